#!/bin/sh
# load.sh -- wrk against phongd with a mixed request list (tests/load/mix.lua).
#
# Short form in `make test` (16 connections, 5 s); `make loadtest` runs the full
# one with LOAD_CONNS=64 LOAD_SECONDS=30. Fails if any response is a 5xx other
# than 503, a 200 render is not a whole PNG (checked in the Lua hook), a
# render sampled with curl during the run does not decode or differs from the
# one rendered before the load, wrk saw timeouts, or the daemon's peak RSS
# (VmHWM) passes a bound computed from the limits it runs with.
. "$(dirname "$0")/../lib.sh"
. "$(dirname "$0")/../reliability/rellib"
here=$(cd "$(dirname "$0")" && pwd)

CONNS=${LOAD_CONNS:-16}
SECS=${LOAD_SECONDS:-5}
WRK_THREADS=${LOAD_THREADS:-2}
NAME=${LOAD_NAME:-load}
# The limits the daemon runs with, and the RSS bound that follows from them:
# a base for the process (libraries, MHD, thread stacks) plus, per request in
# flight, the largest image (16-bit RGBA = 8 bytes/pixel, twice: pixels and
# PNG) and the largest body (times 16 for the body copy and cJSON's tree).
MAX_PIXELS=262144
MAX_BODY=1048576
# --max-inflight 3 with 4 server threads: a fourth request at once gets a 503,
# so the run exercises the saturated path too (503s are allowed, no other 5xx).
INFLIGHT=${LOAD_INFLIGHT:-3}
DTHREADS=${LOAD_DAEMON_THREADS:-4}
# Requests whose bodies and images can be held at once: one per server
# thread or in-flight slot, whichever is more, doubled for the PNG being sent
# while the next request is read.
SLOTS=$(( (INFLIGHT > DTHREADS ? INFLIGHT : DTHREADS) * 2 ))
BASE_KB=65536
BOUND_KB=$((BASE_KB + SLOTS * (MAX_PIXELS * 8 * 2 + MAX_BODY * 16) / 1024))
# Under ASan (make sanitize) every allocation carries redzones and freed memory
# sits in a 256 MiB quarantine: three times the bound plus the quarantine.
if nm "$PHONGD" 2>/dev/null | grep -q __asan_init; then
    BOUND_KB=$((BOUND_KB * 3 + 262144))
fi

figures "$NAME"
fig connections "$CONNS"
fig seconds "$SECS"
fig daemon "--threads $DTHREADS --max-inflight $INFLIGHT --max-pixels $MAX_PIXELS --max-body $MAX_BODY --cache-bytes 0"

# --cache-bytes 0: the mix repeats a few scenes, and the load is meant to be
# shading, not cache hits (tests/integration/daemon_cache.sh loads the cache)
if ! start_daemon --quiet --threads "$DTHREADS" --max-pixels $MAX_PIXELS --max-body $MAX_BODY \
        --max-inflight "$INFLIGHT" --max-connections 1024 --timeout 10 --cache-bytes 0; then
    fail "the daemon starts with the load-test limits"
    finish; exit
fi
ok "the daemon starts"

# Before the load: each kind of request gets its status, and the reference PNG.
st=$(curl_status "$TMP/ref.png" -H 'Content-Type: application/json' \
    --data-binary @"$SCENES/render128.json" "$URL/v1/render")
