#!/bin/sh
# unit.sh -- deploy/phongd.service and deploy/phongd.conf, as the package
# installs them: `systemd-analyze verify` is clean (on a copy whose
# ExecStart is this build's phongd, since /usr/bin/phongd need not be
# installed), `systemd-analyze security --offline=yes` rates it 2.0 or less,
# it has the sandbox settings the issue names, Type=notify and a SIGHUP
# reload; its MemoryMax= is the Kubernetes manifest's memory limit and the
# configuration file runs the daemon with the manifest's --max-body and
# --max-inflight (the limits that memory is for); the configuration file
# names every option of --help as PHONGD_*, and every line of it is one the
# daemon takes.
. tests/lib.sh
U=deploy/phongd.service
C=deploy/phongd.conf
K=deploy/kubernetes.yaml
case "$PHONGD" in /*) BIN=$PHONGD ;; *) BIN=$(pwd)/$PHONGD ;; esac

if ! command -v systemd-analyze >/dev/null; then
    fail "systemd-analyze is installed (the test stage of deps.txt has systemd)"
else
    sed "s#^ExecStart=/usr/bin/phongd#ExecStart=$BIN#" "$U" >"$TMP/phongd.service"
    grep -q "^ExecStart=$BIN" "$TMP/phongd.service" && ok "the unit runs /usr/bin/phongd (rewritten here to $PHONGD)" \
        || fail "the unit has ExecStart=/usr/bin/phongd"
    # --man=no: the man page is not installed here; tests/package/deb-run
    # verifies the packaged unit with its man page.
    if systemd-analyze verify --man=no "$TMP/phongd.service" >"$TMP/verify" 2>&1 && [ ! -s "$TMP/verify" ]; then
        ok "systemd-analyze verify: clean"
    else
        fail "systemd-analyze verify: $(head -n 5 "$TMP/verify")"
    fi
    systemd-analyze security --offline=yes "$TMP/phongd.service" >"$TMP/sec" 2>&1
    score=$(sed -n 's/.*Overall exposure level for phongd.service: \([0-9.]*\).*/\1/p' "$TMP/sec")
    if [ -n "$score" ] && awk -v s="$score" 'BEGIN { exit !(s <= 2.0) }'; then
        ok "systemd-analyze security --offline=yes: exposure $score, at most 2.0"
    else
        fail "systemd-analyze security --offline=yes: exposure '${score}' over 2.0: $(grep '✗' "$TMP/sec" | head -n 10)"
    fi
fi

# The settings the issue asks for, each as written.
for d in Type=notify DynamicUser=yes ProtectSystem=strict ProtectHome=yes PrivateTmp=yes \
         PrivateDevices=yes NoNewPrivileges=yes CapabilityBoundingSet= \
         'RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX' SystemCallFilter=@system-service \
         EnvironmentFile=-/etc/phongd/phongd.conf 'ExecReload=/bin/kill -HUP $MAINPID' \
         WantedBy=multi-user.target; do
    grep -qxF "$d" "$U" && ok "the unit says $d" || fail "the unit says $d"
done

# MemoryMax= and the manifest's limit, in bytes.
bytes() {
    echo "$1" | awk '{ n = $0 + 0; u = $0; sub(/^[0-9.]+/, "", u)
        m["K"] = 2^10; m["M"] = 2^20; m["G"] = 2^30; m["Ki"] = 2^10; m["Mi"] = 2^20; m["Gi"] = 2^30; m[""] = 1
        if (!(u in m)) { print "bad"; exit } printf "%.0f\n", n * m[u] }'
}
mm=$(sed -n 's/^MemoryMax=//p' "$U")
kl=$(awk '/limits:/ { l = 1 } l && /memory:/ { print $2; exit }' "$K")
if [ -n "$mm" ] && [ -n "$kl" ] && [ "$(bytes "$mm")" = "$(bytes "$kl")" ]; then
    ok "MemoryMax=$mm is the Kubernetes manifest's memory limit ($kl)"
else
    fail "MemoryMax=${mm:-unset} is the Kubernetes manifest's memory limit (${kl:-none})"
fi
# MemoryMax= stands for the manifest's limits: the configuration file sets
# every option the manifest's daemon runs with (but where it listens) to the
# manifest's value, so that the same memory bound holds.
awk '/^ *args:/ { a = 1; next } a && /^ *- / { sub(/^ *- /, ""); gsub(/"/, ""); print; next } a { exit }' "$K" >"$TMP/kargs"
[ -s "$TMP/kargs" ] && ok "the manifest's daemon has $(grep -c '^--' "$TMP/kargs") options" || fail "the manifest's args"
awk '/^--/ { if (o) print o, "1"; o = $0; next } o { print o, $0; o = "" } END { if (o) print o, "1" }' "$TMP/kargs" |
while read -r o kv; do
    case "$o" in --bind|--port) continue ;; esac
    var=PHONGD_$(echo "${o#--}" | tr 'a-z-' 'A-Z_')
    cv=$(sed -n "s/^$var=//p" "$C")
    if [ -n "$cv" ] && [ "$(bytes "$kv")" = "$(bytes "$cv")" ]; then echo "PASS $C sets $var=$cv, the manifest's $o $kv"
    else echo "FAIL $C sets $var to the manifest's $o $kv (MemoryMax= is the manifest's limit for its options): got '$cv'"; fi
done >"$TMP/kcheck"
count "$TMP/kcheck" "the manifest's options in $C"

# Every option of --help is in the configuration file, set or commented out.
help=$("$PHONGD" --help 2>&1)
opts=$(echo "$help" | sed -n 's/^  \(--[a-z-]*\) .*/\1/p' | grep -v -x -e --help)
[ -n "$opts" ] && ok "--help lists $(echo "$opts" | wc -l) options" || fail "--help lists options"
for o in $opts; do
    var=PHONGD_$(echo "${o#--}" | tr 'a-z-' 'A-Z_')
    grep -q "^#\{0,1\}$var=" "$C" && ok "$C has $var" || fail "$C has $var (the option $o)"
done
# Every variable it names is an option of --help ...
for v in $(sed -n 's/^#\{0,1\}\(PHONGD_[A-Z_]*\)=.*/\1/p' "$C" | sort -u); do
    o=--$(echo "${v#PHONGD_}" | tr 'A-Z_' 'a-z-')
    echo "$opts" | grep -qx -- "$o" && ok "$v in $C is the option $o" || fail "$v in $C is no option of --help"
done
# ... and every assignment in it, commented out or not, is one the daemon takes: the
# whole file as the environment, with each commented line uncommented.
sed -n 's/^#\{0,1\}\(PHONGD_[A-Z_]*=.*\)$/\1/p' "$C" >"$TMP/all.env"
n=$(wc -l <"$TMP/all.env")
if env -i $(cat "$TMP/all.env" | grep -v -e '^PHONGD_TLS_' -e '^PHONGD_AUTH_TOKEN_FILE=') "$PHONGD" --help >/dev/null 2>"$TMP/env.err"; then
    ok "the daemon takes the file's $n assignments (files left out)"
else
    fail "the daemon takes the file's assignments: $(cat "$TMP/env.err")"
fi
# ... and what the file sets: the daemon starts with it (the unit's way)
set -a; . "./$C"; set +a
start_daemon --quiet && ok "the daemon starts with $C as its environment" || fail "the daemon starts with $C"
stop_daemon
finish
