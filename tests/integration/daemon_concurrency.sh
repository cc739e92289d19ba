#!/bin/sh
# daemon_concurrency.sh -- 32 concurrent requests all correct (bytes equal to
# the one-shot output); 503 with Retry-After past --max-inflight; a fast 503
# past --max-connections; idle connections closed after --timeout.
. tests/lib.sh
J='Content-Type: application/json'

# -- scenes of several sizes and formats, with their one-shot renders
i=0
for spec in "64 48 8 false linear 1" "200 100 16 true srgb 2" "320 240 8 false srgb 1" \
            "17 301 16 false linear 3" "256 256 8 true linear 1" "1 1 8 false linear 1" \
            "640 480 8 false linear 2" "100 100 16 true srgb 1"; do
    set -- $spec
    printf '{"sphere": {"radius": 1}, "material": {"specular": [0.5, 0.5, 0.5], "shininess": %d},
 "image": {"width": %d, "height": %d, "bit_depth": %d, "alpha": %s, "encoding": "%s", "samples": %d}}\n' \
        $((i * 7 + 3)) "$1" "$2" "$3" "$4" "$5" "$6" >"$TMP/s$i.json"
    "$PHONGD" render "$TMP/s$i.json" -o "$TMP/ref$i.png" || fail "one-shot render of scene $i"
    i=$((i + 1))
done
printf '{"sphere": {"center": [0, 0, 0], "radius": 1}, "points": [[0, 0, 1], [1, 1, 1], [0.3, -2, 0.5]], "terms": true}' >"$TMP/pts.json"
"$PHONGD" intensities "$TMP/pts.json" >"$TMP/ref.json" || fail "one-shot intensities"

start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }
# -- 32 at once: 4 rounds of the 8 renders, each in its own curl, plus intensities
# (`wait` alone would wait for the daemon too: wait for the curls by pid)
pids=""
k=0
while [ $k -lt 32 ]; do
    n=$((k % 8))
    if [ $((k % 8)) -eq 7 ] && [ $k -ge 16 ]; then
        curl -s -o "$TMP/out$k.json" -w '%{http_code}\n' -H "$J" --data-binary @"$TMP/pts.json" "$URL/v1/intensities" >"$TMP/code$k" &
    else
        curl -s -o "$TMP/out$k.png" -w '%{http_code}\n' -H "$J" --data-binary @"$TMP/s$n.json" "$URL/v1/render" >"$TMP/code$k" &
    fi
    pids="$pids $!"
    k=$((k + 1))
done
wait $pids
good=0; k=0
while [ $k -lt 32 ]; do
    n=$((k % 8))
    if [ -f "$TMP/out$k.json" ]; then
        [ "$(cat "$TMP/code$k")" = 200 ] && cmp -s "$TMP/out$k.json" "$TMP/ref.json" && good=$((good + 1))
    else
        [ "$(cat "$TMP/code$k")" = 200 ] && cmp -s "$TMP/out$k.png" "$TMP/ref$n.png" && good=$((good + 1))
    fi
    k=$((k + 1))
done
for k in $(seq 0 31); do c=$(cat "$TMP/code$k"); [ "$c" = 200 ] || echo "# request $k: $c"; done
[ $good -eq 32 ] && ok "32 concurrent requests: all 200 and byte-identical to the one-shot output" || fail "32 concurrent: only $good correct"
stop_daemon && ok "exit 0 after the concurrent run" || fail "exit status after the concurrent run"

# -- saturation: 4 pool threads, one request in flight at a time. One render
# that cannot finish while the test looks (the most expensive the default
# pixel, sample and light limits accept, minutes of every core on the
# fastest machine) holds the one slot; seven small renders sent meanwhile
# must each get a 503, whatever the machine's speed; once its client has
# left (the access log's 499), a small render gets its 200.
L=$("$PY" -c 'print(",".join(["{\"type\": \"point\", \"position\": [%d, 2, 5]}" % i for i in range(64)]))')
printf '{"sphere": {}, "image": {"width": 4096, "height": 4096, "samples": 16}, "lights": [%s]}' "$L" >"$TMP/huge.json"
printf '{"sphere": {}, "image": {"width": 16, "height": 16}}' >"$TMP/small.json"
# (lib.sh could read the previous daemon's ready line before the new one truncates it)
rm -f "$TMP/daemon.out"
# (no response cache: it would answer a repeat of the one scene without taking a slot)
start_daemon --threads 4 --max-inflight 1 --cache-bytes 0 --max-work 1000G --deadline 0 || { fail "daemon starts"; finish; exit 1; }
curl -s --max-time 600 -o /dev/null -H "$J" --data-binary @"$TMP/huge.json" "$URL/v1/render" &
hpid=$!
# in flight: /metrics counts itself and the render (up to 30 s, against a hang)
i=0
while [ $i -lt 600 ] && [ "$(curl -s --max-time 10 "$URL/metrics" | sed -n 's/^phongd_inflight_requests //p')" != 2 ]; do sleep 0.05; i=$((i + 1)); done
k=0; pids=""
while [ $k -lt 7 ]; do
    curl -s --max-time 60 -D "$TMP/sat$k.hdr" -o "$TMP/sat$k.out" -w '%{http_code}\n' -H "$J" --data-binary @"$TMP/small.json" "$URL/v1/render" >"$TMP/satcode$k" &
    pids="$pids $!"
    k=$((k + 1))
