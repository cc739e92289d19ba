#!/usr/bin/env python3
"""scale.py -- the client side of tests/scale/scale.sh.

    scale.py mixed   --lb URL --direct URL --replica URL --replica URL [--n 200] [--seed S]
    scale.py killrun --lb URL --direct URL --pid PID --signal KILL|TERM [--n 120] [--after 40]
    scale.py served  --lb URL --replica URL          (waits until nginx routes to it again)
    scale.py flaky   --upstream URL --port-file F [--fail-every K] [--reject-x X]
    scale.py scene   --width W --height H [--bit-depth 8|16] [--alpha] [--region x,y,w,h]

Every check prints one line, "ok - ..." or "FAIL - ...", and informational
lines start with "# "; scale.sh counts them. Everything is seeded (the seed is
printed) and bounded in time. A 200 whose body differs from the expected one
has both bodies kept in $B/test-logs/scale-mismatch/, and the failure says
whether the decoded pixels (or parsed JSON) differ or only the bytes.
"""
import argparse
import http.client
import json
import os
import random
import re
import signal
import socket
import sys
import threading
import time
import urllib.parse
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

TIMEOUT = 60
MAX_BODY = 8 * 1024 * 1024  # phongd's --max-body default and nginx's client_max_body_size 8m


def say(ok, what):
    print(("ok - " if ok else "FAIL - ") + what, flush=True)
    return ok


def info(what):
    print("# " + what, flush=True)


# ---- HTTP ---------------------------------------------------------------

class Client:
    """One keep-alive connection per (thread, base URL)."""

    def __init__(self):
        self.local = threading.local()
        self.lock = threading.Lock()
        self.resent = 0

    def conn(self, base):
        pool = getattr(self.local, "pool", None)
        if pool is None:
            pool = self.local.pool = {}
        c = pool.get(base)
        if c is None:
            u = urllib.parse.urlsplit(base)
            c = pool[base] = http.client.HTTPConnection(u.hostname, u.port, timeout=TIMEOUT)
        return c

    def request(self, base, rq):
        """Returns (status, headers with lower-case names, body bytes)."""
        if rq.get("raw"):
            return raw_request(base, rq)
        hdrs = {}
        if rq.get("ctype"):
            hdrs["Content-Type"] = rq["ctype"]
        body = rq.get("body")
        for attempt in (0, 1):
            c = self.conn(base)
            try:
                c.request(rq["method"], rq["path"], body=body, headers=hdrs)
                r = c.getresponse()
                data = r.read()
                h = {k.lower(): v for k, v in r.getheaders()}
                if r.will_close:
                    c.close()
                return r.status, h, data
            except (ConnectionError, http.client.RemoteDisconnected, http.client.BadStatusLine):
                # A keep-alive connection the server may have closed while
                # idle: open a new one, once, and count it -- the kill tests
                # fail if any happened, since nginx must hide a dead replica
                # from its clients entirely.
                c.close()
                if attempt == 1:
                    raise
                with self.lock:
                    self.resent += 1
        raise AssertionError("unreachable")


def raw_request(base, rq):
    """HTTP/1.1 over a plain socket, Connection: close, that stops sending
    the body as soon as the server answers (a 413 may come before the body
    is sent; http.client would fail with a broken pipe there)."""
    u = urllib.parse.urlsplit(base)
    s = socket.create_connection((u.hostname, u.port), timeout=TIMEOUT)
    body = rq.get("body") or b""
    head = "%s %s HTTP/1.1\r\nHost: %s:%d\r\nConnection: close\r\nContent-Length: %d\r\n" % (
        rq["method"], rq["path"], u.hostname, u.port, len(body))
    if rq.get("ctype"):
        head += "Content-Type: %s\r\n" % rq["ctype"]
    s.sendall((head + "\r\n").encode())
    import select
    off = 0
    while off < len(body):
        r, w, _ = select.select([s], [s], [], TIMEOUT)
        if r:
            break  # an early answer
        try:
            off += s.send(body[off:off + 65536])
        except (BrokenPipeError, ConnectionResetError):
            break
    data = b""
    try:
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
            if b"\r\n\r\n" in data:
                hdr, rest = data.split(b"\r\n\r\n", 1)
                m = re.search(rb"(?im)^content-length:\s*(\d+)", hdr)
                if m and len(rest) >= int(m.group(1)):
                    break
    except ConnectionResetError:
        pass
    s.close()
    if b"\r\n\r\n" not in data:
        raise ConnectionError("no complete answer (%d bytes)" % len(data))
    hdr, rest = data.split(b"\r\n\r\n", 1)
    lines = hdr.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    h = {}
    for ln in lines[1:]:
        k, _, v = ln.partition(":")
        h[k.strip().lower()] = v.strip()
    if "content-length" in h:
        rest = rest[:int(h["content-length"])]
    return status, h, rest


