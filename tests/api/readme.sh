#!/bin/sh
# Every command of README.md works as written. The fenced blocks preceded by
# "<!-- tested: KIND -->" are run as they are (in a scratch folder that has the
# repository's examples/), against a daemon started on a free port: 8080 is
# replaced by that port and build/phongd by $PHONGD, nothing else. Their
# outputs are checked by KIND. Also: every configuration flag of the README is
# one that phongd --help knows, an environment variable works as described,
# and every `make TARGET` the README names exists.
. tests/lib.sh
ROOT=$(pwd)
R=README.md

# The tested blocks, one file each: $TMP/blocks/N.KIND
mkdir -p "$TMP/blocks"
awk -v dir="$TMP/blocks" '
    /^<!-- tested: [a-z]+ -->$/ { kind = $3; next }
    kind != "" && /^```/ && !inb { inb = 1; n++; f = dir "/" n "." kind; printf "" > f; next }
    inb && /^```/ { inb = 0; kind = ""; close(f); next }
    inb { print >> f }
' "$R"
kinds=$(ls "$TMP/blocks" | sed 's/^[0-9]*\.//' | sort | tr '\n' ' ')
[ "$kinds" = "error intensities oneshot operations render " ] && ok "README has its five tested blocks" \
    || fail "README has its five tested blocks (render, intensities, error, operations, oneshot): found '$kinds'"

if [ ! -x "$PHONGD" ]; then fail "$PHONGD exists"; finish; exit; fi
case "$PHONGD" in /*) BIN=$PHONGD ;; *) BIN=$ROOT/$PHONGD ;; esac
# the one-shot program sits beside the daemon
BINDIR=$(dirname "$BIN")
start_daemon --quiet || { fail "the daemon starts"; finish; exit; }
mkdir -p "$TMP/run"
ln -s "$ROOT/examples" "$TMP/run/examples"

# run N.KIND: the block as written, but for the port and the binary.
run() {
    sed -e "s#127\.0\.0\.1:8080#127.0.0.1:$PORT#g" -e "s#build/phongd#$BIN#g" -e "s#build/phong #$BINDIR/phong #g" "$TMP/blocks/$1" > "$TMP/$1.sh"
    grep -q 8080 "$TMP/$1.sh" && fail "block $1 uses port 8080 only in a URL"
    (cd "$TMP/run" && timeout 60 sh -e "$TMP/$1.sh") > "$TMP/$1.out" 2> "$TMP/$1.err"
}
# png_is FILE W H
png_is() {
    "$PY" - "$@" <<'P'
import sys
d = open(sys.argv[1], "rb").read(24)
ok = d[:8] == b"\x89PNG\r\n\x1a\n" and d[12:16] == b"IHDR" and \
     (int.from_bytes(d[16:20], "big"), int.from_bytes(d[20:24], "big")) == (int(sys.argv[2]), int(sys.argv[3]))
sys.exit(0 if ok else 1)
P
}

for b in "$TMP"/blocks/*; do
    n=$(basename "$b"); kind=${n#*.}
    rm -f "$TMP/run/sphere.png" "$TMP/run/openapi.yaml"
    if run "$n"; then ok "README block $n runs"; else fail "README block $n runs: $(tail -n 3 "$TMP/$n.err")"; fi
    out=$TMP/$n.out
    case $kind in
    render)
        png_is "$TMP/run/sphere.png" 512 512 && ok "the README render writes a 512x512 PNG" \
            || fail "the README render writes a 512x512 PNG" ;;
    intensities|oneshot)
        if [ "$kind" = oneshot ]; then
            png_is "$TMP/run/sphere.png" 512 512 && ok "phong render writes a 512x512 PNG" \
                || fail "phong render writes a 512x512 PNG"
        fi
        "$PY" -c '
import json, sys
d = json.load(open(sys.argv[1]))
req = json.load(open(sys.argv[2]))
n = len(req["points"])
assert len(d["rgb"]) == n and all(len(t) == 3 and all(0 <= x <= 1 for x in t) for t in d["rgb"])
assert sorted(d["terms"]) == ["ambient", "diffuse", "emission", "specular"]
assert all(len(d["terms"][k]) == n for k in d["terms"])
' "$out" examples/intensities.json 2>"$TMP/$n.py" \
            && ok "README $kind prints one rgb triple in [0, 1] and the terms per point" \
            || fail "README $kind prints one rgb triple in [0, 1] and the terms per point: $(tail -n 1 "$TMP/$n.py")" ;;
    error)
        head -n 1 "$out" | grep -q '^HTTP/1\.1 422 ' && ok "the README error is HTTP 422" \
            || fail "the README error is HTTP 422: $(head -n 1 "$out")"
        grep -qi '^Content-Type: application/problem+json' "$out" && ok "the README error is application/problem+json" \
            || fail "the README error is application/problem+json"
        sed '1,/^\r*$/d' "$out" > "$TMP/problem.json"
        v=$("$PY" tests/api/apicheck.py response api/openapi.yaml /v1/render post 422 \
            application/problem+json "$TMP/problem.json")
        echo "$v" | grep -q '^FAIL' && fail "the README error is the document's 422 problem: $v" \
            || ok "the README error is the document's 422 problem"
        grep -q '"pointer":"/lights/0/positon"' "$TMP/problem.json" \
            && ok "the README error points at /lights/0/positon, as the README shows" \
            || fail "the README error points at /lights/0/positon: $(cat "$TMP/problem.json")" ;;
    operations)
        [ "$(sed -n 1p "$out")" = ok ] && ok "README /healthz says ok" || fail "README /healthz says ok: $(sed -n 1p "$out")"
        [ "$(sed -n 2p "$out")" = ready ] && ok "README /readyz says ready" || fail "README /readyz says ready: $(sed -n 2p "$out")"
        grep -q '^phongd_requests_total{.*} [0-9]' "$out" && ok "README /metrics shows phongd_requests_total" \
            || fail "README /metrics shows phongd_requests_total"
        cmp -s "$TMP/run/openapi.yaml" api/openapi.yaml && ok "README fetches api/openapi.yaml from the daemon" \
            || fail "README fetches api/openapi.yaml from the daemon" ;;
    esac
done
stop_daemon || fail "the daemon stops cleanly"

# The configuration table: each flag is known to phongd and has its variable.
help=$("$PHONGD" --help 2>&1)
flags=$(sed -n 's/^| `\(--[a-z-]*\).*| `\(PHONGD_[A-Z_]*\)` |.*/\1 \2/p' "$R")
nflags=$(echo "$flags" | grep -c .)
# as many as --help lists (but --help and --version)
nhelp=$(echo "$help" | grep -c '^  --[a-z]' )
nhelp=$((nhelp - $(echo "$help" | grep -c '^  --help')))
[ "$nflags" -eq "$nhelp" ] && ok "README's configuration table has the $nhelp options of --help" \
    || fail "README's configuration table has the $nhelp options of --help ($nflags)"
