#!/bin/sh
# daemon_cache.sh -- contract 1.1's caching over HTTP: the strong ETag of the
# normalized scene, If-None-Match and 304, GET and HEAD ?scene= (the POST's
# bytes), 400 for a missing or bad scene, 414 past --max-url (just under and
# just over), the response cache (Server-Timing, /metrics, --cache-bytes 0),
# and the cache under concurrent mixed load against a cache-off daemon.
. tests/lib.sh
J='Content-Type: application/json'

b64url() { printf '%s' "$1" | base64 -w0 | tr '+/' '-_' | tr -d '='; }
hdr() { sed -n "s/^$1: *//Ip" "$2" | tr -d '\r' | head -n1; }

MIN='{"sphere": {}, "image": {"width": 24, "height": 16}}'
FULL='{"sphere": {"center": [0, 0, 0], "radius": 1.0},
 "material": {"ambient": [0.2, 0.2, 0.2], "diffuse": [0.8, 0.8, 0.8], "specular": [0, 0, 0], "shininess": 0, "emission": [0, 0, 0]},
 "lights": [{"type": "ambient", "color": [0.2, 0.2, 0.2]},
            {"type": "directional", "direction": [0, 0, -4], "ambient": [0, 0, 0], "diffuse": [1, 1, 1], "specular": [1, 1, 1]}],
 "camera": {"projection": "perspective", "eye": [0, 0, 4], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 45, "view_height": 2.5},
 "model": {"specular": "phong", "local_viewer": true},
 "image": {"width": 24, "height": 16.0, "background": [0, 0, 0], "samples": 1, "bit_depth": 8, "encoding": "linear", "alpha": false, "region": [0, 0, 24, 16]}}'

start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }

# -- ETag: the normalized scene
curl -s -D "$TMP/h1" -o "$TMP/min.png" -H "$J" --data-binary "$MIN" "$URL/v1/render"
curl -s -D "$TMP/h2" -o "$TMP/full.png" -H "$J" --data-binary "$FULL" "$URL/v1/render"
T1=$(hdr ETag "$TMP/h1"); T2=$(hdr ETag "$TMP/h2")
case "$T1" in \"[0-9a-f]*\") [ ${#T1} -eq 34 ] && ok "a render carries a strong ETag $T1" || fail "ETag '$T1'" ;;
              *) fail "no strong ETag on a render: '$T1'" ;; esac
[ -n "$T1" ] && [ "$T1" = "$T2" ] && cmp -s "$TMP/min.png" "$TMP/full.png" \
    && ok "the minimal scene and the same scene spelled out in full share the ETag and the bytes" \
    || fail "minimal '$T1' and spelled-out '$T2' differ"
curl -s -D "$TMP/h3" -o /dev/null -H "$J" --data-binary '{"sphere": {}, "image": {"width": 24, "height": 16, "samples": 2}}' "$URL/v1/render"
T3=$(hdr ETag "$TMP/h3")
[ -n "$T3" ] && [ "$T3" != "$T1" ] && ok "a changed member changes the ETag" || fail "samples 2 kept the ETag '$T3'"
grep -qi '^Cache-Control' "$TMP/h1" && fail "a POST's 200 carries Cache-Control" || ok "a POST's 200 has no Cache-Control"

# -- GET ?scene= and HEAD: the POST's bytes
Q=$(b64url "$MIN")
curl -s -D "$TMP/g1" -o "$TMP/get.png" "$URL/v1/render?scene=$Q"
cmp -s "$TMP/get.png" "$TMP/min.png" && [ "$(hdr ETag "$TMP/g1")" = "$T1" ] \
    && ok "GET /v1/render?scene= gives the POST's bytes and ETag" || fail "GET differs from POST"
