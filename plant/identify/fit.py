"""Offline identification of mu from a trend log: least squares on the grey-box model, bootstrap over days.

Steps: split the log into day chunks (also at gaps), hold out the last days, fit the IT power model by
least squares on (IT power, utilisation, supply temperature), fit the room model by output-error least
squares (free-run simulation of each training day from its measured start), estimate each parameter's
spread by refitting on days resampled with replacement, and score the 24-hour free-run zone-temperature
RMSE on the held-out days.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from plant.identify.greybox import (
    INLET_REFERENCE_C,
    Inputs,
    RoomParams,
    fit_it_power,
    it_at_reference,
    it_power_predict,
    simulate,
)
from plant.identify.parameters import MU_PARAMETERS, PlantMu
from plant.identify.quality import (
    BoundHit,
    Extrapolation,
    ModeResidual,
    bound_hits,
    correlations,
    day_modes,
    extrapolations,
    per_mode,
)
from plant.identify.site_points import metered_fan_kw, recirculation
from plant.identify.trendlog import TrendLog, TrendLogError
from plant.psychro import AIR_DENSITY, CP_AIR
from plant.scene import Scene
from policy_artefact.plant_mu import knee_unseen

DAY_S = 86400.0
FAST_MASS = 0.2  # a mass node faster than this fraction of the sample period: its capacity is not seen
ROOM_INPUTS = ("zone_air_temperature", "supply_air_temperature", "airflow", "it_power", "outdoor_dry_bulb")


@dataclass(frozen=True)
class FitOptions:
    holdout_days: int = 4
    min_days: int = 4
    bootstrap: int = 16
    seed: int = 0
    min_supply_std_c: float = 0.3  # below this the thermal response is not excited
    min_util_std: float = 0.02
    max_lag: int = 2  # zone-sensor lags tried, in samples


@dataclass
class Identification:
    mu: PlantMu
    spread: dict[str, float]  # standard deviation over the day bootstrap, in the parameter's unit (nan: none)
    interval: dict[str, tuple[float, float]]  # 5..95 % bootstrap range
    identified: dict[str, bool]
    room: RoomParams
    it_theta: tuple[float, ...]  # (a, b, c, d, knee) of plant.identify.greybox.fit_it_power
    train_days: list[int]
    holdout_days: list[int]
    holdout_rmse: list[float]  # 24-h free-run RMSE per held-out day, C
    it_rmse_kw: float
    notes: list[str] = field(default_factory=list)
    # what the result can be trusted for (plant.identify.quality)
    extrapolated: list[Extrapolation] = field(default_factory=list)
    on_bound: list[BoundHit] = field(default_factory=list)
    correlated: list[tuple[str, str, float]] = field(default_factory=list)
    modes: list[ModeResidual] = field(default_factory=list)
    recirculation: float | None = None  # contained aisle: inlet = supply + r (zone - supply); None: zone air
    fan_source: str = "template"  # metered (crac_fan_power) | fitted | template
    design_load_logged: float = math.nan  # kW at u = 1 and the warmest logged inlet (the logged-range line)
    # traces for the report's plots: (time, measured, simulated) per held-out run; (time, measured, model)
    holdout_traces: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    it_trace: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def is_extrapolated(self, name: str) -> bool:
        return any(e.parameter == name for e in self.extrapolated)


# --- chunks -------------------------------------------------------------------------------------------------
def _fill_short(x: np.ndarray, t: np.ndarray, max_gap_s: float) -> np.ndarray:
    """Linear interpolation across runs of missing cells no longer than `max_gap_s` (a BMS data clean-up)."""
    y = x.copy()
    bad = ~np.isfinite(y)
    if not bad.any() or bad.all():
        return y
    good = np.flatnonzero(~bad)
    idx = np.flatnonzero(bad)
    left = np.searchsorted(good, idx) - 1
    ok = (left >= 0) & (left + 1 < good.size)
    li, ri = good[np.clip(left, 0, good.size - 1)], good[np.clip(left + 1, 0, good.size - 1)]
    ok &= (t[ri] - t[li]) <= max_gap_s
    w = np.where(ok, (t[idx] - t[li]) / np.maximum(t[ri] - t[li], 1e-9), 0.0)
    y[idx[ok]] = (x[li] + w * (x[ri] - x[li]))[ok]
    return y


INPUTS = ("supply_air_temperature", "airflow", "it_power", "outdoor_dry_bulb")
FILL_S = 3600.0  # input cells missing for up to an hour are interpolated


def _chunks(
    log: TrendLog, days: np.ndarray, use: set[int]
) -> tuple[Inputs, np.ndarray, list[tuple[int, int]]]:
    """Contiguous runs of rows within each day in `use`, padded into an Inputs batch, and the day of each
    run. Short input blanks are interpolated; a missing zone temperature only drops that residual."""
    names = INPUTS + (("crac_fan_power",) if "crac_fan_power" in log.values else ())
    filled = {n: _fill_short(log.values[n], log.time, FILL_S) for n in names}
    ok = np.all([np.isfinite(filled[n]) for n in names], axis=0)
    tz = log.values["zone_air_temperature"]
    gap = 2.5 * log.period_s
    runs: list[tuple[int, int]] = []
    start = None
    for i in range(log.time.size):
        cont = start is not None and ok[i] and days[i] == days[start] and log.time[i] - log.time[i - 1] <= gap
        if start is not None and not cont:
            if i - start >= 8:
                runs.append((start, i))
            start = None
        if start is None and ok[i] and np.isfinite(tz[i]) and int(days[i]) in use:
            start = i
    if start is not None and log.time.size - start >= 8:
        runs.append((start, log.time.size))
    if not runs:
        raise TrendLogError(
            "zone_air_temperature", "no contiguous run of >= 8 complete samples in these days"
        )
    width = max(b - a for a, b in runs)

    def pad(v: np.ndarray) -> np.ndarray:
        out = np.zeros((len(runs), width))
        for r, (a, b) in enumerate(runs):
            out[r, : b - a] = v[a:b]
            out[r, b - a :] = v[b - 1]
        return out

    dt = np.zeros((len(runs), width))
    valid = np.zeros((len(runs), width), dtype=bool)
    for r, (a, b) in enumerate(runs):
        dt[r, 1 : b - a] = np.diff(log.time[a:b])
        valid[r, 1 : b - a] = True
    dt[~valid] = log.period_s
    inputs = Inputs(
        dt=dt,
        t_supply=pad(filled["supply_air_temperature"]),
        flow=pad(filled["airflow"]),
        p_it=pad(filled["it_power"]),
        t_out=pad(filled["outdoor_dry_bulb"]),
        p_fan=pad(filled["crac_fan_power"]) if "crac_fan_power" in filled else None,
        t_zone=pad(tz),
        valid=valid,
        absolute=log.airflow_absolute,
    )
    return inputs, np.array([days[a] for a, _ in runs]), runs


def _day_index(log: TrendLog) -> np.ndarray:
    t0 = math.floor(log.time[0] / DAY_S) * DAY_S
    return np.floor((log.time - t0) / DAY_S).astype(np.int64)


# --- fits ---------------------------------------------------------------------------------------------------
ROOM_FIELDS = ("m_design", "c_mass", "k_mass", "g_env", "fan_kw")


@dataclass(frozen=True)
class RoomFit:
    params: RoomParams
    on_bound: list[BoundHit]
    correlated: list[tuple[str, str, float]]


def _room_fit(x: Inputs, p0: RoomParams, free: tuple[str, ...]) -> RoomParams:
    return _room_fit_full(x, p0, free).params


def _room_fit_full(x: Inputs, p0: RoomParams, free: tuple[str, ...]) -> RoomFit:
    """Output-error least squares over the chunks; each chunk's initial mass temperature is fitted too
    (a noisy first zone reading would otherwise bias the slow parameters). Also says which parameters
    ended on their bound and which are strongly correlated (plant.identify.quality)."""
    n_chunks = x.dt.shape[0]
    z0 = np.concatenate([np.log([max(getattr(p0, f), 1e-3) for f in free]), np.zeros(n_chunks)])
    lo = np.concatenate([z0[: len(free)] - np.log(20.0), np.full(n_chunks, -5.0)])
    hi = np.concatenate([z0[: len(free)] + np.log(20.0), np.full(n_chunks, 5.0)])

    def params(z: np.ndarray) -> RoomParams:
        return replace(p0, **{f: float(np.exp(v)) for f, v in zip(free, z[: len(free)], strict=True)})

    def resid(z: np.ndarray) -> np.ndarray:
        sim = simulate(params(z), x, z[len(free) :])
        r = (sim - x.t_zone)[:, 1:][x.valid[:, 1:] & np.isfinite(x.t_zone[:, 1:])]
        return np.nan_to_num(r, nan=10.0)

    sol = least_squares(resid, z0, bounds=(lo, hi), x_scale=1.0, diff_step=1e-4, max_nfev=200)
    k = len(free)
    return RoomFit(
        params(sol.x), bound_hits(free, sol.x[:k], lo[:k], hi[:k]), correlations(free, np.asarray(sol.jac))
    )


def _room_cost(x: Inputs, p: RoomParams) -> float:
    r = (simulate(p, x) - x.t_zone)[:, 1:][x.valid[:, 1:] & np.isfinite(x.t_zone[:, 1:])]
    return float(np.sqrt(np.mean(r**2)))


def _shifted(log: TrendLog, lag: int) -> TrendLog:
    """The log with the zone temperature moved `lag` rows earlier (undoing a lagging sensor)."""
    tz = np.full_like(log.values["zone_air_temperature"], np.nan)
    tz[: tz.size - lag] = log.values["zone_air_temperature"][lag:]
    return replace(log, values={**log.values, "zone_air_temperature": tz})


def _sensor_lag(log: TrendLog, days: np.ndarray, train: set[int], p0: RoomParams, free: tuple[str, ...],
                max_lag: int) -> int:  # fmt: skip
    """The zone-sensor lag (samples) whose room fit explains the training days best."""
    costs = []
    for lag in range(max_lag + 1):
        x, _, _ = _chunks(_shifted(log, lag) if lag else log, days, train)
        costs.append(_room_cost(x, _room_fit(x, p0, free)))
    return int(np.argmin(costs))


def _it_fit(p: np.ndarray, u: np.ndarray | None, t_in: np.ndarray) -> np.ndarray:
    """(a, b, c, d, knee) of the IT power model; without utilisation only D's lower bound (NaN elsewhere)."""
    if u is None:
        return np.array([np.percentile(p, 99), 0.0, math.nan, math.nan, math.nan])
    return fit_it_power(p, u, t_in)


