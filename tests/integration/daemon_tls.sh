#!/bin/sh
# daemon_tls.sh -- HTTPS with --tls-cert/--tls-key (libmicrohttpd's GnuTLS):
# a self-signed certificate made here with openssl, curl --cacert against
# it, a render byte-identical to plain HTTP's, keep-alive (two requests, one
# connection), errors as problem+json, plain HTTP refused on the TLS port;
# a missing, bad or mismatched key or certificate is one line and exit 2.
. tests/lib.sh
command -v openssl >/dev/null || { echo "openssl missing (deps.txt: test openssl)"; fail "openssl is installed"; finish; exit 1; }
J='Content-Type: application/json'
mkcert() { # DIR: a self-signed certificate for 127.0.0.1 and localhost
    mkdir -p "$1"
    openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 \
        -subj /CN=localhost -addext 'subjectAltName=DNS:localhost,IP:127.0.0.1' \
        -keyout "$1/key.pem" -out "$1/cert.pem" >/dev/null 2>&1
}
mkcert "$TMP/a" && mkcert "$TMP/b" && chmod 600 "$TMP/a/key.pem" "$TMP/b/key.pem" && ok "openssl makes two self-signed certificates" || { fail "openssl req"; finish; exit 1; }
SCENE='{"sphere": {}, "image": {"width": 64, "height": 48}}'

start_daemon --quiet || { fail "plain daemon starts"; finish; exit 1; }
curl -s --max-time 10 -o "$TMP/plain.png" -H "$J" --data-binary "$SCENE" "$URL/v1/render"
stop_daemon

start_daemon --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/a/key.pem" || { fail "TLS daemon starts"; finish; exit 1; }
grep -q 'listening on https://' "$TMP/daemon.out" && ok "the ready line says https" || fail "ready line: $(cat "$TMP/daemon.out")"
S="https://127.0.0.1:$PORT"
C="--cacert $TMP/a/cert.pem"
res=$(curl -s --max-time 10 $C -o "$TMP/tls.png" -w '%{http_code} %{content_type}' -H "$J" --data-binary "$SCENE" "$S/v1/render")
[ "$res" = "200 image/png" ] && cmp -s "$TMP/tls.png" "$TMP/plain.png" && ok "a render over TLS: 200, the bytes of plain HTTP" || fail "TLS render: $res"
res=$(curl -s --max-time 10 $C -o "$TMP/e.body" -w '%{http_code} %{content_type}' -H "$J" --data-binary '{"sphere": {"radius": 0}}' "$S/v1/render")
[ "$res" = "422 application/problem+json" ] && ok "an error over TLS is problem+json" || fail "TLS 422: $res"
# keep-alive: two requests, one connection
curl -s -v --max-time 10 $C -o /dev/null -o /dev/null -H "$J" --data-binary "$SCENE" "$S/v1/render" "$S/v1/render" 2>"$TMP/ka.err"
if grep -q 'Re-using existing connection' "$TMP/ka.err" && [ "$(grep -c 'SSL connection using\|TLS handshake, Finished' "$TMP/ka.err")" -ge 1 ]; then
    ok "keep-alive over TLS: the second request re-uses the connection"
