#!/bin/sh
# man.sh -- the man pages phongd(8), phong(1) and phongd-tiles(1), as the
# build makes them from docs/man/*.scd ($B/man): `man -l` shows them without
# a warning (the check lintian runs); each has its sections; every option
# the programs' --help prints (read from the programs now, so that an option
# added later and not documented fails here) is in its page, each phongd
# option's entry with its PHONGD_* variable and --help's default; and the
# EXAMPLES run as written (those that need systemd aside), in a scratch
# folder with $B on PATH, the port 8089 replaced by a free one.
. tests/lib.sh
B=${B:-build}
ROOT=$(pwd)
BIN=$ROOT/$B
export MANWIDTH=100 LC_ALL=C.UTF-8

for page in phongd.8 phong.1 phongd-tiles.1; do
    f=$B/man/$page
    if [ ! -s "$f" ]; then fail "$f was built"; continue; fi
    ok "$f was built"
    man --warnings -E UTF-8 -l -Tutf8 -Z "$f" >/dev/null 2>"$TMP/$page.warn"
    [ ! -s "$TMP/$page.warn" ] && ok "$page: man --warnings is silent" \
        || fail "$page: man --warnings: $(head -n 3 "$TMP/$page.warn")"
    man -P cat -l "$f" 2>/dev/null | sed 's/.\x08//g' >"$TMP/$page.txt"
    head -n 1 "$TMP/$page.txt" | grep -q "^${page%.*}(${page##*.})" && ok "man -l $page shows ${page%.*}(${page##*.})" \
        || fail "man -l $page shows ${page%.*}(${page##*.}): $(head -n 1 "$TMP/$page.txt")"
    secs="NAME SYNOPSIS DESCRIPTION OPTIONS EXIT_STATUS EXAMPLES SEE_ALSO"
    [ "$page" = phongd.8 ] && secs="$secs ENDPOINTS SIGNALS ENVIRONMENT FILES"
    for s in $secs; do
        s=$(echo "$s" | tr _ ' ')
        grep -qx "$s" "$TMP/$page.txt" && ok "$page has $s" || fail "$page has the section $s"
    done
done

# --help of each program, and the options its page must name
"$PHONGD" --help >"$TMP/phongd.help" 2>&1
"$B/phong" >"$TMP/phong.help" 2>&1
"$B/phong" render --help >>"$TMP/phong.help" 2>&1
"$B/phongd-tiles" --help >"$TMP/phongd-tiles.help" 2>&1
"$PY" tests/package/mancheck.py "$TMP/phongd.8.txt" "$TMP/phongd.help" --env >"$TMP/m1" 2>&1
count "$TMP/m1" "mancheck.py phongd.8"
"$PY" tests/package/mancheck.py "$TMP/phong.1.txt" "$TMP/phong.help" --env >"$TMP/m2" 2>&1
count "$TMP/m2" "mancheck.py phong.1"
"$PY" tests/package/mancheck.py "$TMP/phongd-tiles.1.txt" "$TMP/phongd-tiles.help" >"$TMP/m3" 2>&1
count "$TMP/m3" "mancheck.py phongd-tiles.1"
# the signals and exit statuses the daemon has
for w in SIGTERM SIGHUP; do
    grep -q "^ *$w" "$TMP/phongd.8.txt" && ok "phongd.8 describes $w" || fail "phongd.8 describes $w"
done

# The examples: each ``` block of docs/man/PAGE.scd's EXAMPLES, as written
# (scdoc's \\ is a \), but for the port.
free_port() { "$PY" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
mkdir -p "$TMP/ex"
for scd in docs/man/*.scd; do
    awk -v dir="$TMP/ex" -v p="$(basename "$scd" .scd)" '
        /^# / { inex = ($0 == "# EXAMPLES") }
        inex && /^```/ { if (inb) { inb = 0; close(f) } else { inb = 1; n++; f = dir "/" p "." n; printf "" > f }; next }
        inb { print >> f }' "$scd"
done
n=0
for ex in "$TMP"/ex/*; do
    name=$(basename "$ex")
    if grep -q -e systemctl -e journalctl "$ex"; then echo "# $name needs systemd as PID 1: not run"; continue; fi
    n=$((n + 1))
    port=$(free_port)
    sed -e 's/\\\\/\\/g' -e "s/8089/$port/g" "$ex" >"$TMP/$name.sh"
    rm -rf "$TMP/run"; mkdir -p "$TMP/run"
    if (cd "$TMP/run" && PATH="$BIN:$PATH" timeout 120 sh -e "$TMP/$name.sh") >"$TMP/$name.out" 2>"$TMP/$name.err"; then
        ok "example $name runs as written"
    else
        fail "example $name runs as written: $(tail -n 3 "$TMP/$name.err")"
    fi
    # every file it writes with -o is a whole PNG
    for o in $(grep -o -- '-o [^ ]*' "$TMP/$name.sh" | awk '{print $2}'); do
        [ "$o" = - ] && continue
        if [ -s "$TMP/run/$o" ] && [ "$(head -c 8 "$TMP/run/$o" | od -An -tx1 | tr -d ' ')" = 89504e470d0a1a0a ]; then
            ok "example $name writes the PNG $o"
        elif grep -q "|| echo \"exit" "$TMP/$name.sh" && grep -q '^exit 1$' "$TMP/$name.out" && grep -q '"status":422' "$TMP/$name.err"; then
            ok "example $name is refused with a 422 problem and exit status 1, as it says"
        else
            fail "example $name writes the PNG $o"
        fi
    done
done
[ "$n" -ge 4 ] && ok "$n examples were run" || fail "only $n examples were run"
finish
