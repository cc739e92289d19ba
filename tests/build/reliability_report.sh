#!/bin/sh
# reliability_report.sh -- tests/RELIABILITY.md says where its figures come
# from and refuses old ones (tests/reliability/report.py, section.py,
# stamp.py): on scratch figures, a file recorded on this tree's code is shown
# with its commit and machine; one recorded on other code (or unstamped) is
# left out and listed with the command that records it again; a kept section
# of a long run recorded on other code is marked stale, and the mark goes
# once it is current; report.py's exit status says whether anything was.
. tests/lib.sh
R=tests/reliability
code=$("$PY" $R/stamp.py --code)
[ -n "$code" ] && ok "the tree's code id: $code" || fail "stamp.py --code printed nothing"
"$PY" $R/stamp.py >"$TMP/stamp"
grep -q '^commit [0-9a-f]' "$TMP/stamp" && grep -q "^code $code\$" "$TMP/stamp" && grep -q '^machine .*cores' "$TMP/stamp" \
    && ok "stamp.py prints the commit, the code and the machine" || fail "stamp.py: $(cat "$TMP/stamp")"
mkdir -p "$TMP/b/reliability"
{ echo "suite abuse.sh"; echo "date 2026-01-01T00:00:00Z"; cat "$TMP/stamp"; echo "crashes 0"; echo "result 3 passed, 0 failed"; } \
    >"$TMP/b/reliability/abuse.txt"
{ echo "suite faults.sh"; echo "date 2025-01-01T00:00:00Z"; echo "commit 0123456789ab"; echo "code 0000000000ff"
  echo "machine elsewhere"; echo "sigterm_ok 41"; } >"$TMP/b/reliability/faults.txt"
{ echo "suite load.sh"; echo "date 2025-01-01T00:00:00Z"; echo "requests 77"; } >"$TMP/b/reliability/load.txt"
# a kept section of a long run, recorded on other code
printf 'suite stress-run\ndate 2025-01-01T00:00:00Z\ncommit 0123456789ab\ncode 0000000000ff\nmachine elsewhere\nrounds 2000\n' |
    "$PY" $R/section.py "$TMP/out.md" stress "make stress: drain rounds"
grep -q '<!-- code: 0000000000ff -->' "$TMP/out.md" && grep -q 'at commit `0123456789ab` (code `0000000000ff`) on elsewhere' "$TMP/out.md" \
    && ok "section.py stamps a kept section with its commit, code and machine" || fail "section.py: $(cat "$TMP/out.md")"
"$PY" $R/report.py "$TMP/b" "$TMP/out.md" >"$TMP/r.out" 2>&1; rc=$?
[ $rc = 1 ] && ok "report.py exits 1 when it refused or marked a section" || fail "report.py exit $rc: $(cat "$TMP/r.out")"
grep -q '^## Oversized bodies' "$TMP/out.md" && grep -q "at commit \`.*\` (code \`$code\`) on .*cores" "$TMP/out.md" \
    && ok "a section recorded on this code is shown, with its commit and machine" || fail "current section: $(head -c 600 "$TMP/out.md")"
grep -q '^## SIGTERM under load' "$TMP/out.md" || grep -q 'sigterm_ok' "$TMP/out.md" \
    && fail "a section recorded on other code is shown" || ok "a section recorded on other code is not shown"
grep -q '^- SIGTERM under load.*code `0000000000ff`.*rerun `make reliability-report`' "$TMP/out.md" \
    && ok "... it is listed under Not current with the command that records it again" || fail "Not current: $(grep -A6 'Not current' "$TMP/out.md")"
grep -q '^- Load, short.*code `none`' "$TMP/out.md" && ! grep -q '| requests | 77 |' "$TMP/out.md" \
    && ok "an unstamped figures file is refused too" || fail "unstamped: $(grep -i load "$TMP/out.md" | head -n 3)"
grep -q '^> \*\*Stale:\*\* recorded on code `0000000000ff`.*rerun `make stress`' "$TMP/out.md" && grep -q '| rounds | 2000 |' "$TMP/out.md" \
    && ok "a kept section on other code is kept, marked stale, with its rerun command" || fail "kept stale: $(grep -A4 'kept: stress' "$TMP/out.md")"
grep -q 'marked stale: kept section stress' "$TMP/r.out" && grep -q 'refused faults' "$TMP/r.out" \
    && ok "report.py says what it refused and marked" || fail "report.py output: $(cat "$TMP/r.out")"
# the same kept section recorded again on this code: the mark goes, and with
# only current figures report.py exits 0
rm "$TMP/b/reliability/faults.txt" "$TMP/b/reliability/load.txt"
{ echo "suite stress-run"; echo "date 2026-01-01T00:00:00Z"; cat "$TMP/stamp"; echo "rounds 2001"; } |
    "$PY" $R/section.py "$TMP/out.md" stress "make stress: drain rounds"
"$PY" $R/report.py "$TMP/b" "$TMP/out.md" >"$TMP/r.out" 2>&1; rc=$?
[ $rc = 0 ] && ! grep -q '^> \*\*Stale' "$TMP/out.md" && grep -q '| rounds | 2001 |' "$TMP/out.md" && ! grep -q '^## Not current' "$TMP/out.md" \
    && ok "all current: no mark, nothing refused, exit 0" || fail "all current: exit $rc; $(grep -B2 -A2 '^> \*\*Stale\|^## Not current' "$TMP/out.md")"
finish