def _mu(room: RoomParams, it: np.ndarray) -> PlantMu:
    load, idle, slope = it_at_reference(it) if math.isfinite(it[4]) else (float(it[0]), math.nan, math.nan)
    return PlantMu(
        it_design_load=load,
        airflow_per_it_kw=room.m_design / load,
        thermal_capacity=(room.c_air + room.c_mass) / 1000.0,
        inlet_sensitivity=100.0 * slope,
        idle_fraction=idle,
    )


def template_room(scene: Scene) -> RoomParams:
    r = scene.room
    return RoomParams(
        m_design=float(scene.acu["design_airflow"]),
        c_mass=float(r["mass_heat_capacity"]) * 1000.0,
        k_mass=float(r["mass_air_conductance"]),
        g_env=float(r["envelope_ua"]) + float(r["outdoor_air_flow"]) * CP_AIR,
        fan_kw=float(scene.acu["design_fan_power"]),
        c_air=float(r["air_volume"]) * AIR_DENSITY * CP_AIR * float(r["air_capacity_multiplier"]),
        f_air=float(r["it_heat_to_air_fraction"]),
    )


def _coverage_check(log: TrendLog, days: np.ndarray, opts: FitOptions) -> list[int]:
    """Days with >= 50 % complete rows; refuse naming the point that limits the count."""
    n_days = int(days.max()) + 1
    per_day = max(1.0, DAY_S / log.period_s)
    names = [n for n in ROOM_INPUTS if n in log.values]
    if log.has("workload_utilisation"):
        names.append("workload_utilisation")
    good: dict[str, set[int]] = {}
    for n in names:
        fin = np.isfinite(log.values[n])
        good[n] = {d for d in range(n_days) if fin[days == d].sum() >= 0.5 * per_day}
    usable = set.intersection(*good.values())
    if len(usable) < opts.min_days:
        worst = min(names, key=lambda n: len(good[n]))
        raise TrendLogError(
            worst,
            f"too few days: {len(usable)} day(s) with >= 50 % complete samples ({len(good[worst])} for this "
            f"point); need >= {opts.min_days} ({opts.holdout_days} are held out to score the fit)",
        )
    return sorted(usable)


