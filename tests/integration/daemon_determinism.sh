#!/bin/sh
# daemon_determinism.sh -- the same request gives the same bytes, whatever the
# daemon did in between (issue 12). Random scenes, tiny (a few pixels, where
# the ISA-L stream's heap address used to change the deflate bytes) to large
# (several deflate parts on the pool's threads), 8 and 16 bit, RGB and RGBA,
# are rendered repeatedly on one daemon, interleaved in a shuffled order, four
# at a time; every 200 must be byte-identical to that scene's first answer.
# Then the same again on a second and a third daemon (new heap addresses),
# each answer compared with the first daemon's: replicas must agree too.
# These three run with --cache-bytes 0, so that every repeat is rendered and
# encoded afresh (with the response cache on, 7 of 8 repeats would be the
# cache's copy of the first answer, and a render that depends on anything
# but the scene would pass). A fourth daemon runs with the cache on, and its
# answers, most of them the cache's, must equal the fresh ones; /metrics
# shows that the cache did answer and that the fresh daemons' did not.
# A mismatch keeps both bodies in $B/test-logs/determinism/ and says whether
# the decoded pixels differ or only the bytes. SEED=n reproduces the scenes
# and the order; ROUNDS=n repeats each scene n times (default 8). Whether
# the old encoder's address dependence showed depended on where the heap
# landed, so this run catches it often, not always: tests/unit/test_pngdet.c
# is the deterministic check.
. tests/lib.sh
B=${B:-build}
PNGDIFF=$B/tools/pngdiff
KEEP=$B/test-logs/determinism
SEED=${SEED:-$(od -An -N4 -tu4 /dev/urandom | tr -d ' ')}
# Under valgrind (make memcheck) every render is ~50 times slower and now
# every repeat is rendered: fewer scenes and repeats there, where the point
# is the memory errors, not the statistics.
case "$PHONGD" in *valgrind*) : "${ROUNDS:=2}" "${DET_SCENES:=40 5 5}"; export DET_SCENES ;; esac
echo "# SEED=$SEED"

rm -rf "$KEEP"
mkdir -p "$TMP/first"
cat >"$TMP/det.py" <<'PY'
import http.client, json, os, random, subprocess, sys, threading, time

port, seed, rounds, keep, pngdiff, store, run = (int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]),
                                                sys.argv[4], sys.argv[5], sys.argv[6], int(sys.argv[7]))
rng = random.Random(seed)
NTINY, NSMALL, NLARGE = (int(x) for x in os.environ.get("DET_SCENES", "300 20 30").split())

def scene(kind):
    if kind == "large":  # 1 to 8 deflate parts
        w, h = rng.choice([(512, 512), (640, 480), (800, 600), (1024, 768), (300, 900)])
    elif kind == "small":
        w, h = rng.randint(9, 64), rng.randint(9, 64)
    else:             # tiny: the issue's 3 x 2 kind
        w, h = rng.randint(1, 6), rng.randint(1, 6)
    lights = [{"type": "ambient", "color": [rng.random() * 0.3] * 3}]
    for _ in range(rng.randint(0, 3)):
        if rng.random() < 0.5:
            lights.append({"type": "directional",
                           "direction": [rng.uniform(-1, 1), rng.uniform(-1, 1), -1]})
        else:
            lights.append({"type": "point",
                           "position": [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(1, 6)]})
    return {
        "sphere": {"center": [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0],
                   "radius": rng.uniform(0.3, 1.5)},
        "material": {"diffuse": [rng.random() for _ in range(3)],
                     "specular": [rng.random() for _ in range(3)],
                     "shininess": rng.randint(1, 200)},
        "lights": lights,
        "image": {"width": w, "height": h, "samples": rng.randint(1, 3) if w * h < 4096 else 1,
                  "bit_depth": rng.choice([8, 8, 16]), "alpha": rng.random() < 0.3,
                  "encoding": rng.choice(["linear", "srgb"])},
    }

kinds = ["tiny"] * NTINY + ["small"] * NSMALL + ["large"] * NLARGE
rng.shuffle(kinds)
scenes = [json.dumps(scene(kind)).encode() for kind in kinds]
order = [k for k in range(len(scenes)) for _ in range(rounds)]
random.Random(seed * 31 + run).shuffle(order)

first = {}  # the first daemon's first answers, kept in store across daemons
for k in range(len(scenes)):
    f = os.path.join(store, "scene%03d.png" % k)
    if os.path.exists(f):
        with open(f, "rb") as fh: first[k] = fh.read()
lock = threading.Lock()
bad = []       # (scene, repeat index, reason)
errors = []
next_i = [0]
count = [0] * len(scenes)

def post(conn, body):
    conn.request("POST", "/v1/render", body, {"Content-Type": "application/json"})
    r = conn.getresponse()
    return r.status, r.read()

def worker():
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    while True:
        with lock:
            if next_i[0] >= len(order):
                break
            k = order[next_i[0]]; next_i[0] += 1
        try:
            status, data = post(conn, scenes[k])
        except Exception as e:  # a dropped keep-alive connection: one retry on a new one
            conn.close()
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
            try:
                status, data = post(conn, scenes[k])
            except Exception as e2:
                with lock: errors.append("scene %d: %s" % (k, e2))
                continue
        with lock:
            n = count[k]; count[k] += 1
            if status != 200:
                errors.append("scene %d: status %d %s" % (k, status, data[:200]))
            elif k not in first:
                first[k] = data
                with open(os.path.join(store, "scene%03d.png" % k), "wb") as fh: fh.write(data)
            elif data != first[k]:
                bad.append((k, n, data))

t0 = time.time()
threads = [threading.Thread(target=worker) for _ in range(4)]
for t in threads: t.start()
for t in threads: t.join()
dt = time.time() - t0

for k, n, data in bad:
    os.makedirs(keep, exist_ok=True)
    a = os.path.join(keep, "scene%03d.first.png" % k)
    b = os.path.join(keep, "scene%03d.daemon%d.repeat%d.png" % (k, run, n))
    with open(a, "wb") as f: f.write(first[k])
    with open(b, "wb") as f: f.write(data)
    with open(os.path.join(keep, "scene%03d.json" % k), "wb") as f: f.write(scenes[k])
    rc = subprocess.run([pngdiff, a, b], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    how = {0: "decoded pixels identical, only the bytes differ", 1: "DECODED PIXELS DIFFER"}.get(
        rc, "one of them does not decode")
    print("FAIL daemon %d, scene %d repeat %d: %d vs %d bytes; %s; kept %s and %s" % (
        run, k, n, len(first[k]), len(data), how, a, b))
for e in errors[:10]:
    print("FAIL " + e)
sizes = sorted(len(v) for v in first.values())
print("# daemon %d: %d renders of %d scenes (%d to %d bytes), 4 at a time, in %.1f s" % (
    run, len(order), len(scenes), sizes[0] if sizes else 0, sizes[-1] if sizes else 0, dt))
answered = sum(count)
print(("PASS" if answered == len(order) and not errors else "FAIL") +
      " daemon %d: every request answered 200 (%d of %d)" % (run, answered - len(errors), len(order)))
print(("PASS" if not bad else "FAIL") +
      " daemon %d: every answer byte-identical to the scene's first one (%d differ)" % (run, len(bad)))
PY

metric() { curl -s --max-time 30 "$URL/metrics" | sed -n "s/^$1 //p"; }
for run in 1 2 3 4; do
    rm -f "$TMP/daemon.out"
    # daemons 1 to 3: no response cache, every repeat is rendered; 4: the default cache
    [ $run -le 3 ] && cache="--cache-bytes 0" || cache=""
    start_daemon --threads "${DET_THREADS:-4}" --quiet $cache || { fail "daemon $run starts"; continue; }
    # a bound against a hang, not a speed: the run renders ~2800 scenes afresh
    timeout 900 "$PY" "$TMP/det.py" "$PORT" "$SEED" "${ROUNDS:-8}" "$KEEP" "$PNGDIFF" "$TMP/first" "$run" \
        >"$TMP/det$run.out" 2>&1
    rc=$?
    count "$TMP/det$run.out" "the determinism driver"
    [ $rc -eq 0 ] || fail "the determinism driver exited $rc on daemon $run"
    hits=$(metric phongd_cache_hits_total); px=$(metric phongd_pixels_shaded_total)
    echo "# daemon $run ($([ -n "$cache" ] && echo 'no cache' || echo 'cache on')): $hits cache hits, $px pixels shaded"
    if [ -n "$cache" ]; then
        # every repeat rendered: no hit, and the same pixels shaded on each fresh daemon
        [ "$hits" = 0 ] && [ -n "$px" ] && [ "$px" = "${px1:=$px}" ] \
            && ok "daemon $run: no answer came from a cache, every repeat rendered ($px pixels)" \
            || fail "daemon $run: $hits cache hits, $px pixels shaded (daemon 1: $px1)"
    else
        # most answers the cache's: the fresh daemons shaded ROUNDS times the pixels,
        # this one about once each (twice when two workers missed the same scene)
        [ -n "$hits" ] && [ "$hits" -gt 0 ] && [ -n "$px" ] && [ $((px * ${ROUNDS:-8} / 2)) -le "${px1:-0}" ] \
            && ok "daemon $run: $hits answers came from the cache, each equal to the fresh render" \
            || fail "daemon $run: cache hits '$hits', $px pixels shaded (fresh: ${px1:-?}): the cached answers were not tested"
    fi
    stop_daemon && ok "daemon $run exits 0 after the run" || fail "daemon $run exit status"
done
finish
