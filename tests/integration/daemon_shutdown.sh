#!/bin/sh
# daemon_shutdown.sh -- SIGTERM (and SIGINT) while renders are in flight and
# queued: every request sent before the signal completes with a whole,
# correct PNG; /readyz answers 503 on a kept-alive connection while draining;
# the daemon stops accepting, exits 0, in bounded time. And past
# --drain-timeout the drain cuts what is left (it does not finish it for
# nobody), says so in its log, and exits 0.
. tests/lib.sh
J='Content-Type: application/json'
# Sized by measure, not by a guess at the machine's speed: the seven renders
# after the first must take many times the period of the loop below that
# waits for the first one (20 ms), and all eight must drain well within the
# bounds against a hang. The image grows from 256^2 until one render takes
# at least 0.4 s of one core here (1024^2 on a fast core in a plain build;
# under ASan, tens of times slower, it stays small).
scene() { printf '{"sphere": {}, "material": {"specular": [1, 1, 1], "shininess": 20}, "image": {"width": %d, "height": %d, "samples": 16}, "lights": [{"type": "point", "position": [2, 2, 5]}, {"type": "point", "position": [-2, 2, 5]}, {"type": "point", "position": [2, -2, 5]}, {"type": "directional", "direction": [0, 0, -1]}]}' "$1" "$1"; }
side=256
while :; do
    scene $side >"$TMP/slow.json"
    t0=$(date +%s%N)
    "$PHONGD" render "$TMP/slow.json" --threads 1 -o "$TMP/ref.png" || { fail "one-shot render"; break; }
    ms=$((($(date +%s%N) - t0) / 1000000))
    [ $ms -ge 400 ] || [ $side -ge 4096 ] && break
    side=$((side * 2))
done
echo "# each render: ${side}^2 x 16^2 samples x 4 lights, ${ms} ms of one core here"

for sig in TERM INT; do
    rm -f "$TMP/daemon.out"
    # --cache-bytes 0: the eight renders are one scene, and the response cache
    # would answer the queued ones at once, leaving nothing in flight to drain
    # --deadline 0: eight renders queued on a slow machine must not be
    # abandoned at the default 30 s; the test's own bounds are against a hang
    # --drain-timeout 0: nor must the drain cut them at its default 30 s (under
    # valgrind eight such renders take a minute); the cut is tested below
    start_daemon --threads 2 --cache-bytes 0 --deadline 0 --drain-timeout 0 || { fail "daemon starts"; finish; exit 1; }
    # a kept-alive connection that asks /readyz before and after the signal
    cat >"$TMP/ready.py" <<'PY'
import http.client, os, sys, time
c = http.client.HTTPConnection("127.0.0.1", int(sys.argv[1]), timeout=20)
c.request("GET", "/readyz"); r = c.getresponse(); r.read()
print("before", r.status, flush=True)
while not os.path.exists(sys.argv[2]):
    time.sleep(0.005)

# the daemon sets its draining flag just after it logs the signal (the
# script waits for that line before making "go"), but a loaded machine may
# preempt it in between: a 200 then is asked again (the drain lasts as long
# as the renders in flight; 30 s against a hang)
end = time.monotonic() + 30
while True:
    c.request("GET", "/readyz"); r = c.getresponse(); r.read()
    if r.status != 200 or time.monotonic() > end:
        break
    time.sleep(0.01)