def identify(log: TrendLog, scene: Scene, opts: FitOptions | None = None) -> Identification:
    """Fit mu from the trend log, starting from (and keeping the unidentifiable parts of) `scene`."""
    opts = opts or FitOptions()
    days = _day_index(log)
    usable = _coverage_check(log, days, opts)
    n_hold = min(opts.holdout_days, len(usable) - 2)
    train, hold = usable[: len(usable) - n_hold], usable[len(usable) - n_hold :]
    mask_train = np.isin(days, train)
    notes: list[str] = []
    tsa = log.values["supply_air_temperature"]
    if np.nanstd(tsa[mask_train]) < opts.min_supply_std_c:
        raise TrendLogError(
            "supply_air_temperature",
            f"no excitation: std {np.nanstd(tsa[mask_train]):.2f} C over the training days (need >= "
            f"{opts.min_supply_std_c:g} C); add a small supply-air setpoint PRBS (docs/plant.md)",
        )
    util = log.values.get("workload_utilisation")
    if util is not None and np.nanstd(util[mask_train]) < opts.min_util_std:
        raise TrendLogError(
            "workload_utilisation",
            f"no excitation: std {np.nanstd(util[mask_train]):.3f} (need >= {opts.min_util_std:g}): the idle "
            "floor and design load need the utilisation to vary",
        )
    if util is None:
        notes.append(
            "no workload_utilisation point: it_design_load is the 99th percentile of IT power (a lower "
            "bound); idle_fraction and inlet_sensitivity are not identifiable"
        )
    flow = log.values["airflow"]
    p0 = template_room(scene)
    free = ["m_design", "c_mass", "k_mass", "g_env"]
    if log.airflow_absolute:
        free.remove("m_design")
        p0 = replace(p0, m_design=float(np.nanpercentile(flow, 99)))
        notes.append("airflow logged in kg/s: the design airflow is its 99th percentile (a lower bound)")
    fan_source = "template"
    if "crac_fan_power" in log.values:
        p0 = replace(p0, fan_kw=metered_fan_kw(log, p0.m_design))
        fan_source = "metered"
        notes.append(f"fan design power from the metered crac_fan_power: {p0.fan_kw:.2f} kW at full flow")
    elif np.nanstd(flow[mask_train]) >= 0.02:
        free.append("fan_kw")
        fan_source = "fitted"
    else:
        notes.append("constant airflow and no crac_fan_power point: fan heat kept at the template's")
    lag = _sensor_lag(log, days, set(train), p0, tuple(free), opts.max_lag)
    if lag:
        notes.append(f"zone temperature sensor lags the inputs by {lag} sample(s): fitted with that lag")
        log = _shifted(log, lag)
    x_train, _, runs_train = _chunks(log, days, set(train))
    x_hold, _, runs_hold = _chunks(log, days, set(hold))

    def it_fit(sel: np.ndarray) -> np.ndarray:
        ok = sel & np.isfinite(log.values["it_power"]) & np.isfinite(t_inlet)
        u = None if util is None else util
        if u is not None:
            ok &= np.isfinite(u)
        return _it_fit(log.values["it_power"][ok], None if u is None else u[ok], t_inlet[ok])

    fit = _room_fit_full(x_train, p0, tuple(free))
    room = fit.params
    # the servers' inlet over each interval: the fitted room's noise-free, exact interval-mean zone
    # temperature (the air settles within a minute of a setpoint step, so an end-point average would not
    # do; a noisy reading would flatten the slope: errors in variables); the reading where not simulated
    t_inlet = log.values["zone_air_temperature"].copy()
    for x_, runs_ in ((x_train, runs_train), (x_hold, runs_hold)):
        mean_ = np.full(x_.dt.shape, np.nan)
        simulate(room, x_, means=mean_)
        for r, (a, b) in enumerate(runs_):
            t_inlet[a + 1 : b] = mean_[r, 1 : b - a]
    recirc = recirculation(log)
    if recirc is not None:  # contained aisle: the servers breathe the supply air plus recirculated zone air
        t_inlet = tsa + recirc * (t_inlet - tsa)
        notes.append(
            f"contained aisle: rack inlet = supply + {recirc:.3f} x (zone - supply), fitted on the "
            "rack_inlet_temperature point; the IT model is fitted on that inlet"
        )
    it = it_fit(mask_train)
    mu = _mu(room, it)
    warm = t_inlet[mask_train & np.isfinite(t_inlet)]
    unseen = knee_unseen(float(warm.max()), "the training days'") if warm.size and util is not None else ""
    if unseen and recirc is None:  # (a contained aisle's inlet: the fit-quality mark says it)
        notes.append(
            f"inlet_sensitivity: {unseen}; the slope is that of the logged range (log days that run warmer)"
        )
    extrap = extrapolations(None if util is None else util[mask_train], t_inlet[mask_train])
    logged_load = mu.it_design_load
    if warm.size and util is not None and math.isfinite(it[4]):
        logged_load = float(it_power_predict(it, np.array([1.0]), np.array([float(warm.max())]))[0])
    # bootstrap over training days
    rng = np.random.default_rng(opts.seed)
    samples = []
    train_arr = np.array(train)
    for _ in range(opts.bootstrap):
        pick = rng.choice(train_arr, size=train_arr.size, replace=True)
        sel = np.zeros(days.size, dtype=bool)
        counts = {int(d): int((pick == d).sum()) for d in set(pick.tolist())}
        x_b, chunk_days, _ = _chunks(log, days, set(counts))
        x_b = _repeat(x_b, np.array([counts[int(d)] for d in chunk_days]))
        for d in counts:
            sel |= days == d
        room_b = _room_fit(x_b, room, tuple(free))
        samples.append(_mu(room_b, it_fit(sel)).as_dict())
    spread: dict[str, float] = {}
    interval: dict[str, tuple[float, float]] = {}
    identified: dict[str, bool] = {}
    for v in MU_PARAMETERS:
        vals = np.array([s[v.name] for s in samples]) if samples else np.array([])
        est = mu.as_dict()[v.name]
        ok = math.isfinite(est) and vals.size > 0 and bool(np.all(np.isfinite(vals)))
        identified[v.name] = ok
        if ok:
            spread[v.name] = float(np.std(vals))
            interval[v.name] = (float(np.percentile(vals, 5)), float(np.percentile(vals, 95)))
        else:
            spread[v.name] = math.nan
            interval[v.name] = (math.nan, math.nan)
    if log.airflow_absolute:
        identified["airflow_per_it_kw"] = False
    if util is None:
        identified.update(it_design_load=False, idle_fraction=False, inlet_sensitivity=False)
    tau_mass = room.c_mass / room.k_mass
    if tau_mass < FAST_MASS * log.period_s:
        identified["thermal_capacity"] = False
        notes.append(
            f"thermal_capacity: the fitted mass node settles in {tau_mass:.0f} s, well inside one "
            f"{log.period_s:.0f} s sample (a light room): the log cannot tell its capacity from the air's "
            "(the value shown is the fit's, not a measurement); the zone is still predicted (free-run RMSE below), "
            "a 1-minute log would resolve it"
        )
    sim = simulate(room, x_hold)
    rmse = []
    for full in (True, False):
        for r in range(sim.shape[0]):
            v = x_hold.valid[r, 1:] & np.isfinite(x_hold.t_zone[r, 1:])
            if not full or x_hold.dt[r, 1:][x_hold.valid[r, 1:]].sum() >= 0.95 * DAY_S - log.period_s:
                rmse.append(float(np.sqrt(np.mean((sim[r, 1:][v] - x_hold.t_zone[r, 1:][v]) ** 2))))
        if rmse:
            break
        notes.append("no held-out day has a 24-h run without a gap: free-run RMSE over the shorter runs")
    traces = [
        (log.time[a:b], x_hold.t_zone[r, : b - a], sim[r, : b - a]) for r, (a, b) in enumerate(runs_hold)
    ]
    modes = per_mode(day_modes(tsa, days, usable), _rmse_by_day(log, days, usable, room))
    pred = it_power_predict(it, util, t_inlet) if util is not None else np.full_like(tsa, it[0])
    okp = np.isfinite(pred) & np.isfinite(log.values["it_power"]) & np.isin(days, hold)
    it_rmse = (
        float(np.sqrt(np.mean((pred[okp] - log.values["it_power"][okp]) ** 2))) if okp.any() else math.nan
    )
    return Identification(
        mu=mu, spread=spread, interval=interval, identified=identified, room=room,
        it_theta=tuple(float(v) for v in it), train_days=train, holdout_days=hold,
        holdout_rmse=rmse, it_rmse_kw=it_rmse, notes=notes, extrapolated=extrap, on_bound=fit.on_bound,
        correlated=fit.correlated, modes=modes, recirculation=recirc, fan_source=fan_source,
        design_load_logged=logged_load, holdout_traces=traces,
        it_trace=(log.time[np.isin(days, hold)], log.values["it_power"][np.isin(days, hold)],
                  pred[np.isin(days, hold)]),
    )  # fmt: skip


