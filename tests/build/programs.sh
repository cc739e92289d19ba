#!/bin/sh
# Each program links only the layers it uses: the one-shot `phong` loads no
# HTTP server, TLS or HTTP client library, the daemon no HTTP client, and
# `phongd tiles` still reaches the tile client, which is its own program.
. tests/lib.sh
PHONG=${PHONG:-$B/phong}
TILES=$B/phongd-tiles
for p in "$PHONGD" "$PHONG" "$TILES"; do
    [ -x "$p" ] && ok "$p is built" || fail "$p is built"
done
libs() { ldd "$1" 2>/dev/null | awk '{print $1}'; }
l=$(libs "$PHONG")
[ -n "$l" ] && ok "ldd lists phong's libraries" || fail "ldd lists phong's libraries"
for lib in libmicrohttpd libgnutls libcurl; do
    if echo "$l" | grep -q "^$lib"; then fail "phong does not load $lib: $(echo "$l" | grep "^$lib")"
    else ok "phong does not load $lib"; fi
done
echo "$l" | grep -q '^libisal' && ok "phong loads ISA-L (the check above sees its libraries)" \
    || fail "phong loads ISA-L (the check above sees its libraries): $l"
# MPFR is linked in (PHONG_STATIC, mk/service.mk) or, in the Debian package,
# loaded: either way phong has it
{ echo "$l" | grep -q '^libmpfr' || nm "$PHONG" 2>/dev/null | grep -q ' T mpfr_init2$'; } &&
    ok "phong has MPFR, loaded or linked in (the correctly rounded intensities' last resort)" \
    || fail "phong has MPFR, loaded or linked in (the correctly rounded intensities' last resort): $l"
# OpenEXRCore (and the shared zlib) are loaded only for an EXR
for lib in libOpenEXRCore libz; do
    if echo "$l" | grep -q "^$lib"; then fail "phong does not load $lib at start-up"
    else ok "phong does not load $lib at start-up"; fi
done
printf '{"sphere": {}, "image": {"width": 8, "height": 8, "format": "exr"}}' >"$TMP/e.json"
"$PHONG" render "$TMP/e.json" -o "$TMP/e.exr" && [ "$(head -c 4 "$TMP/e.exr" | od -An -tx1 | tr -d ' ')" = 762f3101 ] &&
    ok "phong renders an EXR all the same (OpenEXRCore loaded on demand)" ||
    fail "phong renders an EXR all the same (OpenEXRCore loaded on demand)"
l=$(libs "$PHONGD")
echo "$l" | grep -q '^libcurl' && fail "phongd does not load libcurl" || ok "phongd does not load libcurl"
echo "$l" | grep -q '^libmicrohttpd' && ok "phongd loads libmicrohttpd" || fail "phongd loads libmicrohttpd"
echo "$(libs "$TILES")" | grep -q '^libcurl' && ok "phongd-tiles loads libcurl" || fail "phongd-tiles loads libcurl"

# phong renders what phongd renders, byte for byte
"$PHONG" render examples/spot.json -o "$TMP/a.png" && "$PHONGD" render examples/spot.json -o "$TMP/b.png" &&
    cmp -s "$TMP/a.png" "$TMP/b.png" && ok "phong render = phongd render, byte for byte" \
    || fail "phong render = phongd render, byte for byte"
"$PHONG" intensities examples/intensities.json >"$TMP/a.json" &&
    "$PHONGD" intensities examples/intensities.json >"$TMP/b.json" && cmp -s "$TMP/a.json" "$TMP/b.json" &&
    ok "phong intensities = phongd intensities" || fail "phong intensities = phongd intensities"
"$PHONG" render '{' >/dev/null 2>&1; rc=$?
[ "$rc" -eq 2 ] && ok "phong render of an unreadable file exits 2" || fail "phong render of an unreadable file exits 2 (got $rc)"
"$PHONG" bogus >/dev/null 2>"$TMP/u.err"; rc=$?
[ "$rc" -eq 2 ] && grep -q 'usage: phong render' "$TMP/u.err" && ok "phong with an unknown command prints its usage and exits 2" \
    || fail "phong with an unknown command prints its usage and exits 2 (got $rc)"

# `phongd tiles` runs phongd-tiles: the same usage error from both
"$TILES" >/dev/null 2>"$TMP/t1.err"; r1=$?
"$PHONGD" tiles >/dev/null 2>"$TMP/t2.err"; r2=$?
[ "$r1" -eq 2 ] && [ "$r2" -eq 2 ] && cmp -s "$TMP/t1.err" "$TMP/t2.err" && grep -q 'SCENE.json' "$TMP/t1.err" &&
    ok "phongd tiles runs phongd-tiles (exit 2 and the same usage)" \
    || fail "phongd tiles runs phongd-tiles (exit $r1 / $r2): $(cat "$TMP/t1.err" "$TMP/t2.err" | head -n 4)"
finish
