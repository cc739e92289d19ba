#!/bin/sh
# daemon_auth.sh -- access tokens (--auth-token-file, --metrics-public):
# 401 problem+json with WWW-Authenticate: Bearer realm="phongd" without a
# valid token (before the body is read, before 404), the probes open,
# /metrics behind the token unless --metrics-public, SIGHUP rereads the
# file (a bad file keeps the old tokens), no token or Authorization header
# in any log line, an unreadable file is exit 2 at start-up.
. tests/lib.sh
J='Content-Type: application/json'
T1=tok-$$-alpha-$(date +%s%N)-0123456789abcdef
T2=tok-$$-beta-7f3a9c-0123456789abcdef0123
printf '# the tokens of the test\n%s\n\n  %s  \r\n' "$T1" "$T2" >"$TMP/tokens"

# code ARGS...: the status (headers in $TMP/a.hdr, body in $TMP/a.body)
code() { curl -s --max-time 10 -D "$TMP/a.hdr" -o "$TMP/a.body" -w '%{http_code}' "$@"; }
is401() {
    grep -qi '^WWW-Authenticate: Bearer realm="phongd"' "$TMP/a.hdr" &&
        grep -qi '^Content-Type: application/problem+json' "$TMP/a.hdr" &&
        "$PY" -c 'import json,sys; p=json.load(open(sys.argv[1])); assert p["status"]==401 and p["type"]=="urn:phongd:problem:unauthorized", p' "$TMP/a.body"
}

