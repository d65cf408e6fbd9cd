"""Packaged YAML build configurations (``default.yaml`` and ``family_<x>.yaml`` overrides)."""
