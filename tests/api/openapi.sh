#!/bin/sh
# api/openapi.yaml checked with a real validator: Debian's python3-jsonschema
# (Draft 2020-12) against the vendored OpenAPI 3.1 meta-schema in api/meta/,
# every $ref resolved, the lint proven on mutated copies, the members and
# defaults of the scene schema compared with the contract, and every example
# in examples/ valid against the scene schema (examples/intensities*.json
# against the intensities request schema). No network: every reference
# resolves locally.
. tests/lib.sh
DOC=api/openapi.yaml


if "$PY" -c 'import jsonschema, yaml' 2>/dev/null; then ok "python3-jsonschema and python3-yaml are installed"
else fail "python3-jsonschema and python3-yaml are installed ($PY)"; finish; exit; fi
"$PY" -c 'import jsonschema; from jsonschema import Draft202012Validator' 2>/dev/null \
    && ok "jsonschema has a Draft 2020-12 validator" || fail "jsonschema has a Draft 2020-12 validator"

"$PY" tests/api/apicheck.py lint "$DOC" >"$TMP/lint" 2>&1 || fail "apicheck.py lint ran to the end"
count "$TMP/lint" lint
"$PY" tests/api/apicheck.py selftest "$DOC" >"$TMP/self" 2>&1 || fail "apicheck.py selftest ran to the end"
count "$TMP/self" selftest

# The schema against the contract itself. shared/ lies beside the work tree in
# the team's checkouts and in CI; api/scene-v1.1.md is the copy this version of
# phongd implements (1.1), so the
# check also runs in a clone on its own, and a changed contract shows up as a
# failure here.
SHARED=../shared/scene-v1.1.md
if [ -f "$SHARED" ]; then
    cmp -s "$SHARED" api/scene-v1.1.md && ok "api/scene-v1.1.md is the shared contract, unchanged" \
        || fail "api/scene-v1.1.md differs from $SHARED: the contract changed, update phongd to it"
fi
CONTRACT=${CONTRACT:-api/scene-v1.1.md}
if [ -f "$CONTRACT" ]; then
    "$PY" tests/api/apicheck.py contract "$DOC" "$CONTRACT" >"$TMP/contract" 2>&1 || fail "apicheck.py contract ran to the end"
    count "$TMP/contract" contract
else
    fail "the contract is at $CONTRACT"
fi

[ -f examples/sphere.json ] && ok "examples/sphere.json exists" || fail "examples/sphere.json exists"
scenes=""; reqs=""
for f in examples/*.json; do
    case "$f" in examples/intensities*) reqs="$reqs $f" ;; *) scenes="$scenes $f" ;; esac
done
# shellcheck disable=SC2086
"$PY" tests/api/apicheck.py validate "$DOC" Scene $scenes >"$TMP/ex" 2>&1 || fail "validate examples ran"
# shellcheck disable=SC2086
[ -n "$reqs" ] && { "$PY" tests/api/apicheck.py validate "$DOC" IntensitiesRequest $reqs >>"$TMP/ex" 2>&1 || fail "validate intensities examples ran"; }
[ -n "$reqs" ] && ok "there is an intensities example" || fail "there is an intensities example"
count "$TMP/ex" validate
# and the schema is not a yes-man: a broken copy of the main example is rejected
sed 's/"radius": 1 }/"radius": 0 }/' examples/sphere.json > "$TMP/broken.json"
v=$("$PY" tests/api/apicheck.py verdict "$DOC" Scene "$TMP/broken.json" 2>&1)
[ "$v" = "invalid /sphere/radius" ] && ok "examples/sphere.json with radius 0 is invalid at /sphere/radius" \
    || fail "examples/sphere.json with radius 0 is invalid at /sphere/radius (got: $v)"
finish
