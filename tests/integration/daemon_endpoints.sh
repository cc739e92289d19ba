#!/bin/sh
# daemon_endpoints.sh -- every endpoint of a running phongd, driven with curl:
# renders decoded with pngdiff and identical (bytes and pixels) to the one-shot
# `phongd render` of the same scene; intensities identical to `phongd
# intensities` and parsed; HEAD, keep-alive, Content-Length, Server-Timing,
# /metrics counts, the embedded OpenAPI document.
. tests/lib.sh
B=${B:-build}
PNGDIFF=$B/tools/pngdiff
[ -x "$PNGDIFF" ] || { fail "pngdiff not built at $PNGDIFF"; finish; exit 1; }
COREVALUES=$B/tools/corevalues
[ -x "$COREVALUES" ] || { fail "corevalues not built at $COREVALUES"; finish; exit 1; }

# numbers_exact SCENE BODY: every number of the /v1/intensities BODY, read by
# strtod (Python's float() rounds correctly, as strtod does), has the bits of
# the double the core computed (corevalues: phong_shade_points, as hex
# floats, no printer involved), in order; and its text is no longer than the
# first of %.15g/%.16g/%.17g that reads back. Prints the count checked.
# Under `make memcheck` the daemon runs in valgrind, which computes the x87
# long double arithmetic of the points path in double precision (a documented
# valgrind limitation): the core's values are then taken under valgrind too.
CORE_RUN=
case "$PHONGD" in *phongd-valgrind) CORE_RUN="valgrind -q" ;; esac
numbers_exact() {
    $CORE_RUN "$COREVALUES" "$1" >"$TMP/core.hex" 2>"$TMP/core.err" || { cat "$TMP/core.err" >&2; return 1; }
    "$PY" - "$2" "$TMP/core.hex" <<'PY'
import json, re, struct, sys
# the numbers as their text: parse_float / parse_int keep the source text
doc = json.loads(open(sys.argv[1]).read(), parse_float=str, parse_int=str)
core = [float.fromhex(l) for l in open(sys.argv[2]).read().split()]
texts = [v for t in doc["rgb"] for v in t]
if "terms" in doc:
    assert list(doc["terms"]) == ["emission", "ambient", "diffuse", "specular"], "terms order"
    for k in ("emission", "ambient", "diffuse", "specular"):
        texts += [v for t in doc["terms"][k] for v in t]
assert len(texts) == len(core), "%d numbers printed, the core computed %d" % (len(texts), len(core))
bits = lambda x: struct.pack("<d", x)
def sig(s):
    m = re.sub(r"[eE].*$", "", s).replace("-", "").replace(".", "").strip("0")
    return len(m) or 1
for i, (t, c) in enumerate(zip(texts, core)):
    assert bits(float(t)) == bits(c), "number %d: printed %s, reads as %r, the core's is %r" % (i, t, float(t), c)
    ref = next(r for r in ("%.15g" % c, "%.16g" % c, "%.17g" % c) if float(r) == c)
    assert sig(t) <= sig(ref), "number %d: %s is longer than %s" % (i, t, ref)
print(len(texts))
PY
}
start_daemon --threads 2 || { fail "daemon starts"; finish; exit 1; }
J='Content-Type: application/json'

# -- the GET endpoints
code=$(curl -s -o "$TMP/h" -w '%{http_code} %{content_type}' "$URL/healthz")
if [ "$code" = "200 text/plain; charset=utf-8" ] && [ "$(cat "$TMP/h")" = ok ]; then ok "GET /healthz"; else fail "GET /healthz: $code $(cat "$TMP/h")"; fi
code=$(curl -s -o /dev/null -w '%{http_code}' "$URL/readyz")
if [ "$code" = 200 ]; then ok "GET /readyz is 200 while serving"; else fail "GET /readyz: $code"; fi
code=$(curl -s -o "$TMP/openapi.yaml" -w '%{http_code}' "$URL/v1/openapi.yaml")
if [ "$code" = 200 ] && cmp -s "$TMP/openapi.yaml" api/openapi.yaml; then ok "GET /v1/openapi.yaml is api/openapi.yaml byte for byte"; else fail "GET /v1/openapi.yaml: $code, differs from api/openapi.yaml"; fi
curl -s "$URL/metrics" >"$TMP/m0"
if grep -q '^phongd_build_info{version="[^"]*"} 1$' "$TMP/m0"; then ok "GET /metrics has phongd_build_info"; else fail "GET /metrics: no build info"; fi

