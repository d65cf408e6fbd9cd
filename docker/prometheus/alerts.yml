# Alert rules of the DCoPilot demo (loaded by prometheus.yml; docs/operations.md says what each means).
# Checked by tests/docker/test_alert_rules.py: `promtool check rules` and `promtool test rules` with
# tests/docker/alerts_test.yml.
groups:
  - name: dcopilot
    rules:
      # A zone whose BMS went silent: no control step reached any service process for longer than the
      # service's DCOPILOT_ZONE_STALE_AFTER_S (exported as dcopilot_stale_after_seconds). `min by (zone)`:
      # with several replicas the freshest one counts (a zone is served by whichever the gateway reaches).
      - alert: DCoPilotZoneSilent
        expr: >-
          min by (zone) (dcopilot_zone_last_step_age_seconds)
          > on() group_left() max(dcopilot_stale_after_seconds)
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "zone {{ $labels.zone }}: no control step for {{ $value | humanizeDuration }}"
          description: >-
            The service has received no control step for zone {{ $labels.zone }} for
            {{ $value | humanizeDuration }}. The BMS or its gateway is silent: the zone runs on the
            setpoints it last held or on its local fallback law, and the service cannot see its SLA
            (dcopilot_zone_sla_ok reads 0). Check the BMS gateway's connection and its log.
      # The service itself cannot be scraped: every zone's metrics are gone with it.
      - alert: DCoPilotServiceDown
        expr: up{job="dcopilot"} == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "DCoPilot service {{ $labels.instance }} is not answering the Prometheus scrape"
          description: >-
            Prometheus could not scrape {{ $labels.instance }} for a minute: the BMS gateways cannot get
            setpoints from it either (they hold the last ones until valid_until, then run their local law).
