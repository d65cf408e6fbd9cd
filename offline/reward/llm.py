"""LLM reward proposer over any OpenAI-compatible chat-completions endpoint (hosted APIs, vLLM, Ollama).

Configuration: ``reward.llm.url`` / ``model`` / ``api_key`` in the build config, else the environment
variables ``DCOPILOT_LLM_URL`` (base URL, e.g. ``http://127.0.0.1:8000/v1``; ``/chat/completions`` is
appended unless already there), ``DCOPILOT_LLM_MODEL`` and ``DCOPILOT_LLM_API_KEY`` (optional for local
servers).

The prompt holds the operator objective, the scene description, the training configuration, the reward
language and the top-k candidates with their boundary scores. Replies are parsed for fenced code blocks;
each is compiled by :mod:`offline.reward.compiler`. Replies without code, code the compiler refuses,
timeouts, connection errors and 5xx/429 responses are retried (with the compiler's messages fed back);
every attempt is reported in :attr:`LLMProposer.events` and token usage is summed in
:attr:`LLMProposer.usage` (recorded in the artefact manifest).
"""

from __future__ import annotations

import json
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import httpx

from offline.common.config import LLMConfig
from offline.reward.candidates import Candidate, ScoredCandidate
from offline.reward.compiler import RewardCompileError, compile_reward, reward_names
from plant.spec import METRICS, FamilySpec


class LLMError(RuntimeError):
    """The endpoint could not produce a usable reply within the retry budget."""


@dataclass
class LLMSettings:
    url: str
    model: str
    api_key: str | None = None
    timeout_s: float = 60.0
    retries: int = 3
    temperature: float = 0.8
    max_tokens: int = 1200
    backoff_s: float = 1.0

    @classmethod
    def resolve(cls, section: LLMConfig | Mapping[str, Any] | None = None) -> LLMSettings | None:
        """Settings from the config section, falling back to the environment; ``None`` when no URL/model."""
        cfg = section.model_dump() if isinstance(section, LLMConfig) else dict(section or {})
        url = cfg.get("url") or os.environ.get("DCOPILOT_LLM_URL")
        model = cfg.get("model") or os.environ.get("DCOPILOT_LLM_MODEL")
        if not url or not model:
            return None
        return cls(
            url=str(url),
            model=str(model),
            api_key=cfg.get("api_key") or os.environ.get("DCOPILOT_LLM_API_KEY") or None,
            timeout_s=float(cfg.get("timeout_s", 60.0)),
            retries=int(cfg.get("retries", 3)),
            temperature=float(cfg.get("temperature", 0.8)),
            max_tokens=int(cfg.get("max_tokens", 1200)),
        )

    @property
    def endpoint(self) -> str:
        u = self.url.rstrip("/")
        return u if u.endswith("/chat/completions") else u + "/chat/completions"


@dataclass
class ChatReply:
    content: str
    prompt_tokens: int
    completion_tokens: int
    total_tokens: int
    latency_s: float


@dataclass
class Usage:
    requests: int = 0
    failed_requests: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    prompt_chars: int = 0
    refused_candidates: int = 0
    replies_without_code: int = 0

    def as_dict(self, model: str) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["model"] = model
        d["proposer"] = "llm"
        d["average_prompt_chars"] = round(self.prompt_chars / self.requests, 1) if self.requests else 0
        return d


