#!/usr/bin/env python3
"""hostile.py -- the clients of tests/reliability/hostile.sh (issue 22).

Each command talks to a phongd on 127.0.0.1:PORT and prints
  PASS sentence / FAIL sentence     checks (hostile.sh counts them)
  FIG key value                     figures for tests/RELIABILITY.md
Every wait is bounded; every thread stops by itself.

  probes PORT         /healthz latency while every core renders and requests queue
  refusals PORT TOKEN bodies announced to a daemon with tokens: 401 at once, unread
  openbody PORT PID   a body sent to /healthz: 413 at once; 40 of them cost no memory
  slowup PORT         two uploads at 2 bytes a second: other renders unaffected, then closed
  slowdown PORT       a client that does not read its answer: the slot is free, then closed
  slowloris PORT      headers trickled over many connections: 408, probes still pass
  deadline PORT       a request queued behind another: its deadline counts from its arrival
  memory PORT PID     a big answer and a refused big body: RSS stays within the bound
  slowimg PORT PID W H BITS FORMAT THREADS MAX_ANSWER_MEMORY [REFERENCE]
                      a large PNG or EXR read slowly: RSS grows by far less than
                      the answer; the bytes are REFERENCE's (the file made whole)
"""
import http.client
import json
import multiprocessing
import os
import queue
import signal
import socket
import sys
import threading
import time

HEAVY = {"sphere": {}, "image": {"width": 2048, "height": 2048, "samples": 3}}
SMALL = {"sphere": {}, "image": {"width": 32, "height": 32}}


def say(ok, sentence):
    print(("PASS " if ok else "FAIL ") + sentence, flush=True)


def fig(key, value):
    print("FIG %s %s" % (key, value), flush=True)


def post(port, path, body, timeout=120.0, headers=None):
    """One request on its own connection: (status, seconds, body bytes)."""
    t = time.monotonic()
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    h = {"Content-Type": "application/json"}
    h.update(headers or {})
    try:
        c.request("POST", path, body=json.dumps(body).encode() if not isinstance(body, bytes) else body, headers=h)
        r = c.getresponse()
        data = r.read()
        return r.status, time.monotonic() - t, data
    except (OSError, http.client.HTTPException) as e:
        return "error:%s" % type(e).__name__, time.monotonic() - t, b""
    finally:
        c.close()


def get(port, path, timeout=10.0):
    t = time.monotonic()
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    try:
        c.request("GET", path)
        r = c.getresponse()
        data = r.read()
        return r.status, time.monotonic() - t, data
    except (OSError, http.client.HTTPException) as e:
        return "error:%s" % type(e).__name__, time.monotonic() - t, b""
    finally:
        c.close()


def metric(port, name):
    st, _, data = get(port, "/metrics")
    for line in data.decode(errors="replace").splitlines():
        if line.startswith(name + " ") or line.startswith(name + "{"):
            if line.split(" ")[0] == name or name.endswith("}"):
                return float(line.split()[-1])
    return None


def pct(xs, p):
    xs = sorted(xs)
    if not xs:
        return float("nan")
    k = min(len(xs) - 1, int(round(p / 100.0 * (len(xs) - 1))))
    return xs[k]


def recv_head(s, until):
    """Reads until the end of a response's headers (or EOF / until): the bytes."""
    data = b""
    while b"\r\n\r\n" not in data and time.monotonic() < until:
        s.settimeout(max(0.05, until - time.monotonic()))
        try:
            chunk = s.recv(65536)
        except socket.timeout:
            break
        except OSError:
            break
        if not chunk:
            break
        data += chunk
    return data


# --- probes never wait ---------------------------------------------------------