# (the failure limit is raised: this part counts 401s; the limit has its part below)
start_daemon --auth-token-file "$TMP/tokens" --auth-fail-limit 1000 || { fail "daemon starts"; finish; exit 1; }
c=$(code -H "$J" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$c" = 401 ] && is401 && ! grep -qi 'error=' "$TMP/a.hdr" && ok "render without a token: 401 problem, WWW-Authenticate: Bearer realm=\"phongd\"" || fail "no token: $c $(cat "$TMP/a.hdr")"
c=$(code -H "$J" -H "Authorization: Bearer wrong" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$c" = 401 ] && is401 && grep -qi 'error="invalid_token"' "$TMP/a.hdr" && ok "a wrong token: 401 with error=\"invalid_token\"" || fail "wrong token: $c"
c=$(code -H "$J" -H "Authorization: Bearer ${T1}x" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$c" = 401 ] && ok "a token with one byte more: 401" || fail "longer token: $c"
c=$(code -H "$J" -H "Authorization: Basic $T1" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$c" = 401 ] && ok "another scheme: 401" || fail "Basic: $c"
c=$(code -H "$J" -H "Authorization: Bearer $T1" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$c" = 200 ] && ok "the first token: 200" || fail "token 1: $c"
c=$(code -H "$J" -H "Authorization: bearer $T2" --data-binary '{"sphere": {}, "points": [[0, 0, 1]]}' "$URL/v1/intensities")
[ "$c" = 200 ] && ok "the second token (spaces around it in the file, scheme in lower case): 200" || fail "token 2: $c"
# a large body without a token is refused from the headers, unread
head -c 6000000 /dev/zero | tr '\0' ' ' >"$TMP/big.json"
c=$(code -H "$J" --data-binary @"$TMP/big.json" "$URL/v1/render")
[ "$c" = 401 ] && is401 && ok "a 6 MB body without a token: 401 from the headers" || fail "big body no token: $c"
for p in /healthz /readyz; do
    c=$(code "$URL$p"); [ "$c" = 200 ] && ok "$p needs no token" || fail "$p: $c"
done
c=$(code "$URL/metrics"); [ "$c" = 401 ] && is401 && ok "/metrics needs a token" || fail "/metrics without token: $c"
c=$(code -H "Authorization: Bearer $T2" "$URL/metrics"); [ "$c" = 200 ] && ok "/metrics with a token: 200" || fail "/metrics token: $c"
grep -q 'phongd_requests_total{endpoint="render",code="401"} 5' "$TMP/a.body" && ok "401s are counted by code" || fail "401 count: $(grep 401 "$TMP/a.body")"
c=$(code "$URL/v1/openapi.yaml"); [ "$c" = 401 ] && ok "the API document needs a token" || fail "openapi: $c"
c=$(code "$URL/nope"); [ "$c" = 401 ] && ok "an unknown path without a token: 401, not 404" || fail "/nope no token: $c"
c=$(code -H "Authorization: Bearer $T1" "$URL/nope"); [ "$c" = 404 ] && ok "an unknown path with a token: 404" || fail "/nope token: $c"
# HEAD and GET ?scene= without a token: 401 on every protected path, as a POST
# is (a mutation that skipped the check for HEAD passed every suite before).
# With the token each is answered (200), so the 401 is the token's doing.
b64url() { printf '%s' "$1" | base64 -w0 | tr '+/' '-_' | tr -d '='; }
QR=$(b64url '{"sphere": {}, "image": {"width": 8, "height": 8}}')
QI=$(b64url '{"sphere": {}, "points": [[0, 0, 1]]}')
for p in "/v1/render?scene=$QR" "/v1/intensities?scene=$QI" /metrics /v1/openapi.yaml; do
    name=${p%%\?*}; case "$p" in *scene=*) name="$name?scene=" ;; esac
    for m in HEAD GET; do
        [ $m = HEAD ] && how=-I || how=
        c=$(code $how "$URL$p")
        [ "$c" = 401 ] && grep -qi '^WWW-Authenticate: Bearer realm="phongd"' "$TMP/a.hdr" \
            && ok "$m $name without a token: 401 with WWW-Authenticate" || fail "$m $name without a token: $c"
        c=$(code $how -H "Authorization: Bearer wrong" "$URL$p")
        [ "$c" = 401 ] && ok "$m $name with a wrong token: 401" || fail "$m $name with a wrong token: $c"
        c=$(code $how -H "Authorization: Bearer $T2" "$URL$p")
        [ "$c" = 200 ] && ok "$m $name with a token: 200" || fail "$m $name with a token: $c"
    done
done
for p in /nope /v1/render/x; do
    c=$(code -I "$URL$p"); [ "$c" = 401 ] && ok "HEAD $p (no such path) without a token: 401" || fail "HEAD $p no token: $c"
done
for p in /healthz /readyz /; do
    c=$(code -I "$URL$p"); [ "$c" = 200 ] && ok "HEAD $p needs no token" || fail "HEAD $p: $c"
done
# keep-alive: a 401 without a body leaves the connection usable
curl -s -v --max-time 10 -o /dev/null "$URL/metrics" -o /dev/null -H "Authorization: Bearer $T1" "$URL/metrics" 2>"$TMP/ka.err"
grep -q 'Re-using existing connection' "$TMP/ka.err" && ok "a 401 keeps the connection" || fail "401 closed the connection"

# SIGHUP: a new file
T3=tok-$$-gamma-0123456789abcdef0123456789
printf '%s\n' "$T3" >"$TMP/tokens"
# the reread is done when the daemon logs it (up to 30 s, against a hang)
logged() { i=0; while [ $i -lt 600 ] && [ "$(grep -c "$1" "$LOG")" -lt "$2" ]; do sleep 0.05; i=$((i + 1)); done; }
kill -HUP "$PID"; logged 'SIGHUP: ' 1
c=$(code -H "Authorization: Bearer $T1" "$URL/metrics"); [ "$c" = 401 ] && ok "after SIGHUP a removed token is refused" || fail "old token after SIGHUP: $c"
c=$(code -H "Authorization: Bearer $T3" "$URL/metrics"); [ "$c" = 200 ] && ok "after SIGHUP the new token works" || fail "new token after SIGHUP: $c"
grep -q 'SIGHUP: 1 token from' "$LOG" && ok "SIGHUP is logged with the count" || fail "no SIGHUP line: $(tail -n 2 "$LOG")"
# a bad file keeps the old tokens
printf 'has a space\n' >"$TMP/tokens"
kill -HUP "$PID"; logged 'SIGHUP: ' 2
c=$(code -H "Authorization: Bearer $T3" "$URL/metrics"); [ "$c" = 200 ] && ok "a bad file on SIGHUP keeps the old tokens" || fail "bad file SIGHUP: $c"
grep -q 'the old tokens stay' "$LOG" && ok "... and says so" || fail "no line for the bad file"
kill -0 "$PID" && ok "the daemon lives through SIGHUP" || fail "SIGHUP killed it"
stop_daemon || fail "the daemon stops cleanly"
if grep -qF -e "$T1" -e "$T2" -e "$T3" -e 'has a space' "$LOG" || grep -qi 'authorization' "$LOG"; then
    fail "a token or an Authorization header in the log: $(grep -iF -e "$T1" -e authorization "$LOG" | head -n 2)"
else ok "no token and no Authorization header in the $(wc -l <"$LOG")-line log"; fi

printf '%s\n' "$T1" >"$TMP/tokens"
start_daemon --auth-token-file "$TMP/tokens" --metrics-public || { fail "daemon starts"; finish; exit 1; }
c=$(code "$URL/metrics"); [ "$c" = 200 ] && ok "--metrics-public: /metrics without a token" || fail "metrics-public: $c"
c=$(code -H "$J" --data-binary '{"sphere": {}}' "$URL/v1/render"); [ "$c" = 401 ] && ok "--metrics-public leaves renders closed" || fail "render with metrics-public: $c"
c=$(code -I "$URL/metrics"); [ "$c" = 200 ] && ok "--metrics-public: HEAD /metrics without a token" || fail "metrics-public HEAD: $c"
for m in HEAD GET; do
    [ $m = HEAD ] && how=-I || how=
    c=$(code $how "$URL/v1/render?scene=$QR"); [ "$c" = 401 ] && ok "--metrics-public: $m /v1/render?scene= without a token: 401" || fail "metrics-public $m ?scene=: $c"
    c=$(code $how "$URL/v1/openapi.yaml"); [ "$c" = 401 ] && ok "--metrics-public: $m /v1/openapi.yaml without a token: 401" || fail "metrics-public $m openapi: $c"
done
stop_daemon


# -- issue 22. Each of these failed before it: the answers said
# Cache-Control: public with tokens on, a preflight needed a token, a NUL cut a
# token short, any length was a token, and guesses were never slowed.
printf '%s\n' "$T1" >"$TMP/tokens"
start_daemon --auth-token-file "$TMP/tokens" --auth-fail-limit 3 --cors-origin https://app.example \
    || { fail "daemon starts"; finish; exit 1; }
Q=$("$PY" -c 'import base64,sys; print(base64.urlsafe_b64encode(b"{\"sphere\": {}, \"image\": {\"width\": 8, \"height\": 8}}").decode().rstrip("="))')
c=$(code -H "Authorization: Bearer $T1" "$URL/v1/render?scene=$Q")
cc=$(tr -d '\r' <"$TMP/a.hdr" | sed -n 's/^[Cc]ache-[Cc]ontrol: //p')
vary=$(tr -d '\r' <"$TMP/a.hdr" | sed -n 's/^[Vv]ary: //p')
[ "$c" = 200 ] && case "$cc" in private*) true ;; *) false ;; esac && ok "a GET with tokens on: Cache-Control: $cc" || fail "GET with tokens: $c, Cache-Control '$cc'"
echo "$vary" | grep -q Authorization && ok "... and Vary: $vary" || fail "no Vary: Authorization ('$vary')"
c=$(code "$URL/healthz"); tr -d '\r' <"$TMP/a.hdr" | grep -qi '^Vary:.*Authorization' && ok "every answer varies on Authorization (a probe too)" || fail "probe without Vary"
# the preflight is open, what follows is not
c=$(code -X OPTIONS -H 'Origin: https://app.example' -H 'Access-Control-Request-Method: POST' \
    -H 'Access-Control-Request-Headers: authorization, content-type' "$URL/v1/render")
[ "$c" = 204 ] && grep -qi '^Access-Control-Allow-Origin: https://app.example' "$TMP/a.hdr" && grep -qi '^Access-Control-Allow-Headers:.*Authorization' "$TMP/a.hdr" \
    && ok "a CORS preflight without a token: 204 with the CORS headers" || fail "preflight with tokens on: $c $(cat "$TMP/a.hdr")"
c=$(code -H 'Origin: https://app.example' -H "$J" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$c" = 401 ] && ok "the POST after the preflight still needs its token" || fail "POST after preflight: $c"
# repeated failures: after 3 in a minute, 429 for the rest of it (the valid token too: the
# limit must not tell a guesser which guess was right)
c=$(code -H "Authorization: Bearer guess-1-0123456789abcdef0123456789" "$URL/metrics")
c2=$(code -H "Authorization: Bearer guess-2-0123456789abcdef0123456789" "$URL/metrics")
c3=$(code -H "Authorization: Bearer $T1" "$URL/metrics")
[ "$c" = 401 ] && [ "$c2" = 401 ] && [ "$c3" = 429 ] && grep -qi '^Retry-After: [1-9]' "$TMP/a.hdr" \
    && ok "the 4th request after 3 failures (the POST above was one) in a minute: 429 with Retry-After" || fail "throttle: $c $c2 $c3"
c=$(code "$URL/healthz"); [ "$c" = 200 ] && ok "the probes are not throttled" || fail "probe throttled: $c"
stop_daemon
start_daemon --auth-token-file "$TMP/tokens" --auth-fail-limit 3 --metrics-public || { fail "daemon starts"; finish; exit 1; }
for i in 1 2 3 4 5; do code -H "Authorization: Bearer guess-$i-0123456789abcdef0123456789" -H "$J" --data-binary '{}' "$URL/v1/render" >/dev/null; done
code "$URL/metrics" >/dev/null
grep -q '^phongd_auth_throttled_total 2$' "$TMP/a.body" && ok "the 429s are counted: phongd_auth_throttled_total 2" || fail "throttle metric: $(grep throttled "$TMP/a.body")"
stop_daemon
start_daemon --auth-token-file "$TMP/tokens" || { fail "daemon starts"; finish; exit 1; }
c=$(code -H "Authorization: Bearer $T1" "$URL/v1/render?scene=$Q")
stop_daemon
start_daemon || { fail "daemon starts"; finish; exit 1; }
c=$(code "$URL/v1/render?scene=$Q")
tr -d '\r' <"$TMP/a.hdr" | grep -qi '^Cache-Control: public' && ! tr -d '\r' <"$TMP/a.hdr" | grep -qi '^Vary:.*Authorization' \
    && ok "without tokens a GET stays public and does not vary on Authorization" || fail "no tokens: $(grep -i 'cache-control\|vary' "$TMP/a.hdr")"
stop_daemon

# token files refused at start-up (one line, exit 2) and on SIGHUP (the old tokens stay)
refused() { # NAME: the daemon refuses $TMP/badtok
    "$PHONGD" --port 0 --auth-token-file "$TMP/badtok" >/dev/null 2>"$TMP/e" & p=$!
    # up to 60 s for it to give up: a daemon that takes the file runs on,
    # and is a failure, not a hang of this suite (as it was against b017fca)
    i=0; while kill -0 $p 2>/dev/null && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
    if kill -0 $p 2>/dev/null; then kill $p; wait $p; fail "$1: the daemon started with it"; return; fi
    wait $p; rc=$?
    [ $rc = 2 ] && [ "$(wc -l <"$TMP/e")" = 1 ] && ok "$1: one line, exit 2 ($(cat "$TMP/e"))" || fail "$1: exit $rc: $(cat "$TMP/e")"
}
printf 'abc\000defghij0123456789abcdef0123456789\n' >"$TMP/badtok"; refused "a NUL byte in a token"
grep -q 'NUL' "$TMP/e" && ok "... the line names the NUL" || fail "NUL line: $(cat "$TMP/e")"
"$PY" -c 'print("x" * 300)' >"$TMP/badtok"; refused "a line of 300 bytes"
printf 'short-token-of-31-chars-0123456\n' >"$TMP/badtok"; refused "a token of 31 characters"
printf '%s\n' "$T1" >"$TMP/tokens"
start_daemon --auth-token-file "$TMP/tokens" || { fail "daemon starts"; finish; exit 1; }
for bad in nul long short; do
    case $bad in
        nul) printf 'abc\000defghij0123456789abcdef0123456789\n' >"$TMP/tokens" ;;
        long) "$PY" -c 'print("x" * 300)' >"$TMP/tokens" ;;
        *) printf 'short\n' >"$TMP/tokens" ;;
    esac
    : >"$LOG.mark"; n0=$(wc -l <"$LOG")
    kill -HUP "$PID"; sleep 0.3
    c=$(code -H "Authorization: Bearer $T1" "$URL/metrics")
    [ "$c" = 200 ] && tail -n +$((n0 + 1)) "$LOG" | grep -q 'SIGHUP:.*the old tokens stay' \
        && ok "SIGHUP with a $bad token: refused, logged, the old token still works" || fail "SIGHUP $bad: $c $(tail -n 2 "$LOG")"
    # asked while the NUL file is the one read last (after the next SIGHUP
    # it would pass whatever the NUL did: it passed so against b017fca)
    if [ $bad = nul ]; then
        c=$(code -H "Authorization: Bearer abc" "$URL/metrics"); [ "$c" = 401 ] && ok "the prefix before the NUL is no token" || fail "abc accepted: $c"
    fi
done
stop_daemon

"$PHONGD" --port 0 --auth-token-file "$TMP/none" >/dev/null 2>"$TMP/e"; rc=$?
[ $rc = 2 ] && [ "$(wc -l <"$TMP/e")" = 1 ] && grep -q "none" "$TMP/e" && ok "a missing token file: one line, exit 2" || fail "missing file: exit $rc: $(cat "$TMP/e")"
finish
