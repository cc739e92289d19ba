#!/bin/sh
# The Dockerfile mirrors the tested build (no Docker engine runs here):
# multi-stage on debian:bookworm-slim; each stage installs exactly its stage's
# packages of deps.txt, read from deps.txt itself (the same awk the Dockerfile
# runs, applied here to the real file, must give the same list this test reads
# from deps.txt); the build stage runs the same `make` target as a developer
# (a dry run shows it builds build/phongd and installs only the build stage);
# the runtime stage has every shared library build/phongd needs, a non-root
# user, EXPOSE 8080, a HEALTHCHECK on /healthz with curl, STOPSIGNAL SIGTERM
# and --bind 0.0.0.0.
. tests/lib.sh
D=Dockerfile
[ -f "$D" ] && ok "there is a Dockerfile" || { fail "there is a Dockerfile"; finish; exit; }

# deps.txt, read independently: the packages of stage $1, sorted.
stage_pkgs() {
    while read -r st pkg rest; do
        case "$st" in ''|\#*) continue ;; esac
        [ "$st" = "$1" ] && echo "$pkg"
    done < deps.txt | sort -u
}
# The Dockerfile's lines of stage N (1 = first FROM), continuation lines joined.
stage_text() {
    sed -e ':a' -e '/\\$/N; s/\\\n/ /; ta' "$D" | awk -v n="$1" '/^FROM /{s++} s==n'
}
nfrom=$(grep -c '^FROM debian:bookworm-slim' "$D")
[ "$nfrom" -eq 2 ] && [ "$(grep -c '^FROM ' "$D")" -eq 2 ] \
    && ok "two stages, both FROM debian:bookworm-slim" || fail "two stages, both FROM debian:bookworm-slim ($nfrom)"
stage_text 1 | grep -q '^FROM debian:bookworm-slim AS build' && ok "the first stage is named build" \
    || fail "the first stage is named build"

for n in 1 2; do
    want=$([ $n -eq 1 ] && echo build || echo runtime)
    txt=$(stage_text $n)
    echo "$txt" | grep -q '^COPY deps.txt ' && ok "stage $want copies deps.txt" || fail "stage $want copies deps.txt"
    # the install pipeline of this stage, as written: awk '...' FILE | xargs apt-get install
    prog=$(echo "$txt" | sed -n "s/.*awk '\([^']*\)' [^ |]*deps.txt *| *xargs apt-get install -y --no-install-recommends.*/\1/p" | head -n1)
    if [ -z "$prog" ]; then fail "stage $want installs with awk '...' deps.txt | xargs apt-get install"; continue; fi
    got=$(awk "$prog" deps.txt | sort -u)
    exp=$(stage_pkgs $want)
    if [ -n "$exp" ] && [ "$got" = "$exp" ]; then
        ok "stage $want installs exactly the $want packages of deps.txt ($(echo "$exp" | wc -l))"
    else
        fail "stage $want installs exactly the $want packages of deps.txt: got [$(echo $got)], want [$(echo $exp)]"
    fi
    n_inst=$(echo "$txt" | grep -c 'apt-get install')
    [ "$n_inst" -eq 1 ] && ok "stage $want installs packages in one place only" \
        || fail "stage $want installs packages in one place only ($n_inst)"
done

# The build stage's make command, run dry here: the same target, the same binary.
mk=$(stage_text 1 | sed -n 's/^RUN \(make[^&]*\).*/\1/p' | head -n1)
if [ -n "$mk" ]; then
    ok "the build stage runs make ($mk)"
    # shellcheck disable=SC2086
    # as in the image: no B, no variables inherited from an outer make
    plan=$(env -u B -u MAKEFLAGS -u MFLAGS -u MAKELEVEL -u MAKEOVERRIDES \
        make -n -B $(echo "$mk" | sed 's/^make//') 2>&1)
    echo "$plan" | grep -q -- '-o build/phongd ' && ok "that make builds build/phongd" \
        || fail "that make builds build/phongd: $(echo "$plan" | tail -n 3)"
    echo "$plan" | grep -q '^tools/deps.sh build$' && ok "that make installs only the build stage of deps.txt" \
        || fail "that make installs only the build stage of deps.txt: $(echo "$plan" | grep deps.sh)"
else
    fail "the build stage runs make"
fi
stage_text 2 | grep -q '^COPY --from=build /src/build/phongd ' && ok "the runtime stage copies build/phongd from the build stage" \
    || fail "the runtime stage copies build/phongd from the build stage"
stage_text 1 | grep -q '^WORKDIR /src' && ok "the build stage works in /src" || fail "the build stage works in /src"

