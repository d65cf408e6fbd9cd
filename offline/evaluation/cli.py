"""``python -m offline evaluate`` (also ``python -m offline.evaluation evaluate``): the held-out evaluation
of every family's artefact against the baselines (tables, figures, ``<out>/raw``)."""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from offline.common.config import DEFAULT_WORK_DIR as DEFAULT_BUILD_WORK
from plant.spec import FAMILIES

# = runner.ALL_METHODS (kept here so building the parser imports nothing heavy; a test checks they agree)
METHODS = (
    "pid",
    "fixed_drl",
    "cpn",
    "abl",
    "piecewise",
    "dcopilot_small",
    "dcopilot",
    "maml",
    "pearl",
    "oracle",
    "mpc",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--family", default="all", help=f"{','.join(FAMILIES)}, a comma list, or all")
    p.add_argument("--budget", default="quick", choices=["quick", "full", "smoke"])
    p.add_argument("--out", default="results", help="results folder (tables, figures, raw/)")
    p.add_argument("--methods", default="all", help=f"comma list of {','.join(METHODS)} (default all)")
    p.add_argument("--models", default="models", help="artefact root (models/<family>/manifest.json)")
    p.add_argument("--cache", default="runs/eval_cache", help="cache of trained baselines and episodes")
    p.add_argument(
        "--build-work",
        default=DEFAULT_BUILD_WORK,
        help="a family's build work folder ({family} is replaced; the build's --work-dir), read while its "
        f"artefact does not exist yet (default {DEFAULT_BUILD_WORK})",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figure experiments")
    p.add_argument("--tables-only", action="store_true", help="rebuild tables/figures from <out>/raw only")
    p.add_argument(
        "--all",
        action="store_true",
        help="the whole evaluation: every family and method at the full budget, the figures, then the "
        "transfer table on the plant variants with MAML and PEARL (<out>/transfer); progress and a time "
        "estimate as it goes (overrides --family, --budget, --methods, --no-figures)",
    )


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``evaluate`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser("evaluate", help="held-out evaluation against baselines (Table I, figures)")
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def _families(arg: str) -> list[str]:
    if arg == "all":
        return list(FAMILIES)
    fams = [f.strip().lower() for f in arg.split(",") if f.strip()]
    bad = [f for f in fams if f not in FAMILIES]
    if bad:
        raise SystemExit(f"error: unknown family {bad}; choose from {list(FAMILIES)} or all")
    return fams


def _methods(arg: str) -> list[str]:
    if arg == "all":
        return list(METHODS)
    ms = [m.strip() for m in arg.split(",") if m.strip()]
    bad = [m for m in ms if m not in METHODS]
    if bad:
        raise SystemExit(f"error: unknown method {bad}; choose from {METHODS}")
    return ms


def machine() -> dict[str, Any]:
    import os

    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": len(os.sched_getaffinity(0)),
        "gpu": "none used",
    }


def run(args: argparse.Namespace, argv: list[str] | None = None) -> int:
    from offline.evaluation import figures, report
    from offline.evaluation.budgets import get_budget
    from offline.evaluation.progress import Progress
    from offline.evaluation.runner import planned_stages, run_family

    if args.all:
        args.family, args.budget, args.methods, args.no_figures = "all", "full", "all", False
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    budget = get_budget(args.budget)
    t0 = time.perf_counter()
    families, methods = _families(args.family), _methods(args.methods)
    cmd = _command(argv)
    if not args.tables_only:
        stages = planned_stages(families, methods, not args.no_figures)
        stages += [(f, "transfer") for f in families] if args.all else []
        progress = Progress(stages)
        for f in families:
            run_family(
                f,
                budget,
                methods,
                out,
                Path(args.models),
                Path(args.cache),
                Path(args.build_work.format(family=f)),
                figures=not args.no_figures,
                progress=progress,
            )
        if args.all:
            from offline.evaluation import transfer

            for f in families:
                transfer.write_family(
                    f,
                    transfer.TransferSettings(models=Path(args.models), results=out, meta_rl=True),
                    out / "transfer",
                    cache=Path(args.cache),
                    command=cmd,
                )
                progress.done(f, "transfer")
    prev = json.loads((out / "run.json").read_text()) if (out / "run.json").exists() else {}
    history = list(prev.get("commands", []))
    if not args.tables_only:
        history.append(
            {
                "command": cmd,
                "wall_s": round(time.perf_counter() - t0, 1),
                "at": time.strftime("%Y-%m-%dT%H:%M:%S"),
            }
        )
    # the stamps name the command that made the numbers: a --tables-only rebuild keeps the run's
    made_by = str(prev.get("command", cmd)) if args.tables_only else cmd
    meta: dict[str, Any] = {
        "command": made_by,
        "commands": history,
        "machine": machine(),
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    if args.tables_only:
        meta["tables_rebuilt_by"] = cmd
    text = report.write(out, meta, Path(args.models))
    figures.write_all(out, made_by)
    print(text)
    (out / "run.json").write_text(json.dumps(meta, indent=1))
    return 0


def _command(argv: list[str] | None) -> str:
    return "python -m offline.evaluation evaluate " + " ".join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])
    )


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="python -m offline.evaluation", description="DCoPilot evaluation")
    sub = p.add_subparsers(dest="cmd", required=True)
    register(sub)
    from offline.evaluation import service_gap, transfer

    transfer.register(sub)
    service_gap.register(sub)
    args = p.parse_args(argv)
    return args.func(args, argv[1:])