[ "$(hdr Content-Type "$TMP/g1")" = image/png ] && ok "GET answers image/png" || fail "GET type $(hdr Content-Type "$TMP/g1")"
cc=$(hdr Cache-Control "$TMP/g1")
[ "$cc" = "public, max-age=86400" ] && ok "a GET's 200 carries Cache-Control: $cc" || fail "GET Cache-Control '$cc'"
curl -s -D "$TMP/g2" -o /dev/null "$URL/v1/render?scene=$Q=="
[ "$(hdr ETag "$TMP/g2")" = "$T1" ] && ok "padding is optional (the padded form is the same resource)" || fail "padded scene"
curl -s -I "$URL/v1/render?scene=$Q" >"$TMP/head"
[ "$(head -n1 "$TMP/head" | cut -d' ' -f2)" = 200 ] && [ "$(hdr Content-Length "$TMP/head")" = "$(wc -c <"$TMP/min.png" | tr -d ' ')" ] \
    && [ "$(hdr ETag "$TMP/head")" = "$T1" ] \
    && ok "HEAD ?scene=: 200, the GET's Content-Length and ETag" || fail "HEAD: $(tr -d '\r' <"$TMP/head" | head -n 8)"
PTS='{"sphere": {}, "points": [[0, 0, 1], [0.6, 0.8, 0]], "terms": true}'
curl -s -o "$TMP/ip.json" -H "$J" --data-binary "$PTS" "$URL/v1/intensities"
curl -s -D "$TMP/ig" -o "$TMP/ig.json" "$URL/v1/intensities?scene=$(b64url "$PTS")"
cmp -s "$TMP/ip.json" "$TMP/ig.json" && [ "$(hdr Content-Type "$TMP/ig")" = application/json ] \
    && ok "GET /v1/intensities?scene= gives the POST's bytes" || fail "intensities GET differs"

# -- If-None-Match: 304, no body, no Content-Length, with the ETag
inm() { # NAME WANT-STATUS IF-NONE-MATCH CURL-ARGS...
    name=$1; want=$2; v=$3; shift 3
    rm -f "$TMP/c.body" # curl writes no file when there is no body
    code=$(curl -s -D "$TMP/c.hdr" -o "$TMP/c.body" -w '%{http_code}' -H "If-None-Match: $v" "$@")
    if [ "$code" != "$want" ]; then fail "$name: $code, want $want"; return; fi
    case " $* " in *" -I "*) rm -f "$TMP/c.body" ;; esac # curl -I writes the headers there
    if [ "$want" = 304 ]; then
        if [ -s "$TMP/c.body" ] || grep -qi '^Content-Length' "$TMP/c.hdr" || [ "$(hdr ETag "$TMP/c.hdr")" != "$T1" ]; then
            fail "$name: 304 with a body, a Content-Length or without the ETag: $(tr -d '\r' <"$TMP/c.hdr" | tr '\n' '|')"
            return
        fi
    fi
    ok "$name: $want"
}
inm "GET with the tag" 304 "$T1" "$URL/v1/render?scene=$Q"
inm "GET with the weak form of the tag" 304 "W/$T1" "$URL/v1/render?scene=$Q"
inm "GET with the tag in a list" 304 "\"x\", $T1" "$URL/v1/render?scene=$Q"
inm "GET with *" 304 "*" "$URL/v1/render?scene=$Q"
inm "HEAD with the tag" 304 "$T1" -I "$URL/v1/render?scene=$Q"
inm "POST of the spelled-out scene with the tag" 304 "$T1" -H "$J" --data-binary "$FULL" "$URL/v1/render"
inm "GET with another tag" 200 '"00000000000000000000000000000000"' "$URL/v1/render?scene=$Q"
cmp -s "$TMP/c.body" "$TMP/min.png" && ok "... and its 200 is the render" || fail "200 after a non-matching tag differs"
grep -qi '^Cache-Control: public, max-age=86400' "$TMP/c.hdr" && ok "a 304 to a GET repeats Cache-Control" || true
inm "GET of another scene with the first one's tag" 200 "$T1" "$URL/v1/render?scene=$(b64url '{"sphere": {"radius": 2}}')"
code=$(curl -s -o /dev/null -w '%{http_code}' -H "If-None-Match: *" "$URL/v1/render?scene=$(b64url '{"sphere": {"radius": 0}}')")
[ "$code" = 422 ] && ok "If-None-Match: * on an invalid scene is its 422" || fail "* on an invalid scene: $code"

