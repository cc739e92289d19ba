#!/bin/sh
# daemon_errors.sh -- each error class over HTTP: status, application/problem+json,
# the problem's status and pointer; 413 for declared and undeclared (chunked)
# bodies, answered before the body is read; the one-shot commands' errors
# (one line of problem JSON on stderr, exit 1; usage exit 2).
. tests/lib.sh
start_daemon --threads 2 --max-body 65536 || { fail "daemon starts"; finish; exit 1; }
J='Content-Type: application/json'

# expect NAME STATUS POINTER|- CURL-ARGS...: checks status, type, body status and pointer
expect() {
    name=$1; want=$2; ptr=$3; shift 3
    res=$(curl -s -D "$TMP/e.hdr" -o "$TMP/e.body" -w '%{http_code} %{content_type}' "$@")
    if [ "$res" != "$want application/problem+json" ]; then
        fail "$name: got '$res', want $want application/problem+json ($(head -c 200 "$TMP/e.body"))"
        return
    fi
    if python3 - "$TMP/e.body" "$want" "$ptr" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
assert set(p) == {"type", "title", "status", "detail", "pointer"}, sorted(p)
assert p["status"] == int(sys.argv[2])
assert sys.argv[3] == "-" or p["pointer"] == sys.argv[3], p["pointer"]
assert p["detail"] and p["title"] and p["type"]
PY
    then ok "$name: $want problem+json${ptr:+ at '$ptr'}"; else fail "$name: problem body $(cat "$TMP/e.body")"; fi
}

expect "malformed JSON" 400 - -H "$J" --data-binary '{"sphere": ' "$URL/v1/render"
expect "duplicate key" 400 - -H "$J" --data-binary '{"sphere": {}, "sphere": {}}' "$URL/v1/render"
printf '\357\273\277{"sphere":{}}' >"$TMP/bom.json"
expect "byte-order mark" 400 - -H "$J" --data-binary @"$TMP/bom.json" "$URL/v1/render"
expect "radius 0" 422 /sphere/radius -H "$J" --data-binary '{"sphere": {"radius": 0}}' "$URL/v1/render"
expect "misspelt key" 422 /lights/0/positon -H "$J" --data-binary '{"sphere": {}, "lights": [{"type": "point", "positon": [1, 2, 3]}]}' "$URL/v1/render"
expect "1e999" 422 /sphere/center/0 -H "$J" --data-binary '{"sphere": {"center": [1e999, 0, 0]}}' "$URL/v1/render"
expect "not an object" 422 "" -H "$J" --data-binary '[]' "$URL/v1/render"
expect "too many pixels" 422 - -H "$J" --data-binary '{"sphere": {}, "image": {"width": 4097, "height": 4096}}' "$URL/v1/render"
expect "points on render" 422 /points -H "$J" --data-binary '{"sphere": {}, "points": [[0, 0, 1]]}' "$URL/v1/render"
expect "point at the centre" 422 /points/1 -H "$J" --data-binary '{"sphere": {}, "points": [[0, 0, 1], [0, 0, 0]]}' "$URL/v1/intensities"
expect "text/plain" 415 "" -H 'Content-Type: text/plain' --data-binary '{"sphere": {}}' "$URL/v1/render"
expect "form encoded (curl's default)" 415 "" --data-binary '{"sphere": {}}' "$URL/v1/intensities"
expect "no such path" 404 "" "$URL/v2/render"
expect "GET on render without ?scene=" 400 "" "$URL/v1/render"
expect "PATCH on render" 405 "" -X PATCH "$URL/v1/render"
grep -qi '^Allow: GET, HEAD, POST, OPTIONS' "$TMP/e.hdr" && ok "405 on /v1/render carries Allow: GET, HEAD, POST, OPTIONS" || fail "405 without Allow: GET, HEAD, POST, OPTIONS"
expect "DELETE on healthz" 405 "" -X DELETE "$URL/healthz"
grep -qi '^Allow: GET, HEAD' "$TMP/e.hdr" && ok "405 on /healthz carries Allow: GET, HEAD" || fail "405 without Allow: GET, HEAD"

# 413 declared: Content-Length over the limit, answered from the headers
head -c 10000000 /dev/zero | tr '\0' ' ' >"$TMP/big.json"
expect "declared 10 MB body" 413 "" -H "$J" --data-binary @"$TMP/big.json" "$URL/v1/render"
# 413 undeclared: chunked, the limit passes while it arrives
expect "chunked 10 MB body" 413 "" -H "$J" -H 'Transfer-Encoding: chunked' --data-binary @"$TMP/big.json" "$URL/v1/render"
# ... and the server did not read it all: an endless chunked body still gets its 413
# (judged by how much was sent, not how long it took: read whole, all 4 GB
# would have gone; refused at the limit, the limit and the socket buffers)
res=$( { i=0; while [ $i -lt 400 ]; do cat "$TMP/big.json"; i=$((i + 1)); done; } 2>/dev/null |
    curl -s --max-time 300 -o "$TMP/e.body" -w '%{http_code} %{size_upload}' -H "$J" -X POST -T - "$URL/v1/render")