# The runtime stage has every shared library the binary needs: each NEEDED
# library's Debian package is a runtime package or part of every Debian
# system (an Essential package or something one depends on, so in
# bookworm-slim).
rt=$(stage_pkgs runtime)
dpkg-query -W -f='${Package}\t${Essential}\t${Pre-Depends}, ${Depends}\n' 2>/dev/null | awk -F'\t' '
    { deps[$1] = $3; if ($2 == "yes") { base[$1] = 1; todo[++n] = $1 } }
    END {
        for (i = 1; i <= n; i++) {
            m = split(deps[todo[i]], d, ",")
            for (j = 1; j <= m; j++) {
                split(d[j], alt, "|"); name = alt[1]
                gsub(/\(.*\)|:any| /, "", name)
                if (name != "" && !(name in base) && (name in deps)) { base[name] = 1; todo[++n] = name }
            }
        }
        for (p in base) print p
    }' | sort > "$TMP/base"
grep -qx libc6 "$TMP/base" && ok "libc6 is part of every Debian system" || fail "libc6 is part of every Debian system (the Essential closure)"
if [ -x "$PHONGD" ] && command -v readelf >/dev/null; then
    needed=$(readelf -d "$PHONGD" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p')
    [ -n "$needed" ] && ok "$PHONGD has NEEDED libraries ($(echo $needed))" || fail "$PHONGD has NEEDED libraries"
    for so in $needed; do
        # `make sanitize` links the sanitizer runtimes; the image never does.
        case "$so" in libasan.so*|libubsan.so*|liblsan.so*|libtsan.so*) continue ;; esac
        path=$(ldd "$PHONGD" | awk -v so="$so" '$1==so {print $3}')
        real=$(readlink -f "$path" 2>/dev/null)
        pkg=$(dpkg -S "$path" 2>/dev/null | head -n1 | cut -d: -f1)
        [ -z "$pkg" ] && pkg=$(dpkg -S "$real" 2>/dev/null | head -n1 | cut -d: -f1)
        if echo "$rt" | grep -qx "$pkg" || grep -qx "$pkg" "$TMP/base"; then
            ok "$so ($pkg) is in the runtime image"
        else
            fail "$so (${pkg:-no package}) is in the runtime image: add 'runtime $pkg' to deps.txt"
        fi
    done
else
    fail "$PHONGD exists (to check its shared libraries against the runtime packages)"
fi
echo "$rt" | grep -qx curl && ok "curl (for the HEALTHCHECK) is a runtime package" || fail "curl (for the HEALTHCHECK) is a runtime package"

r=$(stage_text 2)
u=$(echo "$r" | sed -n 's/^USER  *\([^ ]*\).*/\1/p' | tail -n1)
[ -n "$u" ] && [ "$u" != root ] && [ "$u" != 0 ] && echo "$r" | grep -q "useradd.* $u\$" \
    && ok "the runtime stage runs as the non-root user $u it creates" || fail "the runtime stage runs as a non-root user it creates ($u)"
echo "$r" | grep -qx 'EXPOSE 8080' && ok "EXPOSE 8080" || fail "EXPOSE 8080"
echo "$r" | grep -qx 'STOPSIGNAL SIGTERM' && ok "STOPSIGNAL SIGTERM" || fail "STOPSIGNAL SIGTERM"
echo "$r" | grep -q '^HEALTHCHECK .*CMD curl -fsS http://127.0.0.1:8080/healthz' \
    && ok "HEALTHCHECK asks /healthz with curl" || fail "HEALTHCHECK asks /healthz with curl"
echo "$r" | grep -E '^(CMD|ENTRYPOINT) ' | grep -q '"--bind", "0.0.0.0"' \
    && ok "the daemon is started with --bind 0.0.0.0" || fail "the daemon is started with --bind 0.0.0.0"
# The port in CMD, HEALTHCHECK and EXPOSE is the daemon's default, and the flags exist.
grep -q 'PHONGD_DEFAULT_PORT  *8080u' src/service/config.h && ok "8080 is the daemon's default port" \
    || fail "8080 is the daemon's default port"
if [ -x "$PHONGD" ]; then
    help=$("$PHONGD" --help 2>&1)
    for f in --bind --port; do
        echo "$help" | grep -q -- "$f" && ok "phongd --help knows $f" || fail "phongd --help knows $f"
    done
fi
grep -qx 'build/' .dockerignore 2>/dev/null && ok ".dockerignore keeps the host's build/ out of the image" \
    || fail ".dockerignore keeps the host's build/ out of the image"
finish
