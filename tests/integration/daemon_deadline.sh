#!/bin/sh
# daemon_deadline.sh -- a request still being worked on at --deadline is
# abandoned: 503 problem+json of type urn:phongd:problem:deadline with
# Retry-After, counted in phongd_deadline_exceeded_total, soon after the
# deadline (renders and intensities). A render whose client leaves (curl
# --max-time) stops: the daemon's CPU time (/proc/PID/stat) stops growing,
# phongd_client_gone_total counts it, the access log says 499.
. tests/lib.sh
J='Content-Type: application/json'
# far more than a second of two cores on any machine: 4096^2 pixels, 16^2
# samples, 16 lights (work 6.9e10; the fast kernels render the 4^2-sample,
# 8-light scene this was in about a second on 2 cores, so it raced the deadline)
L=$("$PY" -c 'print(",".join(["{\"type\": \"point\", \"position\": [%d, 2, 5]}" % i for i in range(16)]))')
HEAVY="{\"sphere\": {}, \"camera\": {\"eye\": [0, 0, 1.5]}, \"image\": {\"width\": 4096, \"height\": 4096, \"samples\": 16}, \"lights\": [$L]}"
echo "$HEAVY" >"$TMP/heavy.json"
# the same as an EXR (half): the linear rows stop at the flag as the PNG's do
echo "$HEAVY" | sed 's/"samples": 16}/"samples": 16, "format": "exr", "bit_depth": 16}/' >"$TMP/heavy_exr.json"
# 1e6 points, 64 lights: several seconds of intensities
"$PY" - "$TMP/points.json" <<'PY'
import json, sys
pts = [[1 + i * 1e-6, 0.5, 0.25] for i in range(1000000)]
lights = [{"type": "point", "position": [3 + i, 2, 5]} for i in range(64)]
json.dump({"sphere": {}, "lights": lights, "points": pts}, open(sys.argv[1], "w"))
PY

metric() { curl -s --max-time 5 "$URL/metrics" | sed -n "s/^$1 //p"; }
# is_deadline FILE: a 503 deadline problem
is_deadline() {
    "$PY" - "$1" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
assert p["status"] == 503 and p["type"] == "urn:phongd:problem:deadline", p
assert "deadline of 1 s" in p["detail"], p["detail"]
PY
}
ms() { "$PY" -c 'import time; print(int(time.monotonic() * 1000))'; }

start_daemon --threads 2 --deadline 1 --max-work 100G --max-body 64M || { fail "daemon starts"; finish; exit 1; }
for what in render exr intensities; do
    case $what in
    render) ep=render f=$TMP/heavy.json ;;
    exr) ep=render f=$TMP/heavy_exr.json ;;
    *) ep=intensities f=$TMP/points.json ;;
    esac
    t0=$(ms)
    res=$(curl -s --max-time 30 -D "$TMP/d.hdr" -o "$TMP/d.body" -w '%{http_code} %{content_type}' -H "$J" --data-binary @"$f" "$URL/v1/$ep")
    t1=$(ms)
    dt=$((t1 - t0))
    echo "# $what past a 1 s deadline answered after $dt ms"
    eval "client_ms_$what=$dt"
    if [ "$res" = "503 application/problem+json" ] && is_deadline "$TMP/d.body" && grep -qi '^Retry-After: [1-9]' "$TMP/d.hdr"; then
        ok "$what past the deadline: 503 deadline problem with Retry-After"
    else fail "$what past the deadline: got '$res' $(head -c 300 "$TMP/d.body")"; fi
    # the deadline counts from the headers; the upload of 30 MB is part of it
    [ $dt -ge 1000 ] && [ $dt -lt 2500 ] && ok "$what abandoned soon after its deadline ($dt ms)" || fail "$what answered after $dt ms, deadline 1 s"
done
# the daemon's own measure, headers to response queued (the access log)
for ep in render intensities; do
    v=$(sed -n "s/^phongd: POST \/v1\/$ep 503 [0-9]* \([0-9.]*\)ms$/\1/p" "$LOG" | head -n1)
    echo "# $ep, 1 s deadline: the access log says ${v}ms"
    eval "log_ms_$ep=$v"
done
[ "$(metric phongd_deadline_exceeded_total)" = 3 ] && ok "phongd_deadline_exceeded_total counts all three" \
    || fail "phongd_deadline_exceeded_total is '$(metric phongd_deadline_exceeded_total)', want 3"
