#!/usr/bin/env python3
"""exact_report.py -- the cost of the correctly rounded intensities (issue 24)
into bench/EXACT.md: make bench-exact (and make bench) run it.

    bench/exact_report.py [BUILD] [OUT.md]      N=1000000 RUNS=3

Rows: build/bench/bench_exact on the bench scenes, rgb alone and with terms,
in-process against 1.1's kernel side by side (their ratio, and which try
decided the points), one grazing-light set, and bench/exact_e2e.py for POST
/v1/intensities end to end. Every figure is from this run; a ratio is of
medians measured alternately in the same process (or against the baseline
daemon running beside), so a busy machine slows both sides alike.
"""
import datetime
import json
import os
import platform
import subprocess
import sys

B = sys.argv[1] if len(sys.argv) > 1 else "build"
OUT = sys.argv[2] if len(sys.argv) > 2 else "bench/EXACT.md"
N = os.environ.get("N", "1000000")
RUNS = os.environ.get("RUNS", "3")
SCENES = ["1-default-point", "2-eight-lights", "3-shininess-1e4", "4-far-tiny"]
# bench/exact/64-lights.json: 63 lights of every kind and an ambient one, the
# default light limit


def row(args):
    out = subprocess.run(args, capture_output=True, text=True, timeout=1800)
    for line in out.stdout.splitlines():
        if line.startswith("{"):
            return json.loads(line)
    sys.exit("no result from %s: %s" % (" ".join(args), out.stderr[-300:]))


def cpu():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main():
    tool = os.path.join(B, "bench", "bench_exact")
    rows = []
    for sc in SCENES:
        for terms in ("0", "1"):
            rows.append(row([tool, "bench/scenes/%s.json" % sc, "--n", N, "--runs", RUNS, "--terms", terms]))
    # the most lights the default limits allow (64), on a tenth of the points
    for terms in ("0", "1"):
        rows.append(row([tool, "bench/exact/64-lights.json", "--n", str(max(1, int(N) // 10)), "--runs", RUNS,
                         "--terms", terms]))
    hard = row([tool, "bench/scenes/2-eight-lights.json", "--n", str(min(int(N), 200000)), "--runs", RUNS,
                "--terms", "1", "--hard", "1"])
    e2e = row([sys.executable, "bench/exact_e2e.py", B])
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    L = ["# Correctly rounded intensities: the cost",
         "",
         "Written by `bench/exact_report.py` (`make bench-exact`) on %s, %d online CPUs, %s. "
         "The 1.1 kernel (`bench/baseline/phong_points_1.1.c`) and the correctly rounded one run alternately in one "
         "process on the same points (the scene's sphere, uniform directions, 0.5 r to 2 r), %s runs each, "
         "medians of the thread's CPU time (steadier than wall time on a shared machine). \"past first try\": points some of whose values the first try (double-double, or long double where that one does not run) could not round; "
         "\"MPFR\": points that needed MPFR after the pairs (of the first 200 000 points)." % (
             cpu(), os.cpu_count() or 0, now, RUNS),
         "",
         "| scene | values | points | 1.1 ms | 1.2 ms | ratio | past first try | MPFR |",
         "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows + [hard]:
        name = os.path.basename(r["scene"]).replace(".json", "") + (" (every point grazed by a directional light)" if r["hard"] else "")
        L.append("| %s | %s | %s | %.1f | %.1f | %.2f | %.3f %% | %.4f %% |" % (
            name, "rgb and terms" if r["terms"] else "rgb", format(r["n"], ","), r["base_ms"], r["exact_ms"],
            r["ratio"], 100 * r["slow_fraction"], 100 * r["mpfr_fraction"]))
    L += ["",
          "End to end: `POST /v1/intensities`, %s points of `%s` with `\"terms\": true`, the daemon against "
          "`phongd-base` (the same daemon with the 1.1 kernel) running beside it, requests alternating, "
          "curl's total time, median of %d: 1.1 %.3f s, 1.2 %.3f s, ratio %.2f (answers %s)." % (
              format(e2e["points"], ","), os.path.basename(e2e["scene"]), e2e["runs"], e2e["base_s"],
              e2e["exact_s"], e2e["ratio"],
              "identical" if e2e["identical_answers"] else "differ where 1.1 was not correctly rounded"),
          "",
          "Issue 24's targets are at most 2x in-process for 10^6 points and at most 1.2x end to end; "
          "the ratios above say whether this run met them.",
          ""]
    with open(OUT, "w") as f:
        f.write("\n".join(L))
    print("\n".join(L))


if __name__ == "__main__":
    main()
