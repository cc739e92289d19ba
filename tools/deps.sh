#!/bin/sh
# Install the Debian packages of the given stages (see deps.txt) that are missing.
# Idempotent: installs nothing and touches no package list when all are present.
# Usage: tools/deps.sh build [test ...]
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
stages=" $* "
missing=""
while read -r stage pkg; do
    case "$stage" in ''|\#*) continue ;; esac
    case "$stages" in *" $stage "*) ;; *) continue ;; esac
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
        case " $missing " in *" $pkg "*) ;; *) missing="$missing $pkg" ;; esac
    fi
done < "$here/deps.txt"
[ -z "$missing" ] && exit 0
echo "deps: installing:$missing"
sudo=""
if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null 2>&1 || { echo "deps: need root (or sudo) to install:$missing" >&2; exit 1; }
    sudo=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
# shellcheck disable=SC2086
$sudo apt-get install -y -qq --no-install-recommends $missing
