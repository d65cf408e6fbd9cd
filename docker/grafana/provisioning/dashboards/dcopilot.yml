apiVersion: 1
providers:
  - name: dcopilot
    folder: DCoPilot
    type: file
    options:
      path: /var/lib/grafana/dashboards
