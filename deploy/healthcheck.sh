#!/bin/sh
# The container health check (deploy/Dockerfile installs this as
# /opt/marion/bin/marion-healthcheck; deploy/docker-compose.yml runs it):
# GET /healthz on the port marion-server listens on, which it writes to
# MARION_PORT_FILE once bound. So the check follows `--port 9000` after the
# image name and `-e MARION_PORT=9000` alike, where a fixed port would report
# a serving container unhealthy. Exit 0: healthy; anything else: not, with
# the reason on stderr (docker inspect and podman healthcheck run show it).
set -eu

file=${MARION_PORT_FILE:-}
if [ -z "$file" ]; then
    echo "MARION_PORT_FILE is not set: the health check cannot know the port" >&2
    exit 1
fi
if ! port=$(cat "$file" 2>/dev/null) || [ -z "$port" ]; then
    echo "$file is missing or empty: marion-server is not listening (yet)" >&2
    exit 1
fi
case $port in
    *[!0-9]*)
        echo "$file holds \"$port\", not a port number" >&2
        exit 1
        ;;
esac
exec curl --fail --silent --show-error --max-time 2 --output /dev/null \
    "http://127.0.0.1:$port/healthz"
