"""API keys over HTTP: who am I (any role), and the key list (admin) for the operator CLI and console."""