# -- renders: every example scene without points, HTTP vs one-shot
renders=0
for f in examples/*.json; do
    grep -q '"points"' "$f" && continue
    name=$(basename "$f" .json)
    hdr=$TMP/$name.hdr
    code=$(curl -s -D "$hdr" -o "$TMP/$name.http.png" -w '%{http_code} %{content_type}' -H "$J" --data-binary @"$f" "$URL/v1/render")
    renders=$((renders + 1))
    if [ "$code" != "200 image/png" ]; then fail "$name: POST /v1/render gave $code"; continue; fi
    "$PHONGD" render "$f" -o "$TMP/$name.cli.png" 2>"$TMP/$name.err"; rc=$?
    if [ $rc -ne 0 ]; then fail "$name: phongd render exited $rc: $(cat "$TMP/$name.err")"; continue; fi
    if cmp -s "$TMP/$name.http.png" "$TMP/$name.cli.png"; then ok "$name: HTTP and one-shot PNGs are identical bytes"; else fail "$name: HTTP and one-shot PNG bytes differ"; fi
    d=$("$PNGDIFF" "$TMP/$name.http.png" "$TMP/$name.cli.png")
    if [ "$d" = same ]; then ok "$name: pixel for pixel equal"; else fail "$name: pngdiff: $d"; fi
    info=$("$PNGDIFF" "$TMP/$name.http.png")
    # the header must be what the scene asks for
    want=$(python3 - "$f" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
im = s.get("image", {})
w, h = im.get("width", 512), im.get("height", 512)
r = im.get("region", [0, 0, w, h])
ch = 4 if im.get("alpha", False) else 3
chunks = "IHDR sRGB IDAT IEND" if im.get("encoding", "linear") == "srgb" else "IHDR IDAT IEND"
print(r[2], r[3], im.get("bit_depth", 8), ch, chunks)
PY
)
    if [ "$info" = "$want" ]; then ok "$name: PNG is $info"; else fail "$name: PNG is '$info', scene asks '$want'"; fi
    len=$(sed -n 's/^[Cc]ontent-[Ll]ength: *\([0-9]*\).*/\1/p' "$hdr" | tr -d '\r')
    size=$(wc -c <"$TMP/$name.http.png")
    if [ "$len" = "$size" ]; then ok "$name: Content-Length $len matches the body"; else fail "$name: Content-Length '$len' vs $size bytes"; fi
    st=$(sed -n 's/^[Ss]erver-[Tt]iming: *//p' "$hdr" | tr -d '\r')
    case "$st" in
        *parse\;dur=*shade\;dur=*encode\;dur=*path\;desc=\"float\"*|*parse\;dur=*shade\;dur=*encode\;dur=*path\;desc=\"double\"*)
            ok "$name: Server-Timing has parse, shade, encode and the path" ;;
        *) fail "$name: Server-Timing '$st'" ;;
    esac
done
[ $renders -ge 3 ] && ok "rendered $renders example scenes" || fail "only $renders example scenes rendered"