def _rmse_by_day(log: TrendLog, days: np.ndarray, usable: list[int], room: RoomParams) -> dict[int, float]:
    """Free-run zone RMSE of each usable day's runs (all rows of the day pooled)."""
    x, chunk_days, _ = _chunks(log, days, set(usable))
    sim = simulate(room, x)
    out: dict[int, list[float]] = {}
    for r, d in enumerate(chunk_days):
        v = x.valid[r, 1:] & np.isfinite(x.t_zone[r, 1:])
        out.setdefault(int(d), []).extend(((sim[r, 1:][v] - x.t_zone[r, 1:][v]) ** 2).tolist())
    return {d: float(np.sqrt(np.mean(e))) if e else math.nan for d, e in out.items()}


def _repeat(x: Inputs, rep: np.ndarray) -> Inputs:
    idx = np.repeat(np.arange(x.dt.shape[0]), rep)
    take = lambda a: None if a is None else a[idx]  # noqa: E731
    return Inputs(
        dt=x.dt[idx], t_supply=x.t_supply[idx], flow=x.flow[idx], p_it=x.p_it[idx], t_out=x.t_out[idx],
        p_fan=take(x.p_fan), t_zone=x.t_zone[idx], valid=x.valid[idx], absolute=x.absolute,
    )  # fmt: skip


__all__ = ["INLET_REFERENCE_C", "FitOptions", "Identification", "identify", "template_room"]
