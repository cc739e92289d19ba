"""report.py -- RESULTS.md, speed-vs-error.png and PERFORMANCE.md from one run's results.

Called by run.py with the run's results; also usable alone to redraw a report:
    /usr/bin/python3 bench/report.py build/bench/full/results.json bench
Every number in the three files comes from that results.json: nothing is typed in.
"""
import json
import math
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "peers"))

PATHS = [("textbook", 1), ("double", 1), ("float", 1), ("auto", 1), ("auto", 2)]


def fmt_ms(v):
    if v is None:
        return "–"
    if v >= 100:
        return "%.0f" % v
    if v >= 10:
        return "%.1f" % v
    if v >= 1:
        return "%.2f" % v
    return "%.3f" % v


def pct(v):
    return "–" if v is None else "%.3f %%" % (100.0 * v)


def core_index(res):
    return {(r["scene"], r["size"], r["path"], r["threads"]): r for r in res["core"]}


def headline(res):
    """The figures the issue asks for, each with where it comes from."""
    ci = core_index(res)
    h = {}
    sizes = sorted({r["size"] for r in res["core"]})
    big = 1024 if 1024 in sizes else (sizes[-1] if sizes else None)
    h["ratio_size"] = big
    ratios = []
    for sc in sorted({r["scene"] for r in res["core"]}):
        t, a = ci.get((sc, big, "textbook", 1)), ci.get((sc, big, "auto", 1))
        if t and a and a["median_ms"] > 0:
            ratios.append((sc, t["median_ms"] / a["median_ms"], a))
    h["ratios"] = ratios
    d = ci.get(("1-default-point", big, "auto", 2)) or ci.get(("1-default-point", big, "auto", 1))
    h["default_big_ms"] = d["median_ms"] if d else None
    h["default_big_threads"] = d["threads"] if d else None
    e2e = {(r["what"], r["conns"]): r for r in res["e2e"] if "p50_us" in r}
    h["e2e"] = e2e
    pts = [r for r in res["points"] if "median_ms" in r]
    h["points"] = pts
    return h


