#!/bin/sh
# The running daemon answers as api/openapi.yaml says: for each endpoint and
# each error status that can be provoked from outside, the status and media
# type are declared by the document, the body is valid against the declared
# schema (problem types included), the declared headers are present, and
# GET /v1/openapi.yaml serves api/openapi.yaml byte for byte.
. tests/lib.sh
DOC=api/openapi.yaml


if [ ! -x "$PHONGD" ]; then fail "$PHONGD exists"; finish; exit; fi
start_daemon --quiet --max-body 4096 || { fail "the daemon starts"; finish; exit; }

# req NAME METHOD PATH EXPECTED [curl args...]: one request, checked against the document.
req() {
    name=$1 method=$2 path=$3 want=$4; shift 4
    got=$(curl -s --max-time 20 -X "$method" -D "$TMP/$name.h" -o "$TMP/$name.b" \
        -w '%{http_code} %{content_type}' "$@" "$URL$path")
    code=${got%% *} ctype=${got#* }
    [ "$code" = "$want" ] && ok "$method $path is $want" || fail "$method $path is $want (got $code)"
    if [ "$method" != HEAD ] && [ -n "$ctype" ] && [ "$ctype" != "$got" ]; then
        "$PY" tests/api/apicheck.py response "$DOC" "$path" "$method" "$code" "$ctype" \
            "$TMP/$name.b" "$TMP/$name.h" > "$TMP/$name.r" 2>&1
        count "$TMP/$name.r" "response $name"
    fi
}
J='Content-Type: application/json'
req render POST /v1/render 200 -H "$J" --data-binary @examples/sphere.json
head -c 8 "$TMP/render.b" | od -An -c | grep -q 'P   N   G' && ok "the render is a PNG" || fail "the render is a PNG"
req intens POST /v1/intensities 200 -H 'Content-Type: application/json; charset=utf-8' \
    --data-binary @examples/intensities.json
req badjson POST /v1/render 400 -H "$J" --data-binary '{"sphere": '
req media POST /v1/render 415 -H 'Content-Type: text/plain' --data-binary '{"sphere": {}}'
{ printf '{"sphere": {}'; head -c 5000 /dev/zero | tr '\0' ' '; printf '}'; } > "$TMP/big.json"
req big POST /v1/render 413 -H "$J" --data-binary @"$TMP/big.json"
# every path reads the body a request announces, so the GET endpoints have a 413 too
req bigget GET /healthz 413 --data-binary @"$TMP/big.json"
req scene POST /v1/intensities 422 -H "$J" --data-binary '{"sphere": {"radius": 0}, "points": [[0, 0, 1]]}'
req notfound GET /v1/nothing 404
req method GET /v1/render 405
grep -qi '^Allow: POST' "$TMP/method.h" && ok "405 on /v1/render allows POST" || fail "405 on /v1/render allows POST"
req method2 POST /healthz 405 -H "$J" --data-binary '{}'
grep -qi '^Allow: GET, HEAD' "$TMP/method2.h" && ok "405 on /healthz allows GET, HEAD" || fail "405 on /healthz allows GET, HEAD"
req healthz GET /healthz 200
req readyz GET /readyz 200
req metrics GET /metrics 200
grep -q '^phongd_requests_total{' "$TMP/metrics.b" && ok "/metrics counts requests" || fail "/metrics counts requests"
req openapi GET /v1/openapi.yaml 200
cmp -s "$TMP/openapi.b" "$DOC" && ok "GET /v1/openapi.yaml is api/openapi.yaml byte for byte" \
    || fail "GET /v1/openapi.yaml is api/openapi.yaml byte for byte (rebuild after editing it)"
req head HEAD /healthz 200 -I
stop_daemon && ok "the daemon stops cleanly on SIGTERM" || fail "the daemon stops cleanly on SIGTERM"
finish
