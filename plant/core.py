"""`DCManager`: a batch of scenes of one family with their own (mu, psi), workload and weather clocks.

This is the numpy-facing simulator used by the gymnasium env (batch of one), the SB3 vector env and the BMS
emulator. It owns the state arrays, resets scenes from a numpy Generator, calls the numba kernel and turns its
outputs into named observations and metrics (physical units).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from plant import assets, physics, psychro
from plant import kernel_layout as kl
from plant.identify.parameters import mu_of_scene
from plant.scene import Scene, load_scene
from plant.spec import PREVIOUS_PREFIX, FamilySpec, SpecError, get_family
from plant.weather import load_weather
from plant.workload import WorkloadConfig, step_schedule, workload_schedule
from policy_artefact.plant_context import PARAMETERS as CONTEXT_PARAMETERS
from policy_artefact.plant_context import context_name
from policy_artefact.previous_action import initial_previous_action

STEP_SECONDS = 900.0
STEPS_PER_DAY = 96
DEFAULT_SUBSTEP_SECONDS = 60.0

# Metrics that are means over time vs. totals over an episode.
TOTAL_METRICS = ("water", "evaporation", "drift", "blowdown", "it_energy", "hvac_energy")


class PlantError(ValueError):
    """Bad input to the simulator (non-finite action, malformed batch)."""


class DCManager:
    """Batched simulation of `n` scenes of one family (see plant.physics and plant.assets for the physics).

    The plant is the family's scene, or `scene` (a Scene or scene name/path), or the shipped plant variant
    `variant` (plant.variants). `physical_obs()` is what the controller sees (zone readings through the
    scene's sensors: `measured`), `metrics` and `out` are the true values.

    The workload is `workload` (the bursty AI workload's parameters) or, when that is not given, the
    scene's step load schedule if it has one. In a supervisory scene (`scene.integration`) the site's fan PI
    owns the airflow: the airflow action is ignored, the loop holds `loop_setpoint` (default: each zone's
    SLA temperature setpoint; `set_loop_setpoint`), and `previous_airflow_fraction` reads back the
    achieved airflow.
    """

    def __init__(
        self,
        family: str | FamilySpec,
        mus: Sequence[Any],
        psis: Sequence[Any],
        days: float = 1.0,
        substep_seconds: float = DEFAULT_SUBSTEP_SECONDS,
        scene: Scene | str | None = None,
        workload: WorkloadConfig | None = None,
        start_day: int | None = None,
        variant: str | None = None,
        initial_spread: tuple[float, float] = (-0.5, 0.5),
    ) -> None:
        self.spec = family if isinstance(family, FamilySpec) else get_family(family)
        lo, hi = (float(x) for x in initial_spread)
        if not (np.isfinite(lo) and np.isfinite(hi) and -10.0 <= lo <= hi <= 10.0):
            raise SpecError(
                f"initial_spread must be (low, high) C with -10 <= low <= high <= 10, got {initial_spread!r}"
            )
        # C: range of the initial zone temperature around the setpoint; training widens it so that the
        # experts (and the pool) see recoveries from outside the band, not only a zone kept in it
        self.initial_spread = (lo, hi)
        if len(mus) != len(psis) or len(mus) == 0:
            raise SpecError(f"need as many mu as psi values (got {len(mus)} and {len(psis)}), at least one")
        self.n = len(mus)
        self.mu = [self.spec.parse_mu(m) for m in mus]
        self.psi = [self.spec.parse_psi(p) for p in psis]
        if days <= 0 or not np.isfinite(days):
            raise SpecError(f"days must be a positive number, got {days!r}")
        self.days = float(days)
        self.episode_steps = max(1, round(self.days * STEPS_PER_DAY))
        n_sub = round(STEP_SECONDS / substep_seconds)
        if n_sub < 1 or abs(n_sub * substep_seconds - STEP_SECONDS) > 1e-6:
            raise SpecError(f"substep_seconds must divide {STEP_SECONDS:g} s, got {substep_seconds!r}")
        self.n_sub = n_sub
        if variant is not None:
            if scene is not None:
                raise SpecError("give a scene or a variant, not both")
            from plant.variants import variant_scene

            scene = variant_scene(variant, self.spec.name)
        if scene is None:
            scene = self.spec.scene
        self.scene = load_scene(scene) if isinstance(scene, str) else scene
        self.params = self.scene.params()
        self.weather = load_weather(self.scene.weather_file)
        self.wx = self.weather.table()
        self.workload_cfg = workload or WorkloadConfig()
        self.step_load = self.scene.workload if workload is None else None
        self.supervisory = self.scene.integration == "supervisory"
        # C, the local loop's setpoint per zone (NaN: the zone's SLA temperature setpoint)
        self.loop_setpoint = np.full(self.n, np.nan)
        self.start_day = start_day
        self.plant_mode = 1 if "chilled_water_setpoint" in self.spec.action_names else 0
        self.servers = np.array([m["server_units"] for m in self.mu], dtype=np.float64)
        # the identified plant parameters the policy may observe (policy_artefact.plant_context), per env
        self._context = np.array([self._plant_context(u) for u in self.servers])
        self.psi_arrays = {k: np.array([p[k] for p in self.psi]) for k in self.spec.psi_names}
        self.state = np.zeros((self.n, kl.N_STATE))
        self.minute = np.zeros(self.n)
        self.step_idx = np.zeros(self.n, dtype=np.int64)
        self.schedule = np.zeros((self.n, self.episode_steps + 2))
        self.out = np.zeros((self.n, kl.N_OUT))
        self._act = np.zeros((self.n, kl.N_ACT))
        self._act_index = [
            {
                "supply_air_temperature_setpoint": kl.A_TSA,
                "airflow_fraction": kl.A_FLOW,
                "dehumidifier_command": kl.A_DH,
                "chilled_water_setpoint": kl.A_CHW,
                "tower_fan_speed": kl.A_TOWER,
            }[name]
            for name in self.spec.action_names
        ]
        self.metrics: dict[str, np.ndarray] = {}
        self._accum: dict[str, np.ndarray] = {}
        # the physical actions applied during the last step (family order); what `previous_<action>`
        # observations report when the spec lists them (FamilySpec.with_previous_actions)
        self.prev_actions = np.zeros((self.n, len(self.spec.actions)))
        self._action_dicts = [v.as_dict() for v in self.spec.actions]
        self.applied_actions = np.zeros_like(self.prev_actions)
        # zone sensors the controller reads: true value `lag` steps old plus white noise (scene.sensors)
        sn = self.scene.sensors
        self.sensor_noise = np.array([sn["zone_temperature_noise"], sn["zone_humidity_noise"]])
        self.sensor_lag = int(sn["measurement_lag"])
        self.ideal_sensors = self.sensor_lag == 0 and not self.sensor_noise.any()
        self._true_history = np.zeros((self.n, self.sensor_lag + 1, 2))
        self.measured = np.zeros((self.n, 2))  # [zone air temperature C, zone RH %] as the controller sees
        # unit white noise per scene and step, drawn at reset from the scene's seeded generator
        self._noise = np.zeros((self.n, self.schedule.shape[1], 2)) if self.sensor_noise.any() else None

    # --- spec changes (server installation, SLA change) ---------------------------------------------------
    @property
    def plant_context(self) -> np.ndarray:
        """(n, len(CONTEXT_PARAMETERS)): each env's plant-context parameters (policy_artefact.plant_context)."""
        return self._context.copy()

    def _plant_context(self, server_units: float) -> np.ndarray:
        """This plant's context parameters (``CONTEXT_PARAMETERS`` order) with `server_units` installed."""
        mu = mu_of_scene(self.scene, float(server_units)).as_dict()
        return np.array([mu[name] for name in CONTEXT_PARAMETERS], dtype=np.float64)

    def set_mu(self, i: int, mu: Any) -> None:
        self.mu[i] = self.spec.parse_mu(mu)
        self.servers[i] = self.mu[i]["server_units"]
        self._context[i] = self._plant_context(self.servers[i])

    def set_psi(self, i: int, psi: Any) -> None:
        self.psi[i] = self.spec.parse_psi(psi)
        for k in self.spec.psi_names:
            self.psi_arrays[k][i] = self.psi[i][k]

    # --- reset ---------------------------------------------------------------------------------------------
    def reset_one(self, i: int, rng: np.random.Generator) -> None:
        """New episode for scene i: seeded start day and workload, initial state near the setpoint."""
        day = self.start_day if self.start_day is not None else int(rng.integers(0, 365))
        self.minute[i] = day * 1440.0
        self.step_idx[i] = 0
        n_sched = self.episode_steps + 2
        if self.step_load is not None:
            self.schedule[i] = step_schedule(rng, n_sched, day * 24.0, self.step_load)
        else:
            self.schedule[i] = workload_schedule(rng, n_sched, day * 24.0, self.workload_cfg)
        sp = self.psi[i]["temperature_setpoint"]
        ta = sp + rng.uniform(*self.initial_spread)
        p = self.params
        p_base = assets.rack_it_power(p, self.servers[i], self.schedule[i, 0])
        p_chip, p_sfan, v_sfan = assets.server_inlet_power(p, self.servers[i], p_base, ta)
        p_it = p_chip + p_sfan
        tm = ta + (1.0 - p[kl.P_F_AIR]) * p_chip / assets.mass_air_conductance(p, v_sfan)
        rh = self.psi[i].get("humidity_setpoint", 50.0) / 100.0 + rng.uniform(-0.03, 0.03)
        w = float(psychro.humidity_ratio_from_rh(ta, rh, psychro.P_STD))
        _db, _, _, wb = (float(v) for v in self.wx[int(day * 24) % self.wx.shape[0]])
        first = initial_previous_action(self._action_dicts, {})
        loop_start = first.get("airflow_fraction", 0.5 * (p[kl.P_LOOP_UMIN] + p[kl.P_LOOP_UMAX]))
        # the local loop starts from the initial airflow (its integral term; unused in direct zones)
        self.state[i] = (ta, tm, w, wb + 4.0, loop_start)
        # the observation before the first step is that of a plant already running: the supply air a coil
        # removing the present IT heat at the initial airflow delivers (a BMS's first reading is the coil's
        # actual supply air; a fixed 10 K drop made velocity-form policies start ~5 K too cold)
        supply = ta - self._initial_coil_drop(p_it)
        self.out[i] = 0.0
        self.out[i, kl.OUT["zone_air_temperature"]] = ta
        self.out[i, kl.OUT["zone_relative_humidity"]] = 100.0 * rh
        self.out[i, kl.OUT["supply_air_temperature"]] = supply
        self.out[i, kl.OUT["it_power"]] = p_it
        self.out[i, kl.OUT["chilled_water_temperature"]] = 10.0
        self.out[i, kl.OUT["condenser_water_temperature"]] = wb + 4.0
        self.out[i, kl.OUT["server_fan_power"]] = p_sfan
        self.out[i, kl.O_INLET] = assets.rack_inlet_temperature(p, supply, ta)
        self.out[i, kl.O_FLOW] = loop_start
        self._set_outdoor(i)
        for acc in self._accum.values():
            acc[i] = 0.0
        if self._noise is not None:  # drawn only for noisy sensors: ideal scenes keep their random stream
            self._noise[i] = np.random.default_rng(rng.integers(2**63)).standard_normal(self._noise.shape[1:])
        self._true_history[i] = (ta, 100.0 * rh)
        self._measure(np.array([i]))
        first = initial_previous_action(self._action_dicts, {"supply_air_temperature": supply})
        self.prev_actions[i] = [first[v.name] for v in self.spec.actions]

    def _initial_coil_drop(self, p_it: float) -> float:
        """K: supply below zone air when the coil removes `p_it` kW at the initial airflow (the previous-action
        rule's mid-range fraction), bounded to what a CRAC coil does (2..15 K)."""
        first = initial_previous_action(self._action_dicts, {})
        frac = first.get("airflow_fraction", 1.0)
        drop = p_it / (self.params[kl.P_M_CRAC] * frac * psychro.CP_AIR)
        return float(min(15.0, max(2.0, drop)))

    def _measure(self, rows: np.ndarray) -> None:
        """Sensor readings of `rows` from the true-value history: lagged, plus seeded white noise."""
        self.measured[rows] = self._true_history[rows, self.sensor_lag]
        if self._noise is not None:
            self.measured[rows] += self._noise[rows, self.step_idx[rows]] * self.sensor_noise

    def _set_outdoor(self, i: int) -> None:
        db, w, pres, wb = self.wx[int(self.minute[i] // 60) % self.wx.shape[0]]
        self.out[i, kl.OUT["outdoor_dry_bulb"]] = db
        self.out[i, kl.OUT["outdoor_wet_bulb"]] = wb
        rh_out = 100.0 * psychro.relative_humidity(db, w, pres)
        self.out[i, kl.OUT["outdoor_relative_humidity"]] = min(100.0, rh_out)  # as physics.step reports it

    # --- step ----------------------------------------------------------------------------------------------
    def set_loop_setpoint(self, setpoint: np.ndarray | float) -> None:
        """C: the local loop's temperature setpoint per zone (supervisory scenes), applied from the next
        `set_actions`; NaN restores the zone's SLA temperature setpoint."""
        sp = np.broadcast_to(np.asarray(setpoint, dtype=np.float64), (self.n,)).copy()
        given = ~np.isnan(sp)
        if np.any(given & ~((sp >= 5.0) & (sp <= 45.0))):
            raise PlantError(f"loop_setpoint: expected C within [5, 45] (or NaN), got {sp.tolist()}")
        self.loop_setpoint = sp

    def set_actions(self, act_phys: np.ndarray) -> None:
        """Physical actions (n, n_actions) in family order; non-finite values raise PlantError."""
        a = np.asarray(act_phys, dtype=np.float64).reshape(self.n, len(self._act_index))
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0]
            raise PlantError(
                f"action {self.spec.action_names[bad[1]]!r} of scene {bad[0]} is not finite ({a[tuple(bad)]})"
            )
        lo = np.array([v.low for v in self.spec.actions])
        hi = np.array([v.high for v in self.spec.actions])
        a = np.clip(a, lo, hi)
        self._act[:] = 0.0
        if self.plant_mode == 0:
            self._act[:, kl.A_TOWER] = self.params[kl.P_TW_DEFAULT]
        for j, k in enumerate(self._act_index):
            self._act[:, k] = a[:, j]
        sla = self.psi_arrays["temperature_setpoint"]
        self._act[:, kl.A_LOOP_SP] = np.where(np.isnan(self.loop_setpoint), sla, self.loop_setpoint)
        self.applied_actions = a

    def step(self) -> dict[str, np.ndarray]:
        """Advance every scene one control step with the actions set; returns metrics by name."""
        rows = np.arange(self.n)
        if self.step_idx.max() >= self.schedule.shape[1]:
            i = int(np.argmax(self.step_idx >= self.schedule.shape[1]))
            raise PlantError(
                f"scene {i}: its {self.days:g}-day episode ({self.episode_steps} steps) is over; reset it first"
            )
        util = self.schedule[rows, self.step_idx]
        physics.dc_step(
            self.params,
            self.state,
            self._act,
            self.servers,
            util,
            self.minute,
            self.wx,
            self.plant_mode,
            self.n_sub,
            STEP_SECONDS,
            self.out,
        )
        self.minute += STEP_SECONDS / 60.0
        self.step_idx += 1
        self.prev_actions[:] = self.applied_actions
        if self.supervisory and "airflow_fraction" in self.spec.action_names:
            # the site's loop owned the fan: the BMS reads back the airflow it achieved
            self.prev_actions[:, self.spec.action_names.index("airflow_fraction")] = self.out[:, kl.O_FLOW]
        if not self.ideal_sensors:
            h = self._true_history
            h[:, 1:] = h[:, :-1].copy()
            h[:, 0, 0] = self.out[:, kl.OUT["zone_air_temperature"]]
            h[:, 0, 1] = self.out[:, kl.OUT["zone_relative_humidity"]]
            self._measure(rows)
        self.metrics = self._metrics()
        return self.metrics

    def _metrics(self) -> dict[str, np.ndarray]:
        o = self.out
        ix = kl.OUT
        m = {name: o[:, ix[name]].copy() for name in kl.OUT_NAMES}
        t = m["zone_air_temperature"]
        sp = self.psi_arrays["temperature_setpoint"]
        band = self.spec.sla.get("temperature_band", 1.0)
        m["temperature_violation"] = np.maximum(0.0, np.maximum(t - (sp + band), (sp - band) - t))
        m["temperature_error"] = t - sp
        if "humidity_setpoint" in self.psi_arrays:
            rh = m["zone_relative_humidity"]
            hs = self.psi_arrays["humidity_setpoint"]
            hb = self.spec.sla.get("humidity_band", 5.0)
            m["humidity_violation"] = np.maximum(0.0, np.maximum(rh - (hs + hb), (hs - hb) - rh))
        else:
            m["humidity_violation"] = np.zeros(self.n)
        hvac = (
            m["crac_fan_power"]
            + m["chiller_power"]
            + m["chw_pump_power"]
            + m["cw_pump_power"]
            + m["tower_fan_power"]
            + m["dehumidifier_power"]
        )
        m["hvac_power"] = hvac
        m["hvac_energy"] = hvac * STEP_SECONDS / 3600.0
        it = np.maximum(m["it_power"], 1e-9)
        m["pue"] = (it + hvac) / it
        m["water"] = m["evaporation"] + m["drift"] + m["blowdown"]
        m["wue"] = m["water"] / np.maximum(m["it_energy"], 1e-9)
        return m

    # --- observations --------------------------------------------------------------------------------------
    def physical_obs(self) -> np.ndarray:
        """(n, obs_dim) observation in physical units, family order.

        Zone air temperature and RH are what the sensors read (`measured`: lagged and noisy on variants with
        non-ideal sensors); metrics and violations use the true values.
        """
        rows = np.arange(self.n)
        idx = np.minimum(self.step_idx, self.schedule.shape[1] - 2)
        hour = (self.minute / 60.0) % 24.0
        o = self.out
        ix = kl.OUT
        zone_t = o[:, ix["zone_air_temperature"]] if self.ideal_sensors else self.measured[:, 0]
        zone_rh = o[:, ix["zone_relative_humidity"]] if self.ideal_sensors else self.measured[:, 1]
        values = {
            "zone_air_temperature": zone_t,
            "supply_air_temperature": o[:, ix["supply_air_temperature"]],
            "it_power": o[:, ix["it_power"]],
            "workload_utilisation": self.schedule[rows, idx],
            "workload_next": self.schedule[rows, idx + 1],
            "outdoor_dry_bulb": o[:, ix["outdoor_dry_bulb"]],
            "outdoor_wet_bulb": o[:, ix["outdoor_wet_bulb"]],
            "time_of_day_sin": np.sin(2.0 * np.pi * hour / 24.0),
            "time_of_day_cos": np.cos(2.0 * np.pi * hour / 24.0),
            "zone_relative_humidity": zone_rh,
            "outdoor_relative_humidity": o[:, ix["outdoor_relative_humidity"]],
            "chilled_water_temperature": o[:, ix["chilled_water_temperature"]],
            "condenser_water_temperature": o[:, ix["condenser_water_temperature"]],
        }
        for j, a in enumerate(self.spec.action_names):
            values[PREVIOUS_PREFIX + a] = self.prev_actions[:, j]
        for k, name in enumerate(CONTEXT_PARAMETERS):
            values[context_name(name)] = self._context[:, k]
        return np.stack([values[n] for n in self.spec.obs_names], axis=1)

    def done(self) -> np.ndarray:
        return self.step_idx >= self.episode_steps
