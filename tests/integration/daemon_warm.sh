#!/bin/sh
# daemon_warm.sh -- warm buffers (issue 16): once a daemon has answered a few
# requests, a render on a kept-alive connection faults in no fresh pages.
# The rows are shaded and deflated a block at a time (no image-sized
# buffer), and freed blocks stay in the heap (mem_keep_freed), so a request
# reuses what the last one freed. Counted from the kernel's minor-fault
# figure for the whole daemon (/proc/PID/stat), over 100 requests of each
# kind after 30 of warm-up; a fresh 2048^2 image alone would be thousands of
# faults a request. Not a timing: a count. And --release-idle gives that
# memory back once the daemon has been idle that long.
. tests/lib.sh
# valgrind and ASan have allocators of their own (a quarantine of freed
# blocks): the count means nothing there
case "$PHONGD" in *phongd-valgrind)
    echo "# under valgrind: faults not counted"; ok "daemon_warm: skipped under valgrind"; finish; exit 0 ;;
esac
if grep -q __asan_init "$PHONGD" 2>/dev/null; then
    echo "# an ASan build: faults not counted"; ok "daemon_warm: skipped under ASan"; finish; exit 0
fi
start_daemon --quiet --cache-bytes 0 || { fail "daemon starts"; finish; exit 1; }
"$PY" - "$PORT" "$PID" >"$TMP/warm.out" 2>&1 <<'PY'
import http.client, sys
port, pid = int(sys.argv[1]), int(sys.argv[2])

def faults():
    with open("/proc/%d/stat" % pid) as f:
        return int(f.read().rsplit(") ", 1)[1].split()[7])  # minflt

c = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
kinds = [
    ("512² 8-bit", '{"sphere": {}, "image": {"width": 512, "height": 512}}'),
    ("2048² 8-bit", '{"sphere": {}, "image": {"width": 2048, "height": 2048}}'),
    ("1024² 16-bit RGBA", '{"sphere": {}, "image": {"width": 1024, "height": 1024, "bit_depth": 16, "alpha": true}}'),
    ("1024² 8-bit, 2 x 2 samples, a region", '{"sphere": {}, "image": {"width": 1024, "height": 1024, '
     '"samples": 2, "region": [100, 200, 700, 600]}}'),
]
for name, body in kinds:
    def req():
        c.request("POST", "/v1/render", body, {"Content-Type": "application/json"})
        r = c.getresponse()
        data = r.read()
        return r.status == 200 and data[:8] == b"\x89PNG\r\n\x1a\n"
    good = all(req() for _ in range(30))
    a = faults()
    good = all(req() for _ in range(100)) and good
    n = faults() - a
    # a few stray pages a request are allowed (a thread's stack touched
    # deeper, the heap's top, libmicrohttpd zeroing its connection pool);
    # one image's worth on every request is not: a fresh 2048^2 8-bit image
    # alone is over 3000 pages. Since large images may stream (a first pass
    # that keeps the compressed parts, then the file), the 2048^2 case
    # counted 26 to 188 over 100 requests in ten runs (0 to 42 before), so
    # the bound is five a request
    print("%s %s: %d minor faults over 100 kept-alive requests after 30 (at most 500)"
          % ("PASS" if good and n <= 500 else "FAIL", name, n))
PY
count "$TMP/warm.out" "the fault count"
stop_daemon

# --release-idle: what a burst of large requests left free in the heaps
# (their bodies and answers) goes back to the kernel once the daemon has been
# idle that long (the anonymous RSS falls), and not before
rss() { awk '/^RssAnon:/ {print $2}' "/proc/$PID/status"; }
"$PY" -c '
import json, random
random.seed(7)
print(json.dumps({"sphere": {}, "points": [[random.uniform(-1, 1) for _ in range(3)] for _ in range(150000)]}))
' >"$TMP/points.json"
start_daemon --quiet --cache-bytes 0 --max-body 32M --release-idle 2 || { fail "daemon starts with --release-idle 2"; finish; exit 1; }
ms() { "$PY" -c 'import time; print(int(time.monotonic() * 1000))'; }
# The "kept" look must come less than 2 s after the burst's end; on a busy
# machine it may not, and then the burst is tried again (up to 5 times):
# whether the look came in time is measured, not assumed.
try=0
while [ $try -lt 5 ]; do
    try=$((try + 1))
    for i in 1 2 3 4; do
        code=$(curl -s --max-time 60 -o /dev/null -w "%{http_code}" -H "Content-Type: application/json" --data-binary @"$TMP/points.json" "$URL/v1/intensities")
        [ "$code" = 200 ] || fail "intensities of 150 000 points: 200 (got $code)"
    done
    t0=$(ms)
    r0=$(rss)
    sleep 0.5
    r1=$(rss)
    t1=$(ms)
    [ $((t1 - t0)) -lt 1500 ] && break
    echo "# the look came $((t1 - t0)) ms after the burst, not within 1.5 s: again"
done
[ $((t1 - t0)) -lt 1500 ] || fail "--release-idle 2: could not look at the RSS within 1.5 s of a burst in 5 tries"
sleep 3
r2=$(rss)
echo "# anonymous RSS after the burst $r0 KiB, 0.5 s later $r1 KiB, 3.5 s later $r2 KiB"
[ "$r1" -ge $((r0 - 512)) ] && ok "--release-idle 2: the memory is kept while the daemon has been idle less long ($r0 -> $r1 KiB)" ||
    fail "--release-idle 2: the memory is kept while the daemon has been idle less long ($r0 -> $r1 KiB)"
[ "$r2" -le $((r0 - 4096)) ] && ok "--release-idle 2: after 2 s idle the kept memory goes back ($r0 -> $r2 KiB)" ||
    fail "--release-idle 2: after 2 s idle the kept memory goes back ($r0 -> $r2 KiB)"
stop_daemon
finish