def targets(res):
    """Issue 6's "what the numbers should show", checked against this run."""
    ci = core_index(res)
    h = headline(res)
    e = h["e2e"]
    rows = []

    def row(what, value, ok):
        rows.append("| %s | %s | %s |" % (what, value, "met" if ok else "**not met**"))
    if h["ratios"]:
        worst = min(h["ratios"], key=lambda x: x[1])
        row("fast path ≥ 10× textbook at %d² at ≤ 1 LSB (every scene)" % h["ratio_size"],
            "%.1f× to %.1f× (lowest: %s); max %d LSB" % (worst[1], max(r for _, r, _ in h["ratios"]),
                                                          worst[0], max(a["max_lsb"] for _, _, a in h["ratios"])),
            worst[1] >= 10 and all(a["max_lsb"] <= 1 for _, _, a in h["ratios"]))
    # Ratios measured side by side in this run (bench/scaling.py), so that they
    # hold on any machine; the absolute times are in the tables below.
    for o in res.get("oneshot", []):
        want = {512: 200, 2048: 150}.get(o["size"])
        if want:
            row("one-shot `phong render` ≥ %d× POV-Ray at %d² (whole processes)" % (want, o["size"]),
                "%.0f× (%.2f ms against %.0f ms)" % (o["ratio"], o["phong_ms"], o["pov_ms"]), o["ratio"] >= want)
    sc = res.get("scaling") or {}
    cores = sc.get("cores") or 1
    for r in sc.get("sizes", []):
        if "lone_over_t1" in r:
            row("lone request p50 ≤ %.2f × T1 (1.2 / %d cores) at %d²" % (1.2 / cores, cores, r["size"]),
                "%.2f × T1 (%.2f ms, T1 %.2f ms)" % (r["lone_over_t1"], r["lone"]["p50_us"] / 1e3,
                                                     r["t1"]["p50_us"] / 1e3),
                r["lone_over_t1"] <= 1.2 / cores)
            row("4 connections ≥ 0.9 × cores / T1 at %d²" % r["size"],
                "%.2f of %.0f/s (%.0f/s)" % (r["four_over_ideal"], cores / (r["t1"]["p50_us"] / 1e6),
                                             r["four"]["rps"]),
                r["four_over_ideal"] >= 0.9)
    ov = sc.get("overhead")
    if ov:
        floor = ov.get("nginx_static_p50_us")
        row("HTTP overhead of a 16 × 16 render ≤ 60 µs (1-connection p50 against in-process)",
            "%.0f µs (%.0f against %.1f µs)%s" % (
                ov["overhead_us"], ov["http_p50_us"], ov["inproc_p50_us"],
                "; nginx serves the same PNG as a static file at a p50 of %.0f µs, the loopback "
                "floor on this machine" % floor if floor else ""),
            ov["overhead_us"] <= 60)
    for p in res.get("print", []):
        row("intensities printer ≥ 3× snprintf + strtod (%s doubles in [0, 1), 1 thread)" %
            format(p["doubles"], ","), "%.1f× (%s ms against %s ms)" % (
                p["ratio"], fmt_ms(p["fast_ms"]), fmt_ms(p["slow_ms"])), p["ratio"] >= 3)
    slower, better = [], []
    for pr in res["peers"]:
        a = ci.get((pr["scene"], pr["size"], "auto", 1))
        if not a or "max_lsb" not in pr:
            continue
        if pr["median_ms"] <= a["median_ms"]:
            slower.append("%s on %s" % (pr["peer"], pr["scene"]))
        if pr["max_lsb"] < a["max_lsb"] or (pr["max_lsb"] == a["max_lsb"] and pr["exact_frac"] > a["exact_frac"]):
            better.append("%s on %s (%d LSB, %s exact)" % (pr["peer"], pr["scene"], pr["max_lsb"],
                                                          pct(pr["exact_frac"])))
    if res["peers"]:
        row("every peer slower per image", "all slower" if not slower else "faster: " + ", ".join(slower),
            not slower)
        row("no peer more accurate on any scene (interior max LSB, then exact fraction)",
            "none" if not better else "more accurate: " + ", ".join(better), not better)
    fm = [r for r in res.get("formats", []) if "inproc" in r]
    if fm:
        for fmt, what in (("exr16", "half"), ("exr32", "float")):
            worst = max(fm, key=lambda r: r["inproc"][fmt]["median_ms"] / r["inproc"]["png16"]["median_ms"])
            ratio = worst["inproc"][fmt]["median_ms"] / worst["inproc"]["png16"]["median_ms"]
            row("EXR (%s) at most 1.5× the 16-bit PNG of the same scene, in process, same threads" % what,
                "worst %.2f× (%s, %d²)" % (ratio, worst["scene"], worst["size"]), ratio <= 1.5)

        def daemon_ms(r, f):  # the daemon's shade + encode (Server-Timing) of one format
            d = r.get("daemon", {}).get(f, {})
            return d["shade"] + d["encode"] if "shade" in d and "encode" in d else None
        dm = [r for r in fm if all(daemon_ms(r, f) for f in ("png16", "exr16", "exr32"))]
        for fmt, what in (("exr16", "half"), ("exr32", "float")):
            if not dm:
                break
            worst = max(dm, key=lambda r: daemon_ms(r, fmt) / daemon_ms(r, "png16"))
            ratio = daemon_ms(worst, fmt) / daemon_ms(worst, "png16")
            row("EXR (%s) at most 1.5× the 16-bit PNG of the same scene, daemon's Server-Timing "
                "(shade + encode)" % what, "worst %.2f× (%s, %d²)" % (ratio, worst["scene"], worst["size"]),
                ratio <= 1.5)
    if not rows:
        return []
    return ["## Against the targets\n", "Every target is a ratio of two figures measured one after the "
            "other in this run, so that it holds on any machine.\n",
            "| target | this run | |", "| --- | --- | --- |"] + rows + [""] + scaling_tables(res)


