"""``python -m offline build --family {a..e|all} [--scene FILE [--site NAME]]`` and ``python -m offline
evaluate`` (console script ``dcopilot-offline``). Paths: artefacts go to ``--out`` (default
``models/<family>``), pools and reports to ``--work-dir`` (default ``runs/build_<family>``); ``evaluate
--build-work`` reads the latter. With ``--scene`` the build is a site artefact ``<family>@<site>`` trained
on that calibrated scene (``models/<family>@<site>``, ``runs/build_<family>@<site>``), by default with the
family's recorded configuration (``models/<family>/resolved_config.yaml``, the one that made the committed
family artefact; ``--config`` or ``--budget`` choose otherwise). ``python -m offline onboard`` runs the whole
site onboarding (identify -> site build -> pin -> acceptance; :mod:`offline.onboarding`)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from offline.common.config import DEFAULT_WORK_DIR, ConfigError, load_config
from offline.manifest import SiteBuild
from plant.spec import FAMILIES
from policy_artefact import SITE_PATTERN, validate_site_name


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dcopilot-offline", description="DCoPilot offline pipeline")
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build the hypernetwork artefact of one or all families")
    b.add_argument("--family", required=True, choices=[*FAMILIES, "all"])
    b.add_argument(
        "--config",
        help="YAML file merged over the packaged defaults (with --scene, default: the family's recorded "
        "models/<family>/resolved_config.yaml)",
    )
    b.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override, e.g. grid.n_mu=3"
    )
    b.add_argument("--budget", default="default", help="budget preset: default | fast | tiny")
    b.add_argument("--grid", help="grid size MUxPSI, e.g. 5x5")
    b.add_argument("--iterations", type=int, help="reward-evolution iterations")
    b.add_argument("--candidates", type=int, help="reward candidates per iteration")
    b.add_argument("--reward-steps", type=int, help="PPO steps per candidate and scoring spec")
    b.add_argument("--expert-steps", type=int, help="PPO steps per expert")
    b.add_argument("--epochs", type=int, help="distillation epochs (max; early stopping)")
    b.add_argument("--seed", type=int)
    b.add_argument("--proposer", choices=["grammar", "llm"])
    b.add_argument("--scoring", choices=["boundary", "interior"], help="interior = ablation w/o boundary")
    b.add_argument("--executor", choices=["local", "ray", "serial"])
    b.add_argument("--workers", type=int, help="executor workers (default: all cores)")
    b.add_argument("--ray-address", help="Ray cluster address (default: start a local Ray)")
    b.add_argument("--out", help="artefact folder (default models/<family>); with --family all, a parent")
    b.add_argument(
        "--work-dir",
        help=f"scratch folder for pools and logs (default {DEFAULT_WORK_DIR}); with --family all, a parent",
    )
    b.add_argument(
        "--scene",
        metavar="FILE",
        help="a calibrated scene YAML (python -m plant identify --out): build the site artefact "
        "<family>@<site> trained on it (env.plants=[FILE]); one family only",
    )
    b.add_argument(
        "--site",
        metavar="NAME",
        help=f"with --scene: the site id, {SITE_PATTERN} (default: the scene file's stem, lower-cased)",
    )
    from offline.evaluation.cli import register
    from offline.onboarding import register as register_onboard

    register(sub)
    register_onboard(sub)
    return p


RECORDED_CONFIG = "resolved_config.yaml"


def site_config(family: str, config: str | None, budget: str, models: Path = Path("models")) -> str | None:
    """The configuration file a site build uses: ``--config`` when given; else, unless a ``--budget``
    preset was asked for, the family's recorded one (``models/<family>/resolved_config.yaml``, what made
    the committed artefact: a site artefact is that family retrained on its scene); else None (packaged
    defaults). Says which on stderr."""
    if config is not None:
        print(f"site build: configuration {config} (--config)", file=sys.stderr)
        return config
    recorded = models / family / RECORDED_CONFIG
    if budget == "default" and recorded.is_file():
        print(
            f"site build: the family's recorded configuration {recorded} (what built models/{family}; "
            "--config FILE or --budget NAME to change)",
            file=sys.stderr,
        )
        return str(recorded)
    why = f"--budget {budget}" if budget != "default" else f"{recorded} does not exist"
    print(f"site build: the packaged defaults offline/configs ({why})", file=sys.stderr)
    return None


def _overrides(args: argparse.Namespace) -> list[str]:
    o = list(args.set)
    if args.grid:
        try:
            m, s = (int(x) for x in args.grid.lower().split("x"))
        except ValueError:
            raise ConfigError(f"--grid must look like 5x5, got {args.grid!r}") from None
        o += [f"grid.n_mu={m}", f"grid.n_psi={s}"]
    for flag, key in (
        ("iterations", "reward.iterations"),
        ("candidates", "reward.candidates"),
        ("reward_steps", "reward.train_steps"),
        ("expert_steps", "experts.total_steps"),
        ("epochs", "distill.epochs"),
        ("seed", "seed"),
        ("proposer", "reward.proposer"),
        ("scoring", "reward.scoring"),
        ("executor", "executor.kind"),
        ("workers", "executor.workers"),
        ("ray_address", "executor.address"),
    ):
        v = getattr(args, flag)
        if v is not None:
            o.append(f"{key}={v}")
    return o


def site_build(args: argparse.Namespace) -> SiteBuild | None:
    """The site of ``--scene``/``--site`` (None without ``--scene``); :class:`ConfigError` naming the flag."""
    if args.scene is None:
        if args.site is not None:
            raise ConfigError("--site: needs --scene (the calibrated scene the site artefact trains on)")
        return None
    if args.family == "all":
        raise ConfigError("--scene: a site artefact is built for one family (--family a..e), not 'all'")
    if any(o.strip().startswith("env.plants=") for o in args.set):
        raise ConfigError("--set env.plants: --scene sets env.plants to the scene; drop one of the two")
    scene = Path(args.scene).resolve()
    from plant.scene import SceneError, load_scene

    try:
        if scene.suffix not in (".yaml", ".yml"):
            raise SceneError(f"expected a .yaml scene file, got {scene.name!r}")
        load_scene(scene)
    except SceneError as exc:
        raise ConfigError(f"--scene {args.scene}: {exc}") from None
    name = args.site if args.site is not None else scene.stem.lower()
    try:
        validate_site_name(name)
    except ValueError as exc:
        flag = (
            "--site" if args.site is not None else f"--site (default from the scene file name {scene.name!r})"
        )
        raise ConfigError(f"{flag}: {exc}; pass --site NAME") from None
    return SiteBuild(site=name, scene=scene)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    if args.cmd in ("evaluate", "onboard"):
        return int(args.func(args, argv[1:]) or 0)
    from offline.pipeline import build_family

    fams = list(FAMILIES) if args.family == "all" else [args.family]
    command = "python -m offline " + " ".join(shlex.quote(a) for a in argv)
    results = []
    t0 = time.perf_counter()
    try:
        site, overrides = site_build(args), _overrides(args)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    config = args.config
    if site is not None:  # the plants the build trains on: the site's scene only
        overrides.append(f"env.plants={json.dumps([str(site.scene)])}")
        config = site_config(args.family, args.config, args.budget)
    for f in fams:
        try:
            cfg = load_config(f, config, overrides, budget=args.budget)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        out = None
        if args.out:
            out = Path(args.out) / f if args.family == "all" else Path(args.out)
        work = None
        if args.work_dir:
            work = Path(args.work_dir) / f if args.family == "all" else Path(args.work_dir)
        results.append(build_family(f, cfg, out_dir=out, work_dir=work, command=command, site=site))
    if len(results) > 1:
        print(f"built {len(results)} families in {time.perf_counter() - t0:.0f} s:")
        for r in results:
            print(f"  {r.family}: {r.artefact} ({r.timings['total makespan']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
