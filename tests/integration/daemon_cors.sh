#!/bin/sh
# daemon_cors.sh -- CORS over HTTP: off by default (not one Access-Control-*
# header, on answers, errors or OPTIONS); with --cors-origin, the preflight's
# 204 and its headers, Allow-Origin and Expose-Headers on answers and errors,
# Vary: Origin, nothing for an origin not in the list; "*"; bad values refused.
. tests/lib.sh
J='Content-Type: application/json'
S='{"sphere": {}, "image": {"width": 8, "height": 8}}'
Q=$(printf '%s' "$S" | base64 -w0 | tr '+/' '-_' | tr -d '=')
A=https://app.example
hdr() { sed -n "s/^$1: *//Ip" "$2" | tr -d '\r' | head -n1; }
no_cors() { ! grep -qi '^Access-Control-' "$1"; }

# -- off
start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }
curl -s -D "$TMP/h1" -o /dev/null -H "Origin: $A" -H "$J" --data-binary "$S" "$URL/v1/render"
curl -s -D "$TMP/h2" -o /dev/null -H "Origin: $A" "$URL/v1/render?scene=$Q"
curl -s -D "$TMP/h3" -o /dev/null -H "Origin: $A" -H "$J" --data-binary '{}' "$URL/v1/render"
code=$(curl -s -D "$TMP/h4" -o /dev/null -w '%{http_code}' -X OPTIONS -H "Origin: $A" \
    -H 'Access-Control-Request-Method: POST' "$URL/v1/render")
no_cors "$TMP/h1" && no_cors "$TMP/h2" && no_cors "$TMP/h3" && no_cors "$TMP/h4" \
    && ! grep -qi '^Vary' "$TMP/h1" \
    && ok "without --cors-origin: no CORS header at all (POST, GET, 422, OPTIONS), no Vary" \
    || fail "CORS headers while off: $(cat "$TMP/h1" "$TMP/h4" | tr -d '\r' | tr '\n' '|')"
[ "$code" = 204 ] && [ "$(hdr Allow "$TMP/h4")" = "GET, HEAD, POST, OPTIONS" ] \
    && ok "OPTIONS /v1/render is 204 with Allow even without CORS" || fail "OPTIONS while off: $code"
stop_daemon || fail "daemon exits cleanly"

# -- a list of two origins (once from the environment, replaced by the command line)
PHONGD_CORS_ORIGIN=https://env.example start_daemon --threads 2 --cors-origin "$A" \
    --cors-origin http://localhost:5173 || { fail "daemon starts"; finish; exit 1; }
code=$(curl -s -D "$TMP/p" -o "$TMP/pb" -w '%{http_code}' -X OPTIONS -H "Origin: $A" \
    -H 'Access-Control-Request-Method: POST' -H 'Access-Control-Request-Headers: content-type, if-none-match' \
    "$URL/v1/render")
if [ "$code" = 204 ] && [ ! -s "$TMP/pb" ] && [ "$(hdr Access-Control-Allow-Origin "$TMP/p")" = "$A" ] \
    && [ "$(hdr Access-Control-Allow-Methods "$TMP/p")" = "GET, HEAD, POST, OPTIONS" ] \
    && [ "$(hdr Access-Control-Allow-Headers "$TMP/p")" = "Content-Type, Authorization, If-None-Match" ] \
    && [ "$(hdr Access-Control-Max-Age "$TMP/p")" = 86400 ] && [ "$(hdr Vary "$TMP/p")" = Origin ]; then
    ok "preflight: 204, no body, Allow-Origin, -Methods, -Headers, -Max-Age, Vary: Origin"
else
    fail "preflight: $code $(tr -d '\r' <"$TMP/p" | tr '\n' '|')"
