#!/bin/sh
# tests/reliability/worstcase.sh -- `make worstcase`: the most expensive
# requests the default limits accept (work exactly 2^31, in every shape:
# 4096^2 x 8^2 samples x 2 lights down to 256 x 512 x 16^2 x 64), timed on
# one core on the FLOAT and the DOUBLE path (tests/tools/worstcase.c), then
# the slowest end to end through a daemon with --threads 1. The figures go
# to $B/reliability/worstcase.txt and into tests/RELIABILITY.md (a section
# report.py keeps). Not part of make test: each shape is about a minute of
# one core on the DOUBLE path; SHAPES="NAME ..." times only those.
. tests/lib.sh
B=${B:-build}
WC=$B/tools/worstcase
mkdir -p "$TMP/s"
# NAME W H K M: lights are m spots (non-integer exponent, specular) plus an
# ambient one (not counted), the sphere fills the frame, shininess 37.3
"$PY" - "$TMP/s" "${SHAPES:-}" <<'PY'
import json, os, sys
d = sys.argv[1]
only = sys.argv[2].split()
shapes = [("4096x4096_k8_m1", 4096, 4096, 8, 1), ("4096x4096_k4_m7", 4096, 4096, 4, 7),
          ("4096x4096_k2_m31", 4096, 4096, 2, 31), ("2048x2048_k16_m1", 2048, 2048, 16, 1),
          ("512x512_k16_m31", 512, 512, 16, 31), ("256x512_k16_m63", 256, 512, 16, 63)]
for name, w, h, k, m in shapes:
    assert w * h * k * k * (1 + m) == 2 ** 31, name
    if only and name not in only:
        continue
    lights = [{"type": "ambient", "color": [0.1, 0.1, 0.1]}]
    for i in range(m):
        lights.append({"type": "spot", "position": [2 + 0.1 * i, 3, 4], "direction": [-2 - 0.1 * i, -3, -4],
                       "cutoff": 60, "exponent": 7.5, "diffuse": [0.02, 0.02, 0.02], "specular": [0.02, 0.02, 0.02],
                       "attenuation": [1, 0.01, 0.001]})
    s = {"sphere": {}, "material": {"specular": [0.5, 0.5, 0.5], "shininess": 37.3},
         "camera": {"eye": [0, 0, 1.3]}, "lights": lights,
         "image": {"width": w, "height": h, "samples": k}}
    json.dump(s, open(os.path.join(d, name + ".json"), "w"))
PY
"$WC" "$TMP"/s/*.json >"$TMP/wc.out" 2>&1 || fail "worstcase: $(tail -n 3 "$TMP/wc.out")"
cat "$TMP/wc.out" | sed "s#$TMP/s/##; s/^/# /"
n=$(grep -c 'work 2147483648 ' "$TMP/wc.out")
want=$((2 * $(ls "$TMP"/s/*.json | wc -l)))
[ "$n" = "$want" ] && ok "$((want / 2)) shapes of work 2^31 accepted and timed on both paths" || fail "timed $n of $want"
worst() { grep "path $1 " "$TMP/wc.out" | sort -t' ' -k9 -g | tail -n 1; }
wf=$(worst float); wd=$(worst double)
grep 'path float (used double)' "$TMP/wc.out" >/dev/null && echo "# (a FLOAT render the float kernel does not take is a DOUBLE one)"
# the slowest shape end to end, one thread: parse, shade, encode
slow=$(echo "$wf
$wd" | sort -t' ' -k9 -g | tail -n 1 | sed 's/:.*//')
start_daemon --quiet --threads 1 --deadline 0 || { fail "daemon starts"; finish; exit 1; }
t=$(curl -s --max-time 600 -D "$TMP/h" -o "$TMP/out.png" -w '%{http_code} %{time_total}' -H 'Content-Type: application/json' --data-binary @"$slow" "$URL/v1/render")
stop_daemon
st=$(sed -n 's/^Server-Timing: //ip' "$TMP/h" | tr -d '\r')
echo "# end to end, $(basename "$slow"), --threads 1 --deadline 0: $t s; Server-Timing: $st"
case "$t" in 200*) ok "the slowest shape renders end to end (200)" ;; *) fail "end to end: $t" ;; esac
mkdir -p "$B/reliability"
{
    echo "suite worstcase.sh"
    echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    echo "limit work 2147483648 (2^31), max pixels 4096x4096, max lights 64"
    grep ': work ' "$TMP/wc.out" | sed "s#$TMP/s/##; s#\\.json: work 2147483648 path #_#; s/ (used \\([a-z]*\\)) cpu_s \\([0-9.]*\\) wall_s \\([0-9.]*\\)/ \\2 s CPU (\\3 s wall, \\1 path used)/"
    echo "worst_float $(echo "$wf" | sed "s#$TMP/s/##; s/\\.json.*cpu_s \\([0-9.]*\\).*/: \\1 s CPU/")"
    echo "worst_double $(echo "$wd" | sed "s#$TMP/s/##; s/\\.json.*cpu_s \\([0-9.]*\\).*/: \\1 s CPU/")"
    echo "end_to_end $(basename "$slow" .json), one thread: HTTP ${t% *}, ${t#* } s ($st)"
    echo "machine $(sed -n 's/^model name.*: //p' /proc/cpuinfo | head -n 1), shared with other work at the time"
    echo "result $PASSED passed, $FAILED failed"
} >"$B/reliability/worstcase.txt"
$PY tests/reliability/section.py tests/RELIABILITY.md worstcase "make worstcase: the most expensive accepted request, one core" <"$B/reliability/worstcase.txt"
finish