def scaling_tables(res):
    """The figures behind the ratio targets."""
    L = []
    sc = res.get("scaling") or {}
    if sc.get("sizes"):
        L += ["## Using the machine\n",
              "T1 is the 1-connection p50 of `phongd --threads 1`; the other columns are the default "
              "daemon (%d cores) in the same run.\n" % sc.get("cores", 1),
              "| size | T1 | lone request | lone / T1 | 4 connections | of cores / T1 |",
              "| --- | ---: | ---: | ---: | ---: | ---: |"]
        for r in sc["sizes"]:
            if "lone_over_t1" in r:
                L.append("| %d² | %.2f ms | %.2f ms | %.2f | %.0f/s | %.2f |" % (
                    r["size"], r["t1"]["p50_us"] / 1e3, r["lone"]["p50_us"] / 1e3, r["lone_over_t1"],
                    r["four"]["rps"], r["four_over_ideal"]))
        L.append("")
    ce = [c for c in sc.get("ceiling", []) if "p50_us" in c]
    if ce:
        L += ["The HTTP ceiling on this machine: nginx serving the same 512² PNG as a static file "
              "over loopback.\n", "| connections | p50 | requests/s |", "| ---: | ---: | ---: |"]
        for c in ce:
            L.append("| %d | %.3f ms | %.0f/s |" % (c["conns"], c["p50_us"] / 1e3, c["rps"]))
        L.append("")
    if res.get("oneshot"):
        L += ["One-shot renders as whole processes (start-up, parse, render, PNG, exit), runs interleaved:\n",
              "| size | `phong render` | POV-Ray 3.7 | ratio |", "| ---: | ---: | ---: | ---: |"]
        for o in res["oneshot"]:
            L.append("| %d² | %.2f ms (%d runs) | %.0f ms (%d runs) | %.0f× |" % (
                o["size"], o["phong_ms"], o["phong_runs"], o["pov_ms"], o["pov_runs"], o["ratio"]))
        L.append("")
    return L