def get(base, path):
    u = urllib.parse.urlsplit(base)
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=10)
    try:
        c.request("GET", path)
        r = c.getresponse()
        return r.status, r.read()
    finally:
        c.close()


# ---- requests -----------------------------------------------------------

def vec(r, lo, hi):
    return [round(r.uniform(lo, hi), 6) for _ in range(3)]


def rand_scene(r, sizes):
    cen = vec(r, -2, 2)
    rad = round(r.uniform(0.3, 3), 4)
    s = {"sphere": {"center": cen, "radius": rad}}
    if r.random() < 0.7:
        s["material"] = {"ambient": vec(r, 0, 0.3), "diffuse": vec(r, 0.2, 1),
                         "specular": vec(r, 0, 1), "shininess": r.choice([0, 1, 8, 50, 1e3])}
    if r.random() < 0.6:
        lights = []
        for _ in range(r.randint(0, 3)):
            t = r.choice(["ambient", "directional", "point", "spot"])
            if t == "ambient":
                lights.append({"type": t, "color": vec(r, 0, 0.5)})
            elif t == "directional":
                lights.append({"type": t, "direction": [-1, r.uniform(-1, -0.1), -1]})
            else:
                L = {"type": t, "position": [cen[0] + 5 * rad, cen[1] + 4 * rad, cen[2] + 6 * rad],
                     "attenuation": [1, round(r.uniform(0, 0.1), 3), 0]}
                if t == "spot":
                    L["direction"] = [-5, -4, -6]
                    L["cutoff"] = r.choice([10, 30, 90, 180])
                    L["exponent"] = r.choice([0, 2, 20])
                lights.append(L)
        s["lights"] = lights
    if r.random() < 0.4:
        ortho = r.random() < 0.5
        s["camera"] = {"projection": "orthographic" if ortho else "perspective",
                       "eye": [cen[0], cen[1] + rad, cen[2] + 5 * rad], "look_at": cen,
                       "fov": r.choice([30, 45, 60]), "view_height": round(3 * rad, 3)}
    if r.random() < 0.3:
        s["model"] = {"specular": r.choice(["phong", "blinn-phong"]), "local_viewer": r.random() < 0.5}
    w, h = r.choice(sizes)
    img = {"width": w, "height": h}
    if r.random() < 0.5:
        img["bit_depth"] = r.choice([8, 16])
    if r.random() < 0.4:
        img["alpha"] = True
    if r.random() < 0.4:
        img["encoding"] = "srgb"
    if r.random() < 0.3:
        img["samples"] = r.randint(1, 3)
    if r.random() < 0.3:
        img["background"] = r.choice([[0.1, 0.3, 0.7], [0.9, 0.9, 0.9], [0, 0, 0]])
    if r.random() < 0.2 and w > 2 and h > 2:
        x, y = r.randrange(w - 1), r.randrange(h - 1)
        img["region"] = [x, y, r.randint(1, w - x), r.randint(1, h - y)]
    s["image"] = img
    return s


def post(path, obj=None, body=None, ctype="application/json"):
    if body is None:
        body = json.dumps(obj).encode()
    return {"method": "POST", "path": path, "ctype": ctype, "body": body}