class ChatClient:
    """Minimal chat-completions client with retries on transient failures."""

    def __init__(self, settings: LLMSettings, transport: httpx.BaseTransport | None = None) -> None:
        self.settings = settings
        headers = {"Content-Type": "application/json"}
        if settings.api_key:
            headers["Authorization"] = f"Bearer {settings.api_key}"
        self._http = httpx.Client(timeout=settings.timeout_s, headers=headers, transport=transport)
        self.usage = Usage()
        self.events: list[dict[str, Any]] = []

    def close(self) -> None:
        self._http.close()

    def chat(self, messages: Sequence[Mapping[str, str]]) -> ChatReply:
        s = self.settings
        body = {
            "model": s.model,
            "messages": list(messages),
            "temperature": s.temperature,
            "max_tokens": s.max_tokens,
        }
        last = "no attempt"
        for attempt in range(s.retries + 1):
            t0 = time.perf_counter()
            self.usage.requests += 1
            self.usage.prompt_chars += sum(len(m["content"]) for m in messages)
            try:
                resp = self._http.post(s.endpoint, json=body)
            except httpx.TimeoutException:
                last = f"timeout after {s.timeout_s:g} s"
            except httpx.HTTPError as exc:
                last = f"connection error: {exc}"
            else:
                if resp.status_code == 200:
                    try:
                        reply = _parse_reply(resp.json(), time.perf_counter() - t0)
                    except (ValueError, KeyError, TypeError, IndexError) as exc:
                        last = f"malformed reply: {exc}"
                    else:
                        self.usage.prompt_tokens += reply.prompt_tokens
                        self.usage.completion_tokens += reply.completion_tokens
                        self.usage.total_tokens += reply.total_tokens
                        self.events.append({"attempt": attempt, "ok": True, "latency_s": reply.latency_s})
                        return reply
                elif resp.status_code == 429 or resp.status_code >= 500:
                    last = f"HTTP {resp.status_code}: {resp.text[:200]}"
                else:
                    self.usage.failed_requests += 1
                    self.events.append({"attempt": attempt, "ok": False, "error": f"HTTP {resp.status_code}"})
                    raise LLMError(f"{s.endpoint} answered HTTP {resp.status_code}: {resp.text[:300]}")
            self.usage.failed_requests += 1
            self.events.append({"attempt": attempt, "ok": False, "error": last})
            if attempt < s.retries:
                time.sleep(s.backoff_s * (2**attempt))
        raise LLMError(f"{s.endpoint}: no usable reply after {s.retries + 1} attempts (last: {last})")


def _parse_reply(data: Any, latency: float) -> ChatReply:
    content = data["choices"][0]["message"]["content"]
    if not isinstance(content, str):
        raise ValueError("choices[0].message.content is not a string")
    usage = data.get("usage") or {}
    pt = int(usage.get("prompt_tokens", 0) or 0)
    ct = int(usage.get("completion_tokens", 0) or 0)
    tt = int(usage.get("total_tokens", pt + ct) or pt + ct)
    return ChatReply(content, pt, ct, tt, latency)


