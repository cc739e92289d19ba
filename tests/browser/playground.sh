#!/bin/sh
# The playground (issue 15, GET /) in a real browser: Debian's chromium,
# headless, driven through chromedriver by python3-selenium
# (tests/browser/playground.py, one PASS/FAIL line per check) against a
# daemon on a free port. The page's screenshot goes to
# $B/test-logs/playground.png for a person to look at.
. tests/lib.sh
B=${B:-build}
for f in /usr/bin/chromium /usr/bin/chromedriver; do
    [ -x "$f" ] || { fail "$f is installed (deps.txt, stage test)"; finish; exit; }
done
"$PY" -c 'import selenium' 2>/dev/null || { fail "python3-selenium is installed (deps.txt, stage test)"; finish; exit; }
start_daemon --quiet || { fail "the daemon starts"; finish; exit; }
mkdir -p "$B/test-logs"
# bounded against a hang (not a speed: it takes seconds): the script quits
# the browser on SIGTERM; -k kills it 5 s later if not
timeout -k 5 900 "$PY" tests/browser/playground.py "$URL" "$B/test-logs/playground.png" "$TMP" \
    >"$TMP/playground.out" 2>&1
rc=$?
count "$TMP/playground.out" "tests/browser/playground.py"
[ $rc -eq 0 ] || fail "tests/browser/playground.py exited $rc"
if stop_daemon; then ok "the daemon stops cleanly"; else fail "the daemon stops cleanly"; fi
finish
