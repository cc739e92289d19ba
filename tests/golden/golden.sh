#!/bin/sh
# The outputs a refactor must not change: every example, every bench scene and
# a few errors give the pixels, intensities and problem bodies recorded in
# tests/golden/outputs.txt (made by tests/golden/make-golden with the tree as
# it was before the layered move; see that file for what is hashed).
. tests/lib.sh
PNGDIFF=${PNGDIFF:-$B/tools/pngdiff}
[ -x "$PNGDIFF" ] || { fail "pngdiff is built ($PNGDIFF)"; finish; exit 1; }
. tests/golden/cases.lib
golden_cases "${PHONG:-$PHONGD}" "$PNGDIFF" "$TMP" >"$TMP/now.txt" 2>"$TMP/err.txt" ||
    fail "every golden case ran: $(tail -n 3 "$TMP/err.txt")"
n=0
while read -r name want; do
    n=$((n + 1))
    got=$(awk -v k="$name" '$1 == k {print $2}' "$TMP/now.txt")
    if [ "$got" = "$want" ]; then ok "$name gives its golden output"
    else fail "$name gives its golden output ($want), got ${got:-nothing}"; fi
done <tests/golden/outputs.txt
[ "$n" -ge 20 ] && ok "the golden set has its $n cases" || fail "the golden set has at least 20 cases (got $n)"
finish
