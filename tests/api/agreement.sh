#!/bin/sh
# The schema of api/openapi.yaml and the real parser agree, case by case
# (tests/api/cases/*.json: a body, the endpoint, the expected status and
# pointer, and what the schema says of it):
#  (a) the schema accepts exactly the valid ones and rejects the invalid ones
#      at the expected pointer (cases the schema cannot judge say so);
#  (b) `$PHONGD render FILE -o OUT` / `$PHONGD intensities FILE` exit 0 on the
#      valid ones (a PNG of the right size, one rgb per point) and 1 on the
#      others, with the problem+json on stderr carrying the same status and
#      pointer. (b) is required: the suite fails without $PHONGD.
. tests/lib.sh


if [ -x "$PHONGD" ]; then
    ok "$PHONGD exists"
    bin=$PHONGD
else
    fail "$PHONGD exists: the parser side of the agreement test cannot run"
    bin=""
fi
# shellcheck disable=SC2086
"$PY" tests/api/apicheck.py cases api/openapi.yaml tests/api/cases $bin >"$TMP/cases" 2>&1 \
    || fail "apicheck.py cases ran to the end"
count "$TMP/cases" cases
grep -c '^FAIL .*phongd' "$TMP/cases" | sed 's/^/# parser disagreements: /'
finish