echo "$flags" | while read -r f e; do
    want=PHONGD_$(echo "${f#--}" | tr 'a-z-' 'A-Z_')
    if echo "$help" | grep -q -- "$f " && [ "$e" = "$want" ]; then echo "PASS $f / $e"; else echo "FAIL $f / $e (help knows it? want $want)"; fi
done > "$TMP/flags"
while IFS= read -r l; do case $l in PASS*) ok "option ${l#PASS }";; *) fail "option ${l#FAIL }";; esac; done < "$TMP/flags"
# An environment variable and the command line, as the README says (the command line wins).
code=$(PHONGD_MAX_PIXELS=1000 "$PHONGD" render examples/sphere.json -o "$TMP/x.png" 2>"$TMP/env.err"; echo $?)
[ "$code" = 1 ] && grep -q '"status":422' "$TMP/env.err" && ok "PHONGD_MAX_PIXELS=1000 refuses a 512x512 render" \
    || fail "PHONGD_MAX_PIXELS=1000 refuses a 512x512 render (exit $code: $(cat "$TMP/env.err"))"
code=$(PHONGD_MAX_PIXELS=1000 "$PHONGD" render --max-pixels 512x512 examples/sphere.json -o "$TMP/x.png" 2>"$TMP/env.err"; echo $?)
[ "$code" = 0 ] && ok "--max-pixels 512x512 on the command line wins over PHONGD_MAX_PIXELS" \
    || fail "--max-pixels 512x512 on the command line wins over PHONGD_MAX_PIXELS (exit $code: $(cat "$TMP/env.err"))"

# Every file the README links to is in the repository (the contract, beside it, excepted).
for l in $(grep -o '](\([^)#]*\))' "$R" | sed 's/^](\(.*\))$/\1/' | grep -v '^\.\./' | grep -v '://' | sort -u); do
    [ -e "$l" ] && ok "README's link $l exists" || fail "README's link $l exists"
done
# Every `make TARGET` the README names exists (a dry run, nothing is built).
targets=$(grep -o 'make [a-z][a-z-]*' "$R" | awk '{print $2}' | sort -u)
for t in $targets; do
    if env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL -u MAKEOVERRIDES \
        make -n "$t" FUZZ_SECONDS=1 B="$TMP/mk" >"$TMP/mk.out" 2>&1; then ok "make $t exists"
    else fail "make $t exists: $(grep -m1 -i 'no rule\|error' "$TMP/mk.out")"; fi
done
finish
