#!/bin/sh
# daemon_shutdown.sh -- SIGTERM (and SIGINT) while renders are in flight and
# queued: every request sent before the signal completes with a whole,
# correct PNG; /readyz answers 503 on a kept-alive connection while draining;
# the daemon stops accepting, exits 0, in bounded time.
. tests/lib.sh
J='Content-Type: application/json'
printf '{"sphere": {}, "material": {"specular": [1, 1, 1], "shininess": 20}, "image": {"width": 768, "height": 768, "samples": 6}}' >"$TMP/slow.json"
"$PHONGD" render "$TMP/slow.json" -o "$TMP/ref.png" || fail "one-shot render"

for sig in TERM INT; do
    rm -f "$TMP/daemon.out"
    start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }
    # a kept-alive connection that asks /readyz before and after the signal
    cat >"$TMP/ready.py" <<'PY'
import http.client, os, sys, time
c = http.client.HTTPConnection("127.0.0.1", int(sys.argv[1]), timeout=20)
c.request("GET", "/readyz"); r = c.getresponse(); r.read()
print("before", r.status, flush=True)
while not os.path.exists(sys.argv[2]):
    time.sleep(0.005)

c.request("GET", "/readyz"); r = c.getresponse(); r.read()
print("during", r.status, (r.getheader("Connection") or "").lower(), flush=True)
PY
    python3 "$TMP/ready.py" "$PORT" "$TMP/go" >"$TMP/ready.out" 2>&1 &
    rpid=$!
    i=0
    while [ $i -lt 250 ] && ! grep -q '^before' "$TMP/ready.out" 2>/dev/null; do sleep 0.02; i=$((i + 1)); done
    pids=""
    k=0
    while [ $k -lt 8 ]; do
        curl -s --max-time 30 -o "$TMP/out$k.png" -w '%{http_code}\n' -H "$J" --data-binary @"$TMP/slow.json" "$URL/v1/render" >"$TMP/code$k" &
        pids="$pids $!"
        k=$((k + 1))
    done
    # wait until the daemon has some in flight, then signal it
    i=0
    while [ $i -lt 100 ]; do
        n=$(curl -s "$URL/metrics" | sed -n 's/^phongd_inflight_requests \([0-9]*\)$/\1/p')
        [ -n "$n" ] && [ "$n" -ge 2 ] && break
        sleep 0.02; i=$((i + 1))
    done
    t0=$(date +%s)
    kill -$sig "$PID"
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
    [ $rc -eq 0 ] && ok "SIG$sig: exit 0" || fail "SIG$sig: exit $rc"
    [ $((t1 - t0)) -le 20 ] && ok "SIG$sig: stopped in $((t1 - t0)) s" || fail "SIG$sig: took $((t1 - t0)) s"
    sed 's/^/# /' "$TMP/ready.out"
    grep -q '^before 200$' "$TMP/ready.out" && ok "/readyz is 200 before the signal" || fail "/readyz before: $(cat "$TMP/ready.out")"
    grep -q '^during 503 close$' "$TMP/ready.out" && ok "/readyz is 503 (Connection: close) while draining" || fail "/readyz while draining: $(cat "$TMP/ready.out")"
    code=$(curl -s --max-time 2 -o /dev/null -w '%{http_code}' "$URL/healthz")
    [ "$code" = 000 ] && ok "after exit nothing listens" || fail "after exit: $code"
    rm -f "$TMP/go" "$TMP"/code* "$TMP"/out*.png
done
finish
