#!/usr/bin/env python3
"""run.py -- `make bench` / `make bench-quick`: speed against error in one run.

    bench/run.py --mode full|quick --build B --report DIR

Runs, on this machine and in this order: the core's paths in-process
(B/bench/bench_core render: textbook, double, float, auto x sizes, error against
the MPFR reference), the points (bench_core points), the intensities printer
against snprintf + strtod (B/bench/bench_print), the peers (POV-Ray, numpy,
OSMesa gluSphere at several tessellations: whole-process time, error of their PNG
via bench_core compare), and the daemon end to end under wrk. Then writes
DIR/RESULTS.md, DIR/speed-vs-error.png (gnuplot) and DIR/PERFORMANCE.md from the
numbers of this run only. Raw results: B/bench/<mode>/results.json.
Every child process runs under a timeout; a failed step is reported, not hidden.
"""
import argparse
import json
import os
import platform
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(HERE, "peers"))
import gl as gl_peer  # noqa: E402
import pov as pov_peer  # noqa: E402
import scenejson  # noqa: E402
import scaling  # noqa: E402

ALL_SCENES = ["1-default-point", "2-eight-lights", "3-shininess-1e4", "4-far-tiny", "5-16bit",
              "6-samples4", "7-srgb", "8-alpha"]
MODES = {
    "full": dict(scenes=ALL_SCENES, sizes=[256, 512, 1024, 2048], runs=5, budget=1.5e6,
                 pts_time=1000000, pts_err=2000, peer_sizes=[1024], peer_runs=3,
                 slices=[8, 16, 32, 64, 128, 256], wrk_s=3, renders=[256, 512, 1024],
                 points=[1000, 1000000], conns=[1, 4], print_n=1000000),
    "quick": dict(scenes=["1-default-point", "2-eight-lights", "4-far-tiny"], sizes=[256, 512],
                  runs=5, budget=1e6, pts_time=100000, pts_err=200, peer_sizes=[256],
                  peer_runs=1, slices=[8, 32, 128], wrk_s=1, renders=[512], points=[1000],
                  conns=[1, 4], oneshot_sizes=[512], oneshot_runs=5, oneshot_pov_runs=1,
                  scaling_sizes=[512], scaling_s=1, print_n=200000, formats_size=512,
                  startup_runs=7),
}
PY = sys.executable


def log(*a):
    print("bench:", *a, flush=True)


def run(cmd, timeout, **kw):
    """(returncode, stdout, stderr); -9 on timeout."""
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
        return p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as e:
        return -9, (e.stdout or b"").decode() if isinstance(e.stdout, bytes) else (e.stdout or ""), "timeout"


def json_lines(text):
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("JSON "):
            line = line[5:]
        if line.startswith("{"):
            try:
                out.append(json.loads(line))
            except ValueError:
                pass
    return out


def machine():
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "kernel": platform.release(),
            "load": os.getloadavg()}


def scene_file(work, name, size):
    """The bench scene at size x size (image.width/height set, nothing else changed)."""
    with open(os.path.join(HERE, "scenes", name + ".json")) as f:
        doc = json.load(f)
    doc.setdefault("image", {})
    doc["image"]["width"] = size
    doc["image"]["height"] = size
    path = os.path.join(work, "scenes", "%s-%d.json" % (name, size))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    text = json.dumps(doc, sort_keys=True)
    if not os.path.exists(path) or open(path).read() != text:
        with open(path, "w") as f:
            f.write(text)
    return path


# ---------------------------------------------------------------- core

def bench_core(cfg, B, work, refdir, res):
    tool = os.path.join(B, "bench", "bench_core")
    for name in cfg["scenes"]:
        for size in cfg["sizes"]:
            sf = scene_file(work, name, size)
            t0 = time.time()
            rc, out, err = run([tool, "render", sf, "--runs", str(cfg["runs"]), "--ref-dir", refdir,
                                "--budget", "%g" % cfg["budget"]], timeout=240)
            recs = json_lines(out)
            for r in recs:
                r["scene"] = name
            res["ref"] += [r for r in recs if r.get("kind") == "ref"]
            res["core"] += [r for r in recs if r.get("kind") == "core"]
            if rc != 0:
                res["failures"].append("bench_core render %s %d: rc %d %s" % (name, size, rc, err.strip()[:200]))
            log("core %-16s %4d: %d results, %.1f s" % (name, size, len(recs), time.time() - t0))
        sf = scene_file(work, name, 64)
        rc, out, err = run([tool, "points", sf, "--n-err", str(cfg["pts_err"]), "--n-time",
                            str(cfg["pts_time"]), "--runs", str(cfg["runs"])], timeout=120)
        for r in json_lines(out):
            r["scene"] = name
            res["points"].append(r)
        if rc != 0:
            res["failures"].append("bench_core points %s: rc %d %s" % (name, rc, err.strip()[:200]))


