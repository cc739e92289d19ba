"""scaling.py -- the bench's ratio targets, measured side by side in one run.

Imported by run.py (steps "oneshot" and "scaling"). Every figure here is a ratio
of two things measured one after the other on this machine, so that it holds
on any machine, not an absolute time that holds only on the one it came from:

- one-shot: `phong render` of the default scene against POV-Ray 3.7 on the
  same scene, both as whole processes (start-up, parse, render, PNG, exit),
  runs interleaved; at 512² and 2048².
- scaling: T1 = the 1-connection p50 of `phongd --threads 1`; a lone request
  to the default daemon (every core) against T1; requests/s with 4
  connections against cores / T1; at 512², 1024², 2048².
- HTTP overhead: the 1-connection p50 of a 16 × 16 render against the same
  request handled in-process (bench/handler_bench.c).
- the HTTP ceiling: nginx serving the 512² PNG as a static file over loopback,
  1 and 4 connections, beside phongd rendering it.
"""
import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def _free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _scene(work, size, base="1-default-point", extra=None):
    with open(os.path.join(HERE, "scenes", base + ".json")) as f:
        d = json.load(f)
    d.setdefault("image", {}).update({"width": size, "height": size})
    if extra:
        d["image"].update(extra)
    path = os.path.join(work, "scaling", "%s-%d.json" % (base, size))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(d, f, sort_keys=True)
    return path