print("during", r.status, (r.getheader("Connection") or "").lower(), flush=True)
PY
    # Empty ready.out here, before the child starts: its redirection truncates
    # the file only once it runs, and until then the loop below would read the
    # last round's "before 200" and go on at once; the signal could then come
    # before this round's first /readyz, answered 503 by the draining daemon
    # (the flake of issue 21: "the first /readyz of a fresh daemon answered
    # 503, the next request was refused").
    : >"$TMP/ready.out"
    "$PY" "$TMP/ready.py" "$PORT" "$TMP/go" >"$TMP/ready.out" 2>&1 &
    rpid=$!
    # until it has asked, however long that takes on a busy machine (60 s
    # against a hang): the signal must come after it
    i=0
    while [ $i -lt 3000 ] && ! grep -q '^before' "$TMP/ready.out" 2>/dev/null; do sleep 0.02; i=$((i + 1)); done
    grep -q '^before' "$TMP/ready.out" || fail "SIG$sig: the /readyz client had not asked after 60 s: $(cat "$TMP/ready.out")"
    pids=""
    k=0
    while [ $k -lt 8 ]; do
        curl -s --max-time 300 -o "$TMP/out$k.png" -w '%{http_code}\n' -H "$J" --data-binary @"$TMP/slow.json" "$URL/v1/render" >"$TMP/code$k" &
        pids="$pids $!"
        k=$((k + 1))
    done
    # signal it once the first render has come back, while the others are in
    # flight or queued (a render takes a fraction of a second; /metrics cannot
    # tell, being answered only by a server thread that is not rendering).
    # Up to 30 s: a busy machine is slow, never a reason to test less.
    i=0; done_=0
    while [ $i -lt 1500 ] && [ $done_ -eq 0 ]; do
        for c in "$TMP"/code*; do [ -s "$c" ] && done_=$((done_ + 1)); done
        [ $done_ -eq 0 ] && sleep 0.02; i=$((i + 1))
    done
    if [ $done_ -ge 1 ] && [ $done_ -lt 8 ]; then ok "SIG$sig: sent with $((8 - done_)) of 8 renders still out"
    else fail "SIG$sig: $done_ of 8 renders back before the signal, none in flight to drain"; fi
    t0=$(date +%s)
    : >"$TMP/signalled"
    kill -$sig "$PID"
    # the /readyz client asks once the daemon says it is draining (up to 30 s)
    i=0; while [ $i -lt 600 ] && ! grep -q 'draining' "$LOG"; do sleep 0.05; i=$((i + 1)); done
    touch "$TMP/go"
    wait $pids
    wait "$PID"; rc=$?
    t1=$(date +%s)
    PID=""
    wait $rpid
    good=0; k=0
    while [ $k -lt 8 ]; do
        [ "$(cat "$TMP/code$k")" = 200 ] && cmp -s "$TMP/out$k.png" "$TMP/ref.png" && good=$((good + 1))
        k=$((k + 1))
    done
    [ $good -eq 8 ] && ok "SIG$sig during 8 renders: all 8 complete, byte-identical to the one-shot render" || fail "SIG$sig: only $good of 8 renders whole and correct ($(cat "$TMP"/code* | tr '\n' ' '))"
    # the drain was tested only if renders were still in flight or queued at the
    # signal: their PNGs were written after it (newer than the file made just before)
    late=$(find "$TMP" -maxdepth 1 -name 'out*.png' -newer "$TMP/signalled" | wc -l)
    [ "$late" -ge 2 ] && ok "SIG$sig: $late renders in flight or queued at the signal completed after it" \
        || fail "SIG$sig: only $late renders completed after the signal, the drain is not tested"
    [ $rc -eq 0 ] && ok "SIG$sig: exit 0" || fail "SIG$sig: exit $rc"
    # a bound against a hang, not a speed: 7 renders draining on a busy machine or
    # under ASan take seconds
    [ $((t1 - t0)) -le 300 ] && ok "SIG$sig: stopped in $((t1 - t0)) s" || fail "SIG$sig: took $((t1 - t0)) s"
    sed 's/^/# /' "$TMP/ready.out"
    grep -q '^before 200$' "$TMP/ready.out" && ok "/readyz is 200 before the signal" || fail "/readyz before: $(cat "$TMP/ready.out")"
    grep -q '^during 503 close$' "$TMP/ready.out" && ok "/readyz is 503 (Connection: close) while draining" || fail "/readyz while draining: $(cat "$TMP/ready.out")"
    code=$(curl -s --max-time 2 -o /dev/null -w '%{http_code}' "$URL/healthz")
    [ "$code" = 000 ] && ok "after exit nothing listens" || fail "after exit: $code"
    rm -f "$TMP/go" "$TMP"/code* "$TMP"/out*.png
done