else fail "no connection re-use over TLS: $(grep -i 'connect\|re-us' "$TMP/ka.err" | head -n 5)"; fi
# a body over the limit is refused over TLS too (MHD closes, no raw bytes on the socket)
head -c 9000000 /dev/zero | tr '\0' ' ' >"$TMP/big.json"
res=$(curl -s --max-time 10 $C -o "$TMP/e.body" -w '%{http_code}' -H "$J" --data-binary @"$TMP/big.json" "$S/v1/render")
[ "$res" = 413 ] && ok "413 over TLS" || fail "413 over TLS: $res"
# the wrong CA is refused by the client; plain HTTP on the TLS port gets no HTTP answer
curl -s --max-time 10 --cacert "$TMP/b/cert.pem" -o /dev/null "$S/healthz"; rc=$?
[ $rc = 60 ] || [ $rc = 35 ] && ok "another CA does not verify (curl exit $rc)" || fail "wrong CA: curl exit $rc"
res=$(curl -s --max-time 5 -o /dev/null -w '%{http_code}' "http://127.0.0.1:$PORT/healthz")
[ "$res" != 200 ] && ok "plain HTTP on the TLS port is not served ($res)" || fail "plain HTTP answered 200 on the TLS port"
# Mozilla's intermediate profile (issue 22): TLS 1.2 and 1.3 only, forward
# secret AEAD suites only. Failed before it, when GnuTLS's NORMAL took TLS 1.0,
# 1.1 and AES128-SHA with RSA key exchange.
hs() { # openssl s_client ARGS: "ok" if the handshake completes
    echo | timeout 10 openssl s_client -connect "127.0.0.1:$PORT" -servername localhost "$@" \
        >"$TMP/s.out" 2>&1
    grep -q 'Cipher is [A-Z0-9_-]*$' "$TMP/s.out" && echo ok || echo refused
}
TLSFIG=""
for v in tls1 tls1_1; do
    r=$(hs -$v -cipher 'ALL:@SECLEVEL=0')
    TLSFIG="$TLSFIG $v=$r"
    [ "$r" = refused ] && ok "openssl s_client -$v: refused" || fail "-$v handshake completed: $(grep -i 'protocol\|cipher' "$TMP/s.out" | head -n 3)"
done
r=$(hs -tls1_2 -cipher ECDHE-ECDSA-AES128-GCM-SHA256); TLSFIG="$TLSFIG tls1_2/ECDHE-ECDSA-AES128-GCM-SHA256=$r"
[ "$r" = ok ] && ok "TLS 1.2 with ECDHE-ECDSA-AES128-GCM-SHA256: accepted" || fail "ECDHE-ECDSA AES-GCM refused: $(tail -n 5 "$TMP/s.out")"
r=$(hs -tls1_2 -cipher ECDHE-ECDSA-CHACHA20-POLY1305); TLSFIG="$TLSFIG tls1_2/ECDHE-ECDSA-CHACHA20-POLY1305=$r"
[ "$r" = ok ] && ok "TLS 1.2 with ECDHE-ECDSA-CHACHA20-POLY1305: accepted" || fail "ChaCha20 refused"
r=$(hs -tls1_3); TLSFIG="$TLSFIG tls1_3=$r"
[ "$r" = ok ] && ok "TLS 1.3: accepted" || fail "TLS 1.3 refused: $(tail -n 5 "$TMP/s.out")"
stop_daemon || fail "the TLS daemon stops cleanly"
# RSA key exchange needs an RSA key: with the ECDSA certificate above no
# RSA suite can be negotiated whatever the priorities, so these checks
# passed against b017fca (GnuTLS NORMAL), which took AES128-SHA; with an
# RSA certificate they show what the priorities refuse, beside a
# forward-secret RSA suite that is accepted (the certificate works)
mkdir -p "$TMP/r"
openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=localhost \
    -addext 'subjectAltName=DNS:localhost,IP:127.0.0.1' -keyout "$TMP/r/key.pem" -out "$TMP/r/cert.pem" >/dev/null 2>&1 &&
    chmod 600 "$TMP/r/key.pem" || fail "openssl makes an RSA certificate"
start_daemon --quiet --tls-cert "$TMP/r/cert.pem" --tls-key "$TMP/r/key.pem" || fail "the RSA TLS daemon starts"
r=$(hs -tls1_2 -cipher ECDHE-RSA-AES128-GCM-SHA256); TLSFIG="$TLSFIG rsa/tls1_2/ECDHE-RSA-AES128-GCM-SHA256=$r"
[ "$r" = ok ] && ok "RSA certificate, TLS 1.2 with ECDHE-RSA-AES128-GCM-SHA256: accepted" || fail "ECDHE-RSA refused: $(tail -n 5 "$TMP/s.out")"
r=$(hs -tls1_2 -cipher AES128-SHA); TLSFIG="$TLSFIG rsa/tls1_2/AES128-SHA=$r"
[ "$r" = refused ] && ok "RSA certificate, TLS 1.2 with AES128-SHA (RSA key exchange, no AEAD): refused" || fail "AES128-SHA accepted: $(grep -i 'protocol\|cipher' "$TMP/s.out" | head -n 3)"
r=$(hs -tls1_2 -cipher AES256-GCM-SHA384); TLSFIG="$TLSFIG rsa/tls1_2/AES256-GCM-SHA384=$r"
[ "$r" = refused ] && ok "RSA certificate, TLS 1.2 with AES256-GCM-SHA384 (RSA key exchange): refused" || fail "RSA key exchange accepted: $(grep -i 'protocol\|cipher' "$TMP/s.out" | head -n 3)"
r=$(hs -tls1_2 -cipher ECDHE-RSA-AES128-SHA); TLSFIG="$TLSFIG rsa/tls1_2/ECDHE-RSA-AES128-SHA=$r"
[ "$r" = refused ] && ok "RSA certificate, TLS 1.2 with ECDHE-RSA-AES128-SHA (CBC, no AEAD): refused" || fail "a CBC suite accepted"
stop_daemon || fail "the RSA TLS daemon stops cleanly"
mkdir -p "${B:-build}/reliability"
{
    echo "suite daemon_tls.sh"
    echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    "$PY" tests/reliability/stamp.py
    echo "handshakes (openssl s_client against the default priorities):$TLSFIG"
} >"${B:-build}/reliability/tls.txt"