# ---------------------------------------------------------------- printer

def bench_print(cfg, B, res):
    """The /v1/intensities printer against snprintf + strtod (bench_print)."""
    rc, out, err = run([os.path.join(B, "bench", "bench_print"), "--n", str(cfg["print_n"]),
                        "--runs", str(cfg["runs"])], timeout=300)
    res["print"] += [r for r in json_lines(out) if r.get("kind") == "print"]
    if rc != 0:
        res["failures"].append("bench_print: rc %d %s" % (rc, err.strip()[:200]))
    for r in res["print"]:
        log("printer: %.1f ms against %.1f ms for snprintf + strtod (%.1fx)" %
            (r["fast_ms"], r["slow_ms"], r["ratio"]))


# ---------------------------------------------------------------- peers

def timed(cmd, runs, cwd, timeout=120):
    """Median whole-process wall time of up to `runs` runs; a process that takes
    more than 1 s is run once (the bench's time budget), which the table shows."""
    ts, last = [], None
    for _ in range(runs):
        t = time.perf_counter()
        last = run(cmd, timeout=timeout, cwd=cwd)
        ts.append(time.perf_counter() - t)
        if last[0] != 0 or ts[-1] > 1.0:
            break
    return statistics.median(ts), len(ts), last


def bench_peers(cfg, B, work, refdir, res):
    tool = os.path.join(B, "bench", "bench_core")
    glbin = os.path.abspath(os.path.join(B, "bench", "gl_sphere"))
    pdir = os.path.abspath(os.path.join(work, "peers"))
    os.makedirs(pdir, exist_ok=True)
    have_pov = shutil.which("povray") is not None
    for name in cfg["scenes"]:
        for size in cfg["peer_sizes"]:
            sf = os.path.abspath(scene_file(work, name, size))
            sc = scenejson.load(sf)
            base = os.path.join(pdir, "%s-%d" % (name, size))
            jobs = []
            if have_pov:
                tr = pov_peer.translate(sc, base + "-pov")
                jobs.append(("POV-Ray", ["povray", os.path.basename(base) + "-pov.ini"],
                             base + "-pov.png", tr))
            else:
                res["failures"].append("povray not installed")
            jobs.append(("numpy", [PY, os.path.join(HERE, "peers", "numpy_peer.py"), sf,
                                   base + "-numpy.png"], base + "-numpy.png",
                         {"exact": True, "notes": ["textbook formulas in float64, np.round (half to even) on the double product"]}))
            trg = gl_peer.translate(sc, base + ".gl")
            for sl in cfg["slices"]:
                jobs.append(("GL %d" % sl, [glbin, base + ".gl", str(sl), base + "-gl%d.png" % sl],
                             base + "-gl%d.png" % sl, trg))
            for label, cmd, png, tr in jobs:
                if os.path.exists(png):
                    os.remove(png)
                med, nruns, (rc, out, err) = timed(cmd, cfg["peer_runs"], pdir)
                rec = {"kind": "peer", "scene": name, "size": size, "peer": label,
                       "median_ms": med * 1e3, "runs": nruns, "rc": rc,
                       "exact_mapping": tr["exact"], "notes": tr["notes"]}
                if rc == 0 and os.path.exists(png):
                    rc2, out2, err2 = run([tool, "compare", sf, png, "--ref-dir", refdir, "--budget",
                                           "%g" % cfg["budget"]], timeout=240)
                    cmp_ = json_lines(out2)
                    if cmp_ and "error" not in cmp_[0]:
                        rec.update({k: v for k, v in cmp_[0].items() if k not in ("kind", "scene", "size")})
                    else:
                        rec["error"] = (cmp_[0].get("error") if cmp_ else err2.strip()[:200])
                else:
                    rec["error"] = "rc %d: %s" % (rc, (err or "").strip()[-200:])
                if "error" in rec:
                    res["failures"].append("peer %s %s %d: %s" % (label, name, size, rec["error"]))
                res["peers"].append(rec)
            log("peers %-16s %4d done" % (name, size))


# ---------------------------------------------------------------- end to end