# -- intensities
for f in examples/*.json; do
    grep -q '"points"' "$f" || continue
    name=$(basename "$f" .json)
    code=$(curl -s -o "$TMP/$name.http.json" -w '%{http_code} %{content_type}' -H "$J" --data-binary @"$f" "$URL/v1/intensities")
    if [ "$code" != "200 application/json" ]; then fail "$name: POST /v1/intensities gave $code"; continue; fi
    "$PHONGD" intensities "$f" >"$TMP/$name.cli.json" 2>"$TMP/$name.err" || fail "$name: phongd intensities failed: $(cat "$TMP/$name.err")"
    if python3 - "$f" "$TMP/$name.http.json" "$TMP/$name.cli.json" <<'PY'
import json, sys
scene = json.load(open(sys.argv[1]))
a = json.load(open(sys.argv[2]))
b = json.load(open(sys.argv[3]))
n = len(scene["points"])
assert a == b, "HTTP and one-shot differ"
assert len(a["rgb"]) == n and all(len(t) == 3 and all(0 <= v <= 1 for v in t) for t in a["rgb"]), "rgb shape"
if scene.get("terms"):
    assert sorted(a["terms"]) == ["ambient", "diffuse", "emission", "specular"], "terms keys"
    for k, v in a["terms"].items():
        assert len(v) == n and all(len(t) == 3 for t in v), k
    # the clamped rgb is the clamp of the sum of the terms (to rounding)
    for i in range(n):
        for c in range(3):
            s = sum(a["terms"][k][i][c] for k in a["terms"])
            assert abs(min(1, max(0, s)) - a["rgb"][i][c]) <= 1e-12, (i, c)
else:
    assert "terms" not in a
PY
    then ok "$name: intensities parse, match the one-shot output and the terms add up"; else fail "$name: intensities check failed"; fi
    if nn=$(numbers_exact "$f" "$TMP/$name.http.json" 2>"$TMP/$name.nerr"); then
        ok "$name: each of the $nn numbers printed reads back as the core's own double"
    else
        fail "$name: printed numbers against the core's doubles: $(tail -n 1 "$TMP/$name.nerr")"
    fi
done
# ... and on many points with every term: random directions and distances
"$PY" - >"$TMP/many.json" <<'PY'
import json, random
r = random.Random(17)
pts = []
for _ in range(2000):
    x, y, z = (r.uniform(-1, 1) for _ in range(3))
    d = max(1e-3, (x * x + y * y + z * z) ** 0.5)
    s = r.choice([1.0, r.uniform(0.5, 2.0), 10.0 ** r.uniform(-3, 3)])
    pts.append([x / d * s, y / d * s, z / d * s])
print(json.dumps({"sphere": {}, "material": {"specular": [0.7, 0.5, 0.3], "shininess": 37.5},
                  "points": pts, "terms": True}))
PY
code=$(curl -s -o "$TMP/many.http.json" -w '%{http_code}' -H "$J" --data-binary @"$TMP/many.json" "$URL/v1/intensities")
if [ "$code" = 200 ] && nn=$(numbers_exact "$TMP/many.json" "$TMP/many.http.json" 2>"$TMP/many.nerr"); then
    ok "2000 random points with terms: each of the $nn numbers printed reads back as the core's own double"
else
    fail "2000 random points with terms: status $code, $(tail -n 1 "$TMP/many.nerr" 2>/dev/null)"
fi

# -- HEAD on GET endpoints: headers only, the GET's Content-Length
for p in /healthz /v1/openapi.yaml /readyz; do
    curl -s -I "$URL$p" >"$TMP/head" 2>&1
    hl=$(sed -n 's/^[Cc]ontent-[Ll]ength: *\([0-9]*\).*/\1/p' "$TMP/head" | tr -d '\r')
    st=$(head -n1 "$TMP/head" | cut -d' ' -f2)
    want=$(curl -s "$URL$p" | wc -c)
    if [ "$st" = 200 ] && [ -n "$hl" ] && [ "$hl" = "$want" ]; then ok "HEAD $p: 200, Content-Length $hl"; else fail "HEAD $p: status $st, Content-Length '$hl' (GET: $want)"; fi
done
# /metrics changes with every request (each is counted), so a HEAD is compared
# with the GETs just before and after it on the same connection: the counters
# only grow, so when those two bodies have the same length, so has the one the
# HEAD describes. Up to 5 tries for a pair whose length did not change (a
# counter passing 9 -> 10 between them); none is a failure.
"$PY" - "$PORT" >"$TMP/mhead" 2>&1 <<'PY'
import http.client, sys
c = http.client.HTTPConnection("127.0.0.1", int(sys.argv[1]), timeout=10)
def req(m):
    c.request(m, "/metrics")
    r = c.getresponse()
    body = r.read()
    return r.status, r.getheader("Content-Length"), body
for attempt in range(5):
    s1, _, a = req("GET")
    sh, hl, hb = req("HEAD")
    s2, _, b = req("GET")
    if len(a) == len(b):
        print("pair", s1, sh, s2, hl, len(a), len(hb))
        break
else:
    print("no stable pair")
PY
read -r m_kind m_s1 m_sh m_s2 m_hl m_len m_hb <"$TMP/mhead"
if [ "$m_kind" = pair ] && [ "$m_s1 $m_sh $m_s2" = "200 200 200" ] && [ "$m_hl" = "$m_len" ] && [ "$m_hb" = 0 ]; then
    ok "HEAD /metrics: 200, no body, Content-Length $m_hl = the GETs' around it"
else
    fail "HEAD /metrics: $(cat "$TMP/mhead")"
fi
code=$(curl -s -X DELETE -o /dev/null -w '%{http_code}' "$URL/v1/render")
[ "$code" = 405 ] && ok "DELETE /v1/render is 405" || fail "DELETE /v1/render: $code"

