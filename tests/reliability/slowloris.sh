#!/bin/sh
# slowloris.sh -- hundreds of connections trickling a request a byte a second,
# plus idle ones that sent half a request line and went silent.
#   - /healthz keeps answering 200 (each before curl gives up at 5 s; the
#     latency is recorded in tests/RELIABILITY.md, not judged);
#   - the idle ones are closed after --timeout (2 s here), not before (how soon
#     after is a figure; the check is that they are closed at all);
#   - afterwards the daemon still renders correctly and exits 0 on SIGTERM.
# SLOW_CONNS (500) and SLOW_SECONDS (8; the full run, REL_FULL=1, uses 20).
. "$(dirname "$0")/../lib.sh"
. "$(dirname "$0")/rellib"

CONNS=${SLOW_CONNS:-500}
SECS=${SLOW_SECONDS:-8}
[ -n "${REL_FULL:-}" ] && SECS=${SLOW_SECONDS:-20}
IDLE=20
TIMEOUT=2
# Two descriptors per connection (client and daemon) plus slack must fit.
nofile=$(ulimit -n)
if [ "$nofile" != unlimited ] && [ $((2 * (CONNS + IDLE) + 200)) -gt "$nofile" ]; then
    CONNS=$(( (nofile - 200) / 2 - IDLE ))
    echo "# ulimit -n is $nofile: $CONNS slow connections"
fi

figures "${SLOW_NAME:-slowloris}"
fig slow_connections "$CONNS"
fig idle_connections "$IDLE"
fig seconds "$SECS"

if ! start_daemon --quiet --timeout $TIMEOUT --max-connections $((CONNS + IDLE + 100)); then
    fail "the daemon starts"; finish; exit
fi
st=$(curl_status "$TMP/ref.png" -H 'Content-Type: application/json' \
    --data-binary @"$SCENES/render128.json" "$URL/v1/render")
[ "$st" = 200 ] && ok "reference render" || fail "reference render: $st"

$ABUSE slowloris "$PORT" --conns "$CONNS" --idle $IDLE --seconds "$SECS" --mode mixed \
    >"$TMP/slow.json" 2>"$TMP/slow.err" &
slow=$!
sleep 1.5
# /healthz while they trickle: 25 probes, 0.2 s apart.
: >"$TMP/lat.txt"
i=0; bad=0
while [ $i -lt 25 ]; do
    r=$(curl -s -o /dev/null -w '%{http_code} %{time_total}' --max-time 5 "$URL/healthz" || true)
    echo "$r" >>"$TMP/lat.txt"
    case "$r" in "200 "*) ;; *) bad=$((bad + 1)) ;; esac
    i=$((i + 1)); sleep 0.2
done
# A render while they trickle: recorded, not judged (slow bodies of renders
# hold --max-inflight slots, so a fast 503 with Retry-After is a fair answer;
# a hang is not: curl gives up after 5 s).
rst=$(curl -s -o "$TMP/during.png" -w '%{http_code} %{time_total}' --max-time 5 \
    -H 'Content-Type: application/json' --data-binary @"$SCENES/render128.json" "$URL/v1/render" || true)
fig render_during "$rst"
case "$rst" in 200\ *|503\ *) ok "a render during the slow clients: $rst" ;;
    *) fail "a render during the slow clients: '$rst' (a hang or an error)" ;; esac
wait $slow
maxlat=$(awk '{ if ($2 > m) m = $2 } END { printf "%.1f", m * 1000 }' "$TMP/lat.txt")
p50lat=$(awk '{print $2}' "$TMP/lat.txt" | sort -n | awk '{a[NR]=$1} END {printf "%.1f", a[int((NR+1)/2)]*1000}')
fig healthz_probes 25
fig healthz_failed "$bad"
fig healthz_p50_ms "$p50lat"
fig healthz_max_ms "$maxlat"
[ "$bad" = 0 ] && ok "/healthz answered 200 every time under $CONNS slow clients" \
    || fail "/healthz failed $bad of 25 times under slow clients"
# How fast: a figure for tests/RELIABILITY.md, not a check (a wall-clock bound
# on a shared 2-core machine, or under ASan, is noise). Starvation is checked
# above: every probe answered 200 before curl's 5 s.
slow100=$(awk '$2 >= 0.1' "$TMP/lat.txt" | wc -l)
fig healthz_over_100ms "$slow100"
echo "# /healthz latency under the slow clients: p50 $p50lat ms, max $maxlat ms, $slow100 of 25 over 100 ms"

if [ -s "$TMP/slow.json" ]; then
    opened=$(jget "$TMP/slow.json" opened)
    fig opened "$opened"
    fig failed_connect "$(jget "$TMP/slow.json" failed_connect)"
    ic=$(jget "$TMP/slow.json" idle.closed)
    imin=$(jget "$TMP/slow.json" idle.closed_min)
    imax=$(jget "$TMP/slow.json" idle.closed_max)
    fig idle_closed "$ic"
    fig idle_closed_after_s "$imin .. $imax"
    fig trickle_headers_closed "$(jget "$TMP/slow.json" headers.closed) of $(jget "$TMP/slow.json" headers.n)"
    fig trickle_body_closed "$(jget "$TMP/slow.json" body.closed) of $(jget "$TMP/slow.json" body.n)"
    [ "$opened" = $((CONNS + IDLE)) ] && ok "all $opened connections were accepted" \
        || fail "only $opened of $((CONNS + IDLE)) connections opened"
    [ "$ic" = $IDLE ] && ok "all $IDLE idle connections were closed by the server" \
        || fail "$ic of $IDLE idle connections were closed"
    # not before the timeout (half a second of rounding), and at all: the
    # 30 s over it are against a hang, not a speed (the figure says how soon)
    if [ "$imin" != null ] && awk -v a="$imin" -v b="$imax" -v t=$TIMEOUT \
            'BEGIN { exit !(a >= t - 0.5 && b <= t + 30) }'; then
        ok "idle connections closed between $imin s and $imax s (timeout $TIMEOUT s)"
    else
        fail "idle connections closed between $imin s and $imax s, expected from $TIMEOUT s on"
    fi
else
    fail "the slow client reported nothing"; cat "$TMP/slow.err"
fi

st=$(curl_status "$TMP/after.png" -H 'Content-Type: application/json' \
    --data-binary @"$SCENES/render128.json" "$URL/v1/render")
if [ "$st" = 200 ] && cmp -s "$TMP/after.png" "$TMP/ref.png"; then ok "renders correctly afterwards"
else fail "render afterwards: $st, or not the reference"; fi
fig peak_rss_kb "$(vmhwm "$PID")"
crashes=0; kill -0 "$PID" 2>/dev/null || crashes=1
fig crashes $crashes
if stop_daemon; then ok "exits 0"; else fail "did not exit 0 on SIGTERM"; fi
fig result "$PASSED passed, $FAILED failed"
finish
