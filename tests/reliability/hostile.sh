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
#   memory     a refused 8 MB body gives its memory back (finding 5)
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
    $H "$@" >"$TMP/h.out" 2>"$TMP/h.err" || echo "FAIL hostile.py $1 exited $?: $(tail -n 3 "$TMP/h.err")" >>"$TMP/h.out"
    grep '^FIG ' "$TMP/h.out" | while read -r _ k v; do fig "$1_$k" "$v"; done
    grep -v '^FIG ' "$TMP/h.out" >"$TMP/h.checks"
    count "$TMP/h.checks" "hostile.py $1"
}
Q=--quiet

start_daemon $Q --threads 2 --max-inflight 4 --cache-bytes 0 || { fail "daemon starts"; finish; exit 1; }
run probes "$PORT" 8 4
stop_daemon || fail "exit status after probes"

start_daemon $Q --threads 1 --deadline 1 --max-work 8G --cache-bytes 0 || { fail "daemon starts"; finish; exit 1; }
run deadline "$PORT"
stop_daemon || fail "exit status after deadline"

printf 'tok-hostile-0123456789abcdef0123456789\n' >"$TMP/tokens"
start_daemon $Q --threads 1 --auth-token-file "$TMP/tokens" --auth-fail-limit 0 || { fail "daemon starts"; finish; exit 1; }
run refusals "$PORT" 8 3
stop_daemon || fail "exit status after refusals"

start_daemon $Q --threads 2 --max-inflight 2 --min-rate 100 --min-rate-window 2 --cache-bytes 0 || { fail "daemon starts"; finish; exit 1; }
run slowup "$PORT" 3
stop_daemon || fail "exit status after slowup"

start_daemon $Q --threads 2 --max-inflight 1 --min-rate 100000 --min-rate-window 2 --cache-bytes 0 || { fail "daemon starts"; finish; exit 1; }
run slowdown "$PORT" 100000
stop_daemon || fail "exit status after slowdown"

start_daemon $Q --threads 2 --release-idle 1 --cache-bytes 0 || { fail "daemon starts"; finish; exit 1; }
run memory "$PORT" "$PID" 400
run openbody "$PORT" "$PID"
stop_daemon || fail "exit status after openbody"

start_daemon $Q --threads 2 --header-timeout 2 --max-connections 40 || { fail "daemon starts"; finish; exit 1; }
run slowloris "$PORT" 80 4
stop_daemon || fail "exit status after slowloris"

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