# -- a missing or bad scene: 400 problem
bad() { # NAME WANT QUERY [POINTER]
    code=$(curl -s -o "$TMP/b.body" -w '%{http_code} %{content_type}' "$URL/v1/render$3")
    if [ "$code" = "$2 application/problem+json" ] && python3 - "$TMP/b.body" "$2" "${4:-}" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
assert p["status"] == int(sys.argv[2]) and p["pointer"] == sys.argv[3] and p["detail"], p
PY
    then ok "$1: $2 problem+json at '${4:-}'"; else fail "$1: '$code' $(head -c 300 "$TMP/b.body")"; fi
}
bad "GET without a query" 400 ""
bad "GET without scene" 400 "?x=1"
bad "GET with an empty scene" 400 "?scene="
bad "GET with standard base64 (+ and /)" 400 "?scene=$(printf '{"sphere":{"radius":1.5}}>>' | base64 -w0)"
bad "GET with a scene of 4n+1 characters" 400 "?scene=$Q"A
bad "GET with scene twice" 400 "?scene=$Q&scene=$Q"
bad "GET with an extra parameter" 400 "?scene=$Q&v=2"
bad "GET whose scene is not JSON" 400 "?scene=$(b64url 'not json')"
bad "GET whose scene breaks the contract" 422 "?scene=$(b64url '{"sphere": {"radius": -1}}')" /sphere/radius

# -- 414: the request-target's bytes against --max-url (16 KiB by default)
url_of() { # TOTAL-LENGTH: a valid render URL of exactly that many bytes
    python3 - "$1" <<'PY'
import base64, sys
total = int(sys.argv[1]); prefix = "/v1/render?scene="
n = total - len(prefix)
tail = ""
if n % 4 == 1:  # no base64url has 4k+1 characters: end with an empty parameter
    n -= 1; tail = "&"
k = n // 4 * 3 + {0: 0, 2: 1, 3: 2}[n % 4]
js = b'{"sphere":{},"image":{"width":8,"height":8}}'
js = js + b" " * (k - len(js))
print(prefix + base64.urlsafe_b64encode(js).rstrip(b"=").decode() + tail)
PY
}
for spec in "16384 200" "16385 414" "16383 200" "20000 414" "40000 414"; do
    set -- $spec
    u=$(url_of "$1")
    [ ${#u} -eq "$1" ] || { fail "url_of $1 made ${#u} bytes"; continue; }
    code=$(curl -s -o "$TMP/u.body" -w '%{http_code} %{content_type}' "$URL$u")
    case "$2" in
        200) [ "$code" = "200 image/png" ] && ok "a URL of $1 bytes is served" || fail "URL of $1 bytes: $code $(head -c 200 "$TMP/u.body")" ;;
        414) [ "$code" = "414 application/problem+json" ] && grep -q '"status":414' "$TMP/u.body" \
                 && ok "a URL of $1 bytes is a 414 problem" || fail "URL of $1 bytes: $code $(head -c 200 "$TMP/u.body")" ;;
    esac
done
code=$(curl -s -o /dev/null -w '%{http_code}' "$URL/healthz?$(head -c 17000 /dev/zero | tr '\0' a)")
[ "$code" = 414 ] && ok "any path with a URL over the limit is 414" || fail "long /healthz URL: $code"