done
wait $pids
kill "$hpid" 2>/dev/null; wait "$hpid" 2>/dev/null
# the slot is free once the big render has returned: its 499 is logged then
i=0; while [ $i -lt 600 ] && ! grep -q 'POST /v1/render 499 ' "$LOG"; do sleep 0.05; i=$((i + 1)); done
after=$(curl -s --max-time 60 -o "$TMP/after.png" -w '%{http_code}' -H "$J" --data-binary @"$TMP/small.json" "$URL/v1/render")
n503=0; other=0; ra=0; k=0
while [ $k -lt 7 ]; do
    case "$(cat "$TMP/satcode$k")" in
        503) n503=$((n503 + 1)); grep -qi '^Retry-After: [0-9]' "$TMP/sat$k.hdr" && grep -q '"status":503' "$TMP/sat$k.out" && ra=$((ra + 1)) ;;
        *) other=$((other + 1)); echo "# saturation request $k: $(cat "$TMP/satcode$k") $(head -c 200 "$TMP/sat$k.out" | tr -c '[:print:]' '.')" ;;
    esac
    k=$((k + 1))
done
echo "# --max-inflight 1, one render holding the slot, 7 small renders: $n503 x 503; after it left: $after"
[ $n503 -eq 7 ] && ok "past --max-inflight: all 7 requests sent while the slot was taken got 503" || fail "saturation: $n503 x 503, $other other"
[ $ra -eq $n503 ] && ok "every 503 is a problem with Retry-After" || fail "503 without Retry-After: $ra of $n503"
[ "$after" = 200 ] && ok "once the slot is free again: 200" || fail "after the slot was freed: $after"
m=$(curl -s "$URL/metrics")
echo "$m" | grep -q "^phongd_requests_total{endpoint=\"render\",code=\"503\"} $n503\$" && ok "/metrics counts the 503s" || fail "/metrics 503 count: $(echo "$m" | grep 'code="503"')"
stop_daemon || fail "exit status after saturation"

# -- --max-connections: a fast 503, not a hang; --timeout closes idle connections
rm -f "$TMP/daemon.out"
start_daemon --threads 2 --max-connections 3 --timeout 4 || { fail "daemon starts"; finish; exit 1; }
python3 - "$PORT" >"$TMP/conn.out" 2>&1 <<'PY'
import socket, sys, time
port = int(sys.argv[1])
idle = [socket.create_connection(("127.0.0.1", port)) for _ in range(3)]
time.sleep(0.2)
t = time.time()
s = socket.create_connection(("127.0.0.1", port))
s.settimeout(30)
s.sendall(b"GET /v1/openapi.yaml HTTP/1.1\r\nHost: x\r\n\r\n")
data = b""
try:
    while b"\r\n\r\n" not in data:
        chunk = s.recv(4096)
        if not chunk: break
        data += chunk
except socket.timeout:
    pass
dt = time.time() - t
print("over-limit:", data.split(b"\r\n")[0].decode(errors="replace"), "retry-after" in data.decode().lower(), "%.3f" % dt)
# a probe over the limit still passes: the connections above --max-connections are the probes'
p = socket.create_connection(("127.0.0.1", port))
p.settimeout(30)
p.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
try:
    print("probe over-limit:", p.recv(4096).split(b"\r\n")[0].decode(errors="replace"))
except socket.timeout:
    print("probe over-limit: timeout")
p.close()
for c in idle: c.close()
# not a probe (probes pass the limit): asked until the server has seen the
# idle ones go (up to 30 s, against a hang), a 503 meanwhile
end = time.time() + 30
while True:
    s2 = socket.create_connection(("127.0.0.1", port))
    s2.settimeout(30)
    s2.sendall(b"GET /v1/openapi.yaml HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
    first = s2.recv(4096).split(b"\r\n")[0].decode()
    s2.close()
    if " 200 " in first or time.time() > end:
        break
    time.sleep(0.1)
print("after:", first)
# --timeout 4: an idle connection is closed by the server
t = time.time()
s3 = socket.create_connection(("127.0.0.1", port))
s3.settimeout(60)
try:
    closed = s3.recv(1) == b""
except (socket.timeout, ConnectionResetError):
    closed = False
print("idle closed:", closed, "%.1f" % (time.time() - t))
PY
cat "$TMP/conn.out" | sed 's/^/# /'
# a 503 and not a hang: a connection queued instead would get its answer only
# once the idle ones time out (--timeout 4), and then a 200. How fast is
# printed, not judged; the client's 30 s is against a hang. (The 4 s leave a
# busy machine time to open the fourth connection before the idle three are
# closed.)
grep -q '^over-limit: HTTP/1.1 503 .* True [0-9.]*$' "$TMP/conn.out" && ok "past --max-connections: 503 with Retry-After, not a queued 200" || fail "max-connections: $(grep over-limit "$TMP/conn.out")"
grep -q '^probe over-limit: HTTP/1.1 200' "$TMP/conn.out" && ok "past --max-connections, /healthz still 200" || fail "probe past the limit: $(grep 'probe over' "$TMP/conn.out")"
grep -q '^after: HTTP/1.1 200' "$TMP/conn.out" && ok "below the limit again: 200" || fail "after closing: $(grep after "$TMP/conn.out")"
# closed by the server, and not before its 4 s (MHD counts whole seconds):
# bounded from below; the client's 60 s is against a hang
t=$(sed -n 's/^idle closed: True \([0-9]*\)\..*/\1/p' "$TMP/conn.out")
[ -n "$t" ] && [ "$t" -ge 3 ] && ok "an idle connection is closed after --timeout 4 (after $t s)" || fail "idle timeout: $(grep idle "$TMP/conn.out")"
stop_daemon && ok "exit 0" || fail "exit status"
finish
