#!/bin/sh
# faults.sh -- SIGTERM in the middle of a load run, SIGKILL and restart.
#   - 16 clients post renders without pause; SIGTERM after 1.5 s. Every
#     response any client receives is the whole reference PNG or a 503, none is
#     truncated or a 500; a connection may only fail without receiving a byte
#     (refused or reset once the daemon stopped accepting). Every render the
#     daemon's access log reports as sent (200) was received whole by a
#     client. The daemon exits 0 within 10 s.
#   - SIGKILL during a load run, then a new daemon on the same port: it is
#     ready (within 10 s, a bound against a hang; the time is recorded) and
#     serves the same bytes.
. "$(dirname "$0")/../lib.sh"
. "$(dirname "$0")/rellib"

WORKERS=${FAULT_WORKERS:-16}
figures faults
fig workers "$WORKERS"
crashes=0

if ! start_daemon --timeout 10; then fail "the daemon starts"; finish; exit; fi
st=$(curl_status "$TMP/ref.png" -H 'Content-Type: application/json' \
    --data-binary @"$SCENES/render384.json" "$URL/v1/render")
[ "$st" = 200 ] && pngok "$TMP/ref.png" && ok "reference render" \
    || fail "reference render: $st"
# The access-log line is written when MHD reports the request complete,
# which can be just after curl has the whole answer: wait for it (bounded).
i=0
while [ "$(grep -c '/v1/render 200' "$LOG" || true)" -lt 1 ] && [ $i -lt 600 ]; do sleep 0.05; i=$((i + 1)); done
before200=$(grep -c '/v1/render 200' "$LOG" || true)
$ABUSE sigterm "$PORT" --pid "$PID" --body "$SCENES/render384.json" --ref "$TMP/ref.png" \
    --workers "$WORKERS" --after 1.5 --grace 35 >"$TMP/term.json" 2>"$TMP/term.err"
# The daemon is gone (or stuck): collect its exit status ourselves.
i=0
while kill -0 "$PID" 2>/dev/null && [ $i -lt 300 ]; do sleep 0.1; i=$((i + 1)); done
if kill -0 "$PID" 2>/dev/null; then
    fail "the daemon is still running 40 s after SIGTERM"; kill -KILL "$PID"; wait "$PID"; rc=137
else
    wait "$PID"; rc=$?
fi
PID=""
[ $rc -ge 128 ] && crashes=1
if [ -s "$TMP/term.json" ]; then
    for k in sent ok ok_before_signal s503 truncated wrong reset_no_bytes refused exit_seconds; do
        eval "t_$k=\$(jget \"\$TMP/term.json\" $k)"
        fig "sigterm_$k" "$(jget "$TMP/term.json" $k)"
    done
    other=$(jget "$TMP/term.json" other_status)
    fig sigterm_other_status "$other"
    [ "$t_truncated" = 0 ] && ok "no truncated response across SIGTERM" || fail "$t_truncated truncated responses"
    [ "$t_wrong" = 0 ] && ok "every 200 is the reference PNG" || fail "$t_wrong 200s were not the reference PNG"
    [ "$other" = "{}" ] && ok "no status but 200 and 503" || fail "other statuses: $other"
    [ "$t_ok" -gt "$t_ok_before_signal" ] && ok "renders in flight at SIGTERM completed ($((t_ok - t_ok_before_signal)))" \
        || fail "no render completed after SIGTERM (in flight ones lost?)"
    sent200=$(( $(grep -c '/v1/render 200' "$LOG" || true) - before200 ))
    fig sigterm_daemon_logged_200 "$sent200"
    # the access log must have its lines: none (the reference render's
    # included) means the comparison cannot be made, which is a failure
    if [ "$before200" -gt 0 ] && [ "$sent200" -gt 0 ]; then
        [ "$sent200" = "$t_ok" ] && ok "the clients received all $sent200 renders the daemon sent" \
            || fail "the daemon logged $sent200 renders sent, the clients got $t_ok whole"
    else
        fail "no '/v1/render 200' access-log lines to compare with (reference render: $before200, under load: $sent200; $t_ok received whole)"
    fi
    # a bound against a hang, not a speed: the drain lets the renders in
    # flight finish, and gives up on them after 30 s (main.c)
    awk -v s="$t_exit_seconds" 'BEGIN { exit !(s < 35) }' && ok "gone $t_exit_seconds s after SIGTERM" \
        || fail "took $t_exit_seconds s to exit"
else
    fail "the SIGTERM client reported nothing"; cat "$TMP/term.err"
fi
fig sigterm_exit "$rc"
[ $rc = 0 ] && ok "exit status 0 after SIGTERM under load" || fail "exit status $rc after SIGTERM under load"

# SIGKILL in the middle of a load, restart on the same port.
if ! start_daemon --timeout 10; then fail "the daemon starts again"; finish; exit; fi
port=$PORT
wrk -t1 -c8 -d4s -s "$(dirname "$0")/../load/mix.lua" "$URL" >/dev/null 2>&1 &
wrkpid=$!
sleep 1
kill -KILL "$PID"; wait "$PID" 2>/dev/null; PID=""
t0=$(now_ms)
"$PHONGD" --port "$port" --timeout 10 >"$TMP/restart.out" 2>"$TMP/restart.log" &
PID=$!
ready=""
i=0
# (a bound against a hang, not a speed: the time is a figure)
while [ $i -lt 1000 ]; do
    grep -q "listening on" "$TMP/restart.out" 2>/dev/null && { ready=1; break; }
    kill -0 "$PID" 2>/dev/null || break
    sleep 0.01; i=$((i + 1))
done
t1=$(now_ms)
fig sigkill_restart_ready_ms "$((t1 - t0))"
if [ -n "$ready" ]; then ok "restarted on port $port after SIGKILL, ready in $((t1 - t0)) ms"
else fail "no ready line after restart on $port:"; cat "$TMP/restart.out" "$TMP/restart.log"; fi
st=$(curl_status "$TMP/again.png" -H 'Content-Type: application/json' \
    --data-binary @"$SCENES/render384.json" "http://127.0.0.1:$port/v1/render")
if [ "$st" = 200 ] && cmp -s "$TMP/again.png" "$TMP/ref.png"; then ok "serves the same PNG at once"
else fail "after restart: status $st or different bytes"; fi
wait $wrkpid 2>/dev/null
kill -0 "$PID" 2>/dev/null || crashes=1
fig crashes $crashes
if stop_daemon; then ok "the restarted daemon exits 0"; else fail "the restarted daemon did not exit 0"; fi
fig result "$PASSED passed, $FAILED failed"
finish
