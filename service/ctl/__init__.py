"""``dcopilot``: the operator CLI over the service's REST API (zones, specs, keys); no database access."""
