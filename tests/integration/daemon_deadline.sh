#!/bin/sh
# daemon_deadline.sh -- a request still being worked on at --deadline is
# abandoned: 503 problem+json of type urn:phongd:problem:deadline with
# Retry-After, counted in phongd_deadline_exceeded_total (renders and
# intensities), and the work stops. A request whose client leaves (curl
# --max-time) stops too: phongd_client_gone_total counts it, the access log
# says 499. The one-shot commands' --deadline likewise.
#
# No check here assumes a speed:
# - the work meant to outlast the deadline is the most expensive request the
#   limits accept, with --max-work and --max-lights raised for it: a 4096^2
#   render with 16^2 samples and 256 lights (as a half EXR, with the
#   default 64 lights), and the default 1e6 points under 1e4 lights. On two threads of the
#   fastest machine either takes far more than 20 times the deadline, and
#   far more CPU than CPU_MAX below;
# - whether the work stopped is judged by the daemon's CPU time
#   (/proc/PID/stat): what the request used while it was answered, at most
#   CPU_MAX s, when the whole work is many times that; and nothing once it is
#   answered. A busy machine gives the daemon less CPU, never more;
# - wall time is bounded from below only (not answered before the deadline);
#   the upper bounds (curl --max-time, timeout) are against a hang, far above
#   any honest answer.
. tests/lib.sh
J='Content-Type: application/json'
B=${B:-build}
# Under valgrind everything is ~50 times the CPU, the parse and the last
# chunk of work each thread finishes after the flag too.
case "$PHONGD" in *valgrind*) SLOW=50 ;; *) SLOW=1 ;; esac
# What a request abandoned at a 1 s deadline may use: each thread's second
# (two render threads; intensities take up to 8 of the cores), the parse of
# its body, the row or 256-point chunk each thread finishes after the flag is
# set: 5 s a thread; the whole work is many times this bound.
T=$(getconf _NPROCESSORS_ONLN 2>/dev/null || echo 2)
[ "$T" -gt 8 ] && T=8
[ "$T" -lt 2 ] && T=2
CPU_MAX=$((5 * T * SLOW))
LIMITS="--max-work 10000G --max-lights 65536 --max-body 64M"

