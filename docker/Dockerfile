# DCoPilot images, multi-stage. Two final targets:
#   service  - the online service only (fastapi, sqlalchemy, torch CPU; no gymnasium, no stable-baselines3)
#   emulator - the simulated plant as a BMS client (numba physics, httpx)
# Wheels are installed in builder stages; runtimes hold a venv, the code, the committed artefacts and run as a
# non-root user. torch comes from PyTorch's CPU index, never a CUDA build.

ARG PYTHON_VERSION=3.11

FROM python:${PYTHON_VERSION}-slim AS base-builder
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src
RUN pip install --index-url https://download.pytorch.org/whl/cpu "torch==2.13.0"
COPY pyproject.toml README.md ./
COPY plant ./plant
COPY offline ./offline
COPY service ./service

FROM base-builder AS service-builder
RUN pip install ".[service]"

FROM base-builder AS emulator-builder
RUN pip install ".[plant]" tqdm

FROM python:${PYTHON_VERSION}-slim AS runtime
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
ENV DCOPILOT_MODELS_DIR=/app/models DCOPILOT_HOST=0.0.0.0 DCOPILOT_PORT=8000
USER dcopilot
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=5 \
  CMD ["python", "-c", "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2).status != 200)"]
CMD ["python", "-m", "service", "serve", "--host", "0.0.0.0", "--port", "8000"]