def invalid_requests(r):
    """(kind, request) pairs, each a distinct way to be wrong."""
    big_valid = b'{"sphere": {}, "image": {"width": 8, "height": 8}}'
    big_valid += b" " * (MAX_BODY - len(big_valid))
    return [
        ("400 not JSON", post("/v1/render", body=b'{"sphere": {')),
        ("400 duplicate key", post("/v1/render", body=b'{"sphere": {}, "sphere": {}}')),
        ("422 unknown key", post("/v1/render", {"sphere": {"positon": [0, 0, 0]}})),
        ("422 radius 0", post("/v1/render", {"sphere": {"radius": 0}})),
        ("422 light type", post("/v1/render", {"sphere": {}, "lights": [{"type": "laser"}]})),
        ("422 region outside", post("/v1/render", {"sphere": {}, "image": {"width": 4, "height": 4,
                                                                       "region": [2, 2, 3, 1]}})),
        ("422 points on render", post("/v1/render", {"sphere": {}, "points": [[1, 0, 0]]})),
        ("422 too many pixels", post("/v1/render", {"sphere": {}, "image": {"width": 5000, "height": 5000}})),
        ("422 1e999", post("/v1/render", body=b'{"sphere": {"radius": 1e999}}')),
        ("422 not an object", post("/v1/intensities", body=b"[]")),
        ("422 point at centre", post("/v1/intensities", {"sphere": {}, "points": [[0, 0, 0]]})),
        ("415 text/plain", post("/v1/render", {"sphere": {}}, ctype="text/plain")),
        ("400 GET render without ?scene=", {"method": "GET", "path": "/v1/render"}),
        ("405 DELETE render", {"method": "DELETE", "path": "/v1/render"}),
        ("404 no such path", {"method": "GET", "path": "/v2/nothing"}),
        ("200 healthz", {"method": "GET", "path": "/healthz"}),
        ("200 openapi", {"method": "GET", "path": "/v1/openapi.yaml"}),
        ("200 body of exactly --max-body", dict(post("/v1/render", body=big_valid), raw=True)),
        ("413 body one byte over", dict(post("/v1/render", body=big_valid + b" "), raw=True)),
    ]


def mixed_requests(seed, n):
    r = random.Random(seed)
    sizes = [(1, 1), (7, 3), (1, 40), (32, 32), (64, 48), (100, 1), (128, 128), (200, 120)]
    bad = invalid_requests(r)
    out = [(k, q) for k, q in bad]  # every kind of error at least once
    while len(out) < n:
        x = r.random()
        if x < 0.45:
            out.append(("render", post("/v1/render", rand_scene(r, sizes))))
        elif x < 0.75:
            s = rand_scene(r, sizes)
            c = s["sphere"]["center"]
            s["points"] = [[c[0] + r.uniform(-3, 3), c[1] + r.uniform(-3, 3), c[2] + r.choice([-3, 3])]
                           for _ in range(r.randint(1, 40))]
            if r.random() < 0.4:
                s["terms"] = True
            out.append(("intensities", post("/v1/intensities", s)))
        else:
            k, q = r.choice([b for b in bad if not b[1].get("raw")])
            out.append((k, q))
    out = out[:n]
    r.shuffle(out)
    return out


# Where mismatching bodies are kept, and the pixel judge that says what kind
# of mismatch it was (scale.sh's build directory; B= as in `make test`).
BUILD = os.environ.get("B", "build")
KEEP_DIR = os.path.join(BUILD, "test-logs", "scale-mismatch")
PNGSAME = os.path.join(BUILD, "tests", "scale", "pngsame")
_kept = {}


def keep_mismatch(ba, bb, content_type):
    """Keeps both bodies of a 200 that differs under build/test-logs/ and
    returns what kind of difference it is: for PNGs, whether the decoded
    pixels differ or only the bytes (pngsame); for JSON, whether the parsed
    values differ. The same pair is kept once."""
    import hashlib
    import subprocess
    key = (hashlib.sha256(ba).hexdigest()[:16], hashlib.sha256(bb).hexdigest()[:16])
    if key in _kept:
        return _kept[key]
    png = content_type.startswith("image/png")
    ext = "png" if png else "json" if "json" in content_type else "bin"
    os.makedirs(KEEP_DIR, exist_ok=True)
    stem = os.path.join(KEEP_DIR, "%d-%d-%s" % (os.getpid(), len(_kept) + 1, key[0]))
    fa, fb = stem + ".a." + ext, stem + ".b." + ext
    with open(fa, "wb") as f:
        f.write(ba)
    with open(fb, "wb") as f:
        f.write(bb)
    if png:
        try:
            rc = subprocess.run([PNGSAME, fa, fb], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                timeout=60).returncode
            how = {0: "decoded pixels identical, only the bytes differ",
                   1: "DECODED PIXELS DIFFER"}.get(rc, "a body does not decode as PNG")
        except (OSError, subprocess.TimeoutExpired) as e:
            how = "pixels not compared (%s)" % e
    else:
        try:
            how = "parsed JSON identical, only the bytes differ" if json.loads(ba) == json.loads(bb) \
                else "PARSED JSON DIFFERS"
        except ValueError:
            how = "a body is not JSON"
    _kept[key] = "%s; kept %s and %s" % (how, fa, fb)
    return _kept[key]


