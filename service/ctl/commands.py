"""The CLI's commands: each calls the API and returns a table (or the JSON with --json)."""

from __future__ import annotations

import argparse
from typing import Any

from service.ctl.client import Client
from service.ctl.tables import block, duration, fmt, number, pairs, plus_minus, table, when


def _mu(z: dict[str, Any]) -> str:
    """The mu estimate with its standard error and status where the zone view has them."""
    if z.get("mu_estimate") is None:
        return "-"
    status = z.get("mu_estimate_status")
    text = plus_minus(z["mu_estimate"], z.get("mu_estimate_stderr"))
    return text + (f" ({status})" if status and status != "ok" else "")


def _zone_row(z: dict[str, Any]) -> list[Any]:
    sla, spec, trust = z.get("sla") or {}, z.get("active_spec"), z.get("policy_trust")
    state = sla.get("state", "unknown")
    if state == "violating":
        state += f" {fmt(sla.get('temperature_violation'))} C"
    elif state == "stale":  # the BMS is silent: how long
        state += f" {duration(sla.get('last_step_age_s'))}"
    return [
        z["id"],
        z["family"],
        state,
        sla.get("mode") or "-",
        trust["state"] if trust else "-",
        f"r{spec['revision']}" if spec else "-",
        pairs(spec["psi"]) if spec else "-",
        _mu(z),
        when(sla.get("last_step_at")),
    ]


def zones_list(c: Client, args: argparse.Namespace) -> Any:
    zones = c.get("/v1/zones")["zones"]
    if args.json:
        return zones
    heads = (
        "zone",
        "family",
        "sla",
        "controller",
        "trust",
        "rev",
        "active sla",
        "mu est.",
        "last step (UTC)",
    )
    return table(heads, [_zone_row(z) for z in zones]) if zones else "no zones"


def zones_show(c: Client, args: argparse.Namespace) -> Any:
    z = c.get(f"/v1/zones/{args.zone}")
    if args.json:
        return z
    sla, spec, trust = z.get("sla") or {}, z.get("active_spec"), z.get("policy_trust")
    items: list[tuple[str, Any]] = [
        ("zone", z["id"]),
        ("title", z.get("title") or "-"),
        ("family", z["family"]),
        ("sla", sla.get("state", "unknown")),
        ("temperature violation C", sla.get("temperature_violation")),
        ("humidity violation %RH", sla.get("humidity_violation")),
        ("controller at last step", sla.get("mode") or "-"),
        ("last step (UTC)", when(sla.get("last_step_at"))),
        (
            "last step age",
            f"{duration(sla.get('last_step_age_s'))} (stale after {duration(sla.get('stale_after_s'))})",
        ),
        (
            "active revision",
            f"r{spec['revision']} by {spec['actor']} at {when(spec['created_at'])}" if spec else "-",
        ),
        ("active psi", pairs(spec["psi"]) if spec else "-"),
        ("active mu", pairs(spec["mu"]) if spec else "-"),
        ("reason", spec["reason"] if spec else "-"),
        ("extrapolated", spec["extrapolated"] if spec else "-"),
        ("policy", z.get("active_policy_id") or "-"),
        ("mu estimate", _mu(z)),
        ("mu estimate status", z.get("mu_estimate_status") or "-"),
        ("mu estimate at", when(z.get("mu_estimate_at"))),
        ("mu change pending since", when(z.get("mu_pending_since"))),
        ("auto mu", z.get("auto_mu")),
    ]
    for p in (z.get("mu_vector") or {}).get("parameters", []):
        why = f" ({p['reason']})" if p.get("reason") else ""
        value = plus_minus(p["estimate"], p.get("stderr"), p["unit"])
        items.append((f"mu {p['name']}", f"{value} [{p['status']}]{why}"))
    if trust:
        items.append(
            (
                "policy trust",
                trust["state"] + (f" since {when(trust['since'])}" if trust.get("since") else ""),
            )
        )
    return block(items)