# -- the response cache: hit, metrics
curl -s -D "$TMP/k1" -o "$TMP/k1.png" "$URL/v1/render?scene=$(b64url '{"sphere": {"radius": 0.7}, "image": {"width": 20, "height": 20}}')"
curl -s -D "$TMP/k2" -o "$TMP/k2.png" -H "$J" --data-binary '{"image": {"height": 20, "width": 20}, "sphere": {"radius": 7e-1}}' "$URL/v1/render"
st1=$(hdr Server-Timing "$TMP/k1"); st2=$(hdr Server-Timing "$TMP/k2")
case "$st1" in *'cache;desc="miss"'*) ok "a new scene is a cache miss ($st1)" ;; *) fail "first Server-Timing: $st1" ;; esac
case "$st2" in *'cache;desc="hit"'*) ok "the same scene again, spelled otherwise, is a hit ($st2)" ;; *) fail "second Server-Timing: $st2" ;; esac
cmp -s "$TMP/k1.png" "$TMP/k2.png" && ok "the hit is the miss's bytes" || fail "hit bytes differ"
case "$st2" in *shade*) fail "a hit reports shading" ;; *) ok "a hit costs no shading" ;; esac
curl -s "$URL/metrics" >"$TMP/m"
h=$(sed -n 's/^phongd_cache_hits_total \([0-9]*\)$/\1/p' "$TMP/m")
m=$(sed -n 's/^phongd_cache_misses_total \([0-9]*\)$/\1/p' "$TMP/m")
b=$(sed -n 's/^phongd_cache_bytes \([0-9]*\)$/\1/p' "$TMP/m")
[ -n "$h" ] && [ "$h" -ge 1 ] && [ -n "$m" ] && [ "$m" -ge 4 ] && [ -n "$b" ] && [ "$b" -gt 0 ] \
    && ok "/metrics: $h cache hits, $m misses, $b bytes" || fail "/metrics cache series: hits '$h' misses '$m' bytes '$b'"
grep -q '^phongd_requests_total{endpoint="render",code="304"} [1-9]' "$TMP/m" && ok "/metrics counts the 304s" || fail "no 304 in /metrics"
grep -q '^phongd_requests_total{endpoint="other",code="414"} [1-9]\|^phongd_requests_total{endpoint="render",code="414"} [1-9]' "$TMP/m" \
    && ok "/metrics counts the 414s" || fail "no 414 in /metrics"
stop_daemon || fail "daemon exits cleanly"

# -- pairs that differ in one output member only: different ETags, and the
# second of each pair is its own answer, not the cache's copy of the first
# (a cache key without the format served a PNG for an EXR). Each answer is
# compared with the one-shot render of its scene. The material has every
# term; the last pair has the default one, where emission and specular are
# both 0 and only the term tells the two apart.
start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }
n=0
while IFS='|' read -r mat a b; do
    [ -n "$a" ] || continue
    n=$((n + 1))
    for side in a b; do
        [ $side = a ] && m=$a || m=$b
        printf '{"sphere": {}, %s"image": {"width": 8, "height": 8, %s}}' "$mat" "$m" >"$TMP/p$side.json"
        curl -s -D "$TMP/p$side.hdr" -o "$TMP/p$side.out" -H "$J" --data-binary @"$TMP/p$side.json" "$URL/v1/render"
        "$PHONGD" render "$TMP/p$side.json" -o "$TMP/p$side.ref" 2>/dev/null
    done
    ta=$(hdr ETag "$TMP/pa.hdr"); tb=$(hdr ETag "$TMP/pb.hdr")
    [ -n "$ta" ] && [ -n "$tb" ] && [ "$ta" != "$tb" ] && ok "{$a} and {$b}: different ETags" \
        || fail "{$a} and {$b}: ETags '$ta' and '$tb'"
    cmp -s "$TMP/pa.out" "$TMP/pa.ref" && cmp -s "$TMP/pb.out" "$TMP/pb.ref" \
        && ok "{$a} then {$b}: each answer is its own scene's one-shot render" \
        || fail "{$a} then {$b}: an answer is not its scene's render ($(hdr Content-Type "$TMP/pb.hdr"), $(hdr Server-Timing "$TMP/pb.hdr"))"