"$PY" - "$TMP" <<'PY'
import json, sys
d = sys.argv[1]
# the render: 4096^2 x 16^2 x (1 + 256) = 1.1e12 of work
lights = [{"type": "point", "position": [i % 16 - 8, i // 16 - 8, 5]} for i in range(256)]
json.dump({"sphere": {}, "camera": {"eye": [0, 0, 1.5]},
           "image": {"width": 4096, "height": 4096, "samples": 16}, "lights": lights},
          open(d + "/heavy.json", "w"))
# the same as a half EXR with 64 lights (2.8e11): its linear rows must stop
# at the flag as the PNG's do (a daemon whose EXR does not stop would
# otherwise hold the test for the whole of 1.1e12)
json.dump({"sphere": {}, "camera": {"eye": [0, 0, 1.5]},
           "image": {"width": 4096, "height": 4096, "samples": 16, "format": "exr", "bit_depth": 16},
           "lights": lights[:64]},
          open(d + "/heavy_exr.json", "w"))
# intensities: 1e6 points x (1 + 1e4) lights = 1e10 of work, in long double,
# 256 points (2.6e6 of work) between two looks at the cancellation flag
pts = [[1 + i * 1e-6, 0.5, 0.25] for i in range(1000000)]
lights = [{"type": "point", "position": [3 + i * 1e-3, 2, 5]} for i in range(10000)]
json.dump({"sphere": {}, "lights": lights, "points": pts}, open(d + "/points.json", "w"))
PY

metric() { curl -s --max-time 30 "$URL/metrics" | sed -n "s/^$1 //p"; }
cpu() { awk '{print $14 + $15}' "/proc/$PID/stat"; }  # utime + stime, clock ticks
hz=$(getconf CLK_TCK)
# is_deadline FILE: a 503 deadline problem
is_deadline() {
    "$PY" - "$1" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
assert p["status"] == 503 and p["type"] == "urn:phongd:problem:deadline", p
assert "deadline of 1 s" in p["detail"], p["detail"]
PY
}
# shown: the first bytes of a body, printable only (a PNG in a FAIL line
# would make the log binary, and grep stop reading it)
shown() { head -c 300 "$1" | tr -c '[:print:]' '.'; }
ms() { "$PY" -c 'import time; print(int(time.monotonic() * 1000))'; }
# still CPU-s over 1 s: the daemon's CPU growth in ticks, printed
still() { c1=$(cpu); sleep 1; c2=$(cpu); echo $((c2 - c1)); }
# log_line EP CODE [N]: the access log's milliseconds for the Nth such request
# (1 by default), or nothing;
# waits (up to 30 s, against a hang) for it: the line is written once the
# response is, and a request abandoned on its client's leaving has no reader
log_line() {
    i=0
    while [ $i -lt 600 ]; do
        v=$(sed -n "s/^phongd: POST \/v1\/$1 $2 [0-9]* \([0-9.]*\)ms$/\1/p" "$LOG" | sed -n "${3:-1}p")
        [ -n "$v" ] && { echo "$v"; return 0; }
        sleep 0.05; i=$((i + 1))
    done
    return 1
}

start_daemon --threads 2 --deadline 1 $LIMITS || { fail "daemon starts"; finish; exit 1; }
for what in render exr intensities; do
    case $what in
    render) ep=render f=$TMP/heavy.json ;;
    exr) ep=render f=$TMP/heavy_exr.json ;;
    *) ep=intensities f=$TMP/points.json ;;
    esac
    c0=$(cpu); t0=$(ms)
    res=$(curl -s --max-time 600 -D "$TMP/d.hdr" -o "$TMP/d.body" -w '%{http_code} %{content_type}' -H "$J" --data-binary @"$f" "$URL/v1/$ep")
    t1=$(ms); c1=$(cpu)
    dt=$((t1 - t0)); used=$((c1 - c0))
    echo "# $what past a 1 s deadline answered after $dt ms, the daemon used $used CPU ticks (of $hz a second)"
    eval "client_ms_$what=$dt; cpu_ticks_$what=$used"
    if [ "$res" = "503 application/problem+json" ] && is_deadline "$TMP/d.body" && grep -qi '^Retry-After: [1-9]' "$TMP/d.hdr"; then
        ok "$what past the deadline: 503 deadline problem with Retry-After"
    else fail "$what past the deadline: got '$res' $(shown "$TMP/d.body")"; fi
    # the deadline counts from the headers, the upload is part of it: never sooner
    [ $dt -ge 1000 ] && ok "$what not answered before its deadline ($dt ms)" || fail "$what answered after $dt ms, before its 1 s deadline"
    [ $used -le $((CPU_MAX * hz)) ] && ok "$what stopped at the deadline: $used CPU ticks used, at most $((CPU_MAX * hz))" \
        || fail "$what went on past its deadline: $used CPU ticks used, more than $((CPU_MAX * hz)) (the whole work is many times that)"
    g=$(still)
    [ "$g" -le $((hz / 20)) ] && ok "$what: nothing more is worked on once answered (CPU +$g ticks in 1 s)" \
        || fail "$what: the daemon kept working after the 503: +$g ticks in 1 s"
    # the access log's first 503 of that endpoint not yet read
    n503=$((${n503:-0} + 1)); [ $what = intensities ] && n503=1
    v=$(log_line $ep 503 $n503)
    [ -n "$v" ] && ok "$what: the access log has its 503 (${v}ms)" || fail "$what: no 503 line in the access log: $(tail -n 3 "$LOG")"
    # the daemon's own measure, headers to response queued
    eval "log_ms_$what=\$v"
done
[ "$(metric phongd_deadline_exceeded_total)" = 3 ] && ok "phongd_deadline_exceeded_total counts all three" \
    || fail "phongd_deadline_exceeded_total is '$(metric phongd_deadline_exceeded_total)', want 3"