fi
curl -s -D "$TMP/a1" -o /dev/null -H "Origin: $A" -H "$J" --data-binary "$S" "$URL/v1/render"
curl -s -D "$TMP/a2" -o /dev/null -H "Origin: http://localhost:5173" "$URL/v1/render?scene=$Q"
for f in a1 a2; do
    o=$(hdr Access-Control-Allow-Origin "$TMP/$f")
    if [ -n "$o" ] && [ "$(hdr Access-Control-Expose-Headers "$TMP/$f")" = "ETag, Server-Timing" ] \
        && [ "$(hdr Vary "$TMP/$f")" = Origin ] && ! grep -qi '^Access-Control-Allow-Methods' "$TMP/$f"; then
        ok "an answer to $o carries Allow-Origin: $o, Expose-Headers: ETag, Server-Timing, Vary: Origin"
    else
        fail "answer headers ($f): $(tr -d '\r' <"$TMP/$f" | tr '\n' '|')"
    fi
done
curl -s -D "$TMP/e1" -o /dev/null -H "Origin: $A" -H "$J" --data-binary '{"sphere": {"radius": 0}}' "$URL/v1/render"
curl -s -D "$TMP/e2" -o /dev/null -H "Origin: $A" "$URL/v1/render?scene=!"
curl -s -D "$TMP/e3" -o /dev/null -H "Origin: $A" "$URL/v1/render?scene=$(head -c 17000 /dev/zero | tr '\0' A)"
for f in e1 e2 e3; do
    [ "$(hdr Access-Control-Allow-Origin "$TMP/$f")" = "$A" ] && ok "an error ($(head -n1 "$TMP/$f" | cut -d' ' -f2)) carries Allow-Origin too, so the page can read it" \
        || fail "error without CORS ($f): $(tr -d '\r' <"$TMP/$f" | tr '\n' '|')"
done
curl -s -D "$TMP/x1" -o /dev/null -H "Origin: https://evil.example" "$URL/v1/render?scene=$Q"
code=$(curl -s -D "$TMP/x2" -o /dev/null -w '%{http_code}' -X OPTIONS -H "Origin: https://evil.example" \
    -H 'Access-Control-Request-Method: POST' "$URL/v1/render")
curl -s -D "$TMP/x3" -o /dev/null -H "Origin: https://env.example" "$URL/v1/render?scene=$Q"
curl -s -D "$TMP/x4" -o /dev/null -H "Origin: ${A}x" "$URL/v1/render?scene=$Q"
no_cors "$TMP/x1" && no_cors "$TMP/x2" && no_cors "$TMP/x3" && no_cors "$TMP/x4" && [ "$(hdr Vary "$TMP/x1")" = Origin ] \
    && ok "an origin not in the list (or the environment's, replaced; or a longer one) gets no CORS header, only Vary" \
    || fail "unlisted origin got CORS headers: $(tr -d '\r' <"$TMP/x1" | tr '\n' '|')"
curl -s -D "$TMP/n1" -o /dev/null "$URL/v1/render?scene=$Q"
no_cors "$TMP/n1" && [ "$(hdr Vary "$TMP/n1")" = Origin ] && ok "no Origin: no Allow-Origin, but Vary: Origin (caches)" \
    || fail "no Origin: $(tr -d '\r' <"$TMP/n1" | tr '\n' '|')"
stop_daemon || fail "daemon exits cleanly"

# -- "*" (here from the environment)
PHONGD_CORS_ORIGIN='*' start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }
curl -s -D "$TMP/s1" -o /dev/null -H "Origin: https://anyone.example" "$URL/v1/render?scene=$Q"
[ "$(hdr Access-Control-Allow-Origin "$TMP/s1")" = '*' ] && ok "--cors-origin '*': Allow-Origin: *" \
    || fail "'*': $(tr -d '\r' <"$TMP/s1" | tr '\n' '|')"
stop_daemon || fail "daemon exits cleanly"

# -- bad values are refused at start
for v in "app.example" "https://app.example/" "https://app.example/path" "ftp://x" "https://" "https://a b"; do
    "$PHONGD" --port 0 --cors-origin "$v" >/dev/null 2>"$TMP/err"
    rc=$?
    [ $rc = 2 ] && grep -q 'cors-origin' "$TMP/err" && ok "--cors-origin '$v' is refused (exit 2)" \
        || fail "--cors-origin '$v': exit $rc $(cat "$TMP/err")"
done
finish
