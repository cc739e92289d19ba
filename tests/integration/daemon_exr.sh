#!/bin/sh
# daemon_exr.sh -- image.format "exr" and image.term (1.1) on a running phongd:
# Content-Type image/x-exr; a header that Debian's exrheader (openexr) reads
# as a standard one (channels, types, ZIP, windows); the file read back with
# OpenEXRCore (exrsame); tiles rendered with region stitch into the full
# render bit for bit; the one-shot `phongd render` gives the same bytes; a
# term image is a PNG unlike the full one; the new 422s carry their pointer.
. tests/lib.sh
B=${B:-build}
EXRSAME=$B/tools/exrsame
[ -x "$EXRSAME" ] || { fail "exrsame not built at $EXRSAME"; finish; exit 1; }
command -v exrheader >/dev/null 2>&1 || { fail "exrheader (Debian openexr) is installed"; finish; exit 1; }
start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }
J='Content-Type: application/json'

scene() { # $1: extra image members
    printf '{"sphere": {}, "material": {"specular": [2, 2, 2], "shininess": 30, "emission": [0, 0, 0.5]},
 "image": {"width": 40, "height": 30, "format": "exr", "background": [0.25, 3, 0]%s}}' "$1"
}

for v in '' ', "bit_depth": 32' ', "alpha": true, "samples": 2' ', "bit_depth": 16, "alpha": true, "term": "specular"'; do
    scene "$v" >"$TMP/s.json"
    code=$(curl -s -o "$TMP/full.exr" -w '%{http_code} %{content_type}' -H "$J" --data-binary @"$TMP/s.json" "$URL/v1/render")
    if [ "$code" = "200 image/x-exr" ]; then ok "exr$v: 200 image/x-exr"; else fail "exr$v: $code"; continue; fi
    exrheader "$TMP/full.exr" >"$TMP/hdr" 2>&1; rc=$?
    type=half; case "$v" in *32*) type=float ;; esac
    want_t="16-bit floating-point"; [ $type = float ] && want_t="32-bit floating-point"
    nch=3; case "$v" in *alpha*) nch=4 ;; esac
    if [ $rc -eq 0 ] && [ "$(grep -c "^    [RGBA], $want_t, sampling 1 1" "$TMP/hdr")" = $nch ] &&
        grep -q 'compression (type compression): zip' "$TMP/hdr" &&
        grep -q 'dataWindow (type box2i): (0 0) - (39 29)' "$TMP/hdr" &&
        grep -q 'displayWindow (type box2i): (0 0) - (39 29)' "$TMP/hdr" &&
        grep -q 'lineOrder (type lineOrder): increasing y' "$TMP/hdr"; then
        ok "exr$v: exrheader reads a standard header ($nch channels $type, zip)"
    else
        fail "exr$v: exrheader (rc $rc): $(cat "$TMP/hdr")"
    fi
    info=$("$EXRSAME" "$TMP/full.exr")
    case "$info" in "40 30 0 0 "*" $type") ok "exr$v: OpenEXRCore reads it back: $info" ;; *) fail "exr$v: exrsame: $info" ;; esac
    "$PHONGD" render "$TMP/s.json" -o "$TMP/cli.exr" 2>"$TMP/err"
    if cmp -s "$TMP/full.exr" "$TMP/cli.exr"; then ok "exr$v: HTTP and one-shot files are the same bytes"; else fail "exr$v: one-shot differs: $(cat "$TMP/err")"; fi
    # four tiles, then one odd region: each is the full render's pixels
    tiles=""
    for r in '0, 0, 20, 15' '20, 0, 20, 15' '0, 15, 20, 15' '20, 15, 20, 15' '7, 3, 1, 26'; do
        scene "$v, \"region\": [$r]" >"$TMP/t.json"
        n=$(echo "$r" | tr -d ' ,')
        code=$(curl -s -o "$TMP/t$n.exr" -w '%{http_code}' -H "$J" --data-binary @"$TMP/t.json" "$URL/v1/render")
        [ "$code" = 200 ] || fail "exr$v region [$r]: $code"
        tiles="$tiles $TMP/t$n.exr"
    done
    # shellcheck disable=SC2086
    res=$("$EXRSAME" "$TMP/full.exr" $tiles)
    if [ "$res" = same ]; then ok "exr$v: tiles with region stitch into the full render exactly"; else fail "exr$v: $res"; fi
    exrheader "$TMP/t73126.exr" | grep -q 'dataWindow (type box2i): (7 3) - (7 28)' &&
        exrheader "$TMP/t73126.exr" | grep -q 'displayWindow (type box2i): (0 0) - (39 29)' &&
        ok "exr$v: a tile's data window is its region, its display window the image" ||
        fail "exr$v: tile windows: $(exrheader "$TMP/t73126.exr")"
