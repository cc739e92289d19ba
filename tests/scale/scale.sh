#!/bin/sh
# tests/scale/scale.sh -- phongd beyond one machine: two replicas behind a real
# nginx running deploy/nginx.conf, on 127.0.0.1 with ports picked at runtime.
#
#   1. 200 mixed requests (renders of several sizes/depths, intensities, every
#      kind of error, probes, bodies at and over --max-body) through nginx,
#      each answer equal to the direct answer of one replica (bytes for PNG and
#      JSON, status + pointer for errors); both replicas served, by /metrics.
#   2. a 4096 x 4096 scene as 64 tiles through nginx with `phongd tiles`,
#      equal pixel for pixel to the one-shot full render; 16-bit RGBA with
#      ragged edge tiles, a region, the tile client's own retries, a failing tile.
#   0. GET ?scene= cached by nginx: the second GET is a HIT with the same bytes
#   3. one replica SIGKILLed in the middle of a run of renders, then (after it
#      is restarted) the other SIGTERMed: no request fails (nginx retries),
#      and the drained replica exits 0.
# Run alone with `make test-scale` (or `make test T=scale`). SEED=n reproduces
# the request mix.
. tests/lib.sh
B=${B:-build}; export B  # scale.py keeps mismatching bodies under $B/test-logs
HERE=tests/scale
PNGSAME=$B/tests/scale/pngsame
NGINX_CONF=${NGINX_CONF:-deploy/nginx.conf}  # another config can be tried the same way
A_PID=""; B_PID=""; NGINX_PID=""; FLAKY_PID=""