done <<'PAIRS'
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"format": "png", "bit_depth": 16|"format": "exr", "bit_depth": 16
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"bit_depth": 8|"bit_depth": 16
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"format": "exr", "bit_depth": 16|"format": "exr", "bit_depth": 32
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"term": "all"|"term": "specular"
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"term": "diffuse"|"term": "specular"
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"term": "emission"|"term": "ambient"
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"encoding": "linear"|"encoding": "srgb"
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"alpha": false|"alpha": true
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"region": [0, 0, 8, 8]|"region": [0, 0, 8, 7]
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"region": [0, 0, 4, 4]|"region": [4, 4, 4, 4]
"material": {"specular": [1, 1, 1], "shininess": 8, "emission": [0.1, 0, 0]}, |"samples": 1|"samples": 3
|"term": "emission"|"term": "specular"
PAIRS
[ $n -eq 12 ] && ok "12 pairs tried" || fail "only $n pairs tried"
stop_daemon || fail "daemon exits cleanly"

# -- --cache-bytes 0 (here from the environment) and --max-url
PHONGD_CACHE_BYTES=0 start_daemon --threads 2 --max-url 1024 || { fail "daemon starts"; finish; exit 1; }
curl -s -D "$TMP/n1" -o /dev/null "$URL/v1/render?scene=$Q"
curl -s -D "$TMP/n2" -o /dev/null "$URL/v1/render?scene=$Q"
case "$(hdr Server-Timing "$TMP/n2")" in *cache*) fail "cache off, yet Server-Timing: $(hdr Server-Timing "$TMP/n2")" ;;
    *shade*) ok "PHONGD_CACHE_BYTES=0: the second GET is shaded again, no cache in Server-Timing" ;;
    *) fail "Server-Timing: $(hdr Server-Timing "$TMP/n2")" ;; esac
[ "$(hdr ETag "$TMP/n2")" = "$T1" ] && ok "the ETag does not depend on the cache" || fail "ETag without cache: $(hdr ETag "$TMP/n2")"
curl -s "$URL/metrics" | grep -q '^phongd_cache_hits_total 0$' && ok "cache off: 0 hits in /metrics" || fail "cache off: hits counted"
for spec in "1024 200" "1025 414"; do
    set -- $spec
    u=$(url_of "$1")
    code=$(curl -s -o /dev/null -w '%{http_code}' "$URL$u")
    [ "$code" = "$2" ] && ok "--max-url 1024: a URL of $1 bytes is $2" || fail "--max-url 1024, $1 bytes: $code"
done
stop_daemon || fail "daemon exits cleanly"

# -- concurrent mixed load: a small cache (evicting all the time) against a cache-off daemon
"$PHONGD" --port 0 --threads 2 --quiet --cache-bytes 0 >"$TMP/plain.out" 2>&1 &
PLAIN_PID=$!
PLAIN_PORT=$(wait_ready "$TMP/plain.out" "$PLAIN_PID")
start_daemon --threads 4 --quiet --cache-bytes 48K || { fail "daemon starts"; finish; exit 1; }
if [ -n "$PLAIN_PORT" ]; then
    tally timeout 240 "$PY" tests/integration/cache_load.py "$URL" "http://127.0.0.1:$PLAIN_PORT" 120 900 8
else
    fail "the cache-off daemon starts"
fi
kill -TERM "$PLAIN_PID" 2>/dev/null; wait "$PLAIN_PID" 2>/dev/null
curl -s "$URL/metrics" >"$TMP/m"
b=$(sed -n 's/^phongd_cache_bytes \([0-9]*\)$/\1/p' "$TMP/m")
[ -n "$b" ] && [ "$b" -le 49152 ] && ok "the cache held at most its 48 KiB ($b bytes)" || fail "cache bytes '$b' over 48 KiB"
stop_daemon || fail "daemon exits cleanly"
finish