sent=${res#* }; sent=${sent%.*}; res=${res%% *}
if [ "$res" = 413 ] && [ -n "$sent" ] && [ "$sent" -lt 1000000000 ]; then ok "a 4 GB chunked body gets 413 after $sent bytes, the rest unread"
else fail "endless chunked body: '$res' after $sent bytes sent"; fi
# exactly the limit is fine
python3 -c 'import sys; s = b"{\"sphere\": {}, \"image\": {\"width\": 8, \"height\": 8}}"; sys.stdout.buffer.write(s + b" " * (65536 - len(s)))' >"$TMP/exact.json"
code=$(curl -s -o /dev/null -w '%{http_code}' -H "$J" --data-binary @"$TMP/exact.json" "$URL/v1/render")
[ "$code" = 200 ] && ok "a body of exactly --max-body bytes is served" || fail "body of exactly the limit: $code"
printf ' ' >>"$TMP/exact.json"
code=$(curl -s -o /dev/null -w '%{http_code}' -H "$J" --data-binary @"$TMP/exact.json" "$URL/v1/render")
[ "$code" = 413 ] && ok "one byte more is 413" || fail "limit + 1 byte: $code"
code=$(curl -s -o /dev/null -w '%{http_code}' -H "$J" -H 'Transfer-Encoding: chunked' --data-binary @"$TMP/exact.json" "$URL/v1/render")
[ "$code" = 413 ] && ok "one byte more, chunked, is 413" || fail "limit + 1 byte chunked: $code"

# the daemon still serves after all that
code=$(curl -s -o /dev/null -w '%{http_code}' "$URL/healthz")
[ "$code" = 200 ] && ok "still serving after the errors" || fail "healthz after errors: $code"
c413=$(curl -s "$URL/metrics" | sed -n 's/^phongd_requests_total{endpoint="render",code="413"} \([0-9]*\)$/\1/p')
[ "$c413" = 5 ] && ok "/metrics counts the five 413s" || fail "/metrics 413 count: '$c413'"

# -- the one-shot commands: the same errors, one line of JSON on stderr, exit 1
printf '{"sphere": {"radius": -1}}' >"$TMP/bad.json"
"$PHONGD" render "$TMP/bad.json" -o "$TMP/bad.png" 2>"$TMP/os.err"; rc=$?
if [ $rc -eq 1 ] && [ "$(wc -l <"$TMP/os.err")" -eq 1 ] && python3 -c '
import json, sys
p = json.loads(open(sys.argv[1]).read())
assert p["status"] == 422 and p["pointer"] == "/sphere/radius"' "$TMP/os.err" && [ ! -e "$TMP/bad.png" ]; then
    ok "phongd render of an invalid scene: exit 1, one line of problem JSON, no file"
else fail "phongd render invalid: rc $rc, stderr $(cat "$TMP/os.err")"; fi
printf '{"sphere": {}, "points": [[0, 0, 0]]}' | "$PHONGD" intensities - >"$TMP/os.out" 2>"$TMP/os.err"; rc=$?
if [ $rc -eq 1 ] && [ ! -s "$TMP/os.out" ] && python3 -c '
import json, sys
p = json.loads(open(sys.argv[1]).read())
assert p["status"] == 422 and p["pointer"] == "/points/0"' "$TMP/os.err"; then
    ok "phongd intensities - (stdin) of an invalid scene: exit 1, problem JSON, nothing on stdout"
else fail "phongd intensities invalid: rc $rc, stderr $(cat "$TMP/os.err")"; fi
printf '{"sphere": ' | "$PHONGD" render - >/dev/null 2>"$TMP/os.err"; rc=$?
[ $rc -eq 1 ] && grep -q '"status":400' "$TMP/os.err" && ok "phongd render of malformed JSON: exit 1, status 400" || fail "malformed one-shot: rc $rc $(cat "$TMP/os.err")"
"$PHONGD" render >/dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && ok "phongd render without a scene: usage, exit 2" || fail "usage error exit $rc"
"$PHONGD" render "$TMP/does-not-exist.json" >/dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && ok "phongd render of a missing file: exit 2" || fail "missing file exit $rc"
"$PHONGD" --no-such-flag >/dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && ok "an unknown flag: exit 2" || fail "unknown flag exit $rc"
PHONGD_MAX_BODY=100 "$PHONGD" render examples/sphere.json -o "$TMP/x.png" 2>"$TMP/os.err"; rc=$?
[ $rc -eq 1 ] && grep -q '"status":413' "$TMP/os.err" && ok "one-shot honours PHONGD_MAX_BODY: 413, exit 1" || fail "one-shot max body: rc $rc $(cat "$TMP/os.err")"

# A HEAD whose announced body is over the limit: the 413's headers, and no body
# (RFC 9110: a HEAD answer never has one, even one refused before routing).
stop_daemon
start_daemon --max-body 100 || { fail "a daemon with --max-body 100 starts"; finish; exit 1; }
python3 - "$PORT" >"$TMP/head.out" 2>&1 <<'PY'
import socket, sys
s = socket.create_connection(("127.0.0.1", int(sys.argv[1])), timeout=5)
s.sendall(b"HEAD /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 500\r\n\r\n")
data = b""
try:
    while True:
        d = s.recv(4096)
        if not d:
            break
        data += d
except OSError:
    pass
head, _, rest = data.partition(b"\r\n\r\n")
lines = head.decode().split("\r\n")
cl = [l for l in lines if l.lower().startswith("content-length:")]
assert lines[0].startswith("HTTP/1.1 413"), lines[0]
assert cl and int(cl[0].split(":")[1]) > 0, cl
assert rest == b"", rest
print("ok")
PY
[ "$(cat "$TMP/head.out")" = ok ] && ok "HEAD with a body over the limit: 413 with Content-Length, and no body" \
    || fail "HEAD with a body over the limit: 413 with Content-Length, and no body: $(tail -n 2 "$TMP/head.out")"
if stop_daemon; then ok "SIGTERM: exit 0"; else fail "SIGTERM: exit status not 0"; fi
finish
