#!/bin/sh
# tests/fuzz/fuzz.sh -- a bounded libFuzzer run of every fuzzer.
#
# Runs each fuzzer named in $FUZZERS (make fuzz), or else every executable in
# $B/fuzz/ (make test), for $FUZZ_SECONDS seconds (default 15) with
# -max_total_time. Each starts from its seed corpus tests/fuzz/corpus/<name>/
# (or corpus/<name without fuzz_>/), read only: new inputs go to a scratch
# directory, so the tree never changes. Dictionary: tests/fuzz/<name>.dict or
# tests/fuzz/<name without fuzz_>.dict. One pass per fuzzer that finishes
# clean having executed at least one input; a failure (with the crash input's
# path, kept under $B/fuzz-crashes/) otherwise, and when no fuzzer is built.
# A fuzzer's crash input becomes a regression row in its unit test.
. tests/lib.sh
B=${B:-build}
secs=${FUZZ_SECONDS:-15}
list=${FUZZERS:-}
if [ -z "$list" ]; then
    for f in "$B"/fuzz/*; do [ -f "$f" ] && [ -x "$f" ] && list="$list $(basename "$f")"; done
fi
if [ -z "$list" ]; then
    # make test builds them (TEST_EXTRA): none there means none ran, a failure
    fail "no fuzzer is built in $B/fuzz/: nothing was fuzzed"
    finish
    exit $?
fi
crashes=$B/fuzz-crashes
for f in $list; do
    bin=$B/fuzz/$f
    if [ ! -x "$bin" ]; then fail "$f: $bin is not built"; continue; fi
    short=${f#fuzz_}
    seeds=tests/fuzz/corpus/$short
    [ -d "$seeds" ] || seeds=tests/fuzz/corpus/$f
    [ -d "$seeds" ] || seeds=""
    dict=""
    for d in tests/fuzz/$f.dict tests/fuzz/$short.dict; do
        if [ -f "$d" ]; then dict="-dict=$d"; break; fi
    done
    work=$TMP/corpus-$f
    art=$TMP/artifacts-$f
    mkdir -p "$work" "$art"
    log=$TMP/$f.log
    # shellcheck disable=SC2086
    timeout $((secs + 120)) "$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 \
        -print_final_stats=1 -artifact_prefix="$art/" $dict "$work" $seeds >"$log" 2>&1
    rc=$?
    runs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\).*/\1/p' "$log" | tail -n1)
    found=$(ls "$art" 2>/dev/null | head -n 5)
    if [ $rc -eq 0 ] && [ -z "$found" ] && [ "${runs:-0}" -gt 0 ] 2>/dev/null; then
        ok "$f ran clean for ${secs} s"
        echo "# $f: ${runs:-?} inputs in ${secs} s, clean"
    else
        mkdir -p "$crashes/$f"
        for x in $found; do cp "$art/$x" "$crashes/$f/"; done
        fail "$f exited $rc after ${runs:-no} inputs; crash input(s): $(for x in $found; do printf '%s ' "$crashes/$f/$x"; done)"
        grep -E '^(==[0-9]+==ERROR|SUMMARY|.*runtime error)' "$log" | head -n 5
        tail -n 25 "$log"
    fi
done
finish
