#!/bin/sh
# tests/scale/stress.sh -- `make stress` (not part of `make test`: minutes).
# The drain scenario of tests/scale repeated ROUNDS times (default 2000):
# renders in flight through nginx (deploy/nginx.conf, two replicas) while
# replica A gets SIGTERM, and straight to one daemon while it gets SIGTERM;
# every 200 compared byte for byte with a reference daemon never signalled
# (tests/scale/stress.py). Records its figures in $B/reliability/stress.txt
# and puts them into tests/RELIABILITY.md (a section report.py keeps).
#   make stress ROUNDS=200   SEED=n reproduces the scenes and their order
. tests/lib.sh
B=${B:-build}
HERE=tests/scale
ROUNDS=${ROUNDS:-2000}
R_PID=""; B_PID=""; NGINX_PID=""
cleanup() {
    for p in $R_PID $B_PID; do kill -TERM "$p" 2>/dev/null; done
    [ -n "$NGINX_PID" ] && kill -QUIT "$NGINX_PID" 2>/dev/null
    sleep 0.5
    for p in $R_PID $B_PID $NGINX_PID; do kill -KILL "$p" 2>/dev/null; done
    rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 1' INT TERM HUP
command -v nginx >/dev/null || { fail "nginx is not installed (deps.txt)"; finish; exit; }
free_port() { $PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
start_bg() { # NAME: a daemon on a free port; NAME_PID, NAME_PORT
    "$PHONGD" --port 0 --quiet >"$TMP/$1.out" 2>"$TMP/$1.err" &
    eval "$1_PID=$!"
    eval "$1_PORT=\$(wait_ready \"$TMP/$1.out\" \$$1_PID)"
}
start_bg R; start_bg B
[ -n "$R_PORT" ] && [ -n "$B_PORT" ] || { fail "the reference and replica B start"; finish; exit; }
A_PORT=$(free_port); ALONE_PORT=$(free_port)
NGX=$TMP/nginx; mkdir -p "$NGX"
LB_PORT=$(free_port)
$PY $HERE/nginxconf.py deploy/nginx.conf "$NGX/nginx.conf" --prefix "$NGX" --listen "$LB_PORT" \
    --replica "127.0.0.1:$A_PORT" --replica "127.0.0.1:$B_PORT" || { fail "nginxconf.py"; finish; exit; }
# The one change to the deployed file: a failed replica is tried again after
# 1 s, not 5, so that the restarted replica A serves in the next round.
sed -i 's/fail_timeout=5s/fail_timeout=1s/' "$NGX/nginx.conf"
nginx -e "$NGX/error.log" -p "$NGX" -c "$NGX/nginx.conf" -g 'daemon off;' >"$NGX/stdout" 2>&1 &
NGINX_PID=$!
sleep 0.5
kill -0 $NGINX_PID 2>/dev/null || { fail "nginx starts"; cat "$NGX/error.log"; finish; exit; }
echo "# reference :$R_PORT, replicas :$A_PORT (signalled) and :$B_PORT, nginx :$LB_PORT, alone :$ALONE_PORT; $ROUNDS rounds"
mkdir -p "$B/test-logs"
$PY $HERE/stress.py --phongd "$PHONGD" --ref "http://127.0.0.1:$R_PORT" --lb "http://127.0.0.1:$LB_PORT" \
    --a-port "$A_PORT" --alone-port "$ALONE_PORT" --rounds "$ROUNDS" --keep "$B/test-logs/stress" \
    --log "$TMP/daemons.err" >"$TMP/stress.out" 2>&1
rc=$?
grep -v '^FIGURES ' "$TMP/stress.out" | while IFS= read -r l; do case "$l" in "# "*) echo "$l" ;; esac; done
while IFS= read -r line; do
    case "$line" in
        "ok - "*) ok "${line#ok - }" ;;
        "FAIL - "*) fail "${line#FAIL - }" ;;
    esac
done <"$TMP/stress.out"
[ $rc = 0 ] || { fail "stress.py exited $rc"; tail -n 20 "$TMP/stress.out"; }
# how much of the traffic through nginx the signalled replica took
a_share=$(grep -c "upstream=\"127.0.0.1:$A_PORT" "$NGX/access.log")
all=$(grep -c 'POST /v1/render' "$NGX/access.log")
echo "# replica A answered or was tried for $a_share of the $all renders through nginx"
echo "FIGURES nginx_requests_tried_on_a $a_share" >>"$TMP/stress.out"
grep -E '\[(alert|emerg|crit)\]' "$NGX/error.log" >/dev/null && fail "nginx logged alerts"
# the figures, for tests/RELIABILITY.md
mkdir -p "$B/reliability"
{
    echo "suite stress.sh"
    echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    sed -n 's/^FIGURES //p' "$TMP/stress.out"
    echo "result $PASSED passed, $FAILED failed"
} >"$B/reliability/stress.txt"
$PY tests/reliability/section.py tests/RELIABILITY.md stress "make stress: SIGTERM drain rounds, every 200 against a daemon never signalled" <"$B/reliability/stress.txt"
finish