def write_results(res, out, plot_name):
    L = []
    m = res["machine"]
    cfg = res["config"]
    L.append("# Benchmark results: speed against error\n")
    L.append("Generated by `make %s` (bench/run.py, mode `%s`) on %s. **Do not edit by hand**: "
             "rerun the command.\n" % ("bench" if res["mode"] == "full" else "bench-quick",
                                       res["mode"], res["date"]))
    L.append("| machine | |\n| --- | --- |")
    L.append("| CPU | %s |" % m["cpu"])
    L.append("| cores | %s |" % m["cores"])
    L.append("| kernel | %s |" % m["kernel"])
    L.append("| load average before (1, 5, 15 min) | %s |" % ", ".join("%.2f" % x for x in m["load"]))
    L.append("| load average after | %s |" % ", ".join("%.2f" % x for x in m.get("load_after", [])))
    L.append("| wall time of the run | %.0f s (core %s s, peers %s s, end to end %s s) |\n" % (
        res["wall_s"], *("%.0f" % res["timings"].get(k, 0) for k in ("core", "peers", "e2e"))))
    busy = max(list(m["load"])[:1] + list(m.get("load_after", []))[:1] or [0])
    if m["cores"] and busy > 0.75 * m["cores"]:
        L.append("**The machine was busy during this run** (load average up to %.1f on %d cores, "
                 "from other processes as well as this benchmark): every time below is inflated "
                 "by the competition for the cores; the errors are not affected.\n" % (busy, m["cores"]))
    if res["failures"]:
        L.append("**Steps that failed in this run** (their rows are missing below):\n")
        for f in res["failures"]:
            L.append("- %s" % f)
        L.append("")
    h = headline(res)
    L.append("## Headline\n")
    if h["ratios"]:
        L.append("Fast path (auto, 1 thread) against the textbook baseline at %d²:\n" % h["ratio_size"])
        L.append("| scene | textbook / auto | auto used | auto max LSB | auto exact | contract holds |")
        L.append("| --- | ---: | --- | ---: | ---: | --- |")
        ci = core_index(res)
        for sc, ratio, a in h["ratios"]:
            L.append("| %s | %.1f× | %s | %d | %s | %s |" % (sc, ratio, a["used"], a["max_lsb"],
                                                          pct(a["exact_frac"]),
                                                          "yes" if a["contract_ok"] else "**no**"))
        L.append("")
    e2e = h["e2e"]
    bullets = []
    for key, text in ((("/v1/render 512²", 1), "`/v1/render` 512², 1 connection: p50 %.3f ms, p99 %.3f ms"),
                      (("/v1/render 1024²", 1), "`/v1/render` 1024², 1 connection: p50 %.3f ms, p99 %.3f ms"),
                      (("/v1/intensities 1,000,000 points", 1),
                       "`/v1/intensities` 1 000 000 points, 1 connection: p50 %.3f ms, p99 %.3f ms")):
        if key in e2e:
            bullets.append(text % (e2e[key]["p50_us"] / 1e3, e2e[key]["p99_us"] / 1e3))
    for key in (("/v1/render 512²", 4),):
        if key in e2e:
            bullets.append("`/v1/render` 512², 4 connections: %.0f requests/s" % e2e[key]["rps"])
    if h["default_big_ms"] is not None:
        bullets.append("in-process 1024² render of the default scene (auto, %d threads): %s ms" %
                       (h["default_big_threads"], fmt_ms(h["default_big_ms"])))
    for p in h["points"]:
        if p["scene"] == "1-default-point":
            bullets.append("in-process %s intensities (phong_shade_points, default scene): %s ms" %
                           (format(p["n_time"], ","), fmt_ms(p["median_ms"])))
    for b in bullets:
        L.append("- " + b)
    L.append("")
    L.extend(targets(res))
    import scaling as _scaling
    L.extend(_scaling.formats_tables(res))
    L.append("![speed against error](%s)\n" % plot_name)
    L.append("The plot: one panel per scene at %s², x = the largest error in LSB over the interior "
             "pixels (exact images are drawn at 0.1 so that they show on a log axis), y = the time "
             "per image (core paths in-process on 1 thread; peers whole-process). Lower left is "
             "better.\n" % "/".join(str(s) for s in cfg["peer_sizes"]))

    # ---- core
    L.append("## Core paths, in-process\n")
    L.append("Median of %d runs (after one warm-up run; a configuration slower than 0.3 s a run "
             "counts its first run instead) of `phong_render` (or the textbook "
             "baseline `bench/textbook.c`) in one process; `auto ×2` uses 2 threads. Error against "
             "the MPFR reference (`tests/ref/ref_mpfr.c`): *max* = largest difference in LSB over "
             "the interior pixels, *exact* = fraction of interior channel values equal to the "
             "correctly rounded value, *edge* = largest difference over pixels whose centre ray "
             "passes within 1.5 pixel footprints of the silhouette (counted apart), *ok* = the "
             "contract's image bound (≤ 1 LSB everywhere and ≥ 99.9 %% exact, pixels within "
             "1e-6 r of the silhouette excepted). *rows*: when the reference of a whole image would "
             "cost more than %g sample-light evaluations, error is measured on every *n*-th row "
             "only (rows n/2, n/2 + n, ...), the timing is always of the whole image.\n" %
             (cfg["runs"], cfg["budget"]))
    ci = core_index(res)
    scenes = []
    for r in res["core"]:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    for sc in scenes:
        L.append("### %s\n" % sc)
        L.append("| size | path | used | ms | ns/pixel | vs textbook | max LSB | exact | edge max | ok | rows |")
        L.append("| ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |")
        for size in cfg["sizes"]:
            tb = ci.get((sc, size, "textbook", 1))
            for p, t in PATHS:
                r = ci.get((sc, size, p, t))
                if not r:
                    continue
                ratio = "%.1f×" % (tb["median_ms"] / r["median_ms"]) if tb and r["median_ms"] > 0 else "–"
                L.append("| %d² | %s | %s | %s | %.1f | %s | %d | %s | %d | %s | %s |" % (
                    size, p + (" ×%d" % t if t > 1 else ""), r["used"], fmt_ms(r["median_ms"]),
                    r["median_ms"] * 1e6 / (size * size), ratio, r["max_lsb"], pct(r["exact_frac"]),
                    r["edge_max"], "yes" if r["contract_ok"] else "**no**",
                    "all" if r["step"] == 1 else "1/%d" % r["step"]))
        L.append("")
    refs = res["ref"]
    if refs:
        fresh = sum(r["seconds"] for r in refs if not r["cached"])
        L.append("Reference: %d scene×size images, %d computed in this run (%.0f s, 2 processes), "
                 "%d from the cache (`$(B)/bench/ref/`, B = the build directory).\n" % (
                     len(refs), sum(1 for r in refs if not r["cached"]), fresh,
                     sum(1 for r in refs if r["cached"])))

    # ---- points
    if res["points"]:
        L.append("## Points (`phong_shade_points`)\n")
        L.append("Time: median of %d runs over n points in one call, 1 thread. Error: %d random "
                 "points (uniform directions, 0.5 r to 2 r from the centre) against "
                 "`ref_shade_point`, in units of the contract's bound "
                 "1e-12 · max(1, |v|) · max(1, sqrt(n/1e6)) (≤ 1 holds it).\n" % (cfg["runs"], cfg["pts_err"]))
        L.append("| scene | n | ms | ns/point | max scaled error |")
        L.append("| --- | ---: | ---: | ---: | ---: |")
        for p in res["points"]:
            L.append("| %s | %s | %s | %.1f | %.3g |" % (p["scene"], format(p["n_time"], ","),
                                                     fmt_ms(p["median_ms"]),
                                                     p["median_ms"] * 1e6 / p["n_time"], p["max_scaled_err"]))
        L.append("")

    # ---- printer
    if res.get("print"):
        L.append("## The intensities printer (`bench/bench_print.c`)\n")
        L.append("`intensities_to_json` (1 thread) on n points of random doubles in [0, 1), "
                 "against the obvious printer: `snprintf` with %%.15g, %%.16g, %%.17g, each read back "
                 "with `strtod` until one round-trips. Median of %d runs each.\n" % cfg["runs"])
        L.append("| doubles | printer ms | ns/double | snprintf + strtod ms | ratio |")
        L.append("| ---: | ---: | ---: | ---: | ---: |")
        for p in res["print"]:
            L.append("| %s | %s | %.1f | %s | %.1f× |" % (format(p["doubles"], ","), fmt_ms(p["fast_ms"]),
                                                       p["ns_per_double"], fmt_ms(p["slow_ms"]), p["ratio"]))
        L.append("")

    # ---- e2e
    if res["e2e"]:
        L.append("## End to end: the daemon under wrk\n")
        L.append("`phongd --port 0 --quiet --max-body 64M --cache-bytes 0` on 127.0.0.1, `wrk -t min(c, cores) -c c -d %ds` "
                 "with `bench/wrk/post.lua` POSTing the default-with-one-point-light scene (wrk runs "
                 "on the same %s cores as the daemon). Server-Timing: of 7 `curl -D` of the "
                 "same request one after the other (3 for bodies over 4 MiB), the one whose stages add up "
                 "to the median. The daemon gives a render a second thread (and the PNG encoder its "
                 "parts' threads) only when no other render or intensities request is in flight. Requests that take seconds (1 000 000 points, a 24 MB body), where wrk's "
                 "fixed duration would see none complete, are timed with curl instead: 3 requests one after "
                 "the other with 1 connection, c parallel single requests with c (p99 = the slowest).\n" % (cfg["wrk_s"], res["machine"]["cores"]))
        L.append("| request | conns | requests/s | p50 ms | p99 ms | errors | body | Server-Timing |")
        L.append("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
        for r in res["e2e"]:
            if "p50_us" not in r:
                L.append("| %s | %d | – | – | – | %s | | |" % (r["what"], r["conns"], r.get("error", "")))
                continue
            L.append("| %s | %d | %s | %.3f | %.3f | %d | %s | %s |" % (
                r["what"] + (" (curl)" if r.get("tool") == "curl" else ""),
                r["conns"], "%.0f" % r["rps"] if r["rps"] >= 10 else "%.2f" % r["rps"], r["p50_us"] / 1e3, r["p99_us"] / 1e3,
                r["errors"] + r["non2xx"], format(r.get("body_bytes", 0), ",") if r.get("body_bytes") else "",
                "`%s`" % r["server_timing"] if r.get("server_timing") else ""))
        L.append("")

    # ---- peers
    if res["peers"]:
        L.append("## Peers, same scenes, same reference\n")
        L.append("Whole-process wall time per image (median of up to %d runs, one when a run takes "
                 "over 1 s; *n* = runs: process start, parsing or "
                 "translation input, rendering, PNG writing), error of the PNG each writes, decoded "
                 "with libpng, against the same reference rows as the core (silhouette band counted "
                 "apart; pixels transparent in both images compare their alpha only). The core's "
                 "figure for comparison is its in-process time (auto, 1 thread) at the same size.\n" %
                 cfg["peer_runs"])
        for sc in scenes:
            rows = [r for r in res["peers"] if r["scene"] == sc]
            if not rows:
                continue
            L.append("### %s\n" % sc)
            L.append("| contestant | size | ms per image | n | max LSB | exact | mean LSB | edge max | mapping |")
            L.append("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
            for size in cfg["peer_sizes"]:
                a = ci.get((sc, size, "auto", 1))
                if a:
                    L.append("| **phongd core (auto, in-process)** | %d² | %s | %d | %d | %s | %.3g | %d | exact |" % (
                        size, fmt_ms(a["median_ms"]), a["runs"], a["max_lsb"], pct(a["exact_frac"]),
                        a["mean_lsb"], a["edge_max"]))
                for r in rows:
                    if r["size"] != size:
                        continue
                    if "max_lsb" not in r:
                        L.append("| %s | %d² | %s | %d | failed: %s | | | | |" % (
                            r["peer"], size, fmt_ms(r["median_ms"]), r["runs"], r.get("error", "")))
                        continue
                    L.append("| %s | %d² | %s | %d | %d | %s | %.3g | %d | %s |" % (
                        r["peer"], size, fmt_ms(r["median_ms"]), r["runs"], r["max_lsb"], pct(r["exact_frac"]),
                        r["mean_lsb"], r["edge_max"],
                        "exact" if r["exact_mapping"] else "; ".join(r["notes"])))
            L.append("")
    L.append(MAPPINGS)
    with open(os.path.join(out, "RESULTS.md"), "w") as f:
        f.write("\n".join(L) + "\n")


MAPPINGS = """## How each peer is driven, and what it cannot express

- **POV-Ray 3.7** (`bench/peers/pov.py`): left-handed, so every z is negated (the
  picture is unchanged); `angle` is horizontal: 2·atan(tan(fov/2)·width/height);
  `File_Gamma=1.0` (or `sRGB`), `assumed_gamma 1.0`, `Antialias=off`, `+FN` PNG at the
  scene's bit depth. Pigment = kd with `diffuse 1` (POV-Ray's |N·L|·kd·Ld: exact);
  ambient and emission go into `ambient` divided by kd (POV-Ray multiplies ambient by the
  pigment) with `ambient_light 1`; `"phong"` → `phong ks phong_size n` (POV-Ray's
  reflected eye ray · L is R·V), `"blinn-phong"` → `specular ks roughness 1/n` (its
  normalised (V+L)/2 · N is N·H). Lights: directional → `parallel`; spot →
  `spotlight radius = falloff = cutoff, tightness = exponent` (pow(c, tightness) with a
  hard edge: exact); attenuation → `fade_distance`/`fade_power` when only one of kl, kq
  is non-zero (exact up to a colour scale), otherwise its value at the sphere's centre.
  Cannot express: a non-grey ks or a light whose specular colour differs from its
  diffuse colour (one light colour, ks a scalar), attenuation with both kl and kq, a
  light's own ambient term under attenuation or spot (folded in at the centre),
  samples > 1 (its adaptive antialiasing has no exact k×k grid), `local_viewer: false`,
  a kd = 0 channel with ambient or emission, blinn-phong with shininess 0. Lights are
  not `shadowless` (in POV-Ray that also removes highlights). Transparent pixels are
  black in its RGBA output (ours keep the background): the comparison ignores the
  colour of pixels transparent in both. It quantises half up on the double product.
  It renders with its default of one thread per core.
- **numpy** (`bench/peers/numpy_peer.py`): what a Python user writes — the contract's
  formulas vectorised in float64 as written (b² − 4ac, `**`), `np.round(v · 255)` (half
  to even on the double product), PIL for 8-bit PNGs and zlib for 16-bit ones. It
  expresses every scene; its errors are those of the textbook arithmetic.
- **OSMesa fixed-function OpenGL** (`bench/peers/gl.py` + `bench/peers/gl_sphere.c`): a
  `gluSphere` with *s* slices and *s*/2 stacks, `GL_SMOOTH` (Gouraud), GL_LIGHT0…7 with
  GL's own attenuation and spot formulas (the same as ours), `GL_LIGHT_MODEL_AMBIENT` =
  the sum of the ambient lights, `GL_LIGHT_MODEL_LOCAL_VIEWER`, `gluPerspective` (vertical
  fov, as ours) or `glOrtho`, a float RGBA framebuffer read back with `glReadPixels`,
  then our sRGB transfer and half-up quantisation in double. Cannot express: the Phong
  (R·V) highlight (GL's is Blinn-Phong, N·H, so a `"phong"` scene gets a different
  highlight), shininess and spot exponents above 128 (clamped), more than 8 lights,
  per-pixel lighting (Gouraud interpolates vertex colours: the error falls with the
  tessellation), samples > 1, and anything that float's 24 bits cannot place (the far
  tiny sphere). Mesa's llvmpipe rasterises with its default threads (one per core).
"""


def write_plot(res, out, work, plot_name):
    gp = shutil.which("gnuplot")
    cfg = res["config"]
    ci = core_index(res)
    scenes = []
    for r in res["core"]:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    size = cfg["peer_sizes"][-1]
    contestants = ["textbook", "double", "float", "auto", "POV-Ray", "numpy"] + \
        ["GL %d" % s for s in cfg["slices"]]
    dat = os.path.join(work, "plot.dat")
    with open(dat, "w") as f:
        for sc in scenes:
            for c in contestants:
                if c in ("textbook", "double", "float", "auto"):
                    r = ci.get((sc, size, c, 1))
                else:
                    r = next((p for p in res["peers"] if p["scene"] == sc and p["size"] == size
                              and p["peer"] == c and "max_lsb" in p), None)
                f.write('"%s"\n' % c)
                if r:
                    f.write("%g %g\n" % (max(r["max_lsb"], 0.1), max(r["median_ms"], 1e-3)))
                else:
                    f.write("NaN NaN\n")
                f.write("\n\n")
    if not gp or not scenes:
        return False
    nc = len(contestants)
    cols = 4
    rows = (len(scenes) + cols - 1) // cols
    gpl = os.path.join(work, "plot.gp")
    with open(gpl, "w") as f:
        f.write('set terminal pngcairo size 1800,%d font ",10"\n' % (430 * rows + 60))
        f.write('set output "%s"\n' % os.path.join(out, plot_name))
        f.write('set multiplot layout %d,%d title "time per image against error, %d² (%s, %s)"\n' %
                (rows, cols, size, res["machine"]["cpu"].replace('"', ""), res["date"]))
        f.write("set logscale xy\nset grid\n")
        f.write('set xlabel "max error (LSB; exact drawn at 0.1)"\nset ylabel "ms per image"\n')
        for k, sc in enumerate(scenes):
            if k == 0:
                f.write('set key inside right bottom font ",8" spacing 0.9 box opaque\n')
            else:
                f.write("unset key\n")
            f.write('set title "%s"\n' % sc)
            errs = [r["max_lsb"] for r in res["core"] + res["peers"]
                    if r.get("scene") == sc and r.get("size") == size and "max_lsb" in r]
            f.write("set xrange [0.05:%g]\n" % max(400.0, 3.0 * max(errs + [0])))
            base = k * nc
            f.write("plot " + ", ".join(
                "'%s' index %d using 1:2 with points pt %d ps 1.6 lc %d title columnheader(1)" %
                (dat, base + i, [5, 7, 9, 11, 13, 15, 4, 6, 8, 10, 12, 14][i % 12], i + 1)
                for i in range(nc)) + "\n")
        f.write("unset multiplot\n")
    rc = subprocess.run([gp, gpl], capture_output=True, text=True, timeout=60)
    if rc.returncode != 0:
        res["failures"].append("gnuplot: " + rc.stderr.strip()[:300])
        return False
    return True


def write_performance(res, out):
    h = headline(res)
    L = ["<!-- generated by `make bench` (bench/report.py) from bench/RESULTS.md's run; "
         "make bench puts it into README.md (bench/readme_perf.py) -->",
         "## Performance\n",
         "Measured by `make bench` on %s (%s cores), %s; full tables and the speed-against-error "
         "plot in [bench/RESULTS.md](bench/RESULTS.md).\n" % (res["machine"]["cpu"],
                                                              res["machine"]["cores"], res["date"])]
    if h["ratios"]:
        rs = [r for _, r, _ in h["ratios"]]
        d = next((x for x in h["ratios"] if x[0] == "1-default-point"), h["ratios"][0])
        L.append("- Fast path against the textbook baseline (double, `pow`, b² − 4ac) at %d², 1 "
                 "thread: %.1f× on the default scene (%.1f× to %.1f× over the %d bench scenes)." %
                 (h["ratio_size"], d[1], min(rs), max(rs), len(rs)))
    ours = [r for r in res["core"] if r.get("path") != "textbook" and "max_lsb" in r]
    if ours:
        exact = sum(1 for r in ours if r["max_lsb"] == 0 and r["exact_frac"] >= 1)
        L.append("- Accuracy against the MPFR reference: %d of %d core renders (every path, scene and size) "
                 "correctly rounded in every measured channel; largest error %d LSB." %
                 (exact, len(ours), max(r["max_lsb"] for r in ours)))
    e = h["e2e"]
    if ("/v1/render 512²", 1) in e:
        L.append("- `POST /v1/render` 512² over loopback: p50 %.3f ms with 1 connection%s." % (
            e[("/v1/render 512²", 1)]["p50_us"] / 1e3,
            ", %.0f requests/s with 4" % e[("/v1/render 512²", 4)]["rps"] if ("/v1/render 512²", 4) in e else ""))
    if ("/v1/render 1024²", 1) in e:
        L.append("- `POST /v1/render` 1024²: p50 %.3f ms end to end (PNG included)%s." % (
            e[("/v1/render 1024²", 1)]["p50_us"] / 1e3,
            "; in-process render %s ms" % fmt_ms(h["default_big_ms"]) if h["default_big_ms"] else ""))
    if ("/v1/intensities 1,000,000 points", 1) in e:
        L.append("- `POST /v1/intensities` with 1 000 000 points: p50 %.0f ms end to end (JSON in and out)." %
                 (e[("/v1/intensities 1,000,000 points", 1)]["p50_us"] / 1e3))
    for p in h["points"]:
        if p["scene"] == "1-default-point":
            L.append("- %s intensities in-process (`phong_shade_points`): %s ms." % (
                format(p["n_time"], ","), fmt_ms(p["median_ms"])))
    L.append("\n![speed against error](bench/speed-vs-error.png)\n")
    with open(os.path.join(out, "PERFORMANCE.md"), "w") as f:
        f.write("\n".join(L) + "\n")


def write_all(res, out, work):
    plot_name = "speed-vs-error.png"
    write_plot(res, out, work, plot_name)
    write_results(res, out, plot_name)
    write_performance(res, out)


if __name__ == "__main__":
    with open(sys.argv[1]) as f:
        r = json.load(f)
    o = sys.argv[2] if len(sys.argv) > 2 else "."
    write_all(r, o, os.path.dirname(os.path.abspath(sys.argv[1])))
