#!/bin/sh
# hostile.sh -- issue 22: hostile and slow networks. Each part reproduces one
# finding of the issue (they all failed against main b017fca):
#   probes     /healthz while every core renders and --max-inflight requests
#              queue: answered 200, its p99 under a tenth of a render's p50
#              (finding 2; the p99 itself is a figure, RELIABILITY.md)
#   deadline   a request queued behind another: its --deadline counts from
#              its arrival (finding 2)
#   refusals   clients announcing bodies without a token get their 401 whole,
#              while /healthz answers (finding 3)
#   slowup     two uploads trickling against --max-inflight 2: the other renders
#              200; --min-rate closes the trickles, counted (finding 4)
#   slowdown   a client that stops reading a large answer holds no slot; it is
#              closed by --min-rate, counted (finding 4)
#   slowbig    intensities with terms for 10^6 points, read slowly: RSS grows by
#              the request's numbers and a few blocks, not by the answer
#              (finding 5: the answer is streamed as it is printed)
#   slowimg    a 4096^2 EXR float and a 4096^2 16-bit PNG read slowly: RSS grows
#              by far less than the answer, whose bytes are `phong render`'s
#              (finding 5: compressed once for the lengths, then made again
#              block by block as the client reads)
#   cut        a stream the server cannot finish (SIGTERM, a slow reader) ends
#              without its final chunk: never a short answer passed as whole
#   memory     a refused 8 MB body gives its memory back (finding 5)
#   k8smem     big answers, EXR and refused bodies at once with the manifest's
#              flags: peak RSS under half its memory limit (finding 5)
#   openbody   a body sent to /healthz: 413 at once, unread, no memory (finding 6)
#   slowloris  trickled headers over --max-connections: 408, probes 200 (finding 7)
#   log        forged lines and escape codes in the access log (finding 8),
#              --log-format json
# Every client is bounded in time; the figures go to $B/reliability/hostile.txt.
. "$(dirname "$0")/../lib.sh"
. "$(dirname "$0")/rellib"
H="$PY $HERE_REL/hostile.py"
figures hostile
run() { # CASE ARGS...: the helper's PASS/FAIL lines counted, its FIG lines kept
    # shellcheck disable=SC2086
    $H "$@" >"$TMP/h.out" 2>"$TMP/h.err" || echo "FAIL hostile.py $1 exited $?: $(tail -n 3 "$TMP/h.err")" >>"$TMP/h.out"
    grep '^FIG ' "$TMP/h.out" | while read -r _ k v; do fig "$1_$k" "$v"; done
    grep -v '^FIG ' "$TMP/h.out" >"$TMP/h.checks"
    count "$TMP/h.checks" "hostile.py $1"
}
Q=--quiet
# part CASE [phongd options] -- [case arguments; PORT and PID are known by then]:
# starts a daemon for one case, runs it, stops it. Options this phongd does not
# know (--help) are left out, so that an older daemon is tested on the rest
# (that is how each part was seen failing against main).
HELP=$("$PHONGD" --help 2>&1)
part() {
    name=$1; shift
    opts=""
    while [ $# -gt 0 ] && [ "$1" != -- ]; do
        case "$1" in
            --*) if echo "$HELP" | grep -q -- "$1 "; then opts="$opts $1"; keep=1; else keep=0; echo "# $name: this phongd has no $1"; fi ;;
            *) [ "$keep" = 1 ] && opts="$opts $1" ;;
        esac
        shift
    done
    [ "${1:-}" = -- ] && shift
    # shellcheck disable=SC2086
    if ! start_daemon $Q $opts; then fail "$name: the daemon starts"; return; fi
    args=""
    for a in "$@"; do case "$a" in @PORT) args="$args $PORT" ;; @PID) args="$args $PID" ;; *) args="$args $a" ;; esac; done
    # shellcheck disable=SC2086
    run "$name" $args
    stop_daemon || fail "$name: exit status"
}

part probes --threads 2 --max-inflight 4 --cache-bytes 0 -- @PORT 8 4
part deadline --threads 1 --deadline 1 --max-work 256G --cache-bytes 0 -- @PORT
printf 'tok-hostile-0123456789abcdef0123456789\n' >"$TMP/tokens"
part refusals --threads 1 --auth-token-file "$TMP/tokens" --auth-fail-limit 0 -- @PORT 8 3
part slowup --threads 2 --max-inflight 2 --min-rate 100 --min-rate-window 2 --cache-bytes 0 -- @PORT 3
part slowdown --threads 2 --max-inflight 1 --min-rate 100000 --min-rate-window 2 --max-answer-memory 4M --cache-bytes 0 -- @PORT 100000
part slowbig --threads 2 --max-body 32M --max-body-memory 64M --max-points 1000000 --max-work 64G --cache-bytes 0 -- @PORT @PID 1000000
# the references: the same files made whole by the one-shot
PHONG=${PHONG:-${B:-build}/phong}
for img in "4096 2048 32 exr 8388608" "4096 4096 16 png 4194304"; do
    # shellcheck disable=SC2086
    set -- $img
    "$PY" -c 'import json, sys; sys.path.insert(0, sys.argv[1]); import hostile
