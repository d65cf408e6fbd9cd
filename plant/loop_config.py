"""The scene fields of a room's `local_loop:` section (the site's own fan PI, `plant.local_loop`): schema,
defaults and allowed values, apart from the kernel so that `plant.scene` stays free of numba code."""

from __future__ import annotations

from typing import Any

# The site's local fan loop (room `local_loop:`, optional; default direct: the airflow is an action).
LOOP_SCHEMA = {
    "integration": ("mode", None, None),  # direct | supervisory
    "controlled_temperature": ("point", None, None),  # zone_air | rack_inlet
    "proportional_gain": ("1/K", 0.0, 5.0),
    "integral_time": ("s", 1.0, 3600.0),
    "min_airflow_fraction": ("1", 0.05, 1.0),
    "max_airflow_fraction": ("1", 0.05, 1.0),
}
LOOP_DEFAULTS: dict[str, Any] = {
    "integration": "direct",
    "controlled_temperature": "zone_air",
    "proportional_gain": 0.4,
    "integral_time": 60.0,
    "min_airflow_fraction": 0.3,
    "max_airflow_fraction": 1.0,
}
INTEGRATIONS = ("direct", "supervisory")
LOOP_POINTS = ("zone_air", "rack_inlet")