_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_+-]*)[ \t]*\n(.*?)```", re.DOTALL)


def extract_code_blocks(text: str) -> list[str]:
    """Fenced code blocks of a reply (any language tag), stripped; empty blocks dropped."""
    return [m.group(2).strip() for m in _FENCE.finditer(text) if m.group(2).strip()]


LANGUAGE_HELP = """A reward form is a short program in a restricted expression language (a subset of Python):
- statements: `name = expression` assignments, then ONE final expression (the reward per 15-minute step);
- numbers, + - * / ** %, comparisons (give 0/1), `and`/`or`/`not`, `x if cond else y`;
- functions: abs, min, max (elementwise, 2+ args), clip(x, lo, hi), exp, sqrt; nothing else may be called;
- no imports, attributes, subscripts, strings, lambdas, comprehensions, loops or function definitions;
- variables are looked up by bare name, all in physical units (listed below)."""


@dataclass
class PromptContext:
    family: FamilySpec
    scene: str
    training: Mapping[str, Any]
    scoring_specs: Sequence[Mapping[str, Any]]
    extra: dict[str, Any] = field(default_factory=dict)


def build_prompt(ctx: PromptContext, n: int, top_k: Sequence[ScoredCandidate]) -> list[dict[str, str]]:
    fam = ctx.family
    names = reward_names(fam)
    lines = []
    for v in fam.observations:
        lines.append(f"  {v.name} [{v.unit}] observation, {v.low:g}..{v.high:g}: {v.description}")
    for v in fam.actions:
        lines.append(f"  {v.name} [{v.unit}] action, {v.low:g}..{v.high:g}: {v.description}")
    for m, unit in METRICS.items():
        if names.get(m) == "metrics":
            lines.append(f"  {m} [{unit}] plant metric of the step")
    for v in fam.psi:
        lines.append(f"  {v.name} [{v.unit}] SLA parameter psi, {v.low:g}..{v.high:g}: {v.description}")
    for k, val in fam.sla.items():
        lines.append(f"  {k} = {val:g} SLA constant (half-width of the band)")
    system = (
        "You design reward functions for deep reinforcement learning controllers of data-center cooling. "
        "You answer with reward forms only, each in its own ```python fenced block."
    )
    user = [
        f"Operator objective: {fam.operator_objective}",
        f"Task family ({fam.name}): {fam.title}. mu: {', '.join(v.name for v in fam.mu)}; "
        f"psi: {', '.join(v.name for v in fam.psi)}. SLA: {json.dumps(dict(fam.sla))}.",
        f"Scene: {ctx.scene}",
        f"Training configuration: {json.dumps(dict(ctx.training), default=str)}",
        "Candidates are scored by training a short policy at each of these specs and measuring the mean "
        f"SLA violation and the objective: {json.dumps(list(ctx.scoring_specs), default=str)}",
        "",
        LANGUAGE_HELP,
        "Available names:",
        *lines,
        "",
        "The same form is used for every (mu, psi); it must refer to psi by name (not hard-code a setpoint). "
        "It should keep the temperature inside the band at every spec, with a margin, while minimising "
        "the objective, and keep rewards roughly within [-10, 1] per step.",
    ]
    if top_k:
        user.append("")
        user.append("Best candidates so far with their scores per scoring spec (lower objective is better):")
        for i, sc in enumerate(top_k):
            rows = [
                f"    {s.spec} -> temperature_violation={s.temperature_violation:.3f} C, "
                f"humidity_violation={s.humidity_violation:.3f} %RH, objective={s.objective:.4f}, "
                f"sla_met={s.sla_met}"
                for s in sc.scores
            ]
            user.append(f"#{i + 1} fitness={sc.fitness:.4f} sla_met_all={sc.sla_met_all}")
            user.append("```python\n" + sc.candidate.source + "\n```")
            user.extend(rows)
    user.append("")
    user.append(f"Propose {n} new, improved reward forms, each in its own ```python block.")
    return [{"role": "system", "content": system}, {"role": "user", "content": "\n".join(user)}]


class LLMProposer:
    """Proposes candidates by asking the LLM; retries with the compiler's feedback until ``n`` are valid."""

    name = "llm"

    def __init__(
        self, family: FamilySpec, settings: LLMSettings, ctx: PromptContext, client: ChatClient | None = None
    ) -> None:
        self.family = family
        self.settings = settings
        self.ctx = ctx
        self.client = client or ChatClient(settings)
        self.seen: set[str] = set()

    @property
    def usage(self) -> dict[str, Any]:
        return self.client.usage.as_dict(self.settings.model)

    @property
    def events(self) -> list[dict[str, Any]]:
        return self.client.events

    def propose(self, n: int, history: Sequence[ScoredCandidate], iteration: int) -> list[Candidate]:
        messages = build_prompt(self.ctx, n, history)
        out: list[Candidate] = []
        for _round in range(self.settings.retries + 1):
            try:
                reply = self.client.chat(messages)
            except LLMError as exc:
                self.client.events.append({"iteration": iteration, "ok": False, "error": str(exc)})
                break
            blocks = extract_code_blocks(reply.content)
            feedback: list[str] = []
            if not blocks:
                self.client.usage.replies_without_code += 1
                feedback.append("Your reply contained no fenced code block.")
            for b in blocks:
                try:
                    compile_reward(b, self.family)
                except RewardCompileError as exc:
                    self.client.usage.refused_candidates += 1
                    feedback.append(f"Refused:\n```python\n{b}\n```\nreason: {exc}")
                    continue
                if b in self.seen:
                    continue
                self.seen.add(b)
                out.append(Candidate(source=b, origin="llm", iteration=iteration))
                if len(out) >= n:
                    break
            self.client.events.append(
                {
                    "iteration": iteration,
                    "blocks": len(blocks),
                    "accepted": len(out),
                    "refused": len(feedback),
                }
            )
            if len(out) >= n:
                break
            messages = [
                *messages,
                {"role": "assistant", "content": reply.content},
                {
                    "role": "user",
                    "content": "\n\n".join(feedback)
                    + f"\n\nI still need {n - len(out)} valid, new reward forms in ```python blocks.",
                },
            ]
        return out
