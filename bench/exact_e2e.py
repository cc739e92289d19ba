#!/usr/bin/env python3
"""exact_e2e.py -- POST /v1/intensities end to end: the correctly rounded
daemon against the same daemon built with 1.1's points kernel
($B/bench/phongd-base, mk/bench.mk), side by side in one run.

    bench/exact_e2e.py [BUILD]      N=1000000 RUNS=5 SCENE=bench/scenes/1-default-point.json

Both daemons run at once on 127.0.0.1 (--port 0, --cache-bytes 0); the
requests go to them alternately, one at a time, with curl (the body of N
points with "terms": true, written once), and the medians of curl's total
time are compared. Prints one JSON object. Not part of make test.
"""
import json
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile

B = sys.argv[1] if len(sys.argv) > 1 else "build"
N = int(os.environ.get("N", "1000000"))
RUNS = int(os.environ.get("RUNS", "5"))
SCENE = os.environ.get("SCENE", "bench/scenes/1-default-point.json")


def start(prog):
    p = subprocess.Popen([prog, "--port", "0", "--quiet", "--max-body", "256M", "--cache-bytes", "0"],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = p.stdout.readline()
    m = re.search(r":(\d+)\s*$", line)
    if not m:
        p.kill()
        sys.exit("no ready line from %s: %r" % (prog, line))
    return p, int(m.group(1))


def main():
    with open(SCENE) as f:
        scene = json.load(f)
    rnd = random.Random(24)
    scene["terms"] = True
    scene["points"] = [[round(rnd.uniform(-2, 2), 4), round(rnd.uniform(-2, 2), 4), round(rnd.uniform(0.1, 2), 4)]
                       for _ in range(N)]
    tmp = tempfile.mkdtemp()
    body = os.path.join(tmp, "body.json")
    with open(body, "w") as f:
        json.dump(scene, f, separators=(",", ":"))
    daemons = {"exact": start(os.path.join(B, "phongd")), "base": start(os.path.join(B, "bench", "phongd-base"))}
    times = {k: [] for k in daemons}
    sizes = {}
    try:
        for r in range(RUNS + 1):
            for name, (_, port) in daemons.items():
                out = subprocess.run(["curl", "-s", "-o", os.path.join(tmp, name + ".out"), "-w",
                                      "%{http_code} %{time_total} %{size_download}",
                                      "-H", "Content-Type: application/json", "--data-binary", "@" + body,
                                      "http://127.0.0.1:%d/v1/intensities" % port],
                                     capture_output=True, text=True, timeout=300).stdout.split()
                if out[0] != "200":
                    sys.exit("%s answered %s" % (name, out[0]))
                if r > 0:  # the first round warms both up
                    times[name].append(float(out[1]))
                sizes[name] = int(out[2])
    finally:
        for p, _ in daemons.values():
            p.terminate()
            p.wait()
    med = {k: statistics.median(v) for k, v in times.items()}
    same = open(os.path.join(tmp, "exact.out"), "rb").read() == open(os.path.join(tmp, "base.out"), "rb").read()
    print(json.dumps({"kind": "exact_e2e", "scene": SCENE, "points": N, "terms": True, "runs": RUNS,
                      "base_s": round(med["base"], 4), "exact_s": round(med["exact"], 4),
                      "ratio": round(med["exact"] / med["base"], 3), "bytes": sizes,
                      "identical_answers": same}))


if __name__ == "__main__":
    main()