def specs_list(c: Client, args: argparse.Namespace) -> Any:
    specs = c.get(f"/v1/zones/{args.zone}/specs", limit=args.limit)["specs"]
    if args.json:
        return specs
    rows = []
    for s in specs:
        flags = [f for f, on in (("active", s["active"]), ("extrapolated", s["extrapolated"])) if on]
        if s.get("rollback_of") is not None:
            flags.append(f"rollback of r{s['rollback_of']}")
        rows.append(
            [f"r{s['revision']}", when(s["created_at"]), s["actor"], s["source"], pairs(s["psi"]), pairs(s["mu"]),
             ", ".join(flags) or "-", s["reason"] or "-"]
        )  # fmt: skip
    return (
        table(("rev", "when (UTC)", "who", "source", "psi", "mu", "flags", "why"), rows)
        if rows
        else "no revisions"
    )


def _parse_pairs(items: list[str] | None, option: str) -> dict[str, float] | None:
    if not items:
        return None
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep or not name:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"{option} expects NAME=NUMBER, got {item!r}") from None
    return out


def _parse_units(items: list[str] | None) -> dict[str, str] | None:
    """`--units NAME=UNIT` pairs (the service names the accepted spellings if one is not)."""
    if not items:
        return None
    out: dict[str, str] = {}
    for item in items:
        name, sep, unit = item.partition("=")
        if not sep or not name.strip() or not unit.strip():
            raise UsageError(f"--units expects NAME=UNIT (e.g. temperature_setpoint=F), got {item!r}")
        out[name.strip()] = unit.strip()
    return out


class UsageError(Exception):
    pass


def _draft(args: argparse.Namespace) -> dict[str, Any]:
    body: dict[str, Any] = {"allow_extrapolation": args.allow_extrapolation}
    psi, mu = _parse_pairs(args.psi, "--psi"), _parse_pairs(args.mu, "--mu")
    if psi is not None:
        body["psi"] = psi
    if mu is not None:
        body["mu"] = mu
    units = _parse_units(args.units)
    if units is not None:
        given = {**(psi or {}), **(mu or {})}
        unused = sorted(set(units) - set(given))
        if unused:
            raise UsageError(f"--units names {unused}, which no --psi or --mu gives")
        body["units"] = units
    return body


def _entered(draft: dict[str, Any], name: str) -> str:
    """' (75 F entered)' where the draft gave `name` in another unit, else ''."""
    unit = (draft.get("units") or {}).get(name)
    if unit is None:
        return ""
    value = {**(draft.get("psi") or {}), **(draft.get("mu") or {})}[name]
    return f" ({number(value)} {unit} entered)"


def _preview_text(p: dict[str, Any], draft: dict[str, Any] | None = None) -> str:
    verdict = (
        ("inside the trained envelope: a post would be accepted" if p["inside_envelope"]
         else "outside the trained envelope: accepted as extrapolated (flagged)")
        if p["accepted"] else f"REFUSED: {p['refusal']}"
    )  # fmt: skip
    base = f"r{p['active_revision']}" if p["active_revision"] is not None else "none"
    lines = [
        f"preview for zone {p['zone_id']} against {base}: {verdict}",
        f"mu from the {p['mu_source'].replace('_', ' ')}",
    ]
    if p["changes"]:
        rows = [
            [
                f"{ch['section']}.{ch['name']}",
                ch["unit"],
                fmt(ch["active"]),
                fmt(ch["proposed"]) + _entered(draft or {}, ch["name"]),
            ]
            for ch in p["changes"]
        ]
        lines.append(table(("value", "unit", "active", "proposed"), rows))
    else:
        lines.append("no change against the active revision")
    out = p.get("policy_output")
    if out:
        lines.append(
            f"setpoints at the last recorded step ({when(out['time'])} UTC), before rate limits and the safety layer:"
        )
        rows = [[name, fmt((out["active"] or {}).get(name)), fmt(v)] for name, v in out["proposed"].items()]
        lines.append(table(("setpoint", "active policy", "proposed"), rows))
    return "\n".join(lines)


