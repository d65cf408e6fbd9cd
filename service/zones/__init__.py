"""Zones: control loops bound to a family, holding their active spec and policy."""
