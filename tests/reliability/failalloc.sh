#!/bin/sh
# failalloc.sh -- allocation failure on every request path (alloc.h's hook).
#   1. $B/tests/reliability/failalloc: every request kind, in process, with
#      the 0th, 1st, 2nd ... allocation failing until the request needs no more;
#      under valgrind memcheck in the plain build (leaks and errors count), under
#      ASan/LSan in `make sanitize`.
#   2. The one-shot commands: PHONGD_FAIL_ALLOC=N phongd render / intensities
#      for N = 0, 1, ... until 5 runs in a row succeed: each run either writes
#      the reference output (exit 0) or fails cleanly (exit 1..125, a problem on
#      stderr, no output file, no sanitizer report), never a signal.
#   3. The daemon: PHONGD_FAIL_ALLOC=N phongd, then a round of requests: each
#      answer is the normal one or a 500/503 problem; a second round is all
#      normal; SIGTERM exits 0 (the sanitizer build also reports leaks there).
. "$(dirname "$0")/../lib.sh"
. "$(dirname "$0")/rellib"

figures failalloc
bin=$B/tests/reliability/failalloc
sanitized=""
nm "$PHONGD" 2>/dev/null | grep -q __asan_init && sanitized=1
# Under `make memcheck` PHONGD is the valgrind wrapper: no ASan there.
crashes=0

# 1. In process.
if [ -x "$bin" ]; then
    if [ -z "$sanitized" ] && command -v valgrind >/dev/null 2>&1; then
        runner="valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect --show-leak-kinds=definite,indirect"
        fig inprocess_checker valgrind
    else
        runner=""
        if [ -n "$sanitized" ]; then fig inprocess_checker asan+ubsan; else fig inprocess_checker none; fi
    fi
    $runner "$bin" >"$TMP/inproc.log" 2>&1
    rc=$?
    grep '^# failalloc: [0-9]' "$TMP/inproc.log"
    grep '^FAIL' "$TMP/inproc.log" | head -n 20
    res=$(grep '^RESULT' "$TMP/inproc.log" | tail -n1)
    runs=$(sed -n 's/^# failalloc: [0-9]* requests, \([0-9]*\) runs, \([0-9]*\) answered 500/\1/p' "$TMP/inproc.log")
    n500=$(sed -n 's/^# failalloc: [0-9]* requests, \([0-9]*\) runs, \([0-9]*\) answered 500/\2/p' "$TMP/inproc.log")
    fig inprocess_runs "${runs:-0}"
    fig inprocess_500 "${n500:-0}"
    leaks=0
    grep -q 'definitely lost\|indirectly lost\|LeakSanitizer' "$TMP/inproc.log" && leaks=1
    fig inprocess_leaks $leaks
    if [ $rc -eq 0 ] && [ -n "$res" ] && [ "$(echo "$res" | awk '{print $3}')" = 0 ] &&
        [ "${runs:-0}" -gt 0 ] 2>/dev/null; then
        ok "in process: $runs runs with one failing allocation, all clean ($res)"
    else
        fail "in process: exit $rc, $res"; tail -n 30 "$TMP/inproc.log"
    fi
    [ $rc -ge 128 ] && crashes=$((crashes + 1))
else
    fail "$bin is not built"
fi

# 2. One-shot commands.
oneshot() { # kind scene reference
    kind=$1; scene=$2; ref=$3
    n=0; good_run=0; clean=0; okruns=0; bad=0
    while [ $n -lt 2000 ] && [ $good_run -lt 5 ]; do
        rm -f "$TMP/o.out"
        if [ "$kind" = render ]; then
            PHONGD_FAIL_ALLOC=$n "$PHONGD" render "$scene" -o "$TMP/o.out" >/dev/null 2>"$TMP/o.err"; rc=$?
        else
            PHONGD_FAIL_ALLOC=$n "$PHONGD" intensities "$scene" >"$TMP/o.out" 2>"$TMP/o.err"; rc=$?
        fi
        if grep -q 'Sanitizer\|runtime error\|definitely lost\|Invalid read\|Invalid write' "$TMP/o.err"; then
            bad=$((bad + 1)); echo "# $kind N=$n: sanitizer/valgrind report:"; head -n 15 "$TMP/o.err"
        elif [ $rc -eq 0 ]; then
            if cmp -s "$TMP/o.out" "$ref"; then okruns=$((okruns + 1)); good_run=$((good_run + 1))
            else bad=$((bad + 1)); echo "# $kind N=$n: exit 0 but not the reference output"; fi
        elif [ $rc -ge 126 ]; then
            bad=$((bad + 1)); crashes=$((crashes + 1)); echo "# $kind N=$n: exit $rc (signal?)"; head -n 5 "$TMP/o.err"
        elif grep -q '"status"' "$TMP/o.err" && { [ "$kind" != render ] || [ ! -s "$TMP/o.out" ]; }; then
            clean=$((clean + 1)); good_run=0
        else
            bad=$((bad + 1)); echo "# $kind N=$n: exit $rc without a problem on stderr, or a partial output"
            head -n 5 "$TMP/o.err"
        fi
        n=$((n + 1))
    done
    fig "oneshot_${kind}_runs" "$n"
    fig "oneshot_${kind}_clean_errors" "$clean"
    fig "oneshot_${kind}_bad" "$bad"
    [ $bad = 0 ] && [ $clean -gt 0 ] && ok "phongd $kind with allocation 0..$((n - 1)) failing: $clean clean errors, $okruns correct outputs" \
        || fail "phongd $kind under allocation failure: $bad bad runs ($clean clean)"
}
"$PHONGD" render "$SCENES/small.json" -o "$TMP/ref.png" 2>"$TMP/e" && ok "one-shot render works" \
    || { fail "one-shot render"; cat "$TMP/e"; }