def start_daemon(B):
    # --cache-bytes 0: wrk repeats one scene, and a cache hit is not a render
    cmd = [os.path.join(B, "phongd"), "--port", "0", "--bind", "127.0.0.1", "--quiet",
           "--max-body", "64M", "--cache-bytes", "0"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t = time.time()
    while time.time() - t < 10:
        line = p.stdout.readline()
        m = re.search(r"listening on (http://127\.0\.0\.1:\d+)", line or "")
        if m:
            return p, m.group(1)
        if p.poll() is not None:
            break
    p.kill()
    return None, None


def stop_daemon(p):
    p.send_signal(signal.SIGTERM)
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def server_timing(url, body_file, reps=7):
    """The Server-Timing header of a warm request: of `reps` requests one after
    the other, the one whose stages add up to the median (the first request
    of a fresh daemon pays its page faults and cold caches)."""
    seen = []
    for _ in range(reps):
        rc, out, _ = run(["curl", "-s", "-D", "-", "-o", "/dev/null", "-H", "Content-Type: application/json",
                          "--data-binary", "@" + body_file, url], timeout=60)
        for line in out.splitlines():
            if line.lower().startswith("server-timing:"):
                v = line.split(":", 1)[1].strip()
                total = sum(float(d) for d in re.findall(r"dur=([0-9.]+)", v))
                seen.append((total, v))
    if not seen:
        return None
    seen.sort()
    return seen[len(seen) // 2][1]


def curl_bench(label, url, path, conns, st):
    """For requests that take seconds (1e6 points), where wrk's fixed duration would
    see none complete: `conns` parallel curl processes, 3 requests one after the
    other with 1 connection, 1 each with more; latencies from curl's time_total, requests/s from the wall time."""
    fmt = "%{http_code} %{time_total}\\n"
    reps = "1 2 3" if conns == 1 else "1"
    cmd = ["sh", "-c", 'for i in ' + reps + '; do curl -s -o /dev/null -w "%s" -H "Content-Type: application/json" '
           '--max-time 60 --data-binary @"%s" "%s"; done' % (fmt, path, url)]
    t = time.perf_counter()
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(conns)]
    lat, errors = [], 0
    for p in procs:
        try:
            out, _ = p.communicate(timeout=200)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
            errors += 1
        toks = out.split()
        for code, tt in zip(toks[0::2], toks[1::2]):
            if code == "200":
                lat.append(float(tt) * 1e6)
            else:
                errors += 1
    wall = time.perf_counter() - t
    rec = {"kind": "e2e", "what": label, "conns": conns, "server_timing": st, "tool": "curl",
           "body_bytes": os.path.getsize(path)}
    if lat:
        lat.sort()
        rec.update({"requests": len(lat), "duration_us": wall * 1e6, "p50_us": lat[len(lat) // 2],
                    "p99_us": lat[-1], "mean_us": sum(lat) / len(lat), "errors": errors, "non2xx": 0,
                    "rps": len(lat) / wall})
    else:
        rec["error"] = "no request completed"
    log("e2e %-32s c%d (curl): %s" % (label, conns, "p50 %.0f ms" % (rec["p50_us"] / 1e3) if lat else rec["error"]))
    return rec


def bench_e2e(cfg, B, work, res):
    if not shutil.which("wrk"):
        res["failures"].append("wrk not installed")
        return
    edir = os.path.join(work, "e2e")
    os.makedirs(edir, exist_ok=True)
    with open(os.path.join(HERE, "scenes", "1-default-point.json")) as f:
        base = json.load(f)
    bodies = []
    for size in cfg["renders"]:
        d = json.loads(json.dumps(base))
        d.setdefault("image", {}).update({"width": size, "height": size})
        path = os.path.join(edir, "render-%d.json" % size)
        with open(path, "w") as f:
            json.dump(d, f)
        bodies.append(("/v1/render %d²" % size, "/v1/render", path))
    import random
    rnd = random.Random(6)
    for n in cfg["points"]:
        path = os.path.join(edir, "points-%d.json" % n)
        if not os.path.exists(path):
            pts = ",".join("[%.4f,%.4f,%.4f]" % (rnd.uniform(-2, 2), rnd.uniform(-2, 2), rnd.uniform(0.1, 2))
                           for _ in range(n))
            with open(path, "w") as f:
                f.write(json.dumps(base)[:-1] + ', "points": [' + pts + "]}")
        bodies.append(("/v1/intensities %s points" % format(n, ","), "/v1/intensities", path))
    p, url = start_daemon(B)
    if not p:
        res["failures"].append("phongd did not start")
        return
    try:
        for label, route, path in bodies:
            st = server_timing(url + route, path, 3 if os.path.getsize(path) > 4 << 20 else 7)
            for c in cfg["conns"]:
                if os.path.getsize(path) > 4 << 20:
                    res["e2e"].append(curl_bench(label, url + route, path, c, st))
                    continue
                thr = min(c, os.cpu_count() or 1)
                cmd = ["wrk", "-t", str(thr), "-c", str(c), "-d", "%ds" % cfg["wrk_s"], "--timeout", "20s",
                       "-s", os.path.join(HERE, "wrk", "post.lua"), url + route]
                rc, out, err = run(cmd, timeout=cfg["wrk_s"] + 40, env=dict(os.environ, BENCH_BODY=path))
                rec = {"kind": "e2e", "what": label, "conns": c, "server_timing": st,
                       "body_bytes": os.path.getsize(path)}
                j = json_lines(out)
                if rc == 0 and j:
                    rec.update(j[0])
                    rec["rps"] = j[0]["requests"] / (j[0]["duration_us"] / 1e6)
                else:
                    rec["error"] = "wrk rc %d %s" % (rc, err.strip()[:200])
                    res["failures"].append("e2e %s c%d: %s" % (label, c, rec["error"]))
                res["e2e"].append(rec)
                log("e2e %-32s c%d: %s" % (label, c, "p50 %.3f ms" % (rec["p50_us"] / 1e3) if "p50_us" in rec else rec.get("error")))
        for c in cfg["conns"]:
            thr = min(c, os.cpu_count() or 1)
            rc, out, err = run(["wrk", "-t", str(thr), "-c", str(c), "-d", "%ds" % cfg["wrk_s"], "-s",
                                os.path.join(HERE, "wrk", "get.lua"), url + "/healthz"],
                               timeout=cfg["wrk_s"] + 40)
            rec = {"kind": "e2e", "what": "GET /healthz", "conns": c}
            j = json_lines(out)
            if rc == 0 and j:
                rec.update(j[0])
                rec["rps"] = j[0]["requests"] / (j[0]["duration_us"] / 1e6)
            else:
                rec["error"] = "wrk rc %d" % rc
            res["e2e"].append(rec)
    finally:
        stop_daemon(p)


# ---------------------------------------------------------------- main

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mode", choices=MODES, default="quick")
    ap.add_argument("--build", default="build")
    ap.add_argument("--report", default=None)
    ap.add_argument("--skip", default="",
                    help="comma list of core,print,peers,e2e,oneshot,scaling,formats,startup to skip")
    ap.add_argument("--only", default="", help="comma list of the steps to run (the others are skipped)")
    a = ap.parse_args()
    cfg = MODES[a.mode]
    B = a.build
    work = os.path.join(B, "bench", a.mode)
    refdir = os.path.join(B, "bench", "ref")
    os.makedirs(work, exist_ok=True)
    report = a.report or work
    os.makedirs(report, exist_ok=True)
    skip = set(filter(None, a.skip.split(",")))
    only = set(filter(None, a.only.split(",")))
    t0 = time.time()
    res = {"mode": a.mode, "config": cfg, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "machine": machine(), "core": [], "ref": [], "points": [], "print": [], "peers": [], "e2e": [],
           "failures": [], "timings": {}}
    for step, fn in (("core", lambda: bench_core(cfg, B, work, refdir, res)),
                     ("print", lambda: bench_print(cfg, B, res)),
                     ("peers", lambda: bench_peers(cfg, B, work, refdir, res)),
                     ("e2e", lambda: bench_e2e(cfg, B, work, res)),
                     ("oneshot", lambda: scaling.bench_oneshot(cfg, B, work, res, run, log, pov_peer,
                                                               scenejson)),
                     ("scaling", lambda: scaling.bench_scaling(cfg, B, work, res, run, log, json_lines)),
                     ("formats", lambda: scaling.bench_formats(cfg, B, work, res, run, log, json_lines)),
                     ("startup", lambda: scaling.bench_startup(cfg, B, work, res, run, log, json_lines))):
        if step in skip or (only and step not in only):
            continue
        t = time.time()
        fn()
        res["timings"][step] = time.time() - t
    res["machine"]["load_after"] = os.getloadavg()
    res["wall_s"] = time.time() - t0
    with open(os.path.join(work, "results.json"), "w") as f:
        json.dump(res, f, indent=1)
    import report as rep
    rep.write_all(res, report, work)
    log("done in %.0f s; report in %s" % (res["wall_s"], report))
    for f_ in res["failures"]:
        log("FAILED:", f_)


if __name__ == "__main__":
    main()
