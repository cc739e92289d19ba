#!/bin/sh
# syscalls.sh -- the unit's SystemCallFilter= lets the daemon work: every
# system call phongd makes (strace -f), over plain HTTP and HTTPS, serving
# renders (PNG and EXR), intensities, a GET with If-None-Match, /metrics, a
# problem, a SIGHUP token reload and the SIGTERM drain, is one that the
# unit's filter allows (tests/package/syscall-set expands it). A call the
# filter refuses would fail with EPERM under systemd, where nothing here runs.
. tests/lib.sh
U=deploy/phongd.service
J='Content-Type: application/json'
if ! command -v strace >/dev/null || ! command -v systemd-analyze >/dev/null; then
    fail "strace and systemd-analyze are installed (deps.txt's test stage)"; finish; exit 1
fi
tests/package/syscall-set "$U" >"$TMP/allowed" 2>"$TMP/set.err"
n=$(wc -l <"$TMP/allowed")
[ "$n" -gt 100 ] && ok "the unit's filter allows $n system calls" || fail "the unit's filter: $n calls $(cat "$TMP/set.err")"
grep -qx execve "$TMP/allowed" && grep -qx accept4 "$TMP/allowed" && ! grep -qx reboot "$TMP/allowed" \
    && ok "execve and accept4 are allowed, reboot is not" || fail "the filter's set is not what @system-service ~@privileged gives"

# Under ASan the runtime's own calls would count: the plain build's phongd.
bin=$PHONGD
if nm "$bin" 2>/dev/null | grep -q __asan_init; then
    bin=build/phongd
    [ -x "$bin" ] || { fail "build/phongd (the plain build) exists: make first"; finish; exit 1; }
    echo "# $PHONGD is built with ASan: the plain $bin is traced instead"
fi
printf 'tok-%s-one-0123456789abcdefghijklmnopq\n' $$ >"$TMP/tokens"
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 \
    -subj /CN=localhost -keyout "$TMP/key.pem" -out "$TMP/cert.pem" >/dev/null 2>&1
chmod 600 "$TMP/key.pem"

# trace PHONGD-ARGS...: starts the daemon under strace -f, its calls in $TMP/st.*
trace() {
    : >"$TMP/daemon.out"
    strace -f -qq -ff -o "$TMP/st" "$bin" --port 0 "$@" >"$TMP/daemon.out" 2>"$TMP/daemon.err" &
    SPID=$!
    PORT=$(wait_ready "$TMP/daemon.out" "$SPID")
    # the daemon is strace's child: signals go to it, not to strace
    DPID=$(pgrep -P "$SPID" | head -n 1)
}
# stop: SIGTERM to the daemon, then strace ends with it (10 s at most)
stop() {
    kill -TERM "$DPID" 2>/dev/null
    i=0
    while kill -0 "$SPID" 2>/dev/null && [ $i -lt 200 ]; do sleep 0.05; i=$((i + 1)); done
    if kill -0 "$SPID" 2>/dev/null; then
        fail "$1: the daemon stops on SIGTERM under strace"; kill -KILL "$DPID" "$SPID" 2>/dev/null
    else
        ok "$1: the daemon stops on SIGTERM under strace"
    fi
    wait "$SPID" 2>/dev/null
}
requests() {
    c=$(curl -s -k --max-time 20 -o /dev/null -w '%{http_code}' -H "$J" -H "$AUTH" --data-binary @examples/sphere.json "$1/v1/render")
    [ "$c" = 200 ] && ok "$2: a render under strace" || fail "$2: render $c"
    curl -s -k --max-time 20 -o /dev/null -H "$J" -H "$AUTH" --data-binary @examples/intensities.json "$1/v1/intensities"
    curl -s -k --max-time 20 -o /dev/null -H "$J" -H "$AUTH" --data '{"sphere": {}, "image": {"format": "exr"}}' "$1/v1/render"
    curl -s -k --max-time 20 -o /dev/null -H "$J" -H "$AUTH" --data '{"sphere": {}, "lights": [{"type": "point", "positon": [5, 5, 5]}]}' "$1/v1/render"
    scene=$(printf '{"sphere": {}}' | base64 -w0 | tr '+/' '-_' | tr -d '=')
    etag=$(curl -s -k --max-time 20 -D - -o /dev/null -H "$AUTH" "$1/v1/render?scene=$scene" | sed -n 's/^ETag: *//Ip' | tr -d '\r')
    c=$(curl -s -k --max-time 20 -o /dev/null -w '%{http_code}' -H "$AUTH" -H "If-None-Match: $etag" "$1/v1/render?scene=$scene")
    [ "$c" = 304 ] && ok "$2: a GET revalidated with 304" || fail "$2: If-None-Match $c"
    curl -s -k --max-time 20 -o /dev/null -H "$AUTH" "$1/metrics"
    curl -s -k --max-time 20 -o /dev/null "$1/healthz"
}
AUTH="Authorization: Bearer tok-$$-one-0123456789abcdefghijklmnopq"
trace --auth-token-file "$TMP/tokens" --threads 2 --release-idle 1
if [ -n "$PORT" ]; then
    requests "http://127.0.0.1:$PORT" "HTTP"
    printf 'tok-%s-two-0123456789abcdefghijklmnopq\n' $$ >"$TMP/tokens"
    kill -HUP "$DPID" 2>/dev/null; sleep 0.3
    AUTH="Authorization: Bearer tok-$$-two-0123456789abcdefghijklmnopq"
    c=$(curl -s --max-time 20 -o /dev/null -w '%{http_code}' -H "$AUTH" "http://127.0.0.1:$PORT/metrics")
    [ "$c" = 200 ] && ok "HTTP: the token reloaded on SIGHUP works" || fail "HTTP: token after SIGHUP: $c"
    sleep 1.2 # past --release-idle: the memory goes back to the kernel
    stop HTTP
else
    fail "the daemon starts under strace: $(cat "$TMP/daemon.err")"
fi
trace --tls-cert "$TMP/cert.pem" --tls-key "$TMP/key.pem" --quiet
if [ -n "$PORT" ]; then
    AUTH="X-None: 1"
    requests "https://127.0.0.1:$PORT" "HTTPS"
    stop HTTPS
else
    fail "the daemon starts under strace with TLS: $(cat "$TMP/daemon.err")"
fi

cat "$TMP"/st.* | sed -n 's/^\([a-z_0-9]*\)(.*/\1/p' | sort -u >"$TMP/used"
u=$(wc -l <"$TMP/used")
[ "$u" -gt 20 ] && ok "phongd made $u distinct system calls" || fail "phongd made $u distinct system calls"
comm -23 "$TMP/used" "$TMP/allowed" >"$TMP/refused"
if [ ! -s "$TMP/refused" ]; then
    ok "every one is allowed by the unit's SystemCallFilter="
else
    fail "the unit's SystemCallFilter= refuses calls phongd makes: $(tr '\n' ' ' <"$TMP/refused")"
fi
finish
