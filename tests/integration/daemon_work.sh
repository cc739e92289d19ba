#!/bin/sh
# daemon_work.sh -- the work limit over HTTP (--max-work, PHONGD_MAX_WORK):
# a request whose work equals the limit is rendered, one unit more is 422
# problem+json at /image (or /points) with the work and the limit in its
# detail; --help documents it.
. tests/lib.sh
J='Content-Type: application/json'
# 10 x 10, samples 3, the two default lights (one not ambient): 10*10*9*2 = 1800
R='{"sphere": {}, "image": {"width": 10, "height": 10, "samples": 3}}'
# 3 points, two non-ambient lights and an ambient one: 3 * (1 + 2) = 9
I='{"sphere": {}, "points": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "lights": [{"type": "ambient"}, {"type": "point"}, {"type": "directional"}]}'

# post PATH BODY: prints the status; the body is in $TMP/w.body
post() { curl -s --max-time 20 -o "$TMP/w.body" -w '%{http_code} %{content_type}' -H "$J" --data-binary "$2" "$URL$1"; }
# problem_at POINTER WORK LIMIT: the body is a 422 problem at POINTER naming both numbers
problem_at() {
    "$PY" - "$TMP/w.body" "$1" "$2" "$3" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
assert p["status"] == 422 and p["type"] == "urn:phongd:problem:invalid-scene", p
assert p["pointer"] == sys.argv[2], p["pointer"]
assert "= " + sys.argv[3] in p["detail"] and "at most " + sys.argv[4] in p["detail"], p["detail"]
PY
}

start_daemon --quiet --max-work 1800 || { fail "daemon starts with --max-work 1800"; finish; exit 1; }
res=$(post /v1/render "$R")
[ "$res" = "200 image/png" ] && ok "render of work 1800 under --max-work 1800: 200" || fail "work = limit: got '$res'"
stop_daemon
PHONGD_MAX_WORK=1799 start_daemon --quiet || { fail "daemon starts with PHONGD_MAX_WORK=1799"; finish; exit 1; }
res=$(post /v1/render "$R")
if [ "$res" = "422 application/problem+json" ] && problem_at /image 1800 1799; then
    ok "render of work 1800 under PHONGD_MAX_WORK=1799: 422 at /image, work and limit stated"
else fail "work = limit + 1: got '$res' $(cat "$TMP/w.body")"; fi
stop_daemon

start_daemon --quiet --max-work 9 || { fail "daemon starts with --max-work 9"; finish; exit 1; }
res=$(post /v1/intensities "$I")
[ "$res" = "200 application/json" ] && ok "intensities of work 9 under --max-work 9: 200" || fail "intensities work = limit: got '$res'"
stop_daemon
start_daemon --quiet --max-work 8 || { fail "daemon starts with --max-work 8"; finish; exit 1; }
res=$(post /v1/intensities "$I")
if [ "$res" = "422 application/problem+json" ] && problem_at /points 9 8; then
    ok "intensities of work 9 under --max-work 8: 422 at /points"
else fail "intensities work = limit + 1: got '$res' $(cat "$TMP/w.body")"; fi
stop_daemon

# the default limit, 2^31: 4096^2 x 2^2 x (1 + 32 point lights) is over it,
# refused at once (nothing rendered)
L=$("$PY" -c 'print(",".join(["{\"type\": \"point\"}"] * 32))')
start_daemon --quiet || { fail "daemon starts"; finish; exit 1; }
res=$(post /v1/render "{\"sphere\": {}, \"image\": {\"width\": 4096, \"height\": 4096, \"samples\": 2}, \"lights\": [$L]}")
# nothing rendered: no pixel shaded (a count, not a time)
px=$(curl -s --max-time 30 "$URL/metrics" | sed -n 's/^phongd_pixels_shaded_total //p')
if [ "$res" = "422 application/problem+json" ] && problem_at /image 2214592512 2147483648 && [ "$px" = 0 ]; then
    ok "the default limit 2^31 refuses 4096^2 x 4 x 33 before any pixel is shaded"
else fail "default work limit: got '$res', $px pixels shaded: $(cat "$TMP/w.body")"; fi
stop_daemon

"$PHONGD" --help | grep -q -- '--max-work N' && ok "--help documents --max-work" || fail "--help lacks --max-work"
"$PHONGD" --port 0 --max-work 0 >/dev/null 2>"$TMP/e"; rc=$?
[ $rc = 2 ] && grep -q max-work "$TMP/e" && ok "--max-work 0 is a usage error (exit 2)" || fail "--max-work 0: exit $rc"
finish