# -- keep-alive: two requests, one connection
curl -sv -o /dev/null -o /dev/null "$URL/healthz" "$URL/healthz" 2>"$TMP/ka"
if grep -qi 're-using existing connection\|reusing existing connection' "$TMP/ka"; then ok "keep-alive: the second request reuses the connection"; else fail "keep-alive: connection not reused"; fi
curl -sv -o /dev/null -o /dev/null -H "$J" --data-binary @examples/sphere.json "$URL/v1/render" --next -s -o /dev/null "$URL/healthz" 2>"$TMP/ka2"
if grep -qi 're-using existing connection\|reusing existing connection' "$TMP/ka2"; then ok "keep-alive after a render"; else fail "keep-alive after a render: connection not reused"; fi

# -- Content-Length on every response, errors included
for spec in "GET /healthz" "GET /nope" "PUT /v1/render" "GET /metrics"; do
    m=${spec% *}; p=${spec#* }
    curl -s -D "$TMP/cl" -o "$TMP/clb" -X "$m" "$URL$p"
    hl=$(sed -n 's/^[Cc]ontent-[Ll]ength: *\([0-9]*\).*/\1/p' "$TMP/cl" | tr -d '\r')
    if [ -n "$hl" ] && [ "$hl" = "$(wc -c <"$TMP/clb")" ]; then ok "$spec has Content-Length $hl"; else fail "$spec: Content-Length '$hl'"; fi
done

# -- /metrics counts what was sent
curl -s "$URL/metrics" >"$TMP/m1"
got=$(sed -n 's/^phongd_requests_total{endpoint="render",code="200"} \([0-9]*\)$/\1/p' "$TMP/m1")
# renders so far: the example renders, plus the keep-alive one
want=$((renders + 1))
if [ "$got" = "$want" ]; then ok "/metrics counts $got renders with code 200"; else fail "/metrics: render 200 count '$got', expected $want"; fi
px=$(sed -n 's/^phongd_pixels_shaded_total \([0-9]*\)$/\1/p' "$TMP/m1")
if [ -n "$px" ] && [ "$px" -gt 0 ]; then ok "/metrics: $px pixels shaded"; else fail "/metrics: pixels shaded '$px'"; fi
c405=$(sed -n 's/^phongd_requests_total{endpoint="render",code="405"} \([0-9]*\)$/\1/p' "$TMP/m1")
[ "$c405" = 2 ] && ok "/metrics counts the two 405s on /v1/render" || fail "/metrics: render 405 count '$c405', expected 2"
hc=$(sed -n 's/^phongd_request_duration_seconds_count{endpoint="render"} \([0-9]*\)$/\1/p' "$TMP/m1")
inf=$(sed -n 's/^phongd_request_duration_seconds_bucket{endpoint="render",le="+Inf"} \([0-9]*\)$/\1/p' "$TMP/m1")
[ -n "$hc" ] && [ "$hc" = "$inf" ] && [ "$hc" -ge "$want" ] && ok "the duration histogram counts every render ($hc)" || fail "histogram count '$hc', +Inf '$inf'"
grep -q '^phongd_inflight_requests 1$' "$TMP/m1" && ok "/metrics sees itself in flight" || fail "phongd_inflight_requests: $(grep '^phongd_inflight' "$TMP/m1")"
# exposition format: every sample line is NAME{labels} VALUE
if awk '/^#/ {next} !/^[a-z_]+(\{[a-z_]+="[^"]*"(,[a-z_]+="[^"]*")*\})? [0-9.e+-]+$/ {bad=1; print "bad line: " $0} END {exit bad}' "$TMP/m1"; then ok "/metrics is valid Prometheus text"; else fail "/metrics has malformed lines"; fi

# -- the access log: one line per request
lines=$(grep -c '^phongd: \(GET\|POST\|PUT\|HEAD\) ' "$LOG")
[ "$lines" -ge 20 ] && ok "access log has $lines request lines" || fail "access log: $lines lines"
grep -q '^phongd: POST /v1/render 200 [0-9]* [0-9.]*ms$' "$LOG" && ok "access log line: method path status bytes duration" || fail "access log format: $(grep -m1 'POST /v1/render' "$LOG")"

if stop_daemon; then ok "SIGTERM: exit 0"; else fail "SIGTERM: exit status not 0"; fi
finish