def same_answer(a, b):
    """None if two answers are the same answer, else why not. Successes must
    match byte for byte; errors by status, media type and JSON pointer."""
    (sa, ha, ba), (sb, hb, bb) = a, b
    if sa != sb:
        return "status %d vs %d" % (sa, sb)
    ca, cb = ha.get("content-type", ""), hb.get("content-type", "")
    if sa < 400:
        if ca != cb:
            return "content-type %r vs %r" % (ca, cb)
        if ba != bb:
            return "bodies differ (%d vs %d bytes): %s" % (len(ba), len(bb), keep_mismatch(ba, bb, ca))
        return None
    if not ca.startswith("application/problem+json") or not cb.startswith("application/problem+json"):
        return "error media types %r vs %r" % (ca, cb)
    try:
        ja, jb = json.loads(ba), json.loads(bb)
    except ValueError as e:
        return "an error body is not JSON: %s" % e
    if ja.get("status") != sa or jb.get("status") != sb:
        return "problem status %r / %r for HTTP %d" % (ja.get("status"), jb.get("status"), sa)
    if ja.get("pointer") != jb.get("pointer"):
        return "pointer %r vs %r" % (ja.get("pointer"), jb.get("pointer"))
    if sa == 405 and ha.get("allow") != hb.get("allow"):
        return "Allow %r vs %r" % (ha.get("allow"), hb.get("allow"))
    return None


