#!/bin/sh
# tests/scale/k8s.sh -- deploy/kubernetes.yaml: valid YAML that kubectl would
# accept (a JSON Schema of the fields used, unknown fields rejected), the
# structure the issue asks for, in step with deploy/nginx.conf, and the
# daemon really accepts the manifest's args (run here on 127.0.0.1, port 0).
. tests/lib.sh
HERE=tests/scale
K8S=deploy/kubernetes.yaml
NGINX_CONF=deploy/nginx.conf


# The manifest, then mutants of it the check must reject (tests the checker).
tally $PY $HERE/k8scheck.py "$K8S" "$NGINX_CONF"

# The daemon takes the manifest's args (bind and port swapped for a test).
# (start_daemon adds --port 0 itself)
args=$($PY $HERE/k8scheck.py --daemon-args "$K8S" | awk '
    skip { skip = 0; next }
    $0 == "--port" { skip = 1; next }
    prev == "--bind" { print "127.0.0.1"; prev = ""; next }
    { print; prev = $0 }')
# shellcheck disable=SC2086
if start_daemon $args; then
    ok "phongd starts with the manifest's args ($(echo $args | tr '\n' ' '))"
    [ "$(curl -sS "$URL/healthz")" = ok ] && ok "the liveness path /healthz answers ok" \
        || fail "/healthz did not answer ok"
    code=$(curl -sS -o /dev/null -w '%{http_code}' "$URL/readyz")
    [ "$code" = 200 ] && ok "the readiness path /readyz answers 200 while serving" || fail "/readyz: $code"
    # --max-body from the manifest: exactly the limit passes, one byte more is 413.
    $PY -c 'import sys; b = b"{\"sphere\": {}, \"image\": {\"width\": 2, \"height\": 2}}"; sys.stdout.buffer.write(b + b" " * (8388608 - len(b)))' >"$TMP/at.json"
    cp "$TMP/at.json" "$TMP/over.json"; printf ' ' >>"$TMP/over.json"
    c1=$(curl -sS -o /dev/null -w '%{http_code}' -H 'Content-Type: application/json' --data-binary @"$TMP/at.json" "$URL/v1/render")
    c2=$(curl -sS -o /dev/null -w '%{http_code}' -H 'Content-Type: application/json' --data-binary @"$TMP/over.json" "$URL/v1/render")
    [ "$c1" = 200 ] && [ "$c2" = 413 ] && ok "the manifest's --max-body admits 8388608 bytes and refuses 8388609 (413)" \
        || fail "--max-body from the manifest: 8 MiB -> $c1, 8 MiB + 1 -> $c2"
    t0=$(date +%s)
    if stop_daemon; then ok "SIGTERM: drained and exited 0 in $(( $(date +%s) - t0 )) s"; else fail "SIGTERM: exit status not 0"; fi
else
    fail "phongd refuses the manifest's args: $(cat "$TMP/daemon.log")"
fi
finish