def specs_preview(c: Client, args: argparse.Namespace) -> Any:
    draft = _draft(args)
    p = c.post(f"/v1/zones/{args.zone}/specs/preview", draft)
    if args.json:
        return p
    if not p["accepted"]:
        raise RefusedError(_preview_text(p, draft))
    return _preview_text(p, draft)


class RefusedError(Exception):
    """A preview that a post would not pass: printed, exit code 1."""


def _revision_text(s: dict[str, Any], what: str) -> str:
    return (
        f"{what}: zone {s['zone_id']} r{s['revision']} is active (psi {pairs(s['psi'])}; mu {pairs(s['mu'])}; "
        f"policy {s['policy_id']}, generated in {number(s['generation_us'] / 1000, 3)} ms)"
    )


def specs_post(c: Client, args: argparse.Namespace) -> Any:
    draft = _draft(args)
    p = c.post(f"/v1/zones/{args.zone}/specs/preview", draft)
    if not p["accepted"]:
        raise RefusedError(_preview_text(p, draft))
    if args.dry_run:
        return p if args.json else _preview_text(p, draft)
    s = c.post(f"/v1/zones/{args.zone}/specs", {**draft, "reason": args.reason})
    return s if args.json else _preview_text(p, draft) + "\n" + _revision_text(s, "posted")


def _rollback_text(p: dict[str, Any]) -> str:
    """The rollback preview: the verdict, what changes against the active revision, mu against the estimate."""
    base = f"r{p['active_revision']}" if p["active_revision"] is not None else "none"
    verdict = "would re-activate it" if p["accepted"] else f"REFUSED: {p['refusal']}"
    lines = [f"rollback of zone {p['zone_id']} to r{p['revision']} (active: {base}): {verdict}"]
    if p["changes"]:
        rows = [
            [f"{ch['section']}.{ch['name']}", ch["unit"], fmt(ch["active"]), fmt(ch["proposed"])]
            for ch in p["changes"]
        ]
        lines.append(table(("value", "unit", "active", "rollback"), rows))
    else:
        lines.append("no change against the active revision")
    est = p.get("mu_estimate")
    if est:
        err = f" ± {fmt(est['stderr'])}" if est.get("stderr") is not None else ""
        lines.append(
            f"mu {est['name']}: rollback {fmt(est['rollback'])}, current estimate {fmt(est['estimate'])}{err} "
            f"({'+' if est['difference'] > 0 else ''}{fmt(est['difference'])})"
        )
    return "\n".join(lines)


def specs_rollback(c: Client, args: argparse.Namespace) -> Any:
    """Preview the rollback (what it would activate), then roll back unless --dry-run."""
    path = f"/v1/zones/{args.zone}/specs/{args.revision}/rollback"
    p = c.post(f"{path}/preview", {"allow_extrapolation": args.allow_extrapolation})
    if not p["accepted"]:
        raise RefusedError(_rollback_text(p))
    if args.dry_run:
        return p if args.json else _rollback_text(p)
    s = c.post(path, {"reason": args.reason, "allow_extrapolation": args.allow_extrapolation})
    if args.json:
        return s
    return _rollback_text(p) + "\n" + _revision_text(s, f"rolled back to r{s['rollback_of']}")


def keys_list(c: Client, args: argparse.Namespace) -> Any:
    keys = c.get("/v1/keys")["keys"]
    if args.json:
        return keys
    rows = [
        [k["name"], k["role"], k["source"], k["key_prefix"] or "-", when(k["created_at"]), when(k["revoked_at"]),
         "active" if k["active"] else "revoked"]
        for k in keys
    ]  # fmt: skip
    return table(("name", "role", "source", "prefix", "created (UTC)", "revoked (UTC)", "state"), rows)