def run_all(client, base, reqs, threads, on_done=None):
    """Sends every request (threads at a time); returns the answers in order
    (an exception instead of an answer for a request that got none)."""
    res = [None] * len(reqs)
    nxt = [0]
    lock = threading.Lock()

    def worker():
        while True:
            with lock:
                i = nxt[0]
                nxt[0] += 1
            if i >= len(reqs):
                return
            try:
                res[i] = client.request(base, reqs[i])
            except Exception as e:  # noqa: BLE001 -- reported as a failed request
                res[i] = e
            if on_done:
                on_done(i)

    ts = [threading.Thread(target=worker) for _ in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(TIMEOUT * 4)
    return res


COUNTED = None  # endpoints whose requests the test counts: all but the probes and /metrics


def served(base):
    """Requests a replica answered, from its /metrics: {endpoint: count},
    /metrics, /healthz and /readyz left out."""
    st, body = get(base, "/metrics")
    if st != 200:
        raise RuntimeError("GET %s/metrics: %d" % (base, st))
    out = {}
    for m in re.finditer(r'^phongd_requests_total\{([^}]*)\}\s+(\d+)', body.decode(), re.M):
        labels = dict(re.findall(r'(\w+)="([^"]*)"', m.group(1)))
        ep = labels.get("endpoint", "?")
        if ep in ("metrics", "healthz", "readyz"):
            continue
        out[ep] = out.get(ep, 0) + int(m.group(2))
    return out


def cmd_mixed(a):
    reqs = mixed_requests(a.seed, a.n)
    info("mixed: seed %d, %d requests: %s" % (a.seed, len(reqs), ", ".join(
        "%d %s" % (sum(1 for k, _ in reqs if k == kind), kind) for kind in ("render", "intensities"))
        + ", %d errors/probes of %d kinds" % (sum(1 for k, _ in reqs if k not in ("render", "intensities")),
                                               len(set(k for k, _ in reqs)) - 2)))
    before = [served(u) for u in a.replica]
    client = Client()
    t0 = time.time()
    via = run_all(client, a.lb, [q for _, q in reqs], a.threads)
    t1 = time.time()
    direct = run_all(client, a.direct, [q for _, q in reqs], 2)
    t2 = time.time()
    # A replica counts a request once its answer has left, so the last
    # answers may not be counted yet: read until the count settles (bounded).
    counted = sum(1 for _, q in reqs if q["path"] not in ("/healthz", "/readyz", "/metrics"))
    stopped = sum(1 for (k, _), v in zip(reqs, via) if k.startswith("413"))  # nginx answers those itself
    deadline = time.time() + 30  # against a hang: left as soon as the count settles
    while True:
        after = [served(u) for u in a.replica]
        total = sum(sum(x.values()) for x in after) - sum(sum(x.values()) for x in before)
        if total >= 2 * counted - stopped or time.time() > deadline:
            break
        time.sleep(0.05)
    info("mixed: %d via nginx in %.2f s (%d threads), %d direct to one replica in %.2f s"
         % (len(reqs), t1 - t0, a.threads, len(reqs), t2 - t1))
    say(client.resent == 0, "mixed: no request had to be resent by the client (%d)" % client.resent)
    bad = 0
    by_kind = {}
    for (kind, q), v, d in zip(reqs, via, direct):
        why = None
        if isinstance(v, Exception):
            why = "no answer via nginx: %r" % v
        elif isinstance(d, Exception):
            why = "no direct answer: %r" % d
        else:
            why = same_answer(v, d)
            if why is None and kind[:3].isdigit() and v[0] != int(kind[:3]):
                why = "status %d, expected %s" % (v[0], kind[:3])
            if why is None and kind.startswith("413") and v[2] != d[2]:
                # nginx answers this one itself: it must say what phongd says
                why = "nginx's 413 body %r differs from phongd's %r" % (v[2], d[2])
        k = kind if kind in ("render", "intensities") else "error/probe"
        by_kind.setdefault(k, [0, 0])[why is not None] += 1
        if why:
            bad += 1
            if bad <= 10:
                say(False, "%s %s (%s) via nginx vs direct: %s" % (q["method"], q["path"], kind, why))
    for k, (good, nbad) in sorted(by_kind.items()):
        say(nbad == 0, "%d of %d %s answers via nginx equal the direct answers" % (good, good + nbad, k))
    pngs = sum(1 for v in via if not isinstance(v, Exception) and v[1].get("content-type") == "image/png")
    info("mixed: %d PNGs and %d JSON bodies compared byte for byte" %
         (pngs, sum(1 for v in via if not isinstance(v, Exception) and v[0] == 200) - pngs))

    # Which replica served what, from their own /metrics.
    delta = [sum(aft.values()) - sum(bef.values()) for bef, aft in zip(before, after)]
    via_lb = [delta[0] - counted, delta[1]]  # replica 0 also got every direct request
    info("mixed: /metrics: replica 1 served %d via nginx (+%d direct), replica 2 served %d; "
         "nginx answered %d oversize bodies itself" % (via_lb[0], counted, via_lb[1], stopped))
    say(via_lb[0] + via_lb[1] == counted - stopped,
        "the replicas' /metrics count every request nginx passed on exactly once "
        "(%d + %d = %d, expected %d)" % (via_lb[0], via_lb[1], sum(via_lb), counted - stopped))
    share = min(via_lb) / max(1, counted - stopped)
    say(share >= 0.25, "both replicas served (the smaller share is %.0f %%)" % (100 * share))
    return 0


def cmd_killrun(a):
    """Renders through nginx while one replica is killed: none may fail."""
    r = random.Random(a.seed)
    sizes = [(256, 256), (320, 200), (200, 300)]
    reqs = []
    for i in range(a.n):
        s = rand_scene(r, sizes)
        s["image"]["samples"] = 3
        s["image"].pop("region", None)
        reqs.append(post("/v1/render", s))
    client = Client()
    expect = run_all(client, a.direct, reqs, 2)
    if any(isinstance(e, Exception) or e[0] != 200 for e in expect):
        say(False, "killrun: the direct answers are not all 200")
        return 1
    killed = [None]
    done = [0]
    lock = threading.Lock()

    def on_done(i):
        with lock:
            done[0] += 1
            if done[0] == a.after and killed[0] is None:
                os.kill(a.pid, getattr(signal, "SIG" + a.signal))
                killed[0] = time.time()

    t0 = time.time()
    via = run_all(client, a.lb, reqs, a.threads, on_done)
    t1 = time.time()
    failed = [i for i, (v, e) in enumerate(zip(via, expect))
              if isinstance(v, Exception) or same_answer(v, e) is not None]
    info("killrun: %d renders via nginx in %.2f s, replica (pid %d) sent SIG%s after %d answers, "
         "%.2f s before the last one" % (len(reqs), t1 - t0, a.pid, a.signal, a.after,
                                         t1 - (killed[0] or t1)))
    for i in failed[:5]:
        v = via[i]
        info("killrun: request %d: %s" % (i, repr(v) if isinstance(v, Exception) else "%d: %s; %s" % (
            v[0], same_answer(v, expect[i]), v[2][:300].decode("utf-8", "replace") if v[0] != 200 else "")))
    say(killed[0] is not None, "killrun: the replica was signalled mid-run")
    say(client.resent == 0, "killrun: no connection to nginx failed (%d requests resent)" % client.resent)
    say(not failed, "killrun: all %d renders answered 200 with the right PNG across SIG%s of a "
        "replica (%d failed)" % (len(reqs), a.signal, len(failed)))
    return 0


def cmd_served(a):
    """Waits (bounded) until nginx sends requests to the replica again."""
    start = sum(served(a.replica).values())
    client = Client()
    body = post("/v1/render", {"sphere": {}, "image": {"width": 4, "height": 4}})
    deadline = time.time() + a.wait
    n = 0
    while time.time() < deadline:
        st, _, _ = client.request(a.lb, body)
        n += 1
        if st != 200:
            say(False, "served: a render via nginx answered %d" % st)
            return 0
        if sum(served(a.replica).values()) > start:
            took = a.wait - (deadline - time.time())
            # ... and it keeps its share: POSTs are hashed by $request_id on
            # a ketama ring of two, so each of the next 60 lands on it with a
            # probability near one half (the ring's split is not exactly
            # even). At least 10 of 60 is more than 3.5 standard deviations
            # below even a 40 % share, where "at least 5 of 20" failed once in
            # a few dozen runs by chance alone.
            mid = sum(served(a.replica).values())
            for _ in range(60):
                client.request(a.lb, body)
            share = sum(served(a.replica).values()) - mid
            say(share >= 10, "nginx routes to the restarted replica again (after %d requests, %.1f s; "
                "then %d of 60)" % (n, took, share))
            return 0
        time.sleep(0.1)
    say(False, "served: nginx did not route to the restarted replica within %d s" % a.wait)
    return 0


def cmd_flaky(a):
    """A misbehaving load balancer for the tile client's own retries: every
    K-th POST gets a 503 with Retry-After: 0 (or the connection is dropped,
    alternately), a region starting at x = X gets a 422; the rest is
    forwarded to the upstream replica."""
    up = urllib.parse.urlsplit(a.upstream)
    count = [0]
    lock = threading.Lock()

    class H(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, *args):
            pass

        def do_POST(self):
            body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
            with lock:
                count[0] += 1
                n = count[0]
            if a.reject_x is not None:
                try:
                    reg = json.loads(body)["image"]["region"]
                except (ValueError, KeyError, TypeError):
                    reg = None
                if reg and reg[0] == a.reject_x:
                    msg = json.dumps({"type": "urn:phongd:problem:invalid-scene", "title": "t",
                                      "status": 422, "detail": "flaky.py rejects this region",
                                      "pointer": "/image/region"}).encode()
                    self.send_response(422)
                    self.send_header("Content-Type", "application/problem+json")
                    self.send_header("Content-Length", str(len(msg)))
                    self.end_headers()
                    self.wfile.write(msg)
                    return
            if a.fail_every and n % a.fail_every == 0:
                if (n // a.fail_every) % 2:
                    self.send_response(503)
                    self.send_header("Retry-After", "0")
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                else:
                    self.close_connection = True
                    self.connection.shutdown(socket.SHUT_RDWR)
                return
            c = http.client.HTTPConnection(up.hostname, up.port, timeout=TIMEOUT)
            c.request("POST", self.path, body=body,
                      headers={"Content-Type": self.headers.get("Content-Type", "")})
            r = c.getresponse()
            data = r.read()
            self.send_response(r.status)
            self.send_header("Content-Type", r.getheader("Content-Type", ""))
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)
            c.close()

    srv = ThreadingHTTPServer(("127.0.0.1", 0), H)
    srv.daemon_threads = True
    with open(a.port_file + ".tmp", "w") as f:
        f.write(str(srv.server_address[1]))
    os.rename(a.port_file + ".tmp", a.port_file)
    threading.Timer(a.lifetime, srv.shutdown).start()
    srv.serve_forever()
    return 0


def cmd_scene(a):
    """The scene of the stitching test: asymmetric (a spot and a point light
    off-axis, specular highlights, a coloured background) so that a tile put
    in the wrong place, flipped or with swapped channels shows."""
    s = {
        "sphere": {"center": [0.1, -0.05, 0], "radius": 1},
        "material": {"ambient": [0.1, 0.05, 0.2], "diffuse": [0.7, 0.5, 0.3],
                     "specular": [0.9, 0.9, 0.8], "shininess": 40},
        "lights": [
            {"type": "ambient", "color": [0.2, 0.2, 0.25]},
            {"type": "point", "position": [4, 3, 5], "attenuation": [1, 0.02, 0.001],
             "diffuse": [1, 0.9, 0.8], "specular": [1, 1, 1]},
            {"type": "spot", "position": [-3, 4, 4], "direction": [3, -4, -4], "cutoff": 25,
             "exponent": 8, "diffuse": [0.2, 0.4, 1], "specular": [0.3, 0.3, 1]},
        ],
        "camera": {"eye": [0.3, 0.4, 3.6], "look_at": [0, 0, 0], "fov": 40},
        "image": {"width": a.width, "height": a.height, "encoding": "srgb",
                  "background": [0.05, 0.1, 0.3], "bit_depth": a.bit_depth, "alpha": a.alpha,
                  "samples": a.samples},
    }
    if a.region:
        s["image"]["region"] = [int(v) for v in a.region.split(",")]
    json.dump(s, sys.stdout, indent=1)
    print()
    return 0


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("mixed")
    p.add_argument("--lb", required=True)
    p.add_argument("--direct", required=True)
    p.add_argument("--replica", action="append", required=True)
    p.add_argument("--n", type=int, default=200)
    p.add_argument("--seed", type=int, default=int(os.environ.get("SEED", "0")) or int(time.time()))
    p.add_argument("--threads", type=int, default=4)
    p = sub.add_parser("killrun")
    p.add_argument("--lb", required=True)
    p.add_argument("--direct", required=True)
    p.add_argument("--pid", type=int, required=True)
    p.add_argument("--signal", choices=["KILL", "TERM"], default="KILL")
    p.add_argument("--n", type=int, default=120)
    p.add_argument("--after", type=int, default=40)
    p.add_argument("--threads", type=int, default=4)
    p.add_argument("--seed", type=int, default=int(os.environ.get("SEED", "0")) or int(time.time()))
    p = sub.add_parser("served")
    p.add_argument("--lb", required=True)
    p.add_argument("--replica", required=True)
    p.add_argument("--wait", type=int, default=15)
    p = sub.add_parser("flaky")
    p.add_argument("--upstream", required=True)
    p.add_argument("--port-file", required=True)
    p.add_argument("--fail-every", type=int, default=0)
    p.add_argument("--reject-x", type=int)
    p.add_argument("--lifetime", type=float, default=120)
    p = sub.add_parser("scene")
    p.add_argument("--width", type=int, required=True)
    p.add_argument("--height", type=int, required=True)
    p.add_argument("--bit-depth", type=int, default=8)
    p.add_argument("--alpha", action="store_true")
    p.add_argument("--samples", type=int, default=1)
    p.add_argument("--region")
    a = ap.parse_args()
    if getattr(a, "seed", None) is not None:
        info("%s: seed %d (SEED=%d reproduces it)" % (a.cmd, a.seed, a.seed))
    return {"mixed": cmd_mixed, "killrun": cmd_killrun, "served": cmd_served, "flaky": cmd_flaky,
            "scene": cmd_scene}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
