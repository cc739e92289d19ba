#!/bin/sh
# Runs every test suite and sums their results into one closing line CI reads:
#   "N passed, N failed"
# A suite is a unit-test program ($B/tests/unit/test_*) or a shell script
# (tests/integration/*.sh, tests/api/*.sh, ...). Each prints "RESULT passed failed";
# a suite that exits non-zero without counting a failure counts as one failure, and
# so does a suite that reports no check at all ("RESULT 0 0": it tested nothing).
# T=substring runs only the suites whose name contains it; the name includes
# the suite's folder (browser/playground.sh, unit/test_scene), so T=browser
# runs tests/browser/*.sh.
B=${B:-build}
export PHONGD=${PHONGD:-$B/phongd} B
passed=0; failed=0; suites_failed=""
log=$B/test-logs; mkdir -p "$log"
for suite in $B/tests/unit/test_* tests/*/*.sh; do
    [ -x "$suite" ] || [ "${suite%.sh}" != "$suite" ] || continue
    case "$suite" in *.o|*.d) continue ;; esac
    [ -f "$suite" ] || continue
    case "$suite" in tests/lib.sh) continue ;; esac
    name=$(basename "$suite")
    case "$(basename "$(dirname "$suite")")/$name" in *"${T:-}"*) ;; *) continue ;; esac
    echo "== $name"
    start=$(date +%s)
    case "$suite" in
        *.sh) sh "$suite" >"$log/$name.log" 2>&1 ;;
        *) "$suite" >"$log/$name.log" 2>&1 ;;
    esac
    rc=$?
    grep -av '^RESULT ' "$log/$name.log" | grep -aE '^(FAIL|#|[A-Za-z_.-]+: [0-9]+ passed)' | head -n 200
    res=$(grep -a '^RESULT ' "$log/$name.log" | tail -n 1)
    p=$(echo "$res" | awk '{print $2+0}'); f=$(echo "$res" | awk '{print $3+0}')
    if [ -z "$res" ] || { [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; }; then
        echo "FAIL - $name exited $rc without a complete report; last lines:"; tail -n 20 "$log/$name.log"
        f=$((f + 1))
    elif [ $((p + f)) -eq 0 ]; then
        # a suite that checked nothing tested nothing: that is a failure, not a pass
        echo "FAIL - $name reported no check at all (RESULT 0 0); last lines:"; tail -n 20 "$log/$name.log"
        f=1
    fi
    passed=$((passed + p)); failed=$((failed + f))
    [ "$f" -gt 0 ] && suites_failed="$suites_failed $name"
    echo "   ($(( $(date +%s) - start )) s)"
done
[ -n "$suites_failed" ] && echo "failing suites:$suites_failed"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ] && [ "$passed" -gt 0 ]
