"""Health, readiness and the Prometheus scrape."""
