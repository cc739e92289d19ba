# tests/lib.sh -- shared helpers for the shell test suites (sourced, not run).
#   ok "sentence"            a check that passed
#   fail "sentence"          a check that failed
#   check CMD... -- "sentence"  is not provided: write `if ...; then ok ..; else fail ..; fi`
#   start_daemon [ARGS...]   starts $PHONGD on a free 127.0.0.1 port; sets PORT, PID, URL
#   stop_daemon              SIGTERM, waits (bounded), checks the exit status
#   finish                   prints "RESULT passed failed" and exits with the status
#   tally CMD...             runs CMD, counts its "ok - " / "FAIL - " lines, passes "# "
#                            lines on; a non-zero exit is one more failure
#   count FILE WHAT          turns a helper's "PASS ..." / "FAIL ..." lines into ok/fail
#   $PY                      Debian's python3 (it has python3-yaml and -jsonschema from
#                            deps.txt; a version manager's python3 first in PATH may not)
PASSED=0
FAILED=0
PY=${PYTHON:-/usr/bin/python3}
[ -x "$PY" ] || PY=python3
PHONGD=${PHONGD:-build/phongd}
TMP=$(mktemp -d)
trap 'stop_daemon >/dev/null 2>&1; rm -rf "$TMP"' EXIT

ok()   { PASSED=$((PASSED + 1)); [ -n "${TEST_VERBOSE:-}" ] && echo "ok - $*"; return 0; }
fail() { FAILED=$((FAILED + 1)); echo "FAIL - $*"; return 0; }

# wait_ready FILE PID: prints the port of the ready line phongd PID writes to
# FILE, waiting up to 60 s (a bound against a hang: a start-up under valgrind
# or on a busy machine takes seconds; the loop ends as soon as the line is
# there); prints nothing if it does not come or PID exits.
wait_ready() {
    i=0
    while [ $i -lt 1200 ]; do
        p=$(sed -n 's/.*listening on https\{0,1\}:\/\/[0-9.]*:\([0-9]*\).*/\1/p' "$1" | head -n1)
        [ -n "$p" ] && { echo "$p"; return 0; }
        # gone, or a zombie: wait_ready runs in a command substitution, a
        # subshell that cannot reap the daemon, and kill -0 succeeds on a
        # zombie; without the State check a daemon that failed at start-up
        # cost the whole bound
        kill -0 "$2" 2>/dev/null || return 1
        grep -q '^State:[[:space:]]*Z' "/proc/$2/status" 2>/dev/null && return 1
        sleep 0.05; i=$((i + 1))
    done
    return 1
}

# start_daemon [phongd options]: port 0 makes the daemon pick a free port and
# print it in its ready line ("phongd ... listening on http://127.0.0.1:PORT").
start_daemon() {
    LOG=$TMP/daemon.log
    # Empty the file first: the child's redirection truncates it only once it
    # runs, and the loop below must never read a previous daemon's ready line.
    : >"$TMP/daemon.out"
    "$PHONGD" --port 0 "$@" >"$TMP/daemon.out" 2>"$LOG" &
    PID=$!
    PORT=$(wait_ready "$TMP/daemon.out" "$PID")
    if [ -z "$PORT" ]; then
        echo "start_daemon: no ready line; stdout:"; cat "$TMP/daemon.out"; echo "stderr:"; cat "$LOG"
        return 1
    fi
    URL="http://127.0.0.1:$PORT"
}

# stop_daemon: SIGTERM, then up to 60 s for the drain (a bound against a hang,
# not a speed: the drain lets requests in flight finish), then SIGKILL and 1.
stop_daemon() {
    [ -n "${PID:-}" ] || return 0
    kill -TERM "$PID" 2>/dev/null || { PID=""; return 0; }
    i=0
    while kill -0 "$PID" 2>/dev/null && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
    if kill -0 "$PID" 2>/dev/null; then kill -KILL "$PID"; wait "$PID" 2>/dev/null; PID=""; return 1; fi
    wait "$PID"; rc=$?
    PID=""
    return $rc
}

count() {
    n=0
    while IFS= read -r line; do
        case "$line" in
            "PASS "*) ok "${line#PASS }"; n=$((n + 1)) ;;
            "FAIL "*) fail "${line#FAIL }"; n=$((n + 1)) ;;
            *) echo "$line" ;;
        esac
    done < "$1"
    [ "$n" -gt 0 ] || fail "$2 printed no check at all"
}

tally() {
    out=$TMP/tally.out
    "$@" >"$out" 2>&1
    rc=$?
    while IFS= read -r line; do
        case "$line" in
            "ok - "*) ok "${line#ok - }" ;;
            "FAIL - "*) fail "${line#FAIL - }" ;;
            "# "*) echo "$line" ;;
        esac
    done <"$out"
    [ $rc -eq 0 ] || { fail "$* exited $rc"; tail -n 15 "$out"; }
}

finish() {
    echo "$(basename "$0"): $PASSED passed, $FAILED failed"
    echo "RESULT $PASSED $FAILED"
    [ "$FAILED" -eq 0 ]
}
