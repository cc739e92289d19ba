#!/bin/sh
# api/openapi.yaml under two real linters from the npm registry, pinned in
# tests/api/package.json and package-lock.json and installed by
# tests/api/linters-install (`npm ci`, skipped when node_modules matches):
#   Spectral with `spectral:oas`      ruleset tests/api/.spectral.yaml
#   Redocly CLI with `recommended`    configuration tests/api/redocly.yaml
# An error or a warning from either fails the suite (Redocly itself exits 0
# on warnings, so the verdict counts problems, not exit codes alone). The
# verdict is proven on copies of the document, in a mirror of the
# repository's layout so that the committed rulesets apply to them as to the
# real one: an unchanged copy is clean, and each planted fault fails it, with
# the rule expected named by the linter expected.
. tests/lib.sh
DOC=api/openapi.yaml
A=tests/api
SPECTRAL=$A/node_modules/.bin/spectral
REDOCLY=$A/node_modules/.bin/redocly
# no telemetry, no update check: the run reads only the files named
export REDOCLY_TELEMETRY=off REDOCLY_SUPPRESS_UPDATE_NOTICE=true

if command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1; then
    ok "node and npm are installed"
    echo "# node $(node --version), npm $(npm --version)"
else
    fail "node and npm are installed (the machine's Node.js 20 or later; see $A/linters-install)"
    finish; exit
fi
if $A/linters-install >"$TMP/install" 2>&1; then ok "the pinned linters are installed ($A/linters-install)"
else fail "the pinned linters are installed ($A/linters-install)"; tail -n 20 "$TMP/install"; finish; exit; fi

# The installed versions are the pins.
for pair in "@stoplight/spectral-cli $SPECTRAL" "@redocly/cli $REDOCLY"; do
    pkg=${pair% *} bin=${pair#* }
    pin=$("$PY" -c 'import json,sys; print(json.load(open(sys.argv[1]))["devDependencies"][sys.argv[2]])' \
        $A/package.json "$pkg")
    got=$("$bin" --version 2>/dev/null | tail -n 1)
    [ -n "$pin" ] && [ "$got" = "$pin" ] && ok "$pkg is the pinned $pin" \
        || fail "$pkg is the pinned ${pin:-?} (got ${got:-nothing})"
done

# lint_tree ROOT WHICH LABEL: ROOT/api/openapi.yaml under the rulesets in
# ROOT/tests/api, WHICH = "spectral redocly" or one of them. Writes each
# problem to $TMP/problems ("linter severity rule pointer: message"), echoes
# them as "# LABEL: " lines, and returns 0 only when no linter reported an
# error or a warning and each exited 0.
lint_tree() {
    root=$1 which=$2 label=$3 bad=0
    : >"$TMP/problems"
    for linter in $which; do
        case $linter in
        spectral) "$SPECTRAL" lint -q -f json --fail-severity=warn \
                      -r "$root/$A/.spectral.yaml" "$root/$DOC" >"$TMP/$linter.json" 2>"$TMP/$linter.err" ;;
        redocly)  "$REDOCLY" lint --format json --config "$root/$A/redocly.yaml" \
                      "$root/$DOC" >"$TMP/$linter.json" 2>"$TMP/$linter.err" ;;
        esac
        rc=$?
        "$PY" - "$linter" "$TMP/$linter.json" >>"$TMP/problems" <<'PYEOF' || { echo "# $linter: no JSON report"; tail -n 5 "$TMP/$linter.err"; bad=1; }
import json, sys
linter, path = sys.argv[1], sys.argv[2]
with open(path, encoding="utf-8") as f:
    rep = json.load(f)
if linter == "spectral":  # a list of results; severity 0 error, 1 warning, 2 info, 3 hint
    names = {0: "error", 1: "warning", 2: "info", 3: "hint"}
    for r in rep:
        ptr = "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in r.get("path", []))
        print(linter, names.get(r["severity"], r["severity"]), r["code"], ptr + ":", r["message"])
else:  # {"totals": ..., "problems": [...]}; severity "error" or "warn"
    for p in rep["problems"]:
        loc = (p.get("location") or [{}])[0].get("pointer", "#")
        sev = {"warn": "warning"}.get(p["severity"], p["severity"])
        print(linter, sev, p["ruleId"], loc.lstrip("#") + ":", p["message"])
PYEOF
        [ "$rc" -eq 0 ] || bad=1
    done
    sed "s|^|# $label: |" "$TMP/problems"
    grep -q '^[a-z]* \(error\|warning\) ' "$TMP/problems" && bad=1
    return $bad
}

# The document itself: clean under both.
for linter in spectral redocly; do
    if lint_tree . $linter "$DOC"; then ok "$DOC has no error and no warning under $linter"
    else fail "$DOC has no error and no warning under $linter"; fi
done

# A mirror of the layout for the copies: ROOT/api/openapi.yaml and the
# committed rulesets, byte for byte, in ROOT/tests/api.
M=$TMP/mirror
mkdir -p "$M/api" "$M/$A"
cp $A/.spectral.yaml $A/redocly.yaml "$M/$A/"
cp "$DOC" "$M/$DOC"
lint_tree "$M" "spectral redocly" "unchanged copy" && ok "an unchanged copy of $DOC is clean under both linters" \
    || fail "an unchanged copy of $DOC is clean under both linters"

# plant LINTER SEVERITY RULE WHAT OLD NEW: the copy with the first OLD
# replaced by NEW (python3 escapes) fails the verdict, and LINTER reports RULE
# at SEVERITY.
plant() {
    linter=$1 sev=$2 rule=$3 what=$4
    if ! "$PY" - "$DOC" "$M/$DOC" "$5" "$6" <<'PYEOF'
import sys
src, dst, old, new = sys.argv[1:5]
old = old.encode().decode("unicode_escape"); new = new.encode().decode("unicode_escape")
text = open(src, encoding="utf-8").read()
if old not in text:
    sys.exit(1)
open(dst, "w", encoding="utf-8").write(text.replace(old, new, 1))
PYEOF
    then fail "the planted fault ($what) finds its text in $DOC"; return; fi
    if lint_tree "$M" "$linter" "planted, $what"; then fail "$linter fails the copy with $what"
    elif grep -q "^$linter $sev $rule " "$TMP/problems"; then ok "$linter fails the copy with $what ($sev $rule)"
    else fail "$linter fails the copy with $what as $sev $rule"; fi
}
plant spectral error array-items "items: false beside prefixItems" \
    '          items:\n            type: integer\n            minimum: 0\n' '          items: false\n'
plant spectral warning operation-description "a HEAD operation without description" \
    '      description: The status and headers of `GET /healthz`, without the body.\n' ''
plant spectral warning oas3-unused-component "a response component nothing uses" \
    '  responses:\n    Ok:\n' '  responses:\n    Unused:\n      description: Nothing refers to it.\n    Ok:\n'
plant redocly error security-defined "an operation without security" \
    "      security: []\n      responses:\n        '200':\n          \$ref: '#/components/responses/Ok'\n" \
    "      responses:\n        '200':\n          \$ref: '#/components/responses/Ok'\n"
plant redocly warning operation-4xx-response "an operation with no 4XX response" \
    "      description: The status and headers of \`GET /healthz\`, without the body.\n      security: []\n      responses:\n        '200':\n          description: As GET, without the body.\n        '413':\n          \$ref: '#/components/responses/BodyTooLarge'\n        '408':\n          \$ref: '#/components/responses/RequestTimeout'\n" \
    "      description: The status and headers of \`GET /healthz\`, without the body.\n      security: []\n      responses:\n        '200':\n          description: As GET, without the body.\n"
finish