if [ "$st" = 200 ] && pngok "$TMP/ref.png"; then ok "reference render is a PNG"
else fail "reference render: status $st"; fi
for pair in "400 {\"sphere\": {" "422 {\"sphere\": {\"positon\": 1}}" \
            "422 {\"sphere\": {}, \"image\": {\"width\": 100000, \"height\": 100000}}"; do
    want=${pair%% *}; body=${pair#* }
    st=$(curl_status /dev/null -H 'Content-Type: application/json' --data-binary "$body" "$URL/v1/render")
    if [ "$st" = "$want" ]; then ok "'$body' is $want"; else fail "'$body' is $st, expected $want"; fi
done
st=$(curl_status /dev/null -H 'Content-Type: text/plain' --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$st" = 415 ] && ok "text/plain is 415" || fail "text/plain is $st, expected 415"
st=$(curl_status /dev/null -X DELETE "$URL/v1/render")
[ "$st" = 405 ] && ok "DELETE /v1/render is 405" || fail "DELETE /v1/render is $st, expected 405"
st=$(curl_status /dev/null "$URL/v1/render")
[ "$st" = 400 ] && ok "GET /v1/render without ?scene= is 400" || fail "GET /v1/render is $st, expected 400"

# Sample renders with curl while wrk runs: each must decode and equal the reference.
: >"$TMP/samples.txt"
(
    n=0
    while [ ! -f "$TMP/stop" ] && [ $n -lt 400 ]; do
        n=$((n + 1))
        st=$(curl_status "$TMP/s$n.png" -H 'Content-Type: application/json' \
            --data-binary @"$SCENES/render128.json" "$URL/v1/render")
        echo "$st $TMP/s$n.png" >>"$TMP/samples.txt"
        sleep 0.1
    done
) &
sampler=$!

wrk -t"$WRK_THREADS" -c"$CONNS" -d"${SECS}s" --timeout 10s -s "$here/mix.lua" "$URL" \
    >"$TMP/wrk.out" 2>&1
wrk_rc=$?
touch "$TMP/stop"
wait "$sampler"
hwm=$(vmhwm "$PID")

get() { awk -v k="$1" '$1 == k {print $2}' "$TMP/wrk.out" | tail -n1; }
if [ $wrk_rc -ne 0 ] || [ -z "$(get requests)" ]; then
    fail "wrk ran (exit $wrk_rc)"; cat "$TMP/wrk.out"
else
    ok "wrk ran"
fi
requests=$(get requests); rps=$(get rps)
fig requests "${requests:-0}"
fig rps "${rps:-0}"
fig p50_ms "$(get p50_ms)"
fig p99_ms "$(get p99_ms)"
fig max_ms "$(get max_ms)"
statuses=$(grep '^status_' "$TMP/wrk.out" | sed 's/^status_//' | tr '\n' ' ' | sed 's/ $//')
fig statuses "$statuses"
for k in png_ok png_bad json_ok json_bad bad_5xx err_connect err_read err_write err_timeout; do
    fig "$k" "$(get $k)"
done

[ "$(get bad_5xx)" = 0 ] && ok "no 5xx but 503" || fail "$(get bad_5xx) responses were a 5xx other than 503"
[ "$(get png_bad)" = 0 ] && ok "every 200 render is a whole PNG" || fail "$(get png_bad) renders were not whole PNGs"
[ "$(get json_bad)" = 0 ] && ok "every 200 intensities is {\"rgb\"...}" || fail "$(get json_bad) intensities bodies were wrong"
[ "$(get png_ok)" -gt 0 ] 2>/dev/null && ok "renders were served under load" || fail "no render was served under load"
[ "$(get json_ok)" -gt 0 ] 2>/dev/null && ok "intensities were served under load" || fail "no intensities were served under load"
[ "$(get err_timeout)" = 0 ] && ok "no request timed out (10 s)" || fail "$(get err_timeout) requests timed out"

# The curl samples: a 503 is allowed (the daemon is saturated on purpose) but
# compares nothing, so at least one sample must be a 200 that was compared.
nsamp=0; sbad=0; s503=0; scmp=0
while read -r st f; do
    nsamp=$((nsamp + 1))
    if [ "$st" = 503 ]; then s503=$((s503 + 1)); continue; fi
    [ "$st" = 200 ] && scmp=$((scmp + 1))
    # Equal bytes to the reference (decoded above) means decodable; a sample
    # that differs is decoded to say why.
    if [ "$st" != 200 ] || ! cmp -s "$f" "$TMP/ref.png"; then
        [ "$st" = 200 ] && pngok "$f" || echo "# $f does not decode"
        sbad=$((sbad + 1)); echo "# sample $f: status $st, not the reference PNG"
    fi
done <"$TMP/samples.txt"
fig curl_samples "$nsamp"
fig curl_samples_503 "$s503"
fig curl_samples_bad "$sbad"
fig curl_samples_compared "$scmp"
[ "$scmp" -gt 0 ] && [ "$sbad" = 0 ] && ok "$scmp sampled renders (of $nsamp; $s503 were 503) decode and equal the reference" \
    || fail "$sbad of $nsamp sampled renders were bad, $scmp were 200s compared with the reference ($s503 were 503)"

fig peak_rss_kb "$hwm"
fig rss_bound_kb "$BOUND_KB"
if [ "${hwm:-0}" -gt 0 ] && [ "$hwm" -le "$BOUND_KB" ]; then ok "peak RSS $hwm kB within $BOUND_KB kB"
else fail "peak RSS $hwm kB over the bound $BOUND_KB kB"; fi

# Still serving, then a clean stop.
crashes=0; kill -0 "$PID" 2>/dev/null || crashes=1
fig crashes $crashes
st=$(curl_status /dev/null "$URL/healthz")
[ "$st" = 200 ] && ok "/healthz after the load" || fail "/healthz after the load is $st"
if stop_daemon; then ok "the daemon exits 0 after the load"; fig exit 0
else fail "the daemon did not exit 0 after the load"; fig exit 1; fi
fig result "$PASSED passed, $FAILED failed"
finish
