# DCoPilot images, multi-stage. Two final targets:
#   service  - the online service only (fastapi, sqlalchemy, numpy + safetensors; no torch, no gymnasium,
#              no stable-baselines3): serving runs the artefacts with the numpy runtime of policy_artefact
#   emulator - the simulated plant as a BMS client (numba physics, httpx; no torch)
# Training (torch) does not run in these images: scripts/bootstrap.sh installs the CPU torch wheel first.
# Wheels are installed in builder stages; runtimes hold a venv, the code, the committed artefacts and run as a
# non-root user.
# Reproducible: the Python packages are the locked, tested versions (docker/requirements-<image>.lock, written
# by scripts/lock_deps.py), installed with --no-deps and checked with `pip check`; the base image is pinned
# to a patch release (docs/operations.md says why not by digest and how to pin one). Needs Compose v2.

ARG PYTHON_IMAGE=python:3.11.7-slim-bookworm

FROM ${PYTHON_IMAGE} AS base-builder
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src
COPY pyproject.toml README.md ./
COPY plant ./plant
COPY offline ./offline
COPY service ./service
COPY policy_artefact ./policy_artefact

FROM base-builder AS service-builder
COPY docker/requirements-service.lock ./
RUN pip install --no-deps -r requirements-service.lock && pip install --no-deps . && pip check

FROM base-builder AS emulator-builder
COPY docker/requirements-emulator.lock ./
RUN pip install --no-deps -r requirements-emulator.lock && pip install --no-deps . && pip check

FROM ${PYTHON_IMAGE} AS runtime
RUN useradd --create-home --uid 10001 dcopilot
ENV PATH=/opt/venv/bin:$PATH PYTHONUNBUFFERED=1 NUMBA_CACHE_DIR=/tmp/numba
WORKDIR /app

FROM runtime AS emulator
LABEL org.opencontainers.image.title="dcopilot-emulator"
COPY --from=emulator-builder /opt/venv /opt/venv
USER dcopilot
CMD ["python", "-m", "plant", "emulate", "--scenario", "paper-40-day"]

FROM runtime AS service
LABEL org.opencontainers.image.title="dcopilot-service" \
      org.opencontainers.image.description="Specification-driven data-center cooling control: online service"
COPY --from=service-builder /opt/venv /opt/venv
COPY --chown=dcopilot:dcopilot models ./models
# the default database is a SQLite file in a directory the non-root user owns (a volume keeps it)
RUN install -d -o dcopilot -g dcopilot /var/lib/dcopilot
VOLUME ["/var/lib/dcopilot"]
ENV DCOPILOT_MODELS_DIR=/app/models DCOPILOT_HOST=0.0.0.0 DCOPILOT_PORT=8000 \
    DCOPILOT_DATABASE_URL=sqlite:////var/lib/dcopilot/dcopilot.db
USER dcopilot
EXPOSE 8000
# ready = artefacts loaded and the database answering (/healthz only says the process is alive)
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=5 \
  CMD ["python", "-c", "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2).status != 200)"]
CMD ["python", "-m", "service", "serve", "--host", "0.0.0.0", "--port", "8000"]