# a small request is not affected
res=$(curl -s --max-time 60 -o /dev/null -w '%{http_code}' -H "$J" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$res" = 200 ] && ok "a small render under the deadline: 200" || fail "small render: $res"
stop_daemon

# The client leaves: the work stops. The client's 1 s (curl --max-time) is a
# wall time, but the check is not: once the access log has the 499 (the
# request's work has returned), the daemon's CPU must not grow.
start_daemon --threads 1 --deadline 600 $LIMITS || { fail "daemon starts"; finish; exit 1; }
n=0
for ep in render intensities; do
    [ $ep = render ] && f=$TMP/heavy.json || f=$TMP/points.json
    n=$((n + 1))
    # long enough to upload the body even on a busy machine (then the client leaves)
    [ $ep = render ] && mt=1 || mt=4
    c0=$(cpu)
    curl -s --max-time $mt -o /dev/null -H "$J" --data-binary @"$f" "$URL/v1/$ep"
    v=$(log_line $ep 499)
    c1=$(cpu)
    [ -n "$v" ] && ok "$ep: the access log records the client's leaving as 499 (${v}ms)" \
        || fail "$ep: no 499 in the log after 30 s: $(tail -n 3 "$LOG")"
    g=$(still)
    echo "# $ep whose client left after $mt s: $((c1 - c0)) CPU ticks until its 499, then $g ticks in 1 s (of $hz)"
    eval "gone_ms_$ep=\$v; gone_ticks_$ep=\$g"
    [ "$g" -le $((hz / 20)) ] && [ $((c1 - c0)) -le $(((CPU_MAX + mt) * hz)) ] \
        && ok "$ep stopped when its client left (CPU +$((c1 - c0)) ticks to the 499, +$g in the next second)" \
        || fail "$ep: the daemon kept working after the client left: +$((c1 - c0)) ticks to the 499, +$g in the next second"
    [ "$(metric phongd_client_gone_total)" = $n ] && ok "phongd_client_gone_total counts it ($n)" \
        || fail "phongd_client_gone_total is '$(metric phongd_client_gone_total)', want $n"
done
# the daemon still answers
res=$(curl -s --max-time 60 -o /dev/null -w '%{http_code}' -H "$J" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$res" = 200 ] && ok "the daemon serves on after a cancelled request" || fail "after the cancellation: $res"
stop_daemon || fail "the daemon stops cleanly"

# One-shot renders: no deadline unless asked for. Two threads, whatever the
# machine has: the work is sized for two. The child's CPU time is the measure.
PHONG=${PHONG:-$B/phong}  # beside the daemon: not beside a wrapper such as phongd-valgrind
cat >"$TMP/cputime.py" <<'PY'
import resource, subprocess, sys
rc = subprocess.call(sys.argv[1:])
r = resource.getrusage(resource.RUSAGE_CHILDREN)
print(rc, int(r.ru_utime + r.ru_stime))
PY
for prog in "$PHONG render" "$PHONGD render"; do
    out=$(PHONGD_MAX_WORK=10000G PHONGD_MAX_LIGHTS=256 PHONGD_THREADS=2 "$PY" "$TMP/cputime.py" timeout 600 $prog "$TMP/heavy.json" --deadline 1 -o "$TMP/o.png" 2>"$TMP/o.err")
    rc=${out% *}; used=${out#* }
    if [ "$rc" = 1 ] && [ ! -s "$TMP/o.png" ] && grep -q 'urn:phongd:problem:deadline' "$TMP/o.err" && [ "$used" -le $CPU_MAX ]; then
        ok "$(basename "${prog% *}") render --deadline 1: exit 1 with the deadline problem after $used CPU-s, no image"
    else fail "$prog --deadline 1: exit $rc after $used CPU-s (at most $CPU_MAX): $(shown "$TMP/o.err")"; fi
done
# without --deadline the one-shot render has none, even with PHONGD_DEADLINE unset and the default 30
printf '{"sphere": {}, "image": {"width": 64, "height": 64}}' >"$TMP/small.json"
"$PHONG" render "$TMP/small.json" -o "$TMP/o.png" && [ -s "$TMP/o.png" ] && ok "a one-shot render without --deadline: exit 0" \
    || fail "one-shot without deadline"
"$PHONG" render "$TMP/small.json" --deadline 30 -o "$TMP/o2.png" && cmp -s "$TMP/o.png" "$TMP/o2.png" \
    && ok "a one-shot render well within its --deadline: the same bytes" || fail "one-shot with a deadline it meets"

# the figures, for tests/RELIABILITY.md
mkdir -p "$B/reliability"
{
    echo "suite daemon_deadline.sh"
    echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    "$PY" tests/reliability/stamp.py
    echo "render_deadline_1s_answered_ms ${log_ms_render:-?} (access log: headers to 503 queued; curl saw ${client_ms_render:-?}; 4096^2 x 16^2 x 257)"
    echo "render_deadline_1s_cpu_ticks ${cpu_ticks_render:-?} of $hz a second (2 threads)"
    echo "exr_deadline_1s_answered_ms ${log_ms_exr:-?} (curl saw ${client_ms_exr:-?}; the render scene as a half EXR)"
    echo "exr_deadline_1s_cpu_ticks ${cpu_ticks_exr:-?} of $hz a second (2 threads)"
    echo "intensities_deadline_1s_answered_ms ${log_ms_intensities:-?} (curl saw ${client_ms_intensities:-?}; 1e6 points, 1e4 lights)"
    echo "intensities_deadline_1s_cpu_ticks ${cpu_ticks_intensities:-?} of $hz a second (2 threads)"
    echo "render_client_gone_after_1s_closed_ms ${gone_ms_render:-?} (curl --max-time 1; access log)"
    echo "cpu_ticks_in_1s_after_client_left ${gone_ticks_render:-?} (render), ${gone_ticks_intensities:-?} (intensities) of $hz"
    echo "result $PASSED passed, $FAILED failed"
} >"$B/reliability/deadline.txt"
finish