# --tls-priorities: another profile on request
start_daemon --quiet --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/a/key.pem" --tls-priorities 'NORMAL:-VERS-ALL:+VERS-TLS1.2' || fail "--tls-priorities daemon starts"
r=$(hs -tls1_3); [ "$r" = refused ] && ok "--tls-priorities without TLS 1.3: a 1.3 handshake is refused" || fail "--tls-priorities ignored"
r=$(hs -tls1_2); [ "$r" = ok ] && ok "--tls-priorities: TLS 1.2 accepted" || fail "--tls-priorities: 1.2 refused"
stop_daemon

# start-up errors: one line, exit 2
bad() { # NAME ARGS...
    name=$1; shift
    "$PHONGD" --port 0 "$@" >"$TMP/o" 2>"$TMP/e" & p=$!
    # up to 60 s for it to give up (against a hang; a busy machine or valgrind is slow to start)
    i=0; while kill -0 $p 2>/dev/null && [ $i -lt 1200 ]; do sleep 0.05; i=$((i + 1)); done
    if kill -0 $p 2>/dev/null; then kill $p; wait $p; fail "$name: the daemon started"; return; fi
    wait $p; rc=$?
    n=$(wc -l <"$TMP/e")
    [ $rc = 2 ] && [ "$n" = 1 ] && ok "$name: exit 2, one line: $(cat "$TMP/e")" || fail "$name: exit $rc, $n lines: $(cat "$TMP/e")"
}
bad "a missing certificate" --tls-cert "$TMP/none.pem" --tls-key "$TMP/a/key.pem"
bad "a missing key" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/none.pem"
bad "a certificate without its key" --tls-cert "$TMP/a/cert.pem"
printf 'not a certificate\n' >"$TMP/junk.pem"
bad "a certificate that is not PEM" --tls-cert "$TMP/junk.pem" --tls-key "$TMP/a/key.pem"
bad "a key that is not PEM" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/junk.pem"
bad "the key of another certificate" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/b/key.pem"
: >"$TMP/empty.pem"
chmod 600 "$TMP/junk.pem" "$TMP/empty.pem"
bad "an empty key file" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/empty.pem"
# a key others may read (issue 22; failed before: a world-writable key was accepted)
cp "$TMP/a/key.pem" "$TMP/open.pem"; chmod 644 "$TMP/open.pem"
bad "a key file others can read (0644)" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/open.pem"
grep -q 'chmod 600' "$TMP/e" && ok "... and the line says what to do" || fail "key mode line: $(cat "$TMP/e")"
chmod 640 "$TMP/open.pem"
bad "a key file its group can read (0640)" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/open.pem"
chmod 666 "$TMP/open.pem"
bad "a world-writable key file" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/open.pem"
bad "a --tls-priorities GnuTLS does not know" --tls-cert "$TMP/a/cert.pem" --tls-key "$TMP/a/key.pem" --tls-priorities 'NORMAL:+NO-SUCH-THING'
# (exit 2 and one line is also what an unknown option gives: the line must be about the string)
grep -q 'priority string' "$TMP/e" && ok "... the line names the priority string" || fail "priorities line: $(cat "$TMP/e")"

finish