json.dump(hostile.image_scene(*map(int, sys.argv[2:5]), sys.argv[5]), sys.stdout)' "$HERE_REL" "$1" "$2" "$3" "$4" >"$TMP/img.json"
    "$PHONG" render "$TMP/img.json" -o "$TMP/ref_$4$3" --max-pixels 4096x4096 2>/dev/null ||
        echo "# slowimg: no reference from $PHONG"
    part slowimg --threads 2 --max-pixels 4096x4096 --max-answer-memory "$5" --cache-bytes 0 -- \
        @PORT @PID "$1" "$2" "$3" "$4" 2 "$5" "$TMP/ref_$4$3"
done
part memory --threads 2 --release-idle 1 --cache-bytes 0 -- @PORT @PID 400
part openbody --threads 2 -- @PORT @PID
part slowloris --threads 2 --header-timeout 2 --max-connections 40 -- @PORT 80 4

# finding 5's combination with deploy/kubernetes.yaml's flags (bind and port made local)
K8ARGS=$($PY tests/scale/k8scheck.py --daemon-args deploy/kubernetes.yaml | tr '\n' ' ' | sed 's/--bind [^ ]*//; s/--port [^ ]*//')
K8MEM=$($PY -c 'import yaml,sys
d=[x for x in yaml.safe_load_all(open("deploy/kubernetes.yaml")) if x and x["kind"]=="Deployment"][0]
m=d["spec"]["template"]["spec"]["containers"][0]["resources"]["limits"]["memory"]
u={"Mi":1,"Gi":1024}; print(int(m[:-2])*u[m[-2:]])')
# shellcheck disable=SC2086
part k8smem $K8ARGS -- @PORT @PID "$K8MEM"

# a stream the server cannot finish: cut without its final chunk, exit 0
if start_daemon $Q --threads 2 --cache-bytes 0 --min-rate 1; then
    run cut "$PORT" "$PID"
    wait "$PID"; rc=$?
    PID=""
    [ "$rc" = 0 ] && ok "cut: the daemon exits 0 after the cut stream" || fail "cut: exit status $rc"
else
    fail "cut: the daemon starts"
fi

# the access log cannot be forged
start_daemon --threads 1 || { fail "daemon starts"; finish; exit 1; }
curl -s -o /dev/null --max-time 5 "$URL/nope%0aphongd:%20POST%20/v1/render%20200%2012%201.0ms"
curl -s -o /dev/null --max-time 5 "$URL/x%1b%5b31mred%c3%28%ff"
curl -s -o /dev/null --max-time 5 "$URL/caf%c3%a9"
stop_daemon
if grep -q '^phongd: POST /v1/render 200 12' "$LOG" || grep -q '^200 12' "$LOG"; then
    fail "a decoded %0a in the path wrote a forged log line: $(grep -n 'v1/render' "$LOG")"
else ok "a decoded %0a in the path stays on its line, escaped: $(grep 'nope' "$LOG")"; fi
esc=$(printf '\033')
if grep -q "$esc" "$LOG"; then fail "an ESC byte reached the log"; else ok "ESC and bytes that are not UTF-8 are escaped: $(grep 'red' "$LOG")"; fi
grep -q 'caf\xc3\xa9\|café' "$LOG" && ok "valid UTF-8 is kept as is: $(grep caf "$LOG")" || fail "UTF-8 escaped: $(grep caf "$LOG")"
start_daemon --threads 1 --log-format json || { fail "daemon starts"; finish; exit 1; }
curl -s -o /dev/null --max-time 5 "$URL/healthz"
curl -s -o /dev/null --max-time 5 "$URL/nope%0a%22%5c%1b%ff"
stop_daemon
grep '^{' "$LOG" >"$TMP/json.log"
if "$PY" - "$TMP/json.log" <<'PY'
import json, sys
lines = open(sys.argv[1], encoding="utf-8").read().splitlines()
assert len(lines) == 2, lines
a, b = (json.loads(l) for l in lines)
assert a["method"] == "GET" and a["path"] == "/healthz" and a["status"] == 200 and "ms" in a and "time" in a, a
assert b["path"] == '/nope\n"\\\x1b\\xff' and b["status"] == 404, b
PY
then ok "--log-format json: one JSON object a line, the path's bytes escaped and kept"
else fail "--log-format json: $(cat "$LOG")"; fi
echo "result $PASSED passed, $FAILED failed" >>"$FIGFILE"
finish