def _timed_process(argv, cwd, output, timeout):
    """One whole process, timed from spawn to exit as hyperfine would: no
    shell, no pipes (its output goes to a file read only on failure), so
    that the harness adds as little as it can to a run of a few ms. The
    output file is removed first, untimed, for both renderers alike: what
    is timed is the renderer writing a new file, not the file system freeing
    the last run's blocks (truncating an old file costs a synchronous
    discard on some disks). A run still going after timeout seconds is
    killed (exit status -9). Returns (seconds, exit status)."""
    if os.path.exists(output):
        os.unlink(output)
    log = os.open(os.path.join(cwd, "run.log"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        actions = [(os.POSIX_SPAWN_DUP2, log, 1), (os.POSIX_SPAWN_DUP2, log, 2)]
        old = os.getcwd()
        os.chdir(cwd)
        try:
            exe = shutil.which(argv[0]) or argv[0]
            # the guard is started before the clock, so that it costs the run nothing
            spawned = []
            guard = threading.Timer(timeout, lambda: spawned and os.kill(spawned[0], signal.SIGKILL))
            guard.start()
            t = time.perf_counter()
            pid = os.posix_spawn(exe, argv, os.environ, file_actions=actions)
            spawned.append(pid)
            _, status = os.waitpid(pid, 0)
            dt = time.perf_counter() - t
            guard.cancel()
        finally:
            os.chdir(old)
    finally:
        os.close(log)
    return dt, os.waitstatus_to_exitcode(status)


def _tail(cwd):
    try:
        with open(os.path.join(cwd, "run.log"), errors="replace") as f:
            return f.read()[-200:].strip()
    except OSError:
        return ""


def bench_oneshot(cfg, B, work, res, run, log, pov_peer, scenejson):
    """Whole-process `phong render` against POV-Ray, runs interleaved."""
    if not shutil.which("povray"):
        res["failures"].append("oneshot: povray not installed")
        return
    phong = os.path.abspath(os.path.join(B, "phong"))
    odir = os.path.abspath(os.path.join(work, "oneshot"))
    os.makedirs(odir, exist_ok=True)
    for size in cfg.get("oneshot_sizes", [512, 2048]):
        sf = os.path.abspath(_scene(work, size))
        base = os.path.join(odir, "default-%d" % size)
        pov_peer.translate(scenejson.load(sf), base + "-pov")
        ini = os.path.basename(base) + "-pov.ini"
        ours, theirs = [], []
        n_pov = cfg.get("oneshot_pov_runs", 3)
        n_ours = cfg.get("oneshot_runs", 21)
        ours_png, pov_png = base + ".png", base + "-pov.png"
        for i in range(max(n_pov, n_ours)):
            if i < n_ours:
                dt, rc = _timed_process([phong, "render", sf, "-o", ours_png], odir, ours_png, 60)
                ours.append(dt)
                if rc:
                    res["failures"].append("oneshot phong %d: exit %d (%s)" % (size, rc, _tail(odir)))
                    return
            if i < n_pov:
                dt, rc = _timed_process(["povray", ini], odir, pov_png, 300)
                theirs.append(dt)
                if rc:
                    res["failures"].append("oneshot povray %d: exit %d (%s)" % (size, rc, _tail(odir)))
                    return
        for f in (ours_png, pov_png):
            with open(f, "rb") as fh:
                if fh.read(8) != b"\x89PNG\r\n\x1a\n":
                    res["failures"].append("oneshot %d: %s is not a PNG" % (size, f))
                    return
        rec = {"kind": "oneshot", "size": size, "phong_ms": statistics.median(ours) * 1e3,
               "phong_min_ms": min(ours) * 1e3, "phong_runs": len(ours),
               "pov_ms": statistics.median(theirs) * 1e3, "pov_runs": len(theirs)}
        rec["ratio"] = rec["pov_ms"] / rec["phong_ms"]
        res.setdefault("oneshot", []).append(rec)
        log("oneshot %4d²: phong %.2f ms, POV-Ray %.0f ms: %.0f×" % (size, rec["phong_ms"], rec["pov_ms"],
                                                                    rec["ratio"]))


def _daemon(B, *args):
    # --cache-bytes 0: the runs repeat one scene, and a cache hit is not a render
    cmd = [os.path.join(B, "phongd"), "--port", "0", "--bind", "127.0.0.1", "--quiet",
           "--max-body", "64M", "--cache-bytes", "0"] + list(args)
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    t = time.time()
    while time.time() - t < 10:
        line = p.stdout.readline()
        if "listening on" in (line or ""):
            return p, line.strip().rsplit(" ", 1)[-1]
        if p.poll() is not None:
            break
    p.kill()
    return None, None


def _stop(p):
    p.terminate()
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def _wrk(run, json_lines, url, conns, seconds, body=None):
    script = "post.lua" if body else "get.lua"
    cmd = ["wrk", "-t", str(min(conns, os.cpu_count() or 1)), "-c", str(conns), "-d", "%ds" % seconds,
           "--timeout", "20s", "-s", os.path.join(HERE, "wrk", script), url]
    env = dict(os.environ, BENCH_BODY=body) if body else None
    rc, out, err = run(cmd, timeout=seconds + 40, env=env)
    j = json_lines(out)
    if rc != 0 or not j:
        return {"error": "wrk rc %d %s" % (rc, err.strip()[:200])}
    r = j[0]
    r["rps"] = r["requests"] / (r["duration_us"] / 1e6)
    return r


def bench_scaling(cfg, B, work, res, run, log, json_lines):
    if not shutil.which("wrk"):
        res["failures"].append("scaling: wrk not installed")
        return
    secs = cfg.get("scaling_s", 3)
    cores = os.cpu_count() or 1
    out = res.setdefault("scaling", {"cores": cores, "sizes": [], "overhead": None, "ceiling": []})
    bodies = {size: _scene(work, size) for size in cfg.get("scaling_sizes", [512, 1024, 2048])}
    # T1: the daemon on one thread, one connection
    p, url = _daemon(B, "--threads", "1")
    if not p:
        res["failures"].append("scaling: phongd --threads 1 did not start")
        return
    t1 = {}
    try:
        for size, body in bodies.items():
            t1[size] = _wrk(run, json_lines, url + "/v1/render", 1, secs, body)
    finally:
        _stop(p)
    p, url = _daemon(B)
    if not p:
        res["failures"].append("scaling: phongd did not start")
        return
    try:
        for size, body in bodies.items():
            lone = _wrk(run, json_lines, url + "/v1/render", 1, secs, body)
            four = _wrk(run, json_lines, url + "/v1/render", 4, secs, body)
            rec = {"size": size, "t1": t1[size], "lone": lone, "four": four}
            if "p50_us" in t1[size] and "p50_us" in lone and "rps" in four:
                T1 = t1[size]["p50_us"]
                rec["lone_over_t1"] = lone["p50_us"] / T1
                rec["lone_target"] = 1.2 / cores
                rec["four_over_ideal"] = four["rps"] / (cores / (T1 / 1e6))
                log("scaling %4d²: T1 %.2f ms, lone %.2f ms = %.2f T1, 4 conns %.0f/s = %.2f of cores/T1" % (
                    size, T1 / 1e3, lone["p50_us"] / 1e3, rec["lone_over_t1"], four["rps"], rec["four_over_ideal"]))
            else:
                res["failures"].append("scaling %d: %s" % (size, [x.get("error") for x in (t1[size], lone, four)]))
            out["sizes"].append(rec)
        # HTTP overhead: 16 x 16 over loopback against in-process
        small = _scene(work, 16)
        http16 = _wrk(run, json_lines, url + "/v1/render", 1, secs, small)
        rc, o, err = run([os.path.join(B, "bench", "handler_bench"), small, "--runs", "3000"], timeout=120)
        inproc = json_lines(o)
        if "p50_us" in http16 and inproc:
            out["overhead"] = {"http_p50_us": http16["p50_us"], "inproc_p50_us": inproc[0]["p50_us"],
                               "overhead_us": http16["p50_us"] - inproc[0]["p50_us"]}
            log("overhead 16²: HTTP p50 %d µs, in-process %.1f µs" % (http16["p50_us"], inproc[0]["p50_us"]))
        else:
            res["failures"].append("scaling overhead: %s %s" % (http16.get("error"), err.strip()[:200]))
        # the 512² PNG, for the static-file ceiling below
        png = os.path.join(work, "scaling", "static", "sphere.png")
        os.makedirs(os.path.dirname(png), exist_ok=True)
        run(["curl", "-s", "-o", png, "-H", "Content-Type: application/json", "--data-binary",
             "@" + bodies.get(512, small), url + "/v1/render"], timeout=60)
        # and the 16² one: what the same bytes cost over loopback with no work at all
        run(["curl", "-s", "-o", os.path.join(os.path.dirname(png), "tiny.png"), "-H",
             "Content-Type: application/json", "--data-binary", "@" + small, url + "/v1/render"], timeout=60)
    finally:
        _stop(p)
    _nginx_ceiling(cfg, work, res, run, log, json_lines, png, secs, out)


def _nginx_ceiling(cfg, work, res, run, log, json_lines, png, secs, out):
    nginx = shutil.which("nginx") or "/usr/sbin/nginx"
    if not os.path.exists(nginx) or not os.path.exists(png):
        res["failures"].append("scaling: nginx or the PNG is missing; no HTTP ceiling")
        return
    d = tempfile.mkdtemp(prefix="bench-nginx-")
    port = _free_port()
    conf = os.path.join(d, "nginx.conf")
    with open(conf, "w") as f:
        f.write("""worker_processes %d;
daemon off;
pid %s/nginx.pid;
error_log %s/error.log;
events { worker_connections 1024; }
http {
  access_log off;
  client_body_temp_path %s; proxy_temp_path %s; fastcgi_temp_path %s; uwsgi_temp_path %s; scgi_temp_path %s;
  types { image/png png; }
  sendfile on; tcp_nopush on; keepalive_requests 1000000;
  server { listen 127.0.0.1:%d; root %s; }
}
""" % ((os.cpu_count() or 1), d, d, d, d, d, d, d, port, os.path.dirname(png)))
    p = subprocess.Popen([nginx, "-c", conf, "-p", d], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.1).close()
                break
            except OSError:
                time.sleep(0.05)
        for c in (1, 4):
            r = _wrk(run, json_lines, "http://127.0.0.1:%d/sphere.png" % port, c, secs)
            r["conns"] = c
            out["ceiling"].append(r)
            if "p50_us" in r:
                log("nginx static 512² PNG c%d: p50 %d µs, %.0f/s" % (c, r["p50_us"], r["rps"]))
        # the loopback floor under the HTTP-overhead target: nginx serving
        # the 16² render's PNG, 1 connection
        if os.path.exists(os.path.join(os.path.dirname(png), "tiny.png")):
            r = _wrk(run, json_lines, "http://127.0.0.1:%d/tiny.png" % port, 1, secs)
            if "p50_us" in r and out.get("overhead"):
                out["overhead"]["nginx_static_p50_us"] = r["p50_us"]
                log("nginx static 16² PNG c1: p50 %d µs (the loopback floor)" % r["p50_us"])
    finally:
        p.terminate()
        p.wait(timeout=10)
        shutil.rmtree(d, ignore_errors=True)


# ---------------------------------------------------------------- formats

def _server_timing(url, body, reps):
    """The Server-Timing stages of `reps` warm requests (the first, cold, is
    dropped): the median of each stage's duration, as a dict."""
    stages = {}
    for i in range(reps + 1):
        out = subprocess.run(["curl", "-s", "-D", "-", "-o", "/dev/null", "-H", "Content-Type: application/json",
                              "--max-time", "60", "--data-binary", "@" + body, url],
                             capture_output=True, text=True, timeout=90).stdout
        if i == 0:
            continue
        for line in out.splitlines():
            if line.lower().startswith("server-timing:"):
                for part in line.split(":", 1)[1].split(","):
                    name, _, rest = part.strip().partition(";")
                    if rest.startswith("dur="):
                        stages.setdefault(name, []).append(float(rest[4:]))
    return {k: statistics.median(v) for k, v in stages.items()}


def bench_formats(cfg, B, work, res, run, log, json_lines):
    """EXR (half and float) against the 16-bit PNG of the same scene: whole
    answers in process on the same threads (bench_core answer: pipeline_run
    over a pool made beforehand), and the daemon's Server-Timing stages."""
    size = cfg.get("formats_size", 1024)
    threads = os.cpu_count() or 1
    tool = os.path.join(B, "bench", "bench_core")
    out = res.setdefault("formats", [])
    bodies = {}
    for name in cfg["scenes"]:
        with open(os.path.join(HERE, "scenes", name + ".json")) as f:
            d = json.load(f)
        im = d.setdefault("image", {})
        im.update({"width": size, "height": size})
        for fmt in ("png16", "exr16", "exr32"):
            e = json.loads(json.dumps(d))
            e["image"]["bit_depth"] = int(fmt[3:])
            e["image"].pop("encoding", None) if fmt.startswith("exr") else None
            if fmt.startswith("exr"):
                e["image"]["format"] = "exr"
            path = os.path.join(work, "formats", "%s-%d-%s.json" % (name, size, fmt))
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w") as f:
                json.dump(e, f, sort_keys=True)
            bodies[(name, fmt)] = path
        rc, o, err = run([tool, "answer", bodies[(name, "png16")], "--threads", str(threads), "--runs",
                          str(cfg["runs"])], timeout=240)
        recs = {r["format"]: r for r in json_lines(o) if r.get("kind") == "answer"}
        if rc != 0 or len(recs) < 3:
            res["failures"].append("formats %s: bench_core answer rc %d %s" % (name, rc, err.strip()[:200]))
            continue
        out.append({"scene": name, "size": size, "threads": threads, "inproc": recs})
    p, url = _daemon(B)
    if not p:
        res["failures"].append("formats: phongd did not start")
        return
    try:
        for rec in out:
            rec["daemon"] = {fmt: _server_timing(url + "/v1/render", bodies[(rec["scene"], fmt)], 5)
                             for fmt in ("png16", "exr16", "exr32")}
    finally:
        _stop(p)
    for rec in out:
        ip = rec["inproc"]
        log("formats %-16s %d²: in process png16 %.2f ms, exr16 %.2f ms (%.2f×), exr32 %.2f ms (%.2f×)" % (
            rec["scene"], size, ip["png16"]["median_ms"], ip["exr16"]["median_ms"],
            ip["exr16"]["median_ms"] / ip["png16"]["median_ms"], ip["exr32"]["median_ms"],
            ip["exr32"]["median_ms"] / ip["png16"]["median_ms"]))


# ---------------------------------------------------------------- start-up

def bench_startup(cfg, B, work, res, run, log, json_lines):
    """Where a one-shot's time goes: the process floor (/bin/true spawned and
    waited for as `phong render` is), `phong render` of the default scene at
    512², and the same render as a warm daemon request (its Server-Timing
    stages, and curl's whole request), runs interleaved."""
    size = cfg.get("startup_size", 512)
    n = cfg.get("startup_runs", 21)
    sf = os.path.abspath(_scene(work, size))
    odir = os.path.abspath(os.path.join(work, "startup"))
    os.makedirs(odir, exist_ok=True)
    phong = os.path.abspath(os.path.join(B, "phong"))
    true = shutil.which("true") or "/bin/true"
    out_png = os.path.join(odir, "out.png")
    floor, ours = [], []
    for _ in range(n):
        dt, rc = _timed_process([true], odir, os.path.join(odir, "true.out"), 10)
        floor.append(dt)
        dt, rc = _timed_process([phong, "render", sf, "-o", out_png], odir, out_png, 60)
        if rc:
            res["failures"].append("startup: phong render exit %d (%s)" % (rc, _tail(odir)))
            return
        ours.append(dt)
    p, url = _daemon(B)
    if not p:
        res["failures"].append("startup: phongd did not start")
        return
    try:
        st = _server_timing(url + "/v1/render", sf, 9)
        fmt = "%{time_total}\\n"
        tot = []
        for _ in range(n):
            o = subprocess.run(["curl", "-s", "-o", "/dev/null", "-w", fmt, "-H", "Content-Type: application/json",
                                "--data-binary", "@" + sf, url + "/v1/render"],
                               capture_output=True, text=True, timeout=60).stdout
            try:
                tot.append(float(o.strip()) * 1e3)
            except ValueError:
                pass
    finally:
        _stop(p)
    rec = {"size": size, "runs": n, "floor_ms": statistics.median(floor) * 1e3,
           "oneshot_ms": statistics.median(ours) * 1e3,
           "warm_server_ms": sum(st.get(k, 0) for k in ("parse", "shade", "encode")),
           "warm_stages": st, "warm_curl_ms": statistics.median(tot) if tot else None}
    rec["oneshot_over_floor_ms"] = rec["oneshot_ms"] - rec["floor_ms"]
    res["startup"] = rec
    log("startup %d²: /bin/true %.2f ms, phong render %.2f ms, warm daemon %.2f ms (server), %s ms (curl)" % (
        size, rec["floor_ms"], rec["oneshot_ms"], rec["warm_server_ms"],
        "%.2f" % rec["warm_curl_ms"] if rec["warm_curl_ms"] else "?"))


def formats_tables(res):
    """The EXR row and the start-up breakdown, for RESULTS.md."""
    L = []
    fm = [r for r in res.get("formats", []) if "inproc" in r]
    if fm:
        L += ["## EXR against the 16-bit PNG of the same scene\n",
              "Whole answers at %d², in process on %d threads of a pool made beforehand "
              "(`bench_core answer`: `pipeline_run`, render and encode), and on the daemon "
              "(`Server-Timing`, median of warm requests). Both formats shade with the DOUBLE "
              "path's batched kernel; the EXR's chunks are OpenEXR's ZIP, their deflate ISA-L's "
              "level 1 as the PNG's (api/CHOICES.md 41), which the bytes depend on.\n" % (fm[0]["size"], fm[0]["threads"]),
              "| scene | PNG 16 | EXR half | ratio | EXR float | ratio | shade PNG 16 / EXR half (in process) "
              "| daemon shade PNG 16 / EXR half / EXR float | daemon encode PNG 16 / EXR half / EXR float |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for r in fm:
            ip = r["inproc"]
            d = r.get("daemon", {})

            def st(fmt, k):
                v = d.get(fmt, {}).get(k)
                return "%.2f" % v if v is not None else "?"
            L.append("| %s | %.2f ms | %.2f ms | %.2f× | %.2f ms | %.2f× | %.2f / %.2f ms | %s / %s / %s ms | "
                     "%s / %s / %s ms |" % (
                         r["scene"], ip["png16"]["median_ms"], ip["exr16"]["median_ms"],
                         ip["exr16"]["median_ms"] / ip["png16"]["median_ms"], ip["exr32"]["median_ms"],
                         ip["exr32"]["median_ms"] / ip["png16"]["median_ms"], ip["png16"]["shade_median_ms"],
                         ip["exr16"]["shade_median_ms"], st("png16", "shade"), st("exr16", "shade"),
                         st("exr32", "shade"), st("png16", "encode"), st("exr16", "encode"),
                         st("exr32", "encode")))
        L.append("")
    s = res.get("startup")
    if s:
        L += ["## Start-up: the process floor, the one-shot and the warm request\n",
              "The default scene at %d², %d runs of each, interleaved: `/bin/true` spawned and waited "
              "for as `phong render` is (the floor any process pays), `phong render` as a whole "
              "process, and the same render as a request to a warm daemon.\n" % (s["size"], s["runs"]),
              "| | median |", "| --- | ---: |",
              "| process floor (`/bin/true`) | %.2f ms |" % s["floor_ms"],
              "| `phong render` (one-shot) | %.2f ms |" % s["oneshot_ms"],
              "| one-shot above the floor | %.2f ms |" % s["oneshot_over_floor_ms"],
              "| warm daemon, Server-Timing parse + shade + encode | %.2f ms |" % s["warm_server_ms"]]
        if s.get("warm_curl_ms"):
            L.append("| warm daemon, curl's whole request over loopback | %.2f ms |" % s["warm_curl_ms"])
        if s["floor_ms"] > 0 and s["warm_server_ms"] > 0:
            L.append("| one-shot / floor, one-shot / warm request (server) | %.2f× / %.2f× |" % (
                s["oneshot_ms"] / s["floor_ms"], s["oneshot_ms"] / s["warm_server_ms"]))
        L += ["", "Where the one-shot's time above the floor goes (`perf stat -e task-clock,page-faults`, "
              "`perf record` over a loop of runs, `LD_DEBUG=statistics`, `strace -r`): the render and the "
              "PNG, the same work as the warm request's shade and encode; the kernel's mapping of the "
              "binary and its libraries (ISA-L, cJSON, libm; xxHash, Nettle, zlib, MPFR and GMP are linked "
              "into `phong`) and their first-touch page faults; the "
              "dynamic loader's relocations; libgcc's CPU-model probe behind the kernels' target clones "
              "(`cpuid`, which a hypervisor traps); and the 8-bit code table, built on the first 8-bit "
              "image from the direct function (the process's own `pow` for sRGB) so that its codes are that "
              "function's. "
              "Nothing else runs: no pool is started for a render too small to pay for its threads, "
              "no watchdog without `--deadline`, and the scene is parsed once.", ""]
    return L
