"""Generated policies: the per-process cache of active zone policies, metadata and weights export."""
