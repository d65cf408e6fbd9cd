"""The closed-loop demo: service on the embedded default, the scenario with DCoPilot and with the
retraining baseline, a per-phase summary and a report folder."""

from __future__ import annotations

import logging
import secrets
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from plant.bms.client import ServiceClient
from plant.bms.emulator import Emulator, RunResult
from plant.bms.report import write_report
from plant.bms.scenario import Scenario, load_scenario
from plant.bms.service_process import ServiceProcess
from plant.bms.summary import format_phases, phases

log = logging.getLogger("plant.bms")


def progress_bar(label: str):
    """A tqdm bar when tqdm is installed, else a line every 10 %."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    state: dict[str, Any] = {}

    def update(done: int, total: int) -> None:
        if tqdm is not None:
            bar = state.setdefault(
                "bar", tqdm(total=total, desc=label, unit="step", file=sys.stderr, leave=False)
            )
            bar.update(done - bar.n)
            if done == total:
                bar.close()
        elif done * 10 // total != (done - 1) * 10 // total:
            print(f"{label}: {100 * done // total}%", file=sys.stderr, flush=True)

    return update


def run_demo(
    scenario: str | Scenario = "paper-40-day",
    report_dir: Path = Path("reports/demo"),
    models_dir: Path = Path("models"),
    retrain_window_days: float = 3.0,
    baseline: bool = True,
    step_wall_s: float = 0.0,
    database_url: str | None = None,
) -> tuple[list[RunResult], list[dict[str, Any]]]:
    """Run the demo end to end; returns the runs and the phase table (also printed and written)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    missing = sorted({z.family for z in sc.zones if not (models_dir / z.family / "manifest.json").is_file()})
    if missing:
        raise SystemExit(
            f"no artefact for famil{'y' if len(missing) == 1 else 'ies'} {missing} in {models_dir}/ "
            f"(expected {models_dir}/<family>/manifest.json); build one with "
            f"`python -m offline build --family {missing[0]}` or pass --models"
        )
    if report_dir.exists():
        shutil.rmtree(report_dir)
    report_dir.mkdir(parents=True)
    keys = {"operator": secrets.token_urlsafe(24), "integrator": secrets.token_urlsafe(24)}
    env = {
        "DCOPILOT_DATABASE_URL": database_url or f"sqlite:///{(report_dir / 'dcopilot.db').resolve()}",
        "DCOPILOT_MODELS_DIR": str(models_dir.resolve()),
        "DCOPILOT_API_KEYS": ",".join(f"{role}:{key}" for role, key in keys.items()),
        "DCOPILOT_ACCESS_LOG": "false",
        "DCOPILOT_STALENESS_CLOCK": "zone",  # simulated time runs ahead of the wall clock
    }
    results: list[RunResult] = []
    t0 = time.monotonic()
    with ServiceProcess(env, report_dir / "service.log") as svc:
        client = ServiceClient(svc.url, keys["operator"], keys["integrator"])
        modes = ["dcopilot", "retrain"] if baseline else ["dcopilot"]
        for mode in modes:
            log.info("running scenario %s (%g days, %d zones) with %s", sc.name, sc.days, len(sc.zones), mode)
            emu = Emulator(
                sc, client, mode=mode, retrain_window_days=retrain_window_days, step_wall_s=step_wall_s,
                restart_service=svc.restart, progress=progress_bar(mode),
            )  # fmt: skip
            results.append(emu.run())
        client.close()
    rows = [p for res in results for p in phases(res)]
    page = write_report(results, rows, report_dir)
    print(f"\nscenario {sc.name}: {sc.days:g} simulated days, {len(sc.zones)} zone(s), "
          f"{time.monotonic() - t0:.0f} s wall; retraining window of the baseline {retrain_window_days:g} days")  # fmt: skip
    print(format_phases(rows))
    print(f"\nreport: {page}")
    return results, rows


def run_emulator(args: Any) -> int:
    """`python -m plant emulate`: the emulator against a service somebody else runs (e.g. docker-compose)."""
    client = ServiceClient(args.url, args.operator_key, args.integrator_key, retry_for_s=args.wait_s)
    deadline = time.monotonic() + args.wait_s
    while not client.ready():
        if time.monotonic() > deadline:
            log.error("service at %s not ready after %.0f s", args.url, args.wait_s)
            return 1
        time.sleep(1.0)
    sc = load_scenario(args.scenario)
    while True:
        emu = Emulator(sc, client, mode=args.mode, retrain_window_days=args.retrain_window_days,
                       step_wall_s=args.step_wall_s, progress=progress_bar(args.mode))  # fmt: skip
        res = emu.run()
        rows = phases(res)
        print(format_phases(rows), flush=True)
        if args.report is not None:
            write_report([res], rows, args.report)
        if not args.repeat:
            return 0
