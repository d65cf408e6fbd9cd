"""YAML build configuration: package defaults <- family file <- user file <- ``key.path=value`` overrides.

The resolved configuration of a run is dumped beside its artefact (``resolved_config.yaml``), so a build
is reproducible from it alone (``python -m offline build --config models/a/resolved_config.yaml``).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration file or override that cannot be used."""


def _read_yaml(path_or_text: Path | str, what: str) -> dict[str, Any]:
    try:
        data = yaml.safe_load(
            Path(path_or_text).read_text() if isinstance(path_or_text, Path) else path_or_text
        )
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"cannot read {what}: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{what} must be a YAML mapping, got {type(data).__name__}")
    return data


def _package_yaml(name: str) -> dict[str, Any]:
    res = resources.files("offline.configs").joinpath(name)
    if not res.is_file():
        return {}
    return _read_yaml(res.read_text(), f"offline/configs/{name}")


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def apply_override(cfg: dict[str, Any], override: str) -> None:
    """Apply ``a.b.c=value`` (value parsed as YAML) in place; the key path must already exist, so a typo
    is an error instead of a silently ignored setting."""
    if "=" not in override:
        raise ConfigError(f"override {override!r} must look like key.path=value")
    path, raw = override.split("=", 1)
    keys = [k for k in path.strip().split(".") if k]
    if not keys:
        raise ConfigError(f"override {override!r} has an empty key")
    node: Any = cfg
    for i, k in enumerate(keys[:-1]):
        if not isinstance(node, dict) or k not in node:
            raise ConfigError(f"override {override!r}: unknown key {'.'.join(keys[: i + 1])!r}")
        node = node[k]
    if not isinstance(node, dict) or keys[-1] not in node:
        raise ConfigError(f"override {override!r}: unknown key {path.strip()!r}")
    try:
        node[keys[-1]] = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"override {override!r}: bad value: {exc}") from exc


def load_config(
    family: str,
    config_file: str | Path | None = None,
    overrides: Iterable[str] = (),
    budget: str | None = None,
) -> dict[str, Any]:
    """The resolved configuration for ``family``: defaults <- family <- budget preset <- file <- overrides."""
    cfg = _package_yaml("default.yaml")
    if not cfg:
        raise ConfigError("offline/configs/default.yaml is missing")
    cfg = deep_merge(cfg, _package_yaml(f"family_{family}.yaml"))
    if budget and budget != "default":
        preset = _package_yaml(f"budget_{budget}.yaml")
        if not preset:
            raise ConfigError(f"unknown budget preset {budget!r} (offline/configs/budget_<name>.yaml)")
        cfg = deep_merge(cfg, preset)
        cfg["budget"] = budget
    if config_file is not None:
        cfg = deep_merge(cfg, _read_yaml(Path(config_file), str(config_file)))
    cfg["family"] = family
    for o in overrides:
        apply_override(cfg, o)
    return cfg


def dump_config(cfg: Mapping[str, Any], path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(dict(cfg), sort_keys=False))
