#!/bin/sh
# tracked_files.sh -- no run output among the files the repository keeps
# (tools/check-tracked): the tree passes it, and a log or a /metrics dump
# planted in a copy of the tree is caught, by its name or by its content.
. tests/lib.sh
CHK=tools/check-tracked
out=$($PY "$CHK" . 2>&1); rc=$?
[ "$rc" -eq 0 ] && ok "no log or metrics dump is tracked ($out)" || fail "tracked run output: $out"

# plant LABEL NAME CONTENT: a git repository holding NAME must fail, naming it
plant() {
    rm -rf "$TMP/t"; mkdir -p "$TMP/t"
    git -C "$TMP/t" init -q 2>/dev/null
    printf 'int main(void) { return 0; }\n' >"$TMP/t/ok.c"
    mkdir -p "$(dirname "$TMP/t/$2")"
    printf '%s\n' "$3" >"$TMP/t/$2"
    git -C "$TMP/t" add -A 2>/dev/null
    out=$($PY "$CHK" "$TMP/t" 2>&1); rc=$?
    if [ "$rc" -ne 0 ] && printf '%s' "$out" | grep -q "^$2: "; then ok "planted: $1 is caught"
    else fail "planted: $1 is caught (exit $rc): $out"; fi
}
M='# HELP phongd_requests_total Requests answered.
# TYPE phongd_requests_total counter
phongd_requests_total{endpoint="render",code="200"} 3
phongd_inflight 0'
D='phongd 1.2.0 listening on http://127.0.0.1:18472
phongd: GET /healthz 200 3 0.123ms
phongd: POST /v1/render 422 240 0.100ms'
plant "a log by its name" new.log 'anything'
plant "a metrics dump by its name (m.PID)" m.18471 'anything'
plant "a core dump" core.1234 'x'
plant "a metrics dump under another name" tests/expected.txt "$M"
plant "a daemon's stderr under another name" notes "$D"
# what only quotes such lines is source
rm -rf "$TMP/t"; mkdir -p "$TMP/t"; git -C "$TMP/t" init -q 2>/dev/null
{ echo '#!/bin/sh'; echo '# the metrics look like this:'; printf '%s\n' "$M" | sed 's/^/# /'
  i=0; while [ $i -lt 10 ]; do echo "echo line $i"; i=$((i + 1)); done; } >"$TMP/t/t.sh"
printf '%s\n' 'Example:' "$D" 'and then more prose' 'and more' 'and more' 'and more' >"$TMP/t/README.md"
git -C "$TMP/t" add -A 2>/dev/null
out=$($PY "$CHK" "$TMP/t" 2>&1) && ok "a script and a document that quote such lines pass" || fail "false alarm: $out"
# outside git: every file but build/
rm -rf "$TMP/t"; mkdir -p "$TMP/t/build"; printf 'x\n' >"$TMP/t/build/test.log"; printf 'x\n' >"$TMP/t/a.c"
out=$($PY "$CHK" "$TMP/t" 2>&1) && ok "not a work tree: build/ is not looked at ($out)" || fail "not a work tree: $out"
printf 'x\n' >"$TMP/t/run.log"
out=$($PY "$CHK" "$TMP/t" 2>&1); [ $? -ne 0 ] && ok "not a work tree: a log outside build/ is caught" || fail "not a work tree, run.log: $out"
finish
