"""The closed-loop demo: service on the embedded default, the scenario with DCoPilot and with the
retraining baseline, a per-phase summary and a report folder."""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from plant.bms.client import ServiceClient
from plant.bms.emulator import Emulator, EmulatorMode, RunResult
from plant.bms.report import write_report
from plant.bms.scenario import Scenario, load_scenario
from plant.bms.service_process import ServiceProcess, emulator_env
from plant.bms.summary import (
    clock_warning,
    format_glossary,
    format_phases,
    format_run_info,
    phases,
    run_info,
)
from plant.progress import Stage

log = logging.getLogger("plant.bms")


def progress_bar(label: str) -> Callable[[int, int], None]:
    """The emulator's step callback: a bar on a terminal, one line when the run ends otherwise."""
    state: dict[str, Stage] = {}

    def update(done: int, total: int) -> None:
        stage = state.setdefault("stage", Stage(total, label, unit="steps"))
        stage.update(done - stage.n)
        if done == total:
            stage.close()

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
    db = database_url or f"sqlite:///{(report_dir / 'dcopilot.db').resolve()}"
    env, keys = emulator_env(db, models_dir, "demo")
    results: list[RunResult] = []
    t0 = time.monotonic()
    with ServiceProcess(env, report_dir / "service.log") as svc:
        client = ServiceClient(svc.url, keys["operator"], keys["integrator"])
        info = run_info(client.families(), sc.name, {z.family for z in sc.zones})
        modes: list[EmulatorMode] = ["dcopilot", "retrain"] if baseline else ["dcopilot"]
        for mode in modes:
            log.info("running scenario %s (%g days, %d zones) with %s", sc.name, sc.days, len(sc.zones), mode)
            emu = Emulator(
                sc, client, mode=mode, retrain_window_days=retrain_window_days, step_wall_s=step_wall_s,
                restart_service=svc.restart, progress=progress_bar(mode),
            )  # fmt: skip
            results.append(emu.run())
        client.close()
    rows = [p for res in results for p in phases(res)]
    page = write_report(results, rows, report_dir, info)
    print(f"\nscenario {sc.name}: {sc.days:g} simulated days, {len(sc.zones)} zone(s), "
          f"{time.monotonic() - t0:.0f} s wall; retraining window of the baseline {retrain_window_days:g} days")  # fmt: skip
    print(format_run_info(info))
    print(format_phases(rows))
    for warning in filter(None, map(clock_warning, results)):
        print(warning)
    print(f"\ncolumns:\n{format_glossary()}")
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
        info = run_info(client.families(), sc.name, {z.family for z in sc.zones})
        emu = Emulator(sc, client, mode=args.mode, retrain_window_days=args.retrain_window_days,
                       step_wall_s=args.step_wall_s, progress=progress_bar(args.mode))  # fmt: skip
        res = emu.run()
        rows = phases(res)
        print(f"{format_run_info(info)}\n{format_phases(rows)}", flush=True)
        warning = clock_warning(res)
        if warning:
            print(warning, flush=True)
        if args.report is not None:
            write_report([res], rows, args.report, info)
        if not args.repeat:
            return 0
