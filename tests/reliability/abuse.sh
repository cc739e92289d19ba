#!/bin/sh
# abuse.sh -- bodies far over --max-body, images over --max-pixels, and more
# connections than --max-connections.
#   - 64 MiB declared with Content-Length, and 64 MiB chunked without one, against
#     --max-body 64 KiB: 413, and the client could send only a small part of it
#     (the daemon stopped reading; kernel socket buffers hold a few MiB at most);
#   - width * height over the limit (also 2^32-1 squared, which overflows 32 bits):
#     422 at once, and the daemon's peak RSS does not move;
#   - --max-connections 8: a ninth connection gets a fast 503 (or a fast close),
#     never a hang, and once the others leave the daemon serves again.
. "$(dirname "$0")/../lib.sh"
. "$(dirname "$0")/rellib"

MAXBODY=65536
BIG=$((64 * 1024 * 1024))
SENT_BOUND=$((16 * 1024 * 1024))
figures abuse
fig max_body "$MAXBODY"
fig body_sent_size "$BIG"

if ! start_daemon --quiet --max-body $MAXBODY --max-pixels 1048576 --timeout 5; then
    fail "the daemon starts"; finish; exit
fi

for mode in declared chunked; do
    $ABUSE bigbody "$PORT" --mode $mode --size $BIG --seconds 10 >"$TMP/big.json"
    st=$(jget "$TMP/big.json" status); sent=$(jget "$TMP/big.json" sent)
    secs=$(jget "$TMP/big.json" seconds); how=$(jget "$TMP/big.json" end)
    fig "bigbody_${mode}" "status $st, $sent bytes sent of $BIG, $secs s, $how"
    fig "bigbody_${mode}_sent" "$sent"
    [ "$st" = 413 ] && ok "$mode 64 MiB body: 413" || fail "$mode 64 MiB body: status $st ($how)"
    if [ "${sent:-$BIG}" -lt $SENT_BOUND ]; then ok "$mode: refused after $sent bytes, not all $BIG"
    else fail "$mode: the client sent $sent bytes before the answer (the daemon read it all)"; fi
done
# Just over and exactly at the limit, with curl: 413 only past it.
for extra in 3 0; do
    python3 -c "import sys; sys.stdout.write('{\"sphere\": {}, \"x\": \"' + 'a' * ($MAXBODY - 23 + $extra) + '\"}')" >"$TMP/edge.json"
    n=$(wc -c <"$TMP/edge.json")
    st=$(curl_status /dev/null -H 'Content-Type: application/json' --data-binary @"$TMP/edge.json" "$URL/v1/render")
    if [ "$extra" = 3 ]; then want=413; else want=422; fi
    [ "$st" = $want ] && ok "a $n-byte body (limit $MAXBODY) is $want" || fail "a $n-byte body (limit $MAXBODY) is $st, expected $want"
done

# Pixels over the limit: refused before the image is allocated.
curl -s -o /dev/null "$URL/healthz"
before=$(vmhwm "$PID")
for dims in "1025 1024" "100000 100000" "4294967295 4294967295" "65536 65536"; do
    set -- $dims
    st=$(curl_status "$TMP/px.json" -H 'Content-Type: application/json' \
        --data-binary "{\"sphere\": {}, \"image\": {\"width\": $1, \"height\": $2}}" "$URL/v1/render")
    ptr=$(jget "$TMP/px.json" pointer 2>/dev/null)
    if [ "$st" = 422 ]; then ok "${1}x${2} is 422 (pointer $ptr)"; else fail "${1}x${2} is $st, expected 422"; fi
done
after=$(vmhwm "$PID")
fig pixels_rss_before_kb "$before"
fig pixels_rss_after_kb "$after"
if [ $((after - before)) -lt 2048 ]; then ok "peak RSS moved $((after - before)) kB over 4 refused giant images"
else fail "peak RSS jumped $((after - before)) kB on refused images: allocated before the check?"; fi
st=$(curl_status "$TMP/ok.png" -H 'Content-Type: application/json' \
    --data-binary '{"sphere": {}, "image": {"width": 1024, "height": 1024}}' "$URL/v1/render")
if [ "$st" = 200 ] && pngok "$TMP/ok.png"; then ok "exactly the pixel limit (1024x1024) renders"
else fail "1024x1024 at the limit: $st"; fi
crashes=0; kill -0 "$PID" 2>/dev/null || crashes=1
if stop_daemon; then ok "exits 0"; else fail "did not exit 0"; fi

# Connection limit.
if ! start_daemon --quiet --max-connections 8 --timeout 30; then
    fail "the daemon starts with --max-connections 8"; finish; exit
fi
$ABUSE maxconn "$PORT" --hold 8 >"$TMP/mc.json"
outcome=$(jget "$TMP/mc.json" outcome); st=$(jget "$TMP/mc.json" status)
secs=$(jget "$TMP/mc.json" seconds); after=$(jget "$TMP/mc.json" status_after)
fig maxconn "held 8, the 9th: $outcome ${st} in $secs s; after: $after"
case "$outcome" in
    # 503, or 200 when the guard made room by answering 408 to the oldest held
    # connection that had sent no request for half a second (issue 22: slow
    # headers must not keep whole requests out)
    status) case "$st" in 503|200) ok "the 9th connection gets $st in $secs s" ;; *) fail "the 9th connection got $st" ;; esac ;;
    closed) ok "the 9th connection is closed at once ($secs s), no 503 sent"
            echo "# maxconn: over the limit the daemon closes the connection without a 503" ;;
    *) fail "the 9th connection: $outcome after $secs s (a hang?)" ;;
esac
# how fast the refusal came is a figure (fig maxconn), not a check: a hang is
# the outcome above ("timeout"), a 1 s bound on a shared machine would be noise
[ "$after" = 200 ] && ok "serves again once the held connections close" || fail "after: $after"
kill -0 "$PID" 2>/dev/null || crashes=1
fig crashes $crashes
if stop_daemon; then ok "exits 0"; else fail "did not exit 0"; fi
fig result "$PASSED passed, $FAILED failed"
finish