# a small request is not affected
res=$(curl -s --max-time 10 -o /dev/null -w '%{http_code}' -H "$J" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$res" = 200 ] && ok "a small render under the deadline: 200" || fail "small render: $res"
stop_daemon

# The client leaves: the render stops.
start_daemon --threads 1 --deadline 600 --max-work 100G || { fail "daemon starts"; finish; exit 1; }
cpu() { awk '{print $14 + $15}' "/proc/$PID/stat"; }  # utime + stime, clock ticks
hz=$(getconf CLK_TCK)
curl -s --max-time 1 -o /dev/null -H "$J" --data-binary @"$TMP/heavy.json" "$URL/v1/render"
sleep 0.3
c1=$(cpu); sleep 1; c2=$(cpu)
grow=$((c2 - c1))
echo "# CPU after the client left: $grow ticks in 1 s (of $hz)"
[ $grow -le $((hz / 20)) ] && ok "the render stopped when its client left (CPU +$grow ticks in 1 s)" \
    || fail "the daemon kept working after the client left: +$grow ticks in 1 s"
[ "$(metric phongd_client_gone_total)" = 1 ] && ok "phongd_client_gone_total counts it" \
    || fail "phongd_client_gone_total is '$(metric phongd_client_gone_total)', want 1"
gone_ms=$(sed -n 's/^phongd: POST \/v1\/render 499 [0-9]* \([0-9.]*\)ms$/\1/p' "$LOG" | head -n1)
echo "# render whose client left after 1 s (curl --max-time 1): the access log says ${gone_ms}ms"
gone_ticks=$grow
grep -q 'POST /v1/render 499 ' "$LOG" && ok "the access log records it as 499" || fail "no 499 in the log: $(tail -n 3 "$LOG")"
# intensities too
curl -s --max-time 1 -o /dev/null -H "$J" --data-binary @"$TMP/points.json" "$URL/v1/intensities" 2>/dev/null
stop_daemon
start_daemon --threads 1 --deadline 600 --max-body 64M || { fail "daemon starts"; finish; exit 1; }
curl -s --max-time 1.5 -o /dev/null -H "$J" --data-binary @"$TMP/points.json" "$URL/v1/intensities"
sleep 0.3
c1=$(cpu); sleep 1; c2=$(cpu)
grow=$((c2 - c1))
[ $grow -le $((hz / 20)) ] && [ "$(metric phongd_client_gone_total)" = 1 ] && ok "intensities stop when the client leaves (CPU +$grow ticks)" \
    || fail "intensities after the client left: +$grow ticks, client_gone $(metric phongd_client_gone_total)"
# the daemon still answers
res=$(curl -s --max-time 10 -o /dev/null -w '%{http_code}' -H "$J" --data-binary '{"sphere": {}}' "$URL/v1/render")
[ "$res" = 200 ] && ok "the daemon serves on after a cancelled request" || fail "after the cancellation: $res"
stop_daemon || fail "the daemon stops cleanly"
# One-shot renders: no deadline unless asked for
PHONG=${PHONG:-${B:-build}/phong}  # beside the daemon: not beside a wrapper such as phongd-valgrind
for prog in "$PHONG render" "$PHONGD render"; do
    t0=$(date +%s)
    PHONGD_MAX_WORK=100G timeout 60 $prog "$TMP/heavy.json" --deadline 1 -o "$TMP/o.png" 2>"$TMP/o.err"; rc=$?
    t1=$(date +%s)
    if [ $rc = 1 ] && [ ! -s "$TMP/o.png" ] && grep -q 'urn:phongd:problem:deadline' "$TMP/o.err" && [ $((t1 - t0)) -le 4 ]; then
        ok "$(basename "${prog% *}") render --deadline 1: exit 1 with the deadline problem after $((t1 - t0)) s, no image"
    else fail "$prog --deadline 1: exit $rc after $((t1 - t0)) s: $(head -c 200 "$TMP/o.err")"; fi
done
# without --deadline the one-shot render has none, even with PHONGD_DEADLINE unset and the default 30
printf '{"sphere": {}, "image": {"width": 64, "height": 64}}' >"$TMP/small.json"
"$PHONG" render "$TMP/small.json" -o "$TMP/o.png" && [ -s "$TMP/o.png" ] && ok "a one-shot render without --deadline: exit 0" \
    || fail "one-shot without deadline"
"$PHONG" render "$TMP/small.json" --deadline 30 -o "$TMP/o2.png" && cmp -s "$TMP/o.png" "$TMP/o2.png" \
    && ok "a one-shot render well within its --deadline: the same bytes" || fail "one-shot with a deadline it meets"

# the figures, for tests/RELIABILITY.md
mkdir -p "${B:-build}/reliability"
{
    echo "suite daemon_deadline.sh"
    echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    echo "render_deadline_1s_answered_ms ${log_ms_render:-?} (access log: headers to 503 queued; curl saw ${client_ms_render:-?})"
    echo "intensities_deadline_1s_answered_ms ${log_ms_intensities:-?} (curl saw ${client_ms_intensities:-?}; 1e6 points, 30 MB body)"
    echo "exr_deadline_1s_answered_ms (curl saw ${client_ms_exr:-?}; the render scene as a half EXR)"
    echo "render_client_gone_after_1s_closed_ms ${gone_ms:-?} (curl --max-time 1; access log)"
    echo "cpu_ticks_in_1s_after_client_left ${gone_ticks:-?} of $hz"
    echo "result $PASSED passed, $FAILED failed"
} >"${B:-build}/reliability/deadline.txt"
finish