cleanup() {
    for p in $A_PID $B_PID $FLAKY_PID; do kill -TERM "$p" 2>/dev/null; done
    [ -n "$NGINX_PID" ] && kill -QUIT "$NGINX_PID" 2>/dev/null
    i=0
    while [ $i -lt 50 ]; do
        alive=""
        for p in $A_PID $B_PID $FLAKY_PID $NGINX_PID; do kill -0 "$p" 2>/dev/null && alive=1; done
        [ -z "$alive" ] && break
        sleep 0.1; i=$((i + 1))
    done
    for p in $A_PID $B_PID $FLAKY_PID $NGINX_PID; do kill -KILL "$p" 2>/dev/null; done
    rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 1' INT TERM HUP
# only this run's mismatching bodies (scale.py keeps both of any 200 that differs)
rm -rf "$B/test-logs/scale-mismatch"


now() { date +%s.%N; }
since() { echo "$1" | awk -v t="$(now)" '{printf "%.2f", t - $1}'; }

# start_replica NAME [PORT]: NAME_PID and NAME_PORT (NAME is A or B).
# --cache-bytes 0: every answer is rendered, so that a replica's answer
# compared with the other's, or through nginx with a direct one, is two
# renders and not a render and the response cache's copy of it (nginx's own
# cache of GET ?scene= is tested in phase 0).
start_replica() {
    name=$1; port=${2:-0}
    "$PHONGD" --port "$port" --quiet --cache-bytes 0 >"$TMP/$name.out" 2>>"$TMP/$name.err" &
    pid=$!
    rport=$(wait_ready "$TMP/$name.out" "$pid")
    eval "${name}_PID=$pid ${name}_PORT=$rport"
    if [ -z "$rport" ]; then
        echo "start_replica $name: no ready line"; cat "$TMP/$name.out" "$TMP/$name.err"
        return 1
    fi
}

# wait_exit PID SECONDS: waits (bounded) for a child to exit; its status in
# WAIT_ST, or "timeout". (Not in $(...): a subshell cannot wait for our children.)
wait_exit() {
    i=0
    while kill -0 "$1" 2>/dev/null && [ $i -lt $(($2 * 10)) ]; do sleep 0.1; i=$((i + 1)); done
    if kill -0 "$1" 2>/dev/null; then WAIT_ST=timeout; return; fi
    wait "$1"; WAIT_ST=$?
}

PHASE_T=$(now)
phase() { echo "# phase '$1' took $(since "$PHASE_T") s"; PHASE_T=$(now); }

. tests/scale/nginxlib

for tool in nginx $PY curl; do
    command -v $tool >/dev/null 2>&1 || { fail "$tool is not installed (deps.txt: make deps)"; finish; exit; }
done
[ -x "$PNGSAME" ] || { fail "$PNGSAME is missing (make $PNGSAME)"; finish; exit; }

start_replica A || { fail "replica A did not start"; finish; exit; }
start_replica B || { fail "replica B did not start"; finish; exit; }
A_URL=http://127.0.0.1:$A_PORT
B_URL=http://127.0.0.1:$B_PORT

# nginx: deploy/nginx.conf with the ports and paths of this run
if start_nginx "$NGINX_CONF" "127.0.0.1:$A_PORT" "127.0.0.1:$B_PORT" && curl -fsS -o /dev/null "$LB/healthz"; then
    [ "$NGINX_T" = 0 ] && ok "$NGINX_CONF passes nginx -t" || { fail "$NGINX_CONF fails nginx -t"; cat "$NGX/nginx-t.out"; }
else
    fail "nginx did not start in front of the replicas"; cat "$NGX/error.log" "$NGX/stdout" 2>/dev/null
    finish; exit
fi
echo "# replicas on ports $A_PORT and $B_PORT, nginx $(nginx -v 2>&1 | sed 's/.*\///') on $LB_PORT"

body=$(curl -sS "$LB/healthz")
[ "$body" = ok ] && ok "/healthz passes through nginx" || fail "/healthz via nginx answered '$body'"
code=$(curl -sS -o /dev/null -w '%{http_code}' "$LB/readyz")
[ "$code" = 200 ] && ok "/readyz passes through nginx" || fail "/readyz via nginx answered $code"

phase "start two replicas and nginx"

# ---- 0. nginx's cache of GET ?scene= ----------------------------------------
# The second GET of a scene is nginx's (X-Cache-Status: HIT), with the bytes
# and ETag a replica sends; HEAD and If-None-Match are answered from it too; a
# POST is never cached; a URL of phongd's --max-url gets through nginx.
b64url() { printf '%s' "$1" | base64 -w0 | tr '+/' '-_' | tr -d '='; }
xcs() { sed -n 's/^[Xx]-[Cc]ache-[Ss]tatus: *//p' "$1" | tr -d '\r'; }
etag() { sed -n 's/^[Ee][Tt][Aa][Gg]: *//p' "$1" | tr -d '\r'; }
SC="{\"sphere\": {\"radius\": 1.25}, \"image\": {\"width\": 48, \"height\": 32}, \"material\": {\"shininess\": 7}}"
GU="/v1/render?scene=$(b64url "$SC")"
curl -sS -D "$TMP/c1.h" -o "$TMP/c1.png" "$LB$GU"
curl -sS -D "$TMP/c2.h" -o "$TMP/c2.png" "$LB$GU"
curl -sS -D "$TMP/cd.h" -o "$TMP/cd.png" "$A_URL$GU"
if [ "$(xcs "$TMP/c1.h")" = MISS ] && [ "$(xcs "$TMP/c2.h")" = HIT ]; then
    ok "the first GET of a scene is a MISS in nginx's cache, the second a HIT"
else
    fail "X-Cache-Status: first '$(xcs "$TMP/c1.h")', second '$(xcs "$TMP/c2.h")'"
fi
cmp -s "$TMP/c1.png" "$TMP/c2.png" && cmp -s "$TMP/c2.png" "$TMP/cd.png" \
    && [ -n "$(etag "$TMP/c2.h")" ] && [ "$(etag "$TMP/c2.h")" = "$(etag "$TMP/cd.h")" ] \
    && ok "the HIT has the bytes and the ETag a replica sends directly" \
    || fail "the cached answer differs from the replica's ($(wc -c <"$TMP/c2.png") vs $(wc -c <"$TMP/cd.png") bytes, ETag '$(etag "$TMP/c2.h")' vs '$(etag "$TMP/cd.h")')"
code=$(curl -sS -o /dev/null -D "$TMP/c3.h" -w '%{http_code}' -H "If-None-Match: $(etag "$TMP/c1.h")" "$LB$GU")
[ "$code" = 304 ] && [ "$(xcs "$TMP/c3.h")" = HIT ] && ok "If-None-Match through nginx: 304 from its cache" \
    || fail "If-None-Match through nginx: $code, X-Cache-Status '$(xcs "$TMP/c3.h")'"
curl -sS -I "$LB$GU" >"$TMP/c4.h"
[ "$(xcs "$TMP/c4.h")" = HIT ] && grep -qi "^content-length: $(wc -c <"$TMP/c1.png" | tr -d ' ')" "$TMP/c4.h" \
    && ok "HEAD is answered from nginx's cache, with the GET's Content-Length" || fail "HEAD through nginx: $(tr -d '\r' <"$TMP/c4.h" | tr '\n' '|')"
for k in 1 2; do
    curl -sS -D "$TMP/p$k.h" -o "$TMP/p$k.png" -H 'Content-Type: application/json' --data-binary "$SC" "$LB/v1/render"
done
cmp -s "$TMP/p2.png" "$TMP/c1.png" && [ "$(xcs "$TMP/p2.h")" != HIT ] && [ "$(etag "$TMP/p2.h")" = "$(etag "$TMP/c1.h")" ] \
    && ok "a POST of the same scene is not answered from nginx's cache, and has the GET's bytes and ETag" \
    || fail "POST through nginx: X-Cache-Status '$(xcs "$TMP/p2.h")', ETag '$(etag "$TMP/p2.h")'"
curl -sS -D "$TMP/i1.h" -o "$TMP/i1.json" "$LB/v1/intensities?scene=$(b64url '{"sphere": {}, "points": [[0, 0, 1]]}')"
curl -sS -D "$TMP/i2.h" -o "$TMP/i2.json" "$LB/v1/intensities?scene=$(b64url '{"sphere": {}, "points": [[0, 0, 1]]}')"
[ "$(xcs "$TMP/i2.h")" = HIT ] && cmp -s "$TMP/i1.json" "$TMP/i2.json" && ok "GET /v1/intensities?scene= is cached too" \
    || fail "intensities through nginx: X-Cache-Status '$(xcs "$TMP/i2.h")'"
LONG=$($PY -c '
import base64, sys
js = b"{\"sphere\":{},\"image\":{\"width\":8,\"height\":8}}"
n = 16384 - len("/v1/render?scene=")
js += b" " * (n // 4 * 3 + {0: 0, 2: 1, 3: 2}[n % 4] - len(js))
print("/v1/render?scene=" + base64.urlsafe_b64encode(js).rstrip(b"=").decode())')
for k in 1 2; do code=$(curl -sS -o /dev/null -D "$TMP/l$k.h" -w '%{http_code}' "$LB$LONG"); done
[ ${#LONG} = 16384 ] && [ "$code" = 200 ] && [ "$(xcs "$TMP/l2.h")" = HIT ] \
    && ok "a URL of 16384 bytes (phongd's --max-url) passes nginx and is cached" \
    || fail "a 16 KiB URL through nginx: ${#LONG} bytes, $code, X-Cache-Status '$(xcs "$TMP/l2.h")'"
code=$(curl -sS -o "$TMP/l3.body" -w '%{http_code} %{content_type}' "$LB${LONG}AAAA")
[ "$code" = "414 application/problem+json" ] && ok "one past it is the replica's 414 problem, through nginx" \
    || fail "16 KiB + 4 through nginx: $code"
phase "nginx's cache of GET ?scene="

# ---- 1. mixed requests ---------------------------------------------------
tally $PY $HERE/scale.py mixed --lb "$LB" --direct "$A_URL" --replica "$A_URL" --replica "$B_URL" --n 200
phase "200 mixed requests"

# ---- 2. tiles --------------------------------------------------------------
# check_tiles NAME SCENE-ARGS -- TILE-ARGS: renders the scene once with the
# one-shot command and as tiles through nginx; both PNGs must be the same.
check_tiles() {
    name=$1; shift
    sargs=""
    while [ "$1" != "--" ]; do sargs="$sargs $1"; shift; done
    shift
    # shellcheck disable=SC2086
    $PY $HERE/scale.py scene $sargs >"$TMP/$name.json"
    t0=$(now)
    if ! "$PHONGD" render "$TMP/$name.json" -o "$TMP/$name-full.png" 2>"$TMP/$name-full.err"; then
        fail "$name: phongd render failed"; cat "$TMP/$name-full.err"; return
    fi
    tfull=$(since "$t0")
    t0=$(now)
    if ! "$PHONGD" tiles "$TMP/$name.json" --url "$LB" -o "$TMP/$name-tiles.png" "$@" 2>"$TMP/$name-tiles.err"; then
        fail "$name: phongd tiles $* failed"; cat "$TMP/$name-tiles.err"; return
    fi
    ttiles=$(since "$t0")
    echo "# $name: full render $tfull s, tiles $ttiles s: $(tail -n 1 "$TMP/$name-tiles.err" | sed 's/^phongd tiles: //')"
    if res=$("$PNGSAME" "$TMP/$name-full.png" "$TMP/$name-tiles.png"); then
        ok "$name: the stitched image equals the full render ($res)"
    else
        fail "$name: stitched vs full: $res"
    fi
    if [ -x "$B/tools/pngdiff" ]; then
        if "$B/tools/pngdiff" "$TMP/$name-full.png" "$TMP/$name-tiles.png" >"$TMP/pngdiff.out" 2>&1; then
            ok "$name: pngdiff agrees"
        else
            fail "$name: pngdiff: $(head -n 3 "$TMP/pngdiff.out")"
        fi
    fi
}

check_tiles big4096 --width 4096 --height 4096 -- --tile 512 --parallel 8
grep -q ' as 64 tiles of up to 512x512' "$TMP/big4096-tiles.err" && ok "4096x4096 went as 64 tiles of 512x512" \
    || fail "4096x4096 did not go as 64 tiles: $(tail -n 1 "$TMP/big4096-tiles.err")"
rm -f "$TMP"/big4096*.png
phase "4096x4096 as 64 tiles"
check_tiles rgba16 --width 1000 --height 700 --bit-depth 16 --alpha --samples 2 -- --tile 256 --parallel 4
check_tiles region --width 3000 --height 2000 --alpha --region 1100,700,777,555 -- --tile 200

phase "16-bit RGBA and region tiles"

# The tile client's own retries: a flaky front that drops or 503s every 3rd
# request, and one that rejects one tile for good.
FLAKY_PORT_FILE=$TMP/flaky.port
$PY $HERE/scale.py flaky --upstream "$A_URL" --port-file "$FLAKY_PORT_FILE" --fail-every 3 >"$TMP/flaky.log" 2>&1 &
FLAKY_PID=$!
i=0; while [ ! -s "$FLAKY_PORT_FILE" ] && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
FLAKY=http://127.0.0.1:$(cat "$FLAKY_PORT_FILE" 2>/dev/null)
$PY $HERE/scale.py scene --width 600 --height 400 >"$TMP/small.json"
"$PHONGD" render "$TMP/small.json" -o "$TMP/small-full.png"
if "$PHONGD" tiles "$TMP/small.json" --url "$FLAKY" --tile 100 --parallel 4 --retries 3 -o "$TMP/small-tiles.png" 2>"$TMP/small.err"; then
    retried=$(sed -n 's/.* \([0-9]*\) retried.*/\1/p' "$TMP/small.err" | tail -n 1)
    res=$("$PNGSAME" "$TMP/small-full.png" "$TMP/small-tiles.png") && [ "${retried:-0}" -gt 0 ] \
        && ok "tiles retries dropped and 503 tiles ($retried retried) and still stitches exactly" \
        || fail "tiles through a flaky front: retried=${retried:-?}, $res"
    echo "# flaky front: $(tail -n 1 "$TMP/small.err" | sed 's/^phongd tiles: //')"
else
    fail "tiles through a flaky front failed"; tail -n 5 "$TMP/small.err"
fi
kill -TERM $FLAKY_PID 2>/dev/null; wait $FLAKY_PID 2>/dev/null; FLAKY_PID=""
rm -f "$FLAKY_PORT_FILE"
$PY $HERE/scale.py flaky --upstream "$A_URL" --port-file "$FLAKY_PORT_FILE" --reject-x 200 >"$TMP/flaky.log" 2>&1 &
FLAKY_PID=$!
i=0; while [ ! -s "$FLAKY_PORT_FILE" ] && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
FLAKY=http://127.0.0.1:$(cat "$FLAKY_PORT_FILE" 2>/dev/null)
"$PHONGD" tiles "$TMP/small.json" --url "$FLAKY" --tile 100 -o "$TMP/rejected.png" 2>"$TMP/rejected.err"
rc=$?
if [ $rc = 1 ] && [ ! -e "$TMP/rejected.png" ] && ! ls "$TMP"/rejected.png.tmp.* >/dev/null 2>&1 \
    && grep -q 'failed after 1 attempt: HTTP 422' "$TMP/rejected.err" && grep -q '/image/region' "$TMP/rejected.err"; then
    ok "a tile the server rejects (422) is not retried, fails the run (exit 1) and leaves no file"
else
    fail "a rejected tile: exit $rc, file $(ls "$TMP"/rejected.png* 2>/dev/null); $(tail -n 3 "$TMP/rejected.err")"
fi
kill -TERM $FLAKY_PID 2>/dev/null; wait $FLAKY_PID 2>/dev/null; FLAKY_PID=""

printf '{"sphere": {"radius": 1}, "image": {"width": 64, "height": 64, "bit_dept": 16}}' >"$TMP/bad.json"
"$PHONGD" tiles "$TMP/bad.json" --url "$LB" -o "$TMP/bad.png" 2>"$TMP/bad.err"
rc=$?
[ $rc = 2 ] && grep -q '/image/bit_dept' "$TMP/bad.err" && [ ! -e "$TMP/bad.png" ] \
    && ok "tiles rejects an invalid scene before sending anything (exit 2, pointer /image/bit_dept)" \
    || fail "tiles on an invalid scene: exit $rc; $(head -n 3 "$TMP/bad.err")"
dead=$(free_port)
t0=$(now)
"$PHONGD" tiles "$TMP/small.json" --url "http://127.0.0.1:$dead" --retries 2 -o "$TMP/dead.png" 2>"$TMP/dead.err"
rc=$?
[ $rc = 1 ] && [ ! -e "$TMP/dead.png" ] && grep -q 'failed after 3 attempts' "$TMP/dead.err" \
    && ok "tiles against nothing gives up after its retries (exit 1, $(since "$t0") s)" \
    || fail "tiles against a closed port: exit $rc; $(tail -n 2 "$TMP/dead.err")"

phase "tile client retries and failures"

# ---- 3. a replica dies mid-run -------------------------------------------
lines0=$(wc -l <"$NGX/access.log")
tally $PY $HERE/scale.py killrun --lb "$LB" --direct "$A_URL" --pid "$B_PID" --signal KILL --n 100 --after 35
wait_exit "$B_PID" 30; st=$WAIT_ST; B_PID=""
[ "$st" = 137 ] && ok "replica B was SIGKILLed (status 137)" || fail "replica B after SIGKILL: $st"
retried=$(tail -n +$((lines0 + 1)) "$NGX/access.log" | grep -c 'upstream="[^"]*, ')
echo "# nginx sent $retried of the requests to the other replica after a failure;" \
    "'no live upstreams' so far: $(grep -c 'no live upstreams' "$NGX/error.log")"

# Back on the same port; nginx takes it back after fail_timeout.
start_replica B "$B_PORT" || fail "replica B did not restart on port $B_PORT"
# (nginx's fail_timeout is 5 s; the 60 s bound only guards against a hang)
tally $PY $HERE/scale.py served --lb "$LB" --replica "$B_URL" --wait 60
phase "SIGKILL a replica mid-run, restart it"

# The graceful way: SIGTERM drains (readyz 503, in-flight requests finish).
lines0=$(wc -l <"$NGX/access.log")
tally $PY $HERE/scale.py killrun --lb "$LB" --direct "$B_URL" --pid "$A_PID" --signal TERM --n 100 --after 35
wait_exit "$A_PID" 30; st=$WAIT_ST; A_PID=""
[ "$st" = 0 ] && ok "replica A drained and exited 0 after SIGTERM" || fail "replica A after SIGTERM: $st"
retried=$(tail -n +$((lines0 + 1)) "$NGX/access.log" | grep -c 'upstream="[^"]*, ')
echo "# nginx sent $retried of the requests to the other replica after a failure;" \
    "'no live upstreams' so far: $(grep -c 'no live upstreams' "$NGX/error.log")"

phase "SIGTERM a replica mid-run"

# With no replica left, nginx itself answers, in phongd's error format.
kill -TERM "$B_PID" 2>/dev/null; wait_exit "$B_PID" 30; B_PID=""
curl -sS -D "$TMP/none.h" -o "$TMP/none.body" -H 'Content-Type: application/json' \
    --data-binary '{"sphere": {}}' "$LB/v1/render" >/dev/null 2>&1
st=$(sed -n '1s/^HTTP\/[0-9.]* \([0-9]*\).*/\1/p' "$TMP/none.h")
if [ "$st" = 503 ] && grep -qi '^content-type: application/problem+json' "$TMP/none.h" \
    && grep -qi '^retry-after: ' "$TMP/none.h" \
    && $PY -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(d["status"] != 503)' "$TMP/none.body"; then
    ok "with every replica gone nginx answers 503 problem+json with Retry-After"
else
    fail "with every replica gone: HTTP $st, $(tr -d '\r' <"$TMP/none.h" | grep -i -e content-type -e retry-after | tr '\n' ' ')"
fi
if grep -E '\[(alert|emerg|crit)\]' "$NGX/error.log" >"$TMP/ngx-bad" 2>/dev/null; then
    fail "nginx logged alerts: $(head -n 3 "$TMP/ngx-bad")"
else
    ok "nginx logged no alert, crit or emerg"
fi
finish