# ---- --drain-timeout: what is left after it is cut, not finished -------------
# A 16-bit render (the double path) of 4096^2 x 16^2 samples x 8 lights is
# 2^35 units of work: minutes of a core here, and still tens of seconds on a
# machine twenty times as fast. One runs and one waits in the queue when
# SIGTERM comes with --drain-timeout 1: both must be cut about a second
# later, not finished. Judged by the CPU the daemon spends after the signal
# (from /proc, not the wall clock): a cut drain spends at most its second on
# each core and a moment to stop; finishing even one render would be far
# more than the 8 s allowed.
big='{"sphere": {}, "material": {"specular": [1, 1, 1], "shininess": 50}, "image": {"width": 4096, "height": 4096, "samples": 16, "bit_depth": 16}, "lights": [{"type": "point", "position": [2, 2, 5]}, {"type": "point", "position": [-2, 2, 5]}, {"type": "point", "position": [2, -2, 5]}, {"type": "point", "position": [-2, -2, 5]}, {"type": "point", "position": [0, 3, 4]}, {"type": "point", "position": [3, 0, 4]}, {"type": "point", "position": [0, -3, 4]}, {"type": "directional", "direction": [0, 0, -1]}]}'
printf '%s' "$big" >"$TMP/big.json"
cpu() { awk '{print $14 + $15}' "/proc/$1/stat" 2>/dev/null; }
if start_daemon --threads 1 --cache-bytes 0 --deadline 0 --drain-timeout 1 --max-work 64G; then
    for k in 0 1; do
        curl -s --max-time 300 -o /dev/null -w '%{http_code}\n' -H "$J" --data-binary @"$TMP/big.json" "$URL/v1/render" >"$TMP/cut$k" 2>&1 &
    done
    # both in flight (one shading, one queued), 60 s against a hang
    i=0
    while [ $i -lt 1200 ] && [ "$(curl -s --max-time 10 "$URL/metrics" | sed -n 's/^phongd_inflight_requests //p')" != 3 ]; do sleep 0.05; i=$((i + 1)); done
    [ $i -lt 1200 ] && ok "--drain-timeout 1: two long renders in flight before the signal" || fail "--drain-timeout: the renders were not in flight"
    c0=$(cpu "$PID"); hz=$(getconf CLK_TCK)
    kill -TERM "$PID"
    # the last reading before it is reaped (a zombie keeps its times); 300 s against a hang
    i=0; c1=$c0
    while [ $i -lt 6000 ] && ! grep -q '^State:[[:space:]]*Z' "/proc/$PID/status" 2>/dev/null && kill -0 "$PID" 2>/dev/null; do
        c=$(cpu "$PID"); [ -n "$c" ] && c1=$c; sleep 0.05; i=$((i + 1))
    done
    c=$(cpu "$PID"); [ -n "$c" ] && c1=$c
    wait "$PID"; rc=$?; PID=""
    wait
    spent=$(awk -v a="$c0" -v b="$c1" -v hz="$hz" 'BEGIN {printf "%.2f", (b - a) / hz}')
    echo "# --drain-timeout 1: $spent s of CPU after the signal; answers $(cat "$TMP"/cut* | tr '\n' ' ')"
    awk -v s="$spent" 'BEGIN {exit !(s < 8)}' && ok "--drain-timeout 1: the renders were cut ($spent s of CPU after the signal)" \
        || fail "--drain-timeout 1: $spent s of CPU after the signal: the renders were finished, not cut"
    [ $rc -eq 0 ] && ok "--drain-timeout: exit 0" || fail "--drain-timeout: exit $rc"
    grep -q '^phongd: drain: 2 requests still in flight after 1 s (--drain-timeout), cut$' "$LOG" \
        && ok "--drain-timeout: the log says 2 requests were cut" || fail "--drain-timeout: no cut line: $(grep drain "$LOG")"
    n=$(grep -c '^phongd: POST /v1/render 503 .*ms (not sent: the server stopped)$' "$LOG")
    [ "$n" = 2 ] && ok "--drain-timeout: the access log says both answers were not sent" \
        || fail "--drain-timeout: $n access-log lines say 'not sent': $(grep 'POST' "$LOG")"
    got=$(cat "$TMP"/cut* | grep -c '^200$')
    [ "$got" = 0 ] && ok "--drain-timeout: no client got a 200 it was not sent" || fail "--drain-timeout: $got clients got 200"
else
    fail "daemon with --drain-timeout 1 starts"
fi
finish
