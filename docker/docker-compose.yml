# DCoPilot demo: PostgreSQL, the service, the simulated plant as a BMS client, Prometheus, Grafana.
#   docker compose -f docker/docker-compose.yml up --build
# then open Grafana at http://localhost:3000 (dashboard "DCoPilot"), Prometheus at http://localhost:9090,
# the API docs at http://localhost:8000/docs. Keys come from the environment (defaults are for the demo only).
name: dcopilot

x-keys: &keys
  DCOPILOT_OPERATOR_KEY: ${DCOPILOT_OPERATOR_KEY:-demo-operator-key-change-me}
  DCOPILOT_INTEGRATOR_KEY: ${DCOPILOT_INTEGRATOR_KEY:-demo-integrator-key-change-me}

services:
  postgres:
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: dcopilot
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-dcopilot}
      POSTGRES_DB: dcopilot
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U dcopilot -d dcopilot"]
      interval: 5s
      timeout: 3s
      retries: 20

  service:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: service
    image: dcopilot-service:latest
    command: ["python", "-m", "service", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      <<: *keys
      DCOPILOT_DATABASE_URL: postgresql+psycopg://dcopilot:${POSTGRES_PASSWORD:-dcopilot}@postgres:5432/dcopilot
      DCOPILOT_API_KEYS: operator:demo-operator:${DCOPILOT_OPERATOR_KEY:-demo-operator-key-change-me},integrator:demo-integrator:${DCOPILOT_INTEGRATOR_KEY:-demo-integrator-key-change-me},viewer:demo-viewer:${DCOPILOT_VIEWER_KEY:-demo-viewer-key-change-me}
      DCOPILOT_MIGRATE_ON_STARTUP: "true"
      # the emulator's clock runs ~4,500x faster than the wall clock: judge staleness on the zone's own clock
      DCOPILOT_STALENESS_CLOCK: zone
    ports:
      - "8000:8000"
    depends_on:
      postgres:
        condition: service_healthy

  emulator:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: emulator
    image: dcopilot-emulator:latest
    command: ["python", "-m", "plant", "emulate", "--scenario", "paper-40-day", "--step-wall-s", "0.2", "--repeat"]
    environment:
      <<: *keys
      DCOPILOT_URL: http://service:8000
    depends_on:
      service:
        condition: service_healthy

  prometheus:
    image: prom/prometheus:v2.53.0
    command: ["--config.file=/etc/prometheus/prometheus.yml", "--storage.tsdb.retention.time=7d"]
    volumes:
      - ./prometheus/prometheus.yml:/etc/prometheus/prometheus.yml:ro
      - ./prometheus/alerts.yml:/etc/prometheus/alerts.yml:ro
    ports:
      - "9090:9090"
    depends_on:
      - service

  grafana:
    image: grafana/grafana:11.1.0
    environment:
      GF_SECURITY_ADMIN_PASSWORD: ${GRAFANA_ADMIN_PASSWORD:-admin}
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
    ports:
      - "3000:3000"
    depends_on:
      - prometheus

volumes:
  pgdata:
