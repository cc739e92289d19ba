#!/usr/bin/env python3
"""cache_load.py CACHED_URL PLAIN_URL [SCENES] [REQUESTS] [THREADS] [SAVE]

The response cache under concurrent mixed load: SCENES distinct scenes (renders
and intensities, some spelled two ways, both must get the same answer), each
first answered by PLAIN_URL (a daemon with --cache-bytes 0: the reference
bytes), then REQUESTS requests spread over THREADS threads to CACHED_URL (a
daemon with a cache small enough to evict all the time), as POST and as
GET ?scene=, in a seeded random order. Every answer must be the reference's
bytes, ETag and Content-Type for its scene. Prints "ok - ..." / "FAIL - ..."
lines (tests/lib.sh's tally) and "# " notes. The first wrong answer and its
reference are written to SAVE.got and SAVE.want when SAVE is given.
"""
import base64
import json
import os
import random
import subprocess
import sys
import tempfile
import threading
import urllib.error
import urllib.request

cached, plain = sys.argv[1], sys.argv[2]
nscenes = int(sys.argv[3]) if len(sys.argv) > 3 else 120
nreq = int(sys.argv[4]) if len(sys.argv) > 4 else 900
nthreads = int(sys.argv[5]) if len(sys.argv) > 5 else 8
seed = 14
rng = random.Random(seed)


def scene(i):
    """Scene i: (endpoint, JSON text, another spelling of the same scene)."""
    r = random.Random(i)
    if i % 4 == 3:
        pts = [[r.uniform(-2, 2), r.uniform(-2, 2), r.uniform(0.1, 2)] for _ in range(1 + i % 7)]
        s = {"sphere": {"radius": 1 + (i % 5) / 8}, "points": pts, "terms": i % 8 == 3}
        return "/v1/intensities", s
    s = {"sphere": {"radius": 0.5 + (i % 9) / 10},
         "image": {"width": 8 + i % 13, "height": 6 + i % 11,
                   "background": [(i % 3) / 4, (i % 5) / 8, (i % 7) / 12]},
         "material": {"specular": [0.5, 0.5, 0.5], "shininess": i % 17}}
    if i % 5 == 0:
        s["lights"] = [{"type": "point", "position": [i % 4, 2, 3]}]
    return "/v1/render", s


def respell(s):
    """The same scene written otherwise: keys reversed, integers as floats."""
    def walk(v):
        if isinstance(v, dict):
            return {k: walk(v[k]) for k in reversed(list(v))}
        if isinstance(v, list):
            return [walk(x) for x in v]
        if isinstance(v, bool):
            return v
        if isinstance(v, int) and not isinstance(v, bool):
            return float(v)
        return v
    return walk(s)


def fetch(base, path, body, get):
    data = json.dumps(body, separators=(",", ":")).encode()
    if get:
        q = base64.urlsafe_b64encode(data).rstrip(b"=").decode()
        req = urllib.request.Request(base + path + "?scene=" + q)
    else:
        req = urllib.request.Request(base + path, data=data,
                                     headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return (r.status, r.read(), r.headers.get("ETag"), r.headers.get("Content-Type"),
                    r.headers.get("Server-Timing") or "")
    except urllib.error.HTTPError as e:
        return (e.code, e.read(), None, None, "")


scenes = [scene(i) for i in range(nscenes)]
ref = []
for path, s in scenes:
    st, body, tag, ct, _ = fetch(plain, path, s, False)
    if st != 200:
        print(f"FAIL - the reference daemon answers scene {len(ref)} with {st}: {body[:200]!r}")
        sys.exit(1)
    ref.append((body, tag, ct))
tags = {t for _, t, _ in ref}
print(f"ok - the cache-off daemon answers {nscenes} scenes, {len(tags)} distinct ETags")

wrong = []
same_pixels = []  # other PNG bytes, the same pixels: the encoder, not the cache
hits = [0]
pngdiff = os.path.join(os.environ.get("B", "build"), "tools", "pngdiff")


def pixels_equal(a, b):
    with tempfile.TemporaryDirectory() as d:
        pa, pb = os.path.join(d, "a.png"), os.path.join(d, "b.png")
        open(pa, "wb").write(a)
        open(pb, "wb").write(b)
        return subprocess.run([pngdiff, pa, pb], capture_output=True).returncode == 0
lock = threading.Lock()
plan = [(rng.randrange(nscenes), rng.random() < 0.5, rng.random() < 0.3) for _ in range(nreq)]


def worker(part):
    for i, get, other in part:
        path, s = scenes[i]
        st, body, tag, ct, timing = fetch(cached, path, respell(s) if other else s, get)
        with lock:
            if 'cache;desc="hit"' in timing:
                hits[0] += 1
            if (st, body, tag, ct) == (200,) + ref[i]:
                continue
            if (st, tag, ct) == (200, ref[i][1], ref[i][2]) and ct == "image/png" and \
                    pixels_equal(body, ref[i][0]):
                same_pixels.append(i)
            else:
                wrong.append((i, get, other, st, tag, ref[i][1], len(body), len(ref[i][0])))
                if len(wrong) == 1 and len(sys.argv) > 6:
                    open(sys.argv[6] + ".got", "wb").write(body)
                    open(sys.argv[6] + ".want", "wb").write(ref[i][0])


threads = [threading.Thread(target=worker, args=(plan[k::nthreads],)) for k in range(nthreads)]
for t in threads:
    t.start()
for t in threads:
    t.join()
for w in wrong[:10]:
    print("# wrong: scene %d get=%s respelt=%s status %s tag %s (want %s) %d bytes (want %d)" % w)
if not wrong:
    print(f"ok - {nreq} concurrent requests ({nthreads} threads, POST and GET, some respelt) "
          f"all got their own scene's pixels, ETag and type: the cache never answered for "
          f"another scene")
else:
    print(f"FAIL - {len(wrong)} of {nreq} concurrent answers were not their scene's")
if not same_pixels:
    print(f"ok - and every answer is the cache-off daemon's bytes, byte for byte")
else:
    print(f"FAIL - {len(same_pixels)} answers (scenes {sorted(set(same_pixels))[:8]}) had their "
          f"scene's pixels in other PNG bytes than the cache-off daemon's: the encoder is not "
          f"deterministic under load, which a strong ETag forbids (not a cache error)")
if hits[0] > 0 and hits[0] < nreq:
    print(f"ok - the load mixed cache hits and misses ({hits[0]} hits of {nreq})")
else:
    print(f"FAIL - the load was not a mix of hits and misses ({hits[0]} hits of {nreq})")
