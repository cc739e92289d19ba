#!/bin/sh
# bytes.sh -- the bytes of the files phongd writes, pinned: what golden.sh
# does not see. golden.sh hashes the pixels (so a refactor may change the
# compression); this suite hashes the whole PNG and EXR files of the examples
# and the bench scenes (8- and 16-bit PNG, RGBA, a region, EXR half and float,
# a large image split into parts, one and several threads), and holds them to
# tests/golden/bytes.txt. The ETag of an answer is a hash of the scene and of
# the encoders' revisions (PNGOUT_REVISION, EXROUT_REVISION: api/CHOICES.md
# 30), not of the bytes, so bytes that change under the same revision would
# let a cache (phongd's, nginx's, a browser's) serve one file for another's
# tag. Hence:
#   - same revision as recorded: every file must be byte for byte the same;
#   - another revision: the record is old, make it again on purpose:
#       RECORD=1 sh tests/golden/bytes.sh   (writes tests/golden/bytes.txt)
. tests/lib.sh
P=${PHONG:-$PHONGD}
REC=tests/golden/bytes.txt
rev() { sed -n "s/^#define $1 \"\([^\"]*\)\".*/\1/p" "$2"; }
PNG_REV=$(rev PNGOUT_REVISION src/output/pngout.h)
EXR_REV=$(rev EXROUT_REVISION src/output/exr.h)
[ -n "$PNG_REV" ] && [ -n "$EXR_REV" ] || { fail "the encoders' revisions are found in their headers"; finish; exit 1; }

# variant FILE NAME JSON-EDIT: a scene made from FILE by a Python expression on d["image"]
variant() {
    python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); im=d.setdefault("image",{}); exec(sys.argv[2]); print(json.dumps(d))' "$1" "$2" >"$TMP/v.json"
}
# one NAME SCENE EXT [ARGS]: renders SCENE and prints "NAME sha256"
one() {
    "$P" render "$2" -o "$TMP/out.$3" $4 2>"$TMP/err" || { echo "$1 FAILED"; cat "$TMP/err" >&2; return; }
    printf '%s %s\n' "$1" "$(sha256sum <"$TMP/out.$3" | cut -d' ' -f1)"
}
cases() {
    for f in examples/*.json bench/scenes/*.json; do
        case "$f" in *intensities*) continue ;; esac
        one "png:$f" "$f" png
    done
    for f in bench/scenes/2-eight-lights.json bench/scenes/8-alpha.json; do
        variant "$f" 'im.update(width=300, height=200, region=[7, 5, 211, 190])'
        one "png:$f@300x200+region" "$TMP/v.json" png
        for depth in 16 32; do
            variant "$f" "im.update(width=257, height=131, format='exr', bit_depth=$depth)"
            one "exr$depth:$f@257x131" "$TMP/v.json" exr
        done
    done
    # large enough to be cut into parts and chunks compressed by several threads
    for t in 1 2; do
        variant bench/scenes/5-16bit.json 'im.update(width=1536, height=1024)'
        one "png:5-16bit@1536x1024,threads=$t" "$TMP/v.json" png "--threads $t"
        variant bench/scenes/1-default-point.json 'im.update(width=1536, height=1024, format="exr", bit_depth=32)'
        one "exr32:1-default-point@1536x1024,threads=$t" "$TMP/v.json" exr "--threads $t"
    done
}

if [ "${RECORD:-}" = 1 ]; then
    {
        echo "# The bytes of phongd's files, by tests/golden/bytes.sh (RECORD=1 sh tests/golden/bytes.sh)."
        echo "# A line: case sha256. The revisions the bytes belong to:"
        echo "revision png $PNG_REV"
        echo "revision exr $EXR_REV"
        cases
    } >"$REC.tmp" && mv "$REC.tmp" "$REC"
    grep -q FAILED "$REC" && fail "every case rendered while recording" || ok "recorded $(grep -c '^[pe]' "$REC") files in $REC"
    finish; exit
fi

[ -f "$REC" ] || { fail "$REC exists (RECORD=1 sh tests/golden/bytes.sh)"; finish; exit 1; }
cases >"$TMP/now.txt"
rec_png=$(sed -n 's/^revision png //p' "$REC"); rec_exr=$(sed -n 's/^revision exr //p' "$REC")
n=0
while read -r name want; do
    case "$name" in '#'*|revision) continue ;; esac
    n=$((n + 1))
    case "$name" in png:*) fmt=png; cur=$PNG_REV; was=$rec_png; macro=PNGOUT_REVISION ;;
                    *) fmt=exr; cur=$EXR_REV; was=$rec_exr; macro=EXROUT_REVISION ;; esac
    got=$(awk -v k="$name" '$1 == k {print $2}' "$TMP/now.txt")
    if [ "$cur" != "$was" ]; then
        fail "$name: $macro is $cur, the record is of $was: make the record again (RECORD=1 sh tests/golden/bytes.sh)"
    elif [ "$got" = "$want" ]; then
        ok "$name: the same bytes"
    else
        fail "$name: the bytes changed (${got:-nothing}, recorded $want) but $macro did not: bump it, so that the ETag changes with the bytes, and make the record again"
    fi
done <"$REC"
[ "$n" -ge 20 ] && ok "the byte record has its $n files" || fail "the byte record has at least 20 files (got $n)"
finish
