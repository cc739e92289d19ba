#!/bin/sh
# `make run`: start phongd on 127.0.0.1:8080 in the foreground, print the
# playground's URL and, once it answers, render examples/sphere.json once to
# build/sphere.png to show it works.
set -eu
bin=${1:-build/phongd}
port=${PHONGD_PORT:-8080}
cat <<MSG
phongd: starting on http://127.0.0.1:$port (Ctrl-C stops it).

Playground: open http://127.0.0.1:$port/ in a browser.

Or try:

  curl -s -H 'Content-Type: application/json' --data-binary @examples/sphere.json \\
       http://127.0.0.1:$port/v1/render -o sphere.png

MSG
(
    i=0
    while [ $i -lt 100 ]; do
        if curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1; then
            if curl -fsS -H 'Content-Type: application/json' --data-binary @examples/sphere.json \
                "http://127.0.0.1:$port/v1/render" -o build/sphere.png; then
                echo "phongd: rendered examples/sphere.json to build/sphere.png"
            fi
            exit 0
        fi
        sleep 0.1; i=$((i + 1))
    done
) &
exec "$bin" --port "$port"
