"""Telemetry: IT power and other samples per zone, the mu estimator and telemetry-driven revisions."""