done

# a term image: a PNG, not the full one's pixels, the same for a spelled-out default
printf '{"sphere": {}, "material": {"specular": [1, 1, 1], "shininess": 20}, "image": {"width": 32, "height": 32, "term": "diffuse"}}' >"$TMP/d.json"
printf '{"sphere": {}, "material": {"specular": [1, 1, 1], "shininess": 20}, "image": {"width": 32, "height": 32}}' >"$TMP/a.json"
c1=$(curl -s -o "$TMP/d.png" -w '%{http_code} %{content_type}' -H "$J" --data-binary @"$TMP/d.json" "$URL/v1/render")
c2=$(curl -s -o "$TMP/a.png" -w '%{http_code}' -H "$J" --data-binary @"$TMP/a.json" "$URL/v1/render")
if [ "$c1" = "200 image/png" ] && [ "$c2" = 200 ] && ! cmp -s "$TMP/d.png" "$TMP/a.png"; then ok "term diffuse: a PNG that differs from the full render"; else fail "term diffuse: $c1 / $c2"; fi

# the cache and the ETag tell a PNG from an EXR of one scene (16 bits both:
# the same core scene), and a term image from the full one
printf '{"sphere": {}, "image": {"width": 16, "height": 16, "bit_depth": 16}}' >"$TMP/p16.json"
printf '{"sphere": {}, "image": {"width": 16, "height": 16, "format": "exr"}}' >"$TMP/e16.json"
printf '{"sphere": {}, "image": {"width": 16, "height": 16, "bit_depth": 16, "term": "all"}}' >"$TMP/p16all.json"
printf '{"sphere": {}, "material": {"ambient": [0, 0, 0]}, "image": {"width": 16, "height": 16, "term": "diffuse"}}' >"$TMP/dif.json"
printf '{"sphere": {}, "material": {"ambient": [0, 0, 0]}, "image": {"width": 16, "height": 16}}' >"$TMP/all.json"
for f in p16 e16 p16 e16 p16all dif all; do
    curl -s -D "$TMP/$f.h" -o "$TMP/$f.out" -H "$J" --data-binary @"$TMP/$f.json" "$URL/v1/render"
done
tag() { sed -n 's/^[Ee][Tt]ag: *//p' "$TMP/$1.h" | tr -d '\r'; }
ctype() { sed -n 's/^[Cc]ontent-[Tt]ype: *//p' "$TMP/$1.h" | tr -d '\r'; }
if [ "$(ctype p16)" = image/png ] && [ "$(ctype e16)" = image/x-exr ] && [ -n "$(tag p16)" ] &&
    [ "$(tag p16)" != "$(tag e16)" ]; then
    ok "a PNG and an EXR of one scene have their own ETags and types, the second time too (cache)"
else
    fail "PNG vs EXR: $(ctype p16) $(tag p16) / $(ctype e16) $(tag e16)"
fi
[ "$(tag p16)" = "$(tag p16all)" ] && ok "term all spelled out shares the default's ETag" ||
    fail "term all: $(tag p16) vs $(tag p16all)"
[ "$(tag dif)" != "$(tag all)" ] && ok "a term image has its own ETag (even where its pixels may equal I's)" ||
    fail "term diffuse and all share ETag $(tag dif)"

# the new 422s, with their pointers
check422() { # $1 body, $2 pointer
    out=$(curl -s -w ' %{http_code}' -H "$J" --data-binary "$1" "$URL/v1/render")
    case "$out" in
        *"\"pointer\":\"$2\""*" 422") ok "422 at $2: $1" ;;
        *) fail "$1: expected 422 at $2, got $out" ;;
    esac
}
check422 '{"sphere": {}, "image": {"format": "exr", "encoding": "srgb"}}' /image/encoding
check422 '{"sphere": {}, "image": {"format": "exr", "bit_depth": 8}}' /image/bit_depth
check422 '{"sphere": {}, "image": {"bit_depth": 32}}' /image/bit_depth
check422 '{"sphere": {}, "image": {"format": "tiff"}}' /image/format
check422 '{"sphere": {}, "image": {"term": "spec"}}' /image/term
stop_daemon || fail "daemon stops cleanly"
finish
