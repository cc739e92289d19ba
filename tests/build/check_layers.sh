#!/bin/sh
# The layering rule (tools/check-layers): the tree passes it, and each kind of
# violation planted in a copy of the tree is caught and named.
. tests/lib.sh
CHK=tools/check-layers
out=$($PY "$CHK" . 2>&1); rc=$?
if [ "$rc" -eq 0 ]; then ok "the tree keeps its layers ($out)"
else fail "the tree keeps its layers: $out"; fi

# plant LABEL FILE LINE EXPECT: a copy of the tree with LINE added to FILE
# must fail the check, naming FILE and EXPECT.
plant() {
    label=$1 file=$2 line=$3 expect=$4
    rm -rf "$TMP/t"; mkdir -p "$TMP/t"
    cp -r src include tools "$TMP/t/"
    mkdir -p "$(dirname "$TMP/t/$file")"
    printf '%s\n' "$line" >>"$TMP/t/$file"
    out=$($PY "$CHK" "$TMP/t" 2>&1); rc=$?
    if [ "$rc" -ne 0 ] && printf '%s' "$out" | grep -q "^$file:.*$expect"; then
        ok "planted: $label is caught"
    else
        fail "planted: $label is caught (exit $rc): $out"
    fi
}
plant "the core includes the service" src/core/phong.c '#include "service/handler.h"' 'service layer'
plant "the core includes the scene layer" src/core/phong_points.c '#include "scene.h"' 'scene layer'
plant "the core includes libpng" src/core/phong.c '#include <png.h>' 'core layer may use'
plant "the scene layer includes the service" src/scene/scene.c '#include "service/config.h"' 'service layer'
plant "the scene layer includes the output layer" src/scene/scene.c '#include "output/pngout.h"' 'output layer'
plant "the output layer includes libmicrohttpd" src/output/pngout.c '#include <microhttpd.h>' 'output layer may use'
plant "the output layer includes the service" src/output/intensities.c '#include "service/metrics.h"' 'service layer'
plant "the core starts a thread" src/core/phong.c 'static void *f(void *a) { pthread_t t; pthread_create(&t, NULL, f, a); return a; }' 'pthread_create in the core layer'
plant "the core asks for the CPU count" src/core/phong_points.c 'static long ncpu(void) { return sysconf(_SC_NPROCESSORS_ONLN); }' 'sysconf in the core layer'
plant "a tool includes an internal header" tools/tiles/tiles.c '#include "util/alloc.h"' 'public headers'
plant "an include that names no layer" src/service/http.c '#include "pngout.h"' 'does not name its layer'
plant "a folder in no layer" src/misc/x.c '#include <stdio.h>' 'in no layer'
plant "a private header in include/" include/http.h '#include <stdio.h>' 'only the public headers'
finish
