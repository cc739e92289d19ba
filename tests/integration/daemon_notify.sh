#!/bin/sh
# daemon_notify.sh -- the sd_notify protocol that the systemd unit's
# Type=notify relies on (src/service/notify.c): with NOTIFY_SOCKET naming an
# AF_UNIX datagram socket (a path, or '@' for an abstract name) phongd sends
# READY=1 once it serves, RELOADING=1 and READY=1 around a SIGHUP's token
# reload, and STOPPING=1 on SIGTERM; a malformed NOTIFY_SOCKET costs one log
# line and nothing else. The listener here is Python's socket module, not
# phongd's code.
. tests/lib.sh

# listen ADDR FILE: receives datagrams on ADDR into FILE, one a line (the
# message's newlines as '|'), until STOPPING=1 or 120 s (against a hang);
# prints "bound" first.
listen() {
    "$PY" -c '
import socket, sys, time
addr, out = sys.argv[1], sys.argv[2]
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind("\0" + addr[1:] if addr.startswith("@") else addr)
print("bound", flush=True)
s.settimeout(0.5)
end = time.monotonic() + 120
with open(out, "a", buffering=1) as f:
    while time.monotonic() < end:
        try:
            m = s.recv(4096).decode()
        except socket.timeout:
            continue
        f.write(m.strip("\n").replace("\n", "|") + "\n")
        if "STOPPING=1" in m.split("\n"):
            break
' "$1" "$2" &
    LPID=$!
}
# wait_msg FILE N: waits (up to 60 s, against a hang: left as soon as they
# are there) until FILE has N lines.
wait_msg() {
    i=0
    while [ "$(wc -l <"$1" 2>/dev/null || echo 0)" -lt "$2" ] && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
    [ "$(wc -l <"$1")" -ge "$2" ]
}
# wait_bound FILE: the listener printed "bound".
wait_bound() {
    i=0
    while ! grep -q bound "$1" 2>/dev/null && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
}

T1=tok-$$-notify-one-0123456789abcdefghijklmnop
T2=tok-$$-notify-two-0123456789abcdefghijklmnop
printf '%s\n' "$T1" >"$TMP/tokens"

# 1. a socket path
: >"$TMP/msgs"
listen "$TMP/notify.sock" "$TMP/msgs" >"$TMP/listen.out"
wait_bound "$TMP/listen.out"
export NOTIFY_SOCKET="$TMP/notify.sock"
start_daemon --auth-token-file "$TMP/tokens" || { fail "the daemon starts with NOTIFY_SOCKET set"; finish; exit 1; }
if wait_msg "$TMP/msgs" 1 && [ "$(sed -n 1p "$TMP/msgs")" = READY=1 ]; then
    ok "READY=1 is the first message, sent once the daemon serves"
else
    fail "READY=1 is the first message: got '$(cat "$TMP/msgs")'"
fi
c=$(curl -s --max-time 10 -o /dev/null -w '%{http_code}' "$URL/healthz")
[ "$c" = 200 ] && ok "after READY=1 /healthz answers 200" || fail "after READY=1 /healthz: $c"
printf '%s\n' "$T2" >"$TMP/tokens"
kill -HUP "$PID"
if wait_msg "$TMP/msgs" 3 && [ "$(sed -n 2p "$TMP/msgs")" = RELOADING=1 ] && [ "$(sed -n 3p "$TMP/msgs")" = READY=1 ]; then
    ok "SIGHUP: RELOADING=1, then READY=1 once the tokens are reread"
else
    fail "SIGHUP: RELOADING=1 then READY=1: got '$(cat "$TMP/msgs" | tr '\n' ' ')'"
fi
c=$(curl -s --max-time 10 -o /dev/null -w '%{http_code}' -H "Authorization: Bearer $T2" "$URL/metrics")
[ "$c" = 200 ] && ok "after the reload's READY=1 the new token is taken" || fail "the new token after READY=1: $c"
stop_daemon && ok "SIGTERM: exit 0" || fail "SIGTERM: exit status not 0"
if wait_msg "$TMP/msgs" 4 && [ "$(sed -n 4p "$TMP/msgs")" = STOPPING=1 ]; then
    ok "SIGTERM: STOPPING=1"
else
    fail "SIGTERM: STOPPING=1: got '$(cat "$TMP/msgs" | tr '\n' ' ')'"
fi
wait "$LPID" 2>/dev/null
[ "$(wc -l <"$TMP/msgs")" -eq 4 ] && ok "four messages in all" || fail "four messages in all: $(wc -l <"$TMP/msgs")"

# 2. an abstract name, as systemd's own socket may be
: >"$TMP/msgs2"
name="@phongd-test-$$-$(date +%s%N)"
listen "$name" "$TMP/msgs2" >"$TMP/listen2.out"
wait_bound "$TMP/listen2.out"
export NOTIFY_SOCKET="$name"
start_daemon --quiet || fail "the daemon starts with an abstract NOTIFY_SOCKET"
if wait_msg "$TMP/msgs2" 1 && [ "$(sed -n 1p "$TMP/msgs2")" = READY=1 ]; then
    ok "an abstract socket name ('@...') gets READY=1"
else
    fail "an abstract socket name gets READY=1: got '$(cat "$TMP/msgs2")'"
fi
stop_daemon
wait_msg "$TMP/msgs2" 2 && [ "$(sed -n 2p "$TMP/msgs2")" = STOPPING=1 ] && ok "... and STOPPING=1" \
    || fail "abstract socket STOPPING=1: got '$(cat "$TMP/msgs2" | tr '\n' ' ')'"
wait "$LPID" 2>/dev/null

# 3. a malformed NOTIFY_SOCKET: one line in the log, and the daemon serves
export NOTIFY_SOCKET=relative/name
start_daemon --quiet && ok "a malformed NOTIFY_SOCKET does not stop the daemon" \
    || fail "a malformed NOTIFY_SOCKET does not stop the daemon"
grep -q '^phongd: NOTIFY_SOCKET: ' "$LOG" && ok "a malformed NOTIFY_SOCKET is logged" \
    || fail "a malformed NOTIFY_SOCKET is logged: $(cat "$LOG")"
stop_daemon && ok "and it stops with exit 0" || fail "malformed NOTIFY_SOCKET: stop"
unset NOTIFY_SOCKET
finish
