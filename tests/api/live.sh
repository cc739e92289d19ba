#!/bin/sh
# The running daemon answers as api/openapi.yaml says: for each endpoint and
# each error status that can be provoked from outside, the status and media
# type are declared by the document, the body is valid against the declared
# schema (problem types included), the declared headers are present, and
# GET /v1/openapi.yaml serves api/openapi.yaml byte for byte.
. tests/lib.sh
DOC=api/openapi.yaml


if [ ! -x "$PHONGD" ]; then fail "$PHONGD exists"; finish; exit; fi
start_daemon --quiet --max-body 4096 --cors-origin https://app.example || { fail "the daemon starts"; finish; exit; }

# req NAME METHOD PATH EXPECTED [curl args...]: one request, checked against the document.
req() {
    name=$1 method=$2 path=$3 want=$4; shift 4
    got=$(curl -s --max-time 20 -X "$method" -D "$TMP/$name.h" -o "$TMP/$name.b" \
        -w '%{http_code} %{content_type}' "$@" "$URL$path")
    code=${got%% *} ctype=${got#* }
    # the document's path has no query; a long one is shortened in the sentences
    doc_path=${path%%\?*}
    shown=$path
    [ "$doc_path" != "$path" ] && shown="$doc_path?$(printf '%s' "${path#*\?}" | cut -c1-40)"
    [ "$code" = "$want" ] && ok "$method $shown is $want" || fail "$method $shown is $want (got $code)"
    if [ "$method" != HEAD ] && [ -n "$ctype" ] && [ "$ctype" != "$got" ]; then
        "$PY" tests/api/apicheck.py response "$DOC" "$doc_path" "$method" "$code" "$ctype" \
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
req method DELETE /v1/render 405
grep -qi '^Allow: GET, HEAD, POST, OPTIONS' "$TMP/method.h" && ok "405 on /v1/render allows GET, HEAD, POST, OPTIONS" \
    || fail "405 on /v1/render allows GET, HEAD, POST, OPTIONS"
# contract 1.1: the scene in the URL, ETag and 304, 414, OPTIONS (CORS is on: see start_daemon)
SQ=$(printf '{"sphere": {}, "image": {"width": 16, "height": 16}}' | base64 -w0 | tr '+/' '-_' | tr -d '=')
PQ=$(printf '%s' '{"sphere": {}, "points": [[0, 0, 1]]}' | base64 -w0 | tr '+/' '-_' | tr -d '=')
req getrender GET "/v1/render?scene=$SQ" 200
req getintens GET "/v1/intensities?scene=$PQ" 200
TAG=$(sed -n 's/^[Ee][Tt][Aa][Gg]: *//p' "$TMP/getrender.h" | tr -d '\r')
req notmod GET "/v1/render?scene=$SQ" 304 -H "If-None-Match: $TAG"
req notmodpost POST /v1/render 304 -H "$J" -H "If-None-Match: $TAG" --data-binary '{"sphere": {}, "image": {"width": 16, "height": 16}}'
req badquery GET "/v1/render?scene=%2B%2B" 400
req badscene GET "/v1/intensities?scene=e30" 422
req toolong GET "/v1/render?scene=$(head -c 17000 /dev/zero | tr '\0' A)" 414
req preflight OPTIONS /v1/render 204 -H 'Origin: https://app.example' -H 'Access-Control-Request-Method: POST'
req preflight2 OPTIONS /v1/intensities 204 -H 'Origin: https://app.example' -H 'Access-Control-Request-Method: GET'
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
