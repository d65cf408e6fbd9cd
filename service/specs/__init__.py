"""Spec revisions: (mu, psi) per zone with who/when/why; posting one generates and activates a policy."""
