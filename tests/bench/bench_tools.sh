#!/bin/sh
# bench_tools.sh -- a smoke test of the benchmark's tools (no timing, no peers'
# packages needed): every bench scene is a valid scene for the daemon, and the
# POV-Ray and OpenGL translators turn each into a complete description.
. tests/lib.sh
PY=python3
[ -x /usr/bin/python3 ] && PY=/usr/bin/python3  # Debian's, not a version-manager shim
for f in bench/scenes/*.json; do
    n=$(basename "$f" .json)
    # the scene as it is but 64 x 64 (the size is the one thing the bench changes),
    # and the number of its non-ambient lights
    nl=$($PY -c "
import json, sys
d = json.load(open('$f'))
d.setdefault('image', {}).update({'width': 64, 'height': 64})
json.dump(d, open('$TMP/$n-64.json', 'w'))
print(sum(1 for l in d.get('lights', [{'type': 'ambient'}, {'type': 'directional'}]) if l['type'] != 'ambient'))")
    if "$PHONGD" render "$TMP/$n-64.json" -o "$TMP/$n.png" 2>"$TMP/$n.err" && [ -s "$TMP/$n.png" ] &&
        [ "$(head -c 8 "$TMP/$n.png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ]; then
        ok "bench scene $n renders to a PNG"
    else
        fail "bench scene $n renders to a PNG: $(head -c 300 "$TMP/$n.err")"
    fi
    if out=$($PY bench/peers/pov.py "$f" "$TMP/pov-$n") &&
        grep -q '^camera {' "$TMP/pov-$n.pov" && grep -q '^sphere {' "$TMP/pov-$n.pov" &&
        grep -q '^light_source {' "$TMP/pov-$n.pov" && grep -q '^Width=512$' "$TMP/pov-$n.ini" &&
        echo "$out" | $PY -c 'import json,sys; d=json.load(sys.stdin); assert isinstance(d["exact"], bool)'; then
        ok "pov.py translates $n into a camera, a sphere and its lights"
    else
        fail "pov.py translates $n"
    fi
    if $PY bench/peers/gl.py "$f" "$TMP/$n.gl" >/dev/null && grep -q '^size 512 512$' "$TMP/$n.gl" &&
        [ "$(grep -c '^light ' "$TMP/$n.gl")" -eq "$nl" ]; then
        ok "gl.py translates $n with its $nl non-ambient lights"
    else
        fail "gl.py translates $n with its $nl non-ambient lights"
    fi
done
# the translators' mappings that must be exact where POV-Ray can be exact
out=$($PY bench/peers/pov.py bench/scenes/1-default-point.json "$TMP/p1")
case "$out" in *'"exact": true'*) ok "the default scene maps onto POV-Ray exactly" ;;
    *) fail "the default scene maps onto POV-Ray exactly: $out" ;; esac
if grep -q 'angle 45' "$TMP/p1.pov"; then ok "a square image's horizontal angle equals the vertical fov"
else fail "a square image's horizontal angle equals the vertical fov"; fi
out=$($PY bench/peers/gl.py bench/scenes/3-shininess-1e4.json "$TMP/g3.gl")
case "$out" in *"clamped to GL's 128"*) ok "GL's shininess limit is reported" ;;
    *) fail "GL's shininess limit is reported: $out" ;; esac
finish