def cmd_probes(a):
    port, loaders, secs = int(a[0]), int(a[1]), float(a[2])
    # the loaders are processes of their own: threads of this one would make the
    # probes wait for the interpreter's lock, not for the daemon
    stop = multiprocessing.Event()
    results = multiprocessing.Queue()

    def loader():
        while not stop.is_set():
            st, dt, _ = post(port, "/v1/render", HEAVY)
            results.put((st, dt))
            if st != 200:
                time.sleep(0.05)

    ts = [multiprocessing.Process(target=loader, daemon=True) for _ in range(loaders)]
    for t in ts:
        t.start()
    # wait until the compute threads are busy and requests queue behind them
    until = time.monotonic() + 30
    while time.monotonic() < until:
        v = metric(port, "phongd_inflight_requests")
        if v is not None and v >= loaders:
            break
        time.sleep(0.02)
    inflight_seen = []
    lat = []
    fresh = []
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    end = time.monotonic() + secs
    bad = 0
    while time.monotonic() < end:
        t = time.monotonic()
        try:
            c.request("GET", "/healthz")
            r = c.getresponse()
            r.read()
            ok = r.status == 200
        except (OSError, http.client.HTTPException):
            ok = False
            c.close()
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        lat.append(time.monotonic() - t)
        bad += 0 if ok else 1
        if len(lat) % 10 == 0:
            st, dt, _ = get(port, "/healthz", timeout=30)
            fresh.append(dt)
            v = metric(port, "phongd_inflight_requests")
            inflight_seen.append(v if v is not None else -1)
        time.sleep(0.01)
    c.close()
    stop.set()
    renders = []  # (status, seconds)
    deadline = time.monotonic() + 120
    while any(t.is_alive() for t in ts) and time.monotonic() < deadline:
        try:
            renders.append(results.get(timeout=0.1))
        except queue.Empty:
            pass
    while True:
        try:
            renders.append(results.get(timeout=0.2))
        except queue.Empty:
            break
    for t in ts:
        t.join(timeout=1)
        if t.is_alive():
            t.terminate()
    ok_renders = [dt for st, dt in renders if st == 200]
    r50 = pct(ok_renders, 50)
    p50, p99, mx = pct(lat, 50), pct(lat, 99), max(lat) if lat else float("nan")
    fig("probes", len(lat))
    fig("probe_failed", bad)
    fig("healthz_p50_ms", "%.2f" % (p50 * 1e3))
    fig("healthz_p99_ms", "%.2f" % (p99 * 1e3))
    fig("healthz_max_ms", "%.2f" % (mx * 1e3))
    fig("healthz_new_connection_p99_ms", "%.2f" % (pct(fresh, 99) * 1e3))
    fig("renders_200", len(ok_renders))
    fig("renders_503", sum(1 for st, _ in renders if st == 503))
    fig("render_p50_ms", "%.1f" % (r50 * 1e3))
    fig("inflight_while_probing_min", min(inflight_seen) if inflight_seen else "?")
    say(bad == 0 and len(lat) >= 20, "%d /healthz probes under load, every one 200" % len(lat))
    say(bool(inflight_seen) and min(inflight_seen) >= 2,
        "requests were in flight throughout the probes (at least %s)" % (min(inflight_seen) if inflight_seen else "?"))
    # relative, not a wall-clock bound: a probe that waited for a render would
    # take about as long as one, and so would most probes. The median, not
    # the p99: on a loaded machine (other jobs on the cores) a few probes wait
    # for a core, not for a render, and the tail says the machine's load (it
    # is a figure above)
    say(len(ok_renders) >= 2 and p50 * 10 < r50,
        "/healthz p50 %.2f ms is under a tenth of a render's p50 %.1f ms (it waits for none; p99 %.2f ms)"
        % (p50 * 1e3, r50 * 1e3, p99 * 1e3))


# --- refusals cost no thread ---------------------------------------------------

