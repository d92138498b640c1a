---
# marion-server on one Docker host with the NVIDIA container toolkit
# (docs/operations.md). From the repository root:
#
#   MARION_OPERATOR_TOKEN=$(openssl rand -hex 32) docker compose -f deploy/docker-compose.yml up --build
#
# Without an NVIDIA GPU, remove the deploy: section; the server renders on
# Mesa's llvmpipe.
name: marion

services:
  marion-server:
    image: marion-server:latest
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    # Appended to the image's ENTRYPOINT (marion-server, on 0.0.0.0:8080).
    # The drain timeout must stay below stop_grace_period.
    command: ["--drain-timeout", "30"]
    ports:
      - "${MARION_PORT:-8080}:8080"
    environment:
      # Taken from the shell that runs compose; unset or empty, the operator
      # actions (POST /api/drain, /api/reload) answer 403.
      - MARION_OPERATOR_TOKEN
      - MARION_LOG_LEVEL=${MARION_LOG_LEVEL:-info}
    volumes:
      # Processed data, cost tables and the drivers' shader caches: a restart
      # reads them back instead of processing and timing again.
      - marion-cache:/var/cache/marion
      # A cell of your own: mount it and add "--manifest", "/data/cell.json"
      # to command.
      # - ./data:/data:ro
    healthcheck:
      # The image's check (deploy/healthcheck.sh: /healthz on the port the
      # server wrote to MARION_PORT_FILE), given again because podman-compose
      # builds in the OCI format, which drops the image's HEALTHCHECK.
      test: ["CMD", "/opt/marion/bin/marion-healthcheck"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 10s
    stop_signal: SIGTERM
    # docker stop's default of 10 s would cut the 30 s drain short: SIGKILL
    # comes after stop_grace_period, so it is the drain timeout plus the up
    # to 6 s in which the WebSockets are closed, plus a margin.
    stop_grace_period: 45s
    restart: unless-stopped
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: all
              # graphics: the toolkit injects the EGL and OpenGL driver
              # libraries (the default, compute, would not); utility: nvidia-smi.
              capabilities: [gpu, graphics, utility]

volumes:
  marion-cache:
