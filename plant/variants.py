"""Plant variants: scenes that differ from the nominal ones in what real sites differ in.

Each variant is an overlay file in `plant/scenes/variants/` (`base: zone1` + `overrides`, see
`plant.scene.apply_overlay`) with a `variant:` header:

```yaml
variant:
  description: what differs from the nominal scene and why it matters
  families: [a, d, e]     # task families it is meant for (their scene must be the base)
  heldout: false          # true: held out -- no training, tuning or selection may use it
  extrapolation: false    # true (held-out only): deliberately outside the training range of mu
base: zone1
overrides: {acu: {design_airflow: {scale: 0.6}}}
```

`variants("train" | "heldout" | "all")` lists them; `variant_scene(name, family)` loads one for a family;
`plant.make_env(..., variant=name)`, `make_vec_env(..., variant=name)`, `DCManager(..., variant=name)` and
a scenario zone's `variant:` run on it. The held-out split is the transfer bench: nothing in this repository
may train, tune or select on it; code that trains or tunes over variants calls `assert_not_heldout` on its
names. (`plant.variants` at package level is the function; import helpers from `plant.variants` the module.)
Held-out variants marked `extrapolation` (the real-site bench of issue 24: light, contained, step-loaded
rooms) lie outside what the training variants span, on purpose; the others are interpolation.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from plant.scene import SCENE_DIR, Scene, SceneError, load_scene
from plant.spec import FAMILIES, SpecError, get_family

VARIANT_DIR = SCENE_DIR / "variants"
Split = Literal["train", "heldout", "all"]


@dataclass(frozen=True)
class Variant:
    """One shipped plant variant (metadata; `scene()` loads and validates the physics)."""

    name: str
    description: str
    base: str
    families: tuple[str, ...]
    heldout: bool
    path: Path
    extrapolation: bool = False  # held out *and* outside the training range of mu (a site unlike ours)

    def scene(self) -> Scene:
        return load_scene(self.path)


def _parse(path: Path) -> Variant:
    doc = yaml.safe_load(path.read_text())
    head = doc.get("variant") if isinstance(doc, dict) else None
    if not isinstance(head, dict):
        raise SceneError(f"{path}: a variant file needs a 'variant:' header (description, families, heldout)")
    base = str(doc.get("base", ""))
    families = tuple(str(f) for f in head.get("families") or ())
    for f in families:
        if f not in FAMILIES or FAMILIES[f].scene != base:
            raise SceneError(
                f"{path}.variant.families: {f!r} is not a family on scene {base!r} "
                f"(valid: {sorted(k for k, v in FAMILIES.items() if v.scene == base)})"
            )
    if not families:
        raise SceneError(f"{path}.variant.families: at least one family is needed")
    heldout = head.get("heldout", False)
    if not isinstance(heldout, bool):
        raise SceneError(f"{path}.variant.heldout: expected true or false, got {heldout!r}")
    extrapolation = head.get("extrapolation", False)
    if not isinstance(extrapolation, bool) or (extrapolation and not heldout):
        raise SceneError(f"{path}.variant.extrapolation: expected true (held-out variants only) or false")
    description = str(head.get("description", "")).strip()
    return Variant(path.stem, description, base, families, heldout, path, extrapolation)


@cache
def _registry() -> dict[str, Variant]:
    return {p.stem: _parse(p) for p in sorted(VARIANT_DIR.glob("*.yaml"))}


def variants(split: Split = "all", family: str | None = None) -> list[Variant]:
    """Shipped variants of a split (`train`, `heldout` or `all`), optionally only those for `family`."""
    if split not in ("train", "heldout", "all"):
        raise SpecError(f"split must be 'train', 'heldout' or 'all', got {split!r}")
    out = [v for v in _registry().values() if split == "all" or v.heldout == (split == "heldout")]
    if family is not None:
        fam = get_family(family).name
        out = [v for v in out if fam in v.families]
    return out


def get_variant(name: str) -> Variant:
    """The shipped variant `name`, or SpecError listing the valid names."""
    try:
        return _registry()[name]
    except KeyError:
        raise SpecError(f"unknown plant variant {name!r}; shipped variants: {sorted(_registry())}") from None


def variant_scene(name: str, family: str) -> Scene:
    """The scene of variant `name` for `family` (SpecError if the variant is not meant for that family)."""
    v = get_variant(name)
    fam = get_family(family).name
    if fam not in v.families:
        raise SpecError(f"plant variant {name!r} is for families {list(v.families)}, not {fam!r}")
    return v.scene()


def assert_not_heldout(names: list[str] | tuple[str, ...], purpose: str) -> None:
    """Refuse held-out variants for training, tuning or selection (`purpose` names the caller)."""
    bad = [n for n in names if get_variant(n).heldout]
    if bad:
        raise SpecError(f"{purpose} may not use held-out plant variants {bad}; use variants('train')")


def _ratio(x: float, nominal: float) -> str:
    return "1" if abs(x - nominal) <= 1e-9 * max(1.0, abs(nominal)) else f"{x / nominal:.2g}x"


def variants_table(split: Split = "all") -> str:
    """Markdown table of the variants of `split`, every figure read from the loaded scenes (vs their base)."""
    rows = [
        "| variant | families | split | airflow (x nominal) | coil CF / ADP K | capacity (x) | envelope UA (x) "
        "| idle floor | inlet %/K (ref C) | server fans kW | sensor noise K, %RH / lag "
        "| site: aisle r / cooling x IT / load / integration |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for v in variants(split):
        s, b = v.scene(), load_scene(v.base)
        cap = s.room["air_volume"] * s.room["air_capacity_multiplier"], s.room["mass_heat_capacity"]
        cap0 = b.room["air_volume"] * b.room["air_capacity_multiplier"], b.room["mass_heat_capacity"]
        cap_s = (
            _ratio(cap[0], cap0[0])
            if _ratio(cap[0], cap0[0]) == _ratio(cap[1], cap0[1])
            else (f"air {_ratio(cap[0], cap0[0])}, mass {_ratio(cap[1], cap0[1])}")
        )
        k, sn = s.rack, s.sensors
        inlet = f"{100 * k['inlet_sensitivity']:g} ({k['inlet_reference_temperature']:g})" if k[
            "inlet_sensitivity"] else "0"  # fmt: skip
        rows.append(
            f"| `{v.name}` | {', '.join(v.families)} | {'held-out' if v.heldout else 'train'} "
            f"| {_ratio(s.acu['design_airflow'], b.acu['design_airflow'])} "
            f"({s.acu['design_airflow'] / b.server_units:.2f} kg/s/server, "
            f"{s.acu['design_airflow'] / (b.server_units * k['server_peak_power']):.2f} per kW peak) "
            f"| {s.acu['coil_max_contact_factor']:g} / {s.acu['coil_adp_approach']:g} | {cap_s} "
            f"| {_ratio(s.room['envelope_ua'], b.room['envelope_ua'])} "
            f"| {100 * k['server_idle_power'] / k['server_peak_power']:.0f} % of {k['server_peak_power']:g} kW "
            f"| {inlet} | {k['fan_power']:g} "
            f"| {sn['zone_temperature_noise']:g}, {sn['zone_humidity_noise']:g} / {sn['measurement_lag']:g} "
            f"| {_site(s)} |"
        )
    return "\n".join(rows)


def _site(s: Scene) -> str:
    """The real-site fields of a scene in one cell: '-' for an open, unlimited, bursty, direct room."""
    r = s.room["rack_inlet_recirculation"]
    sizing = s.cooling_sizing
    parts = (
        "open" if r >= 1.0 else f"r {r:g}",
        "-" if sizing is None else f"{sizing:.2g}x",
        "bursty" if s.workload is None else f"steps {'/'.join(f'{x:g}' for x in s.workload.levels)}",
        s.integration,
    )
    return "-" if parts == ("open", "-", "bursty", "direct") else " / ".join(parts)


# Mixtures of the training variants (domain randomisation) ------------------------------------------------
MIX_PREFIX = "mix:"
MIX_SEED = 20261216  # the mixture stream's root seed: plant "mix:k" is the same scene in every build
# overlay fields a mixture draws together: the room's heat capacity and its envelope are separate groups
_ENVELOPE_FIELDS = ("envelope_ua", "outdoor_air_flow")


# groups drawn after the others, in this order, so that adding one left every earlier mixture as it was
_LATE_GROUPS = ("acu.coil",)


def _mix_group(group: str, key: str) -> str:
    if group == "room":
        return "room.envelope" if key in _ENVELOPE_FIELDS else "room.capacity"
    if group == "acu" and key.startswith("coil_"):
        return "acu.coil"  # the coil's reach, apart from the unit's airflow
    return group


@cache
def _mix_donors() -> dict[str, list[tuple[str, dict[str, dict[str, dict]]]]]:
    """mixture group -> [(training variant, its overrides of that group)], over both base scenes.

    Every override of a shipped variant is a scale of its base or a value of a rack / sensor field the two
    base scenes define alike, so a donor applies to either base (server fans are a rack property whichever
    zone the racks stand in)."""
    out: dict[str, list[tuple[str, dict[str, dict[str, dict]]]]] = {}
    for v in variants("train"):
        doc = yaml.safe_load(v.path.read_text())
        per: dict[str, dict[str, dict[str, dict]]] = {}
        for group, fields in (doc.get("overrides") or {}).items():
            for key, item in fields.items():
                per.setdefault(_mix_group(group, key), {}).setdefault(group, {})[key] = dict(item)
        for mg, overrides in per.items():
            out.setdefault(mg, []).append((v.name, overrides))
    order = sorted(
        out, key=lambda g: (g in _LATE_GROUPS, _LATE_GROUPS.index(g) if g in _LATE_GROUPS else 0, g)
    )
    return {g: out[g] for g in order}


def mixture_overlay(k: int, family: str) -> dict:
    """The overlay of plant ``mix:<k>`` for `family`: each mixture group (airflow, room heat capacity,
    envelope, rack, sensors, coil) independently keeps the nominal values or moves a uniform fraction t of the
    way to one training variant's (geometric for a scale, linear for a value; a whole-step sensor lag is
    taken at t >= 0.5). Every field stays on a segment from the nominal scene to a training variant, so the
    mixtures span the training subset, while the combinations (low airflow with a heavy room and leaky
    servers, say) are new. Deterministic in `k`; held-out variants are never donors."""
    from plant.scene import SCENE_DIR, _base_value, _overlay_target

    if k < 0:
        raise SpecError(f"plant mixture index must be >= 0, got {k}")
    fam = get_family(family)
    base_doc = yaml.safe_load((SCENE_DIR / f"{fam.scene}.yaml").read_text())
    rng = np.random.default_rng([MIX_SEED, int(k)])
    overrides: dict[str, dict[str, Any]] = {}
    picked: list[str] = []
    for mg, donors in _mix_donors().items():
        j = int(rng.integers(0, len(donors) + 1))  # len(donors): this group stays nominal
        t = float(rng.uniform(0.0, 1.0))
        if j == len(donors):
            continue
        name, groups = donors[j]
        picked.append(f"{mg}<-{name}@{t:.2f}")
        for group, fields in groups.items():
            target = _overlay_target(base_doc, group, f"mix:{k}.{group}")
            for key, item in fields.items():
                if "scale" in item:
                    new = {"scale": float(item["scale"]) ** t}
                else:
                    base, unit = _base_value(target, key, group, f"mix:{k}.{group}.{key}")
                    x = float(item["value"])
                    if key == "measurement_lag":
                        new = {"value": x if t >= 0.5 else base, "unit": unit}
                    elif unit == item["unit"]:
                        new = {"value": base + t * (x - base), "unit": unit}
                    else:  # a unit the base states differently: the donor's value as it is
                        new = dict(item)
                overrides.setdefault(group, {})[key] = new
    overrides.setdefault("building", {})["name"] = f"{fam.scene} mix:{k} ({'; '.join(picked) or 'nominal'})"
    return {"base": fam.scene, "overrides": overrides}


def mixture_scene(k: int, family: str) -> Scene:
    """The validated scene of plant ``mix:<k>`` for `family` (see `mixture_overlay`)."""
    from plant.scene import apply_overlay, parse_scene

    return parse_scene(apply_overlay(mixture_overlay(k, family), str(SCENE_DIR / "mix")), f"mix:{k}")


def parse_mixture(ref: str) -> int | None:
    """`k` of a plant reference ``mix:<k>``; None for any other reference; SpecError if malformed."""
    if not ref.startswith(MIX_PREFIX):
        return None
    tail = ref[len(MIX_PREFIX) :]
    if not tail.isdigit():
        raise SpecError(f"plant {ref!r}: a mixture is 'mix:<k>' with k a whole number >= 0")
    return int(tail)
