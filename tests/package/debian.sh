#!/bin/sh
# debian.sh -- the debian/ folder and the Makefile's stages, without building
# the package (tests/package/deb-run does that, in make test-package):
# the package's version is the source's (tools/deb-build --changelog, also
# for a PHONGD_VERSION newer than debian/changelog); Build-Depends are the
# build stage of deps.txt; the package stage holds the packaging tools and
# the test stage none of them; each goal installs the stages it needs
# (a dry run of make); every lintian override says why.
. tests/lib.sh
version=$(sed -n 's/^#define PHONGD_VERSION "\(.*\)"$/\1/p' src/service/handler.h)
[ -n "$version" ] && ok "PHONGD_VERSION is $version" || fail "PHONGD_VERSION in src/service/handler.h"

# The changelog the package gets: its newest entry is $version-1 ...
tools/deb-build --changelog >"$TMP/changelog" 2>"$TMP/cl.err"
v=$(dpkg-parsechangelog -l "$TMP/changelog" -S Version 2>&1)
[ "$v" = "$version-1" ] && ok "the package's version is $version-1, the source's" \
    || fail "the package's version is $version-1: got '$v' $(cat "$TMP/cl.err")"
top=$(dpkg-parsechangelog -l debian/changelog -S Version)
dpkg --compare-versions "${top%-*}" le "$version" && ok "debian/changelog ($top) is not ahead of the source ($version)" \
    || fail "debian/changelog ($top) is ahead of the source ($version)"
# ... also when the source moves on and debian/changelog does not (a copy
# of the tree's debian/, tools/ and handler.h with the version raised)
mkdir -p "$TMP/t/src/service" "$TMP/t/tools"
cp -r debian "$TMP/t/"; cp tools/deb-build "$TMP/t/tools/"
sed 's/^#define PHONGD_VERSION ".*"$/#define PHONGD_VERSION "99.1.0"/' src/service/handler.h >"$TMP/t/src/service/handler.h"
"$TMP/t/tools/deb-build" --changelog >"$TMP/changelog2" 2>"$TMP/cl2.err"
v2=$(dpkg-parsechangelog -l "$TMP/changelog2" -S Version 2>&1)
n2=$(grep -c "^phongd (" "$TMP/changelog2")
n1=$(grep -c "^phongd (" debian/changelog)
[ "$v2" = 99.1.0-1 ] && [ "$n2" -eq $((n1 + 1)) ] \
    && ok "a PHONGD_VERSION of 99.1.0 makes a package 99.1.0-1 with one entry more" \
    || fail "a PHONGD_VERSION of 99.1.0 makes a package 99.1.0-1: got '$v2' ($n2 entries) $(cat "$TMP/cl2.err")"

# Build-Depends and deps.txt
stage() { awk -v s="$1" '$1 == s { print $2 }' deps.txt | sort -u; }
bd=$(sed -n '/^Build-Depends:/,/^[A-Z]/p' debian/control | sed '$d' | sed 's/^Build-Depends://' |
    tr ',' '\n' | sed 's/(.*)//; s/ //g' | grep . | grep -v '^debhelper-compat$' | sort -u)
want=$( { stage build | grep -v -x build-essential; echo scdoc; } | sort -u)
[ -n "$bd" ] && [ "$bd" = "$want" ] && ok "Build-Depends are deps.txt's build stage (and scdoc for the man pages)" \
    || fail "Build-Depends and deps.txt's build stage differ: $(printf '%s\n%s\n' "$bd" "$want" | sort | uniq -u | tr '\n' ' ')"
grep -q '^Build-Depends:.*debhelper-compat (= 13)' debian/control && ok "debhelper compat 13" || fail "debhelper compat 13"
grep -q '^Depends:.*\${shlibs:Depends}' debian/control && ok "Depends has \${shlibs:Depends}" || fail "Depends has \${shlibs:Depends}"
for p in debhelper dpkg-dev fakeroot lintian scdoc; do
    stage package | grep -qx "$p" && ok "the package stage of deps.txt has $p" || fail "the package stage of deps.txt has $p"
done
for p in debhelper lintian fakeroot; do
    stage test | grep -qx "$p" && fail "the test stage of deps.txt has $p (make test must not need it)" \
        || ok "the test stage does not have $p"
done

# What each goal installs (a dry run: nothing is built or installed).
plan() { env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL -u MAKEOVERRIDES -u DEPS_STAGES \
    make -n -B "$@" B="$TMP/mk" 2>&1 | sed -n 's/^tools\/deps.sh\( .*\)$/\1/p' | head -n 1; }
for g in "run:build" ":build" "test:build test" "install:build package" "deb:build package" \
         "test-package:build package test"; do
    goal=${g%%:*}; want=${g#*:}
    got=$(plan $goal)
    [ "$got" = " $want" ] && ok "make $goal installs the stages: $want" || fail "make $goal installs '$want': got '$got'"
done

# make install with its defaults (PREFIX=/usr/local) into a DESTDIR: the
# FHS places, and a unit that runs the installed phongd with its settings.
# DEPS_STAGES= : this test installs no Debian package.
env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL -u MAKEOVERRIDES make install DEPS_STAGES= B="${B:-build}" \
    DESTDIR="$TMP/dest" >"$TMP/install.log" 2>&1 && ok "make install DESTDIR=... works" \
    || fail "make install DESTDIR=...: $(tail -n 5 "$TMP/install.log")"
for f in bin/phongd bin/phong bin/phongd-tiles share/man/man8/phongd.8 share/man/man1/phong.1 \
         share/man/man1/phongd-tiles.1 etc/phongd/phongd.conf lib/systemd/system/phongd.service \
         share/doc/phongd/scene-v1.1.md; do
    [ -s "$TMP/dest/usr/local/$f" ] && ok "make install puts /usr/local/$f" || fail "make install puts /usr/local/$f"
done
u=$TMP/dest/usr/local/lib/systemd/system/phongd.service
grep -qx 'ExecStart=/usr/local/bin/phongd' "$u" && grep -qx 'EnvironmentFile=-/usr/local/etc/phongd/phongd.conf' "$u" \
    && ok "the installed unit runs /usr/local/bin/phongd with /usr/local/etc/phongd/phongd.conf" \
    || fail "the installed unit's paths: $(grep -e ^ExecStart -e ^EnvironmentFile "$u")"

# lintian overrides: each one has a comment above it
for f in debian/*.lintian-overrides; do
    [ -f "$f" ] || continue
    awk 'NF && !/^#/ { if (prev !~ /^#/) { print "FAIL " FILENAME ": no comment above: " $0; bad = 1 } else print "PASS " FILENAME ": " $1 " " $2 " says why" }
         { prev = $0 }' "$f" >"$TMP/ov"
    count "$TMP/ov" "the overrides of $f"
done
# the maintainer scripts are shell that parses
for f in debian/postinst debian/postrm; do
    sh -n "$f" && ok "$f parses" || fail "$f parses"
done
finish