"$PHONGD" intensities "$SCENES/intens.json" >"$TMP/ref.json" 2>"$TMP/e" && ok "one-shot intensities works" \
    || { fail "one-shot intensities"; cat "$TMP/e"; }
oneshot render "$SCENES/small.json" "$TMP/ref.png"
oneshot intensities "$SCENES/intens.json" "$TMP/ref.json"

# 3. The daemon.
round() { # prints the statuses of one round of requests (one curl process: they are slow to start)
    j='Content-Type: application/json'
    w='%{http_code} '
    curl -s --max-time 10 -w "$w" -o /dev/null -H "$j" --data-binary @"$SCENES/small.json" "$URL/v1/render" \
        --next -s -w "$w" -o /dev/null -H "$j" --data-binary @"$SCENES/intens.json" "$URL/v1/intensities" \
        --next -s -w "$w" -o /dev/null -H "$j" --data-binary @"$SCENES/huge.json" "$URL/v1/render" \
        --next -s -w "$w" -o /dev/null -H "$j" --data-binary '{"sphere": {' "$URL/v1/render" \
        --next -s -w "$w" -o /dev/null "$URL/healthz" --next -s -w "$w" -o /dev/null "$URL/metrics" \
        --next -s -w "$w" -o /dev/null "$URL/v1/openapi.yaml" 2>/dev/null
}
DMAX=${FAILALLOC_DAEMON_MAX:-45}
[ -n "${REL_FULL:-}" ] && DMAX=${FAILALLOC_DAEMON_MAX:-160}
expect="200 200 422 400 200 200 200 "
n=0; dbad=0; d500=0; dstartfail=0
while [ $n -lt "$DMAX" ]; do
    PHONGD_FAIL_ALLOC=$n
    export PHONGD_FAIL_ALLOC
    if start_daemon --quiet >/dev/null 2>&1; then
        unset PHONGD_FAIL_ALLOC
        got=$(round); again=$(round)
        set -- $expect; i=0
        for s in $got; do
            e=$1; shift
            if [ "$s" = "$e" ]; then :; elif [ "$s" = 500 ] || [ "$s" = 503 ]; then d500=$((d500 + 1))
            else dbad=$((dbad + 1)); echo "# daemon N=$n: round '$got', expected '$expect'"; fi
        done
        [ "$again" = "$expect" ] || { dbad=$((dbad + 1)); echo "# daemon N=$n: second round '$again'"; }
        if ! kill -0 "$PID" 2>/dev/null; then
            wait "$PID"; rc=$?; PID=""
            dbad=$((dbad + 1)); [ $rc -ge 126 ] && crashes=$((crashes + 1))
            echo "# daemon N=$n: died during the requests, exit $rc; its stderr:"; tail -n 10 "$LOG"
        elif ! stop_daemon; then dbad=$((dbad + 1)); echo "# daemon N=$n: exit not 0"; tail -n 10 "$LOG"; fi
        grep -q 'Sanitizer\|runtime error' "$LOG" && { dbad=$((dbad + 1)); echo "# daemon N=$n:"; head -n 20 "$LOG"; }
    else
        unset PHONGD_FAIL_ALLOC
        # Failing during start-up is fine if it is a clean exit with a message.
        wait "$PID" 2>/dev/null; rc=$?; PID=""
        dstartfail=$((dstartfail + 1))
        if [ $rc -ge 126 ] || [ $rc = 0 ] || grep -q 'Sanitizer\|runtime error' "$LOG"; then
            dbad=$((dbad + 1)); echo "# daemon N=$n: start-up exit $rc"; tail -n 5 "$LOG"
        fi
    fi
    n=$((n + 1))
done
fig daemon_runs "$n"
fig daemon_startup_failures "$dstartfail"
fig daemon_500_or_503 "$d500"
fig daemon_bad "$dbad"
[ $dbad = 0 ] && ok "daemon with allocation 0..$((n - 1)) failing: $d500 clean 500/503, $dstartfail clean start-up failures" \
    || fail "daemon under allocation failure: $dbad bad outcomes"
fig crashes $crashes
fig leaks "${leaks:-0}"
fig result "$PASSED passed, $FAILED failed"
finish
