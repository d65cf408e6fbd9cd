# promtool unit test of docker/prometheus/alerts.yml (run by tests/docker/test_alert_rules.py).
rule_files:
  - ../../docker/prometheus/alerts.yml
evaluation_interval: 1m
tests:
  - interval: 1m
    input_series:
      # z1: silent from t=0 on both replicas (the age grows a minute per minute)
      - series: 'dcopilot_zone_last_step_age_seconds{zone="z1",instance="a"}'
        values: '0+60x60'
      - series: 'dcopilot_zone_last_step_age_seconds{zone="z1",instance="b"}'
        values: '30+60x60'
      # z2: a step every 15 minutes on replica a; replica b last saw it long ago (only the freshest counts)
      - series: 'dcopilot_zone_last_step_age_seconds{zone="z2",instance="a"}'
        values: '0+60x14 0+60x14 0+60x14 0+60x14'
      - series: 'dcopilot_zone_last_step_age_seconds{zone="z2",instance="b"}'
        values: '5000+60x60'
      - series: 'dcopilot_stale_after_seconds{instance="a"}'
        values: '1800x60'
      - series: 'dcopilot_stale_after_seconds{instance="b"}'
        values: '1800x60'
      - series: 'up{job="dcopilot",instance="a"}'
        values: '1x60'
      - series: 'up{job="dcopilot",instance="b"}'
        values: '1x30 0x30'
    alert_rule_test:
      - eval_time: 30m  # z1 exactly at the threshold: not yet stale
        alertname: DCoPilotZoneSilent
        exp_alerts: []
      - eval_time: 32m  # past it, but pending for 2 minutes
        alertname: DCoPilotZoneSilent
        exp_alerts: []
      - eval_time: 34m
        alertname: DCoPilotZoneSilent
        exp_alerts:
          - exp_labels:
              zone: z1
              severity: warning
            exp_annotations:
              summary: "zone z1: no control step for 34m 0s"
              description: "The service has received no control step for zone z1 for 34m 0s. The BMS or its gateway is silent: the zone runs on the setpoints it last held or on its local fallback law, and the service cannot see its SLA (dcopilot_zone_sla_ok reads 0). Check the BMS gateway's connection and its log."
      - eval_time: 31m
        alertname: DCoPilotServiceDown
        exp_alerts: []
      - eval_time: 32m
        alertname: DCoPilotServiceDown
        exp_alerts:
          - exp_labels:
              job: dcopilot
              instance: b
              severity: critical
            exp_annotations:
              summary: "DCoPilot service b is not answering the Prometheus scrape"
              description: "Prometheus could not scrape b for a minute: the BMS gateways cannot get setpoints from it either (they hold the last ones until valid_until, then run their local law)."
