#!/bin/sh
# tests/scale/auth-scale.sh -- issue 22, finding 1: no authenticated answer in
# nginx's cache. A replica with --auth-token-file behind deploy/nginx.conf
# (ports and paths rewritten by nginxconf.py, nothing else):
#   GET ?scene= with the token: 200; then without a token: 401, not a 200 HIT;
#   the same for HEAD, If-None-Match and an allowed Origin;
#   the answers say Cache-Control: private and Vary: Authorization.
# Before the fix the tokenless GET was a 200 HIT with the token holder's bytes.
# Part of `make test-scale` (its name ends in scale.sh).
. tests/lib.sh
HERE=tests/scale
. tests/scale/nginxlib
for tool in nginx curl; do
    command -v $tool >/dev/null 2>&1 || { fail "$tool is not installed (deps.txt: make deps)"; finish; exit; }
done
TOK=tok-scale-$$-0123456789abcdef0123456789
printf '%s\n' "$TOK" >"$TMP/tokens"
start_daemon --quiet --auth-token-file "$TMP/tokens" --cors-origin https://app.example || { fail "replica starts"; finish; exit; }
trap 'stop_nginx; stop_daemon >/dev/null 2>&1; rm -rf "$TMP"' EXIT
start_nginx deploy/nginx.conf "127.0.0.1:$PORT" ||
    { fail "nginx did not start: $(cat "$NGX/error.log" "$NGX/stdout" 2>/dev/null)"; finish; exit; }

b64url() { printf '%s' "$1" | base64 -w0 | tr '+/' '-_' | tr -d '='; }
hdr() { tr -d '\r' <"$1" | sed -n "s/^$2: *//Ip" | head -n 1; }
code() { curl -sS --max-time 20 -o "$TMP/b" -D "$TMP/h" -w '%{http_code}' "$@"; }
SC='{"sphere": {"radius": 1.1}, "image": {"width": 40, "height": 30}}'
GU="$LB/v1/render?scene=$(b64url "$SC")"
AUTH="Authorization: Bearer $TOK"
c1=$(code -H "$AUTH" "$GU"); cp "$TMP/b" "$TMP/with.png"; cp "$TMP/h" "$TMP/with.h"
[ "$c1" = 200 ] && ok "GET with the token through nginx: 200 (X-Cache-Status '$(hdr "$TMP/h" X-Cache-Status)')" || fail "GET with token: $c1"
case "$(hdr "$TMP/with.h" Cache-Control)" in private*) ok "... Cache-Control: $(hdr "$TMP/with.h" Cache-Control)" ;;
    *) fail "Cache-Control with tokens: '$(hdr "$TMP/with.h" Cache-Control)'" ;; esac
hdr "$TMP/with.h" Vary | grep -q Authorization && ok "... Vary: $(hdr "$TMP/with.h" Vary)" || fail "Vary: '$(hdr "$TMP/with.h" Vary)'"
c2=$(code -H "$AUTH" "$GU")
[ "$c2" = 200 ] && [ "$(hdr "$TMP/h" X-Cache-Status)" != HIT ] && ok "a second GET with the token is not a HIT either ('$(hdr "$TMP/h" X-Cache-Status)')" || fail "second GET with token: $c2 $(hdr "$TMP/h" X-Cache-Status)"
ET=$(hdr "$TMP/with.h" ETag)
leaks=0
for how in plain head inm origin; do
    case $how in
        plain) c=$(code "$GU") ;;
        head) c=$(curl -sS --max-time 20 -I -o "$TMP/h" -w '%{http_code}' "$GU") ;;
        inm) c=$(code -H "If-None-Match: $ET" "$GU") ;;
        origin) c=$(code -H 'Origin: https://app.example' "$GU") ;;
    esac
    if [ "$c" = 401 ]; then ok "then without a token ($how): 401, X-Cache-Status '$(hdr "$TMP/h" X-Cache-Status)'"
    else fail "then without a token ($how): $c, X-Cache-Status '$(hdr "$TMP/h" X-Cache-Status)' (the token holder's answer from the cache)"; leaks=$((leaks + 1)); fi
done
mkdir -p "${B:-build}/reliability"
{
    echo "suite auth-scale.sh"
    echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    "$PY" tests/reliability/stamp.py
    echo "tokenless_requests_after_a_token_holder 4 (GET, HEAD, If-None-Match, Origin) through deploy/nginx.conf"
    echo "tokenless_200_from_cache $leaks"
} >"${B:-build}/reliability/auth-cache.txt"
stop_nginx
stop_daemon || fail "the replica exits 0"
finish
