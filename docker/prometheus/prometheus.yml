# Prometheus scrape configuration of the DCoPilot demo (docker-compose: target service:8000).
# tests/docker/test_prometheus.py runs Debian's prometheus with this file, the target rewritten to loopback.
global:
  scrape_interval: 5s
  evaluation_interval: 5s
# alert rules (a silent zone, the service down): relative to this file, mounted beside it by docker-compose
rule_files:
  - alerts.yml
scrape_configs:
  - job_name: dcopilot
    metrics_path: /metrics
    static_configs:
      - targets: ["service:8000"]