def cmd_refusals(a):
    port, n, hold = int(a[0]), int(a[1]), float(a[2])
    socks, got = [], []
    t0 = time.monotonic()
    for i in range(n):
        s = socket.create_connection(("127.0.0.1", port), timeout=5)
        s.sendall(b"POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                  b"Content-Length: 4000000\r\n\r\n" + b" " * 65536)
        socks.append(s)
    # the refused clients keep sending a little and keep their sockets open for `hold` s;
    # a probe must not wait for them
    lat = []
    end = t0 + hold
    k = 0
    while time.monotonic() < end:
        for s in socks:
            try:
                s.setblocking(False)
                s.send(b" " * 1024)
            except OSError:
                pass
        st, dt, _ = get(port, "/healthz", timeout=hold)
        lat.append((st, dt))
        k += 1
        time.sleep(0.05)
    for s in socks:
        s.setblocking(True)
        got.append(recv_head(s, time.monotonic() + 2).split(b"\r\n")[0])
        s.close()
    n401 = sum(1 for g in got if g.startswith(b"HTTP/1.1 401"))
    fig("refused_clients", n)
    fig("refused_got_401", n401)
    fig("probes_during_refusals", len(lat))
    fig("probe_max_ms_during_refusals", "%.1f" % (max(dt for _, dt in lat) * 1e3 if lat else -1))
    say(n401 == n, "%d of %d clients announcing a body without a token read their 401 (no reset)" % (n401, n))
    say(len(lat) >= 5 and all(st == 200 for st, _ in lat) and all(dt < hold for _, dt in lat),
        "%d /healthz probes while %d refused clients held their sockets open: all 200 before they let go"
        % (len(lat), n))


# --- open endpoints read no body ----------------------------------------------

def rss_kb(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def read_slowly(s, pid, rest):
    """A slow reader: 64 KiB every 50 ms for 4 s after the bytes already
    read (rest), the daemon's RSS sampled after each; (the bytes, peak RSS)."""
    buf = bytearray(rest)
    slow_peak = rss_kb(pid)
    t_end = time.monotonic() + 4
    while time.monotonic() < t_end:
        try:
            buf += s.recv(65536)
        except OSError:
            break
        slow_peak = max(slow_peak, rss_kb(pid))
        time.sleep(0.05)
    return buf, slow_peak


def instrumented(pid):
    """Is the daemon under ASan or valgrind (whose heaps never shrink and hold
    shadow memory): RSS figures are then recorded, not judged."""
    try:
        maps = open("/proc/%d/maps" % pid).read()
    except OSError:
        return False
    return "libasan" in maps or "vgpreload" in maps or "valgrind" in maps


def judge_rss(pid, ok, sentence):
    if instrumented(pid):
        print("# (under ASan or valgrind, not judged) " + sentence, flush=True)
        fig("rss_not_judged", "instrumented build")
    else:
        say(ok, sentence)


def cmd_openbody(a):
    port, pid = int(a[0]), int(a[1])
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    t = time.monotonic()
    s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 8000000\r\n\r\n")
    head = recv_head(s, t + 5)
    dt = time.monotonic() - t
    s.close()
    say(head.startswith(b"HTTP/1.1 413") and b"problem+json" in head,
        "GET /healthz announcing an 8 MB body and sending none: 413 problem+json at once (%.1f ms)" % (dt * 1e3))
    before = rss_kb(pid)
    conns = []
    chunk = b"x" * (1 << 20)
    for i in range(40):
        c = socket.create_connection(("127.0.0.1", port), timeout=5)
        c.sendall(b"POST /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 8000000\r\n\r\n")
        conns.append(c)
    for _ in range(4):
        for c in conns:
            try:
                c.setblocking(False)
                c.send(chunk)
            except OSError:
                pass
        time.sleep(0.05)
    time.sleep(0.3)
    during = rss_kb(pid)
    for c in conns:
        c.close()
    grow = (during - before) / 1024.0
    fig("open_endpoint_bodies", "40 connections x up to 4 MiB sent to /healthz")
    fig("open_endpoint_rss_growth_mb", "%.1f" % grow)
    judge_rss(pid, grow < 32, "40 bodies sent to /healthz: RSS grew %.1f MB (the bodies are not kept)" % grow)


def tcp_established(lport, rport):
    """Is there an ESTABLISHED socket 127.0.0.1:lport -> 127.0.0.1:rport?"""
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(name).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            l, r, st = f[1], f[2], f[3]
            if int(l.split(":")[1], 16) == lport and int(r.split(":")[1], 16) == rport and st == "01":
                return True
    return False


# --- slow clients --------------------------------------------------------------

def cmd_slowup(a):
    port, secs = int(a[0]), float(a[1])
    tricklers = []
    for i in range(2):
        s = socket.create_connection(("127.0.0.1", port), timeout=5)
        s.sendall(b"POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                  b"Content-Length: 10000\r\n\r\n{")
        tricklers.append(s)
    stop = threading.Event()
    closed_at = {}

    def trickle(i, s):
        t0 = time.monotonic()
        while not stop.is_set():
            try:
                s.send(b" ")
            except OSError:
                closed_at[i] = time.monotonic() - t0
                return
            s.settimeout(0.5)
            try:
                if s.recv(4096) == b"":
                    closed_at[i] = time.monotonic() - t0
                    return
            except socket.timeout:
                pass
            except OSError:
                closed_at[i] = time.monotonic() - t0
                return

    ts = [threading.Thread(target=trickle, args=(i, s), daemon=True) for i, s in enumerate(tricklers)]
    for t in ts:
        t.start()
    time.sleep(0.3)
    res = []
    end = time.monotonic() + secs
    while time.monotonic() < end and len(res) < 10:
        st, dt, _ = post(port, "/v1/render", SMALL, timeout=30)
        res.append((st, dt))
    n200 = sum(1 for st, _ in res if st == 200)
    fig("slow_upload_other_renders", "%d of %d answered 200" % (n200, len(res)))
    say(len(res) >= 3 and n200 == len(res),
        "two uploads trickling against --max-inflight 2: %d of %d other renders 200" % (n200, len(res)))
    for t in ts:
        t.join(timeout=20)
    stop.set()
    fig("slow_upload_closed_after_s", " ".join("%.1f" % closed_at[k] for k in sorted(closed_at)))
    say(len(closed_at) == 2, "both trickling uploads were closed by --min-rate (after %s s)"
        % ", ".join("%.1f" % v for v in closed_at.values()))
    v = metric(port, 'phongd_slow_clients_total{direction="upload"}')
    say(v is not None and v >= 2, "phongd_slow_clients_total{direction=\"upload\"} %s" % v)


def slow_reader(port, body):
    """A client that sends an intensities request and reads only the head of
    its answer: (socket, Content-Length or -1 when chunked, head bytes)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.sendall(b"POST /v1/intensities HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
              b"Content-Length: %d\r\n\r\n" % len(body) + body)
    head = recv_head(s, time.monotonic() + 120)
    clen = 0
    for line in head.split(b"\r\n"):
        if line.lower().startswith(b"content-length:"):
            clen = int(line.split(b":")[1])
        if line.lower().replace(b" ", b"") == b"transfer-encoding:chunked":
            clen = -1
    return s, clen, head


def cmd_slowdown(a):
    port, points = int(a[0]), int(a[1])
    body = json.dumps({"sphere": {}, "points": [[0.0, 0.0, 1.0]] * points, "terms": True}).encode()
    s, clen, head = slow_reader(port, body)
    say(head.startswith(b"HTTP/1.1 200") and (clen > 1 << 20 or clen == -1),
        "an intensities answer (%s) begins, and its client stops reading"
        % ("streamed, chunked" if clen == -1 else "%.1f MB" % (clen / 1e6)))
    # the slot is free while the answer waits for the client: others render (--max-inflight 1)
    res = [post(port, "/v1/render", SMALL, timeout=60)[0] for _ in range(5)]
    say(res == [200] * 5, "with --max-inflight 1 and that client not reading, 5 renders: %s" % res)
    # a second one like it: the answers waiting now pass --max-answer-memory, and
    # no new work is taken until they are sent or closed
    s2, clen2, head2 = slow_reader(port, body)
    small_pts = {"sphere": {}, "points": [[0.0, 0.0, 1.0]] * 10}
    st_busy = post(port, "/v1/intensities", small_pts, timeout=60)[0]
    say(head2.startswith(b"HTTP/1.1 200") and st_busy == 503,
        "two answers waiting past --max-answer-memory: new work gets 503 (%s)" % st_busy)
    # the readers are closed by --min-rate: the daemon's side of each connection is gone
    # (/proc/net/tcp: no ESTABLISHED socket from the daemon's port to the client's)
    ports = [s.getsockname()[1], s2.getsockname()[1]]
    t = time.monotonic()
    open_ = True
    while time.monotonic() - t < 40 and open_:
        time.sleep(0.5)
        open_ = any(tcp_established(port, p) for p in ports)
    s.close()
    s2.close()
    fig("slow_download_answer_bytes", clen if clen >= 0 else "streamed")
    fig("slow_download_closed_after_s", "%.1f" % (time.monotonic() - t))
    say(not open_, "the clients that did not read were closed by the daemon (%.1f s after they stopped)"
        % (time.monotonic() - t))
    time.sleep(0.3)
    st_after = post(port, "/v1/intensities", small_pts, timeout=60)[0]
    say(st_after == 200, "once they are closed their answers' memory is given back: intensities %s" % st_after)
    v = metric(port, 'phongd_slow_clients_total{direction="download"}')
    say(v is not None and v >= 2, "phongd_slow_clients_total{direction=\"download\"} %s" % v)


def cmd_slowloris(a):
    port, n, secs = int(a[0]), int(a[1]), float(a[2])
    conns = []
    for i in range(n):
        try:
            c = socket.create_connection(("127.0.0.1", port), timeout=5)
            c.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
            conns.append(c)
        except OSError:
            break
    fig("slowloris_connections", len(conns))
    got408 = 0
    probes = []
    end = time.monotonic() + secs
    while time.monotonic() < end:
        for c in list(conns):
            try:
                c.setblocking(False)
                c.send(b"X-Slow: 1\r\n")
            except OSError:
                pass
        st, dt, _ = get(port, "/healthz", timeout=secs)
        probes.append((st, dt))
        time.sleep(0.2)
    for c in conns:
        c.setblocking(True)
        c.settimeout(0.2)
        try:
            if c.recv(64).startswith(b"HTTP/1.1 408"):
                got408 += 1
        except OSError:
            pass
        c.close()
    fig("slowloris_probes", len(probes))
    fig("slowloris_probe_failed", sum(1 for st, _ in probes if st != 200))
    fig("slowloris_probe_max_ms", "%.1f" % (max(dt for _, dt in probes) * 1e3))
    fig("slowloris_got_408", got408)
    say(probes and all(st == 200 for st, _ in probes),
        "%d /healthz probes while %d connections trickled headers past --max-connections: all 200"
        % (len(probes), len(conns)))
    say(got408 >= len(conns) // 2, "%d of %d trickling connections got 408 and were closed" % (got408, len(conns)))
    v = metric(port, "phongd_header_timeouts_total")
    say(v is not None and v >= got408 > 0, "phongd_header_timeouts_total %s" % v)


def cmd_deadline(a):
    port = int(a[0])
    # work far past the deadline on any machine: it is cancelled at 1 s
    # (4096^2 pixels, 16x16 samples, 32 lights: half a minute on a 2-core machine of 2026)
    long = {"sphere": {"radius": 3}, "image": {"width": 4096, "height": 4096, "samples": 16},
            "lights": [{"type": "point", "position": [i - 16, 5, 5]} for i in range(32)]}
    out = {}

    def one(k):
        out[k] = post(port, "/v1/render", long, timeout=60)

    ta = threading.Thread(target=one, args=("a",))
    ta.start()
    time.sleep(0.1)
    tb = threading.Thread(target=one, args=("b",))
    tb.start()
    ta.join(60)
    tb.join(60)
    (sa, da, _), (sb, db, bb) = out["a"], out["b"]
    fig("deadline_1s_first_ms", "%.0f %s" % (da * 1e3, sa))
    fig("deadline_1s_queued_behind_it_ms", "%.0f %s" % (db * 1e3, sb))
    say(sa == 503 and sb == 503 and b"deadline" in bb, "both requests past --deadline 1: 503 deadline")
    # from its arrival: the queued one is answered about when the first is, not a deadline later
    say(db < 1.5, "the request queued behind the first was answered %.0f ms after it arrived (its "
        "deadline counts from its arrival, not from the start of its work)" % (db * 1e3))


def cmd_memory(a):
    port, pid, limit_mb = int(a[0]), int(a[1]), float(a[2])
    base = rss_kb(pid)
    peak = [base]
    stop = threading.Event()

    def watch():
        while not stop.is_set():
            peak[0] = max(peak[0], rss_kb(pid))
            time.sleep(0.005)

    w = threading.Thread(target=watch, daemon=True)
    w.start()
    # a 422 for an unknown key in an 8 MB body
    pts = ",".join(["[0.5,0.5,1]"] * 600000)
    bad = ('{"sphere": {}, "points": [%s], "nosuchkey": 1}' % pts).encode()
    st, _, _ = post(port, "/v1/intensities", bad, timeout=120)
    say(st == 422, "an unknown key in a %.1f MB body: %s" % (len(bad) / 1e6, st))
    # --release-idle 1: the memory goes back after an idle second. How soon
    # that second ends depends on the machine, so wait for it (bounded)
    # rather than for a fixed time.
    give_up = time.monotonic() + 30
    after = rss_kb(pid)
    while after - base >= 16 * 1024 and time.monotonic() < give_up:
        time.sleep(0.25)
        after = rss_kb(pid)
    stop.set()
    w.join(2)
    fig("refused_body_mb", "%.1f" % (len(bad) / 1e6))
    fig("rss_before_mb", "%.1f" % (base / 1024.0))
    fig("rss_peak_mb", "%.1f" % (peak[0] / 1024.0))
    fig("rss_after_release_mb", "%.1f" % (after / 1024.0))
    judge_rss(pid, after - base < 16 * 1024, "after the refused body, RSS is back to %.1f MB (from %.1f, peak %.1f)"
              % (after / 1024.0, base / 1024.0, peak[0] / 1024.0))
    judge_rss(pid, peak[0] / 1024.0 < limit_mb, "peak RSS %.1f MB under the bound %.0f MB" % (peak[0] / 1024.0, limit_mb))


def dechunk(buf):
    """The body of a chunked transfer, and whether its last (zero) chunk came."""
    out, i = bytearray(), 0
    while True:
        j = buf.find(b"\r\n", i)
        if j < 0:
            return bytes(out), False
        size = int(buf[i:j].split(b";")[0], 16)
        if size == 0:
            return bytes(out), True
        if j + 2 + size > len(buf):
            return bytes(out), False
        out += buf[j + 2:j + 2 + size]
        i = j + 2 + size + 2


def cmd_slowbig(a):
    """Intensities with terms for a large request, read slowly: while the
    client reads, the daemon holds the request's numbers and a few blocks,
    never the answer (api/CHOICES.md 52). Then the rest is read at full
    speed: the answer is whole and ends as JSON does."""
    port, pid, points = int(a[0]), int(a[1]), int(a[2])
    base = rss_kb(pid)
    body = json.dumps({"sphere": {}, "points": [[0.5, 0.5, 1.0]] * points, "terms": True}).encode()
    s = socket.create_connection(("127.0.0.1", port), timeout=120)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 65536)
    s.sendall(b"POST /v1/intensities HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
              b"Content-Length: %d\r\n\r\n" % len(body) + body)
    data = recv_head(s, time.monotonic() + 120)
    head, _, rest = data.partition(b"\r\n\r\n")
    chunked = b"transfer-encoding: chunked" in head.lower()
    say(head.startswith(b"HTTP/1.1 200"), "a %d-point intensities request with terms (%.1f MB): %s"
        % (points, len(body) / 1e6, head.split(b"\r\n")[0].decode(errors="replace")))
    # slowly: 64 KiB every 50 ms for 4 s (some 5 MB of the answer), RSS sampled
    buf, slow_peak = read_slowly(s, pid, rest)
    slow_read = len(buf)
    # then the rest at full speed
    s.settimeout(120)
    t_end = time.monotonic() + 120
    while time.monotonic() < t_end:
        try:
            d = s.recv(1 << 20)
        except OSError:
            break
        if not d:
            break
        buf += d
        if chunked and buf.endswith(b"\r\n0\r\n\r\n"):
            break
        if not chunked and head and b"content-length: %d" % len(buf) in head.lower():
            break
    s.close()
    if chunked:
        answer, whole = dechunk(bytes(buf))
    else:
        answer, whole = bytes(buf), True
    whole = whole and answer.startswith(b'{"rgb":[[') and answer.endswith(b"]]}}") \
        and answer.count(b"[") == 5 * points + 5
    say(whole, "the answer is whole: %.1f MB of JSON with %d triples in each of its 5 sets"
        % (len(answer) / 1e6, points))
    grow = (slow_peak - base) / 1024.0
    # the request's points (three 8-byte doubles each), its body (freed,
    # kept for the next request) and a few blocks: not the answer, nor the
    # five triples a point that it prints (CHOICES 52)
    numbers_mb = points * 3 * 8 / 1e6
    bound_mb = numbers_mb + len(body) / 1e6 + 24
    fig("answer_mb", "%.1f" % (len(answer) / 1e6))
    fig("rss_growth_while_read_slowly_mb", "%.1f" % grow)
    fig("bound_mb", "%.1f" % bound_mb)
    fig("slow_phase_read_mb", "%.1f" % (slow_read / 1e6))
    judge_rss(pid, grow < bound_mb and grow < len(answer) / 1e6 / 3,
              "RSS grew by %.1f MB while a %.1f MB answer was read slowly (bound: the request's "
              "points %.1f MB + its body %.1f MB + 24 MB, under a third of the answer)"
              % (grow, len(answer) / 1e6, numbers_mb, len(body) / 1e6))


def image_scene(w, h, bits, fmt):
    """A render whose compressed file is large: a lit sphere filling most
    of the frame (a narrow field of view), RGBA, one sample a pixel."""
    return {"sphere": {"radius": 1}, "camera": {"fov": 20},
            "material": {"diffuse": [0.8, 0.2, 0.2], "specular": [0.4, 0.4, 0.4], "shininess": 60},
            "lights": [{"type": "ambient", "color": [0.15, 0.15, 0.15]},
                       {"type": "point", "position": [2, 3, 4]}],
            "image": {"width": w, "height": h, "samples": 1, "bit_depth": bits, "alpha": True,
                      "format": fmt, "encoding": "linear" if fmt == "exr" else "srgb"}}


def cmd_slowimg(a):
    """A large PNG or EXR read slowly: its compressed file is over the
    stream's share of --max-answer-memory, so it is compressed once (the
    lengths the header needs) and each block is made again as the client
    reads it (api/CHOICES.md 53a): RSS grows by far less than the answer,
    which is whole, and the bytes of the file made whole (REFERENCE, from
    `phong render`)."""
    port, pid, w, h, bits, fmt = int(a[0]), int(a[1]), int(a[2]), int(a[3]), int(a[4]), a[5]
    threads, max_answer = int(a[6]), int(a[7])
    ref = open(a[8], "rb").read() if len(a) > 8 and os.path.exists(a[8]) else None
    name = "%s %d-bit %dx%d" % (fmt.upper(), bits, w, h)
    base = rss_kb(pid)
    body = json.dumps(image_scene(w, h, bits, fmt)).encode()
    s = socket.create_connection(("127.0.0.1", port), timeout=120)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 65536)
    s.sendall(b"POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
              b"Content-Length: %d\r\n\r\n" % len(body) + body)
    data = recv_head(s, time.monotonic() + 120)
    head, _, rest = data.partition(b"\r\n\r\n")
    say(head.startswith(b"HTTP/1.1 200"), "a %s render: %s" % (name, head.split(b"\r\n")[0].decode(errors="replace")))
    length = None
    for line in head.split(b"\r\n"):
        if line.lower().startswith(b"content-length:"):
            length = int(line.split(b":")[1])
    say(length is not None, "%s: the streamed answer has a Content-Length (%s)" % (name, length))
    # slowly: 64 KiB every 50 ms for 4 s, RSS sampled
    buf, slow_peak = read_slowly(s, pid, rest)
    slow_read = len(buf)
    s.settimeout(120)
    t_end = time.monotonic() + 120
    while length is not None and len(buf) < length and time.monotonic() < t_end:
        try:
            d = s.recv(1 << 20)
        except OSError:
            break
        if not d:
            break
        buf += d
    s.close()
    answer = bytes(buf)
    magic = b"\x89PNG\r\n\x1a\n" if fmt == "png" else b"\x76\x2f\x31\x01"
    whole = length is not None and len(answer) == length and answer.startswith(magic)
    if fmt == "png":
        whole = whole and answer.endswith(b"IEND\xaeB`\x82")
    say(whole, "%s: the answer is whole (%.1f MB, %s)" % (name, len(answer) / 1e6, fmt))
    if ref is not None:
        say(answer == ref, "%s: streamed, the bytes of the file made whole (%d bytes, `phong render`)"
            % (name, len(ref)))
    grow = (slow_peak - base) / 1024.0
    # What the bound allows (api/CHOICES.md 52, a streamed image's A and
    # the threads' W): a quarter of --max-answer-memory kept during the
    # first pass, each compressing thread's buffers (a PNG part's block of
    # rows, band, ISA-L stream and level buffer and deflate output; an EXR
    # chunk's rows three times, its doubles and ISA-L's), the queue's
    # blocks, and 8 MB for the allocator's arenas. Not the answer: the file
    # made whole holds it (and more), and is over this bound.
    ch = 4
    isal = 82384 + 282624
    if fmt == "exr":
        lane = 3 * w * ch * bits // 8 * 16 + 16 * w * ch * 8 + isal
    else:
        stride = w * ch * bits // 8
        lane = 2 * 256 * 1024 + stride + isal + 320 * 1024
    bound_mb = (max_answer / 4 + threads * lane + 4 * 320 * 1024) / 1e6 + 8
    key = "%s%d" % (fmt, bits)
    fig(key + "_answer_mb", "%.1f" % (len(answer) / 1e6))
    fig(key + "_rss_growth_while_read_slowly_mb", "%.1f" % grow)
    fig(key + "_bound_mb", "%.1f" % bound_mb)
    fig(key + "_slow_phase_read_mb", "%.1f" % (slow_read / 1e6))
    judge_rss(pid, grow < bound_mb and grow < len(answer) / 1e6,
              "%s: RSS grew by %.1f MB while a %.1f MB answer was read slowly (bound: a quarter of "
              "--max-answer-memory, %d threads' compression buffers, the queue and 8 MB: %.1f MB; "
              "under the answer)" % (name, grow, len(answer) / 1e6, threads, bound_mb))


def cmd_cut(a):
    """A stream the server cannot finish: SIGTERM while its client reads
    slowly; the drain waits for it (30 s), then the daemon stops and the
    transfer is cut without its final chunk (the client can tell)."""
    port, pid = int(a[0]), int(a[1])
    body = json.dumps({"sphere": {}, "points": [[0.5, 0.5, 1.0]] * 300000, "terms": True}).encode()
    s = socket.create_connection(("127.0.0.1", port), timeout=120)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 65536)
    s.sendall(b"POST /v1/intensities HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
              b"Content-Length: %d\r\n\r\n" % len(body) + body)
    data = recv_head(s, time.monotonic() + 120)
    head, _, rest = data.partition(b"\r\n\r\n")
    say(head.startswith(b"HTTP/1.1 200") and b"transfer-encoding: chunked" in head.lower(),
        "a streamed intensities answer begins (%s)" % head.split(b"\r\n")[0].decode(errors="replace"))
    os.kill(pid, signal.SIGTERM)
    t0 = time.monotonic()
    tail, n, err = rest[-16:], len(rest), None
    while time.monotonic() - t0 < 90:
        try:
            d = s.recv(16384)
        except OSError as e:
            err = e
            break
        if not d:
            break
        n += len(d)
        tail = (tail + d)[-16:]
        time.sleep(0.02)
    s.close()
    fig("cut_after_s", "%.1f" % (time.monotonic() - t0))
    fig("cut_bytes_read", n)
    say(not tail.endswith(b"\r\n0\r\n\r\n") and time.monotonic() - t0 < 90,
        "stopped %.1f s after SIGTERM with the answer unfinished: the transfer ends without its "
        "final chunk (%d bytes read, %s)" % (time.monotonic() - t0, n, err or "closed"))


def cmd_k8smem(a):
    """Finding 5's combination with the manifest's flags: big intensities
    answers, 32-bit EXR renders and 422s of 7 MB bodies at once."""
    port, pid, limit_mb = int(a[0]), int(a[1]), float(a[2])
    peak = [rss_kb(pid)]
    stop = threading.Event()

    def watch():
        while not stop.is_set():
            peak[0] = max(peak[0], rss_kb(pid))
            time.sleep(0.005)

    threading.Thread(target=watch, daemon=True).start()
    pts = json.dumps({"sphere": {}, "points": [[0.5, 0.5, 1.0]] * 250000, "terms": True}).encode()
    exr = json.dumps({"sphere": {}, "image": {"width": 4096, "height": 4096, "format": "exr",
                                               "bit_depth": 32}}).encode()
    bad = ('{"sphere": {}, "points": [%s], "nosuchkey": 1}' % ",".join(["[0.5,0.5,1]"] * 600000)).encode()
    res = []
    lock = threading.Lock()

    whole = []

    def one(path, body):
        st, _, data = post(port, path, body, timeout=300)
        with lock:
            res.append((path, st, len(data)))
            if path == "/v1/intensities" and st == 200:
                whole.append(data.endswith(b"]]}}") and data.count(b"[") == 5 * 250000 + 5)

    jobs = [("/v1/intensities", pts)] * 3 + [("/v1/render", exr)] * 3 + [("/v1/intensities", bad)] * 2
    ts = [threading.Thread(target=one, args=j) for j in jobs]
    for t in ts:
        t.start()
    for t in ts:
        t.join(300)
    stop.set()
    fig("requests", " ".join("%s:%s" % (p.split("/")[-1], st) for p, st, _ in sorted(res)))
    fig("peak_rss_mb", "%.0f" % (peak[0] / 1024.0))
    fig("half_the_manifest_limit_mb", "%.0f" % (limit_mb / 2))
    say(all(st in (200, 422, 503) for _, st, _ in res) and len(res) == len(jobs),
        "8 requests at once with the manifest's flags: %s" % sorted(st for _, st, _ in res))
    # the intensities answers (bodies over 256 KiB) are streamed: each must arrive whole
    say(len(whole) >= 1 and all(whole), "%d streamed intensities answers of 250000 points with "
        "terms, each whole" % len(whole))
    judge_rss(pid, peak[0] / 1024.0 < limit_mb / 2,
              "peak RSS %.0f MB is under half the manifest's memory limit (%.0f MB)" % (peak[0] / 1024.0, limit_mb / 2))


def main():
    cmd = sys.argv[1]
    globals()["cmd_" + cmd](sys.argv[2:])


if __name__ == "__main__":
    main()
