"""LLM proposer and chat client against a local HTTP server speaking OpenAI chat-completions."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from offline.reward.llm import (
    ChatClient,
    LLMError,
    LLMProposer,
    LLMSettings,
    PromptContext,
    extract_code_blocks,
)
from plant.spec import get_family

GOOD = "```python\nband = max(0, abs(zone_air_temperature - temperature_setpoint) - 0.7)\n-10 * band ** 2 - 4 * hvac_power / max(it_power, 1)\n```"
GOOD2 = "```python\n-abs(zone_air_temperature - temperature_setpoint) - hvac_power / max(it_power, 1)\n```"
REFUSED = "```python\nimport os\nos.system('true')\n```"


class FakeOpenAI:
    """Serves scripted replies: each entry is (status, content | None, delay_s)."""

    def __init__(self, script):
        self.script = list(script)
        self.requests: list[dict] = []
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):  # quiet
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                fake.requests.append(
                    {"path": self.path, "body": body, "auth": self.headers.get("Authorization")}
                )
                status, content, delay = fake.script.pop(0) if fake.script else (200, GOOD, 0.0)
                time.sleep(delay)
                if status != 200:
                    payload = json.dumps({"error": {"message": "boom"}}).encode()
                else:
                    payload = json.dumps(
                        {
                            "id": "chatcmpl-1",
                            "object": "chat.completion",
                            "choices": [{"index": 0, "message": {"role": "assistant", "content": content}}],
                            "usage": {"prompt_tokens": 100, "completion_tokens": 20, "total_tokens": 120},
                        }
                    ).encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(payload)))
                    self.end_headers()
                    self.wfile.write(payload)
                except (BrokenPipeError, ConnectionResetError):
                    pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}/v1"

    def close(self):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def server_factory():
    servers = []

    def make(script):
        s = FakeOpenAI(script)
        servers.append(s)
        return s

    yield make
    for s in servers:
        s.close()


def _settings(url, **kw):
    return LLMSettings(url=url, model="test-model", api_key="sk-test", backoff_s=0.0, **kw)


def _proposer(url, **kw):
    fam = get_family("a")
    ctx = PromptContext(fam, "one zone, one CRAC", {"algorithm": "PPO"}, [{"mu": {}, "psi": {}}])
    return LLMProposer(fam, _settings(url, **kw), ctx)


def test_extract_code_blocks():
    text = "intro\n```python\nx = 1\nx\n```\nmore\n```\n2\n```\n```py\n\n```"
    assert extract_code_blocks(text) == ["x = 1\nx", "2"]


def test_endpoint_and_auth(server_factory):
    srv = server_factory([(200, GOOD, 0.0)])
    client = ChatClient(_settings(srv.url))
    reply = client.chat([{"role": "user", "content": "hi"}])
    assert "band" in reply.content and reply.total_tokens == 120
    assert srv.requests[0]["path"] == "/v1/chat/completions"
    assert srv.requests[0]["auth"] == "Bearer sk-test"
    assert srv.requests[0]["body"]["model"] == "test-model"


def test_retries_transient_errors_then_succeeds(server_factory):
    srv = server_factory([(500, None, 0.0), (429, None, 0.0), (200, GOOD, 0.0)])
    client = ChatClient(_settings(srv.url, retries=3))
    client.chat([{"role": "user", "content": "hi"}])
    assert client.usage.requests == 3 and client.usage.failed_requests == 2
    assert client.usage.total_tokens == 120


def test_timeout_is_retried_and_reported(server_factory):
    srv = server_factory([(200, GOOD, 1.0), (200, GOOD, 1.0)])
    client = ChatClient(_settings(srv.url, retries=1, timeout_s=0.2))
    with pytest.raises(LLMError, match="timeout"):
        client.chat([{"role": "user", "content": "hi"}])
    assert client.usage.failed_requests == 2


def test_client_error_is_not_retried(server_factory):
    srv = server_factory([(401, None, 0.0)])
    client = ChatClient(_settings(srv.url, retries=3))
    with pytest.raises(LLMError, match="401"):
        client.chat([{"role": "user", "content": "hi"}])
    assert len(srv.requests) == 1


def test_proposer_retries_bad_replies_with_feedback(server_factory):
    srv = server_factory(
        [
            (200, "I think you should minimise energy.", 0.0),
            (200, REFUSED, 0.0),
            (200, GOOD + "\n" + GOOD2, 0.0),
        ]
    )
    prop = _proposer(srv.url, retries=3)
    cands = prop.propose(2, [], 0)
    assert [c.origin for c in cands] == ["llm", "llm"]
    assert len(srv.requests) == 3
    # the compiler's refusal went back to the model
    last_user = srv.requests[2]["body"]["messages"][-1]["content"]
    assert "Refused" in last_user and "import" in last_user
    u = prop.usage
    assert u["replies_without_code"] == 1 and u["refused_candidates"] == 1
    assert u["prompt_tokens"] == 300 and u["completion_tokens"] == 60 and u["model"] == "test-model"


def test_proposer_prompt_holds_objective_scene_training_and_topk(server_factory):
    from offline.reward.candidates import Candidate, ScoredCandidate, SpecScore

    srv = server_factory([(200, GOOD2, 0.0)])
    prop = _proposer(srv.url)
    sc = SpecScore({"mu": {}, "psi": {}}, 0.3, 0.0, 0.25, 1.0, 0.0, 1.25, 2.0, False)
    top = [ScoredCandidate(Candidate("-hvac_power", "llm", 0), [sc], -10.3, False)]
    prop.propose(1, top, 1)
    prompt = srv.requests[0]["body"]["messages"][-1]["content"]
    fam = get_family("a")
    assert fam.operator_objective in prompt and "one zone, one CRAC" in prompt and "PPO" in prompt
    assert "-hvac_power" in prompt and "temperature_violation=0.300" in prompt


def test_proposer_gives_up_cleanly_when_endpoint_is_down():
    prop = _proposer("http://127.0.0.1:9/v1", retries=1, timeout_s=0.5)
    assert prop.propose(2, [], 0) == []
    assert prop.usage["failed_requests"] == 2


def test_proposer_survives_replies_that_used_to_crash_the_compiler(server_factory):
    """A reply whose code overflowed or recursed in the compiler is refused like any other; the build
    goes on with the next reply."""
    hostile = "```python\n1" + "0" * 400 + "*it_power\n```\n```python\n" + "-" * 3000 + "it_power\n```"
    srv = server_factory([(200, hostile, 0.0), (200, GOOD, 0.0)])
    prop = _proposer(srv.url, retries=2)
    cands = prop.propose(1, [], 0)
    assert len(cands) == 1 and "band" in cands[0].source
    assert prop.usage["refused_candidates"] == 2
    assert "nested too deeply" in srv.requests[1]["body"]["messages"][-1]["content"]
