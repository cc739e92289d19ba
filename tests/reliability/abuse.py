#!/usr/bin/env python3
"""abuse.py -- hostile HTTP clients for phongd's reliability suites (stdlib only).

Every subcommand talks raw sockets to 127.0.0.1, is bounded in time, and
prints one JSON object on stdout with what it measured; the shell suites in
tests/reliability/ decide pass or fail from those figures.

  slowloris PORT --conns N --seconds S [--idle K] [--mode headers|body|mixed]
      N connections trickle a request one byte a second; K more send a partial
      request once and go silent. Reports how many were closed by the server,
      when the idle ones were closed, and the file descriptors used.
  bigbody PORT --mode declared|chunked --size BYTES
      Sends a body far over the limit as fast as the server reads it; reports
      the status received and how many body bytes were sent before it.
  maxconn PORT --hold N
      Holds N idle connections, then sends GET /healthz on one more; reports
      what that one got (a status, a close, or nothing) and how fast.
  sigterm PORT --pid PID --body FILE --ref FILE [--workers N] [--after S]
      A load of render requests; SIGTERM to PID after S seconds; every answer
      must be the whole reference PNG or a 503, every failure a refused or
      reset connection that never got a byte. Reports the counts.
  pngcheck FILE...
      Decodes each PNG fully (chunks, CRCs, zlib, row filters); exit 1 if any is bad.
"""
import argparse
import errno
import json
import os
import select
import signal
import socket
import struct
import sys
import threading
import time
import zlib

HOST = "127.0.0.1"


def out(obj):
    print(json.dumps(obj, sort_keys=True))
    sys.stdout.flush()


# ---------------------------------------------------------------- PNG check
def png_decode(data):
    """Returns (width, height, bit_depth, color_type) or raises ValueError."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("no PNG signature")
    pos, ihdr, idat, seen_iend = 8, None, [], False
    while pos < len(data):
        if pos + 8 > len(data):
            raise ValueError("truncated chunk header")
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        ctype = data[pos + 4:pos + 8]
        if pos + 12 + length > len(data):
            raise ValueError("truncated %r chunk" % ctype)
        cdata = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        if zlib.crc32(ctype + cdata) & 0xFFFFFFFF != crc:
            raise ValueError("bad CRC in %r" % ctype)
        if ctype == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", cdata)
        elif ctype == b"IDAT":
            idat.append(cdata)
        elif ctype == b"IEND":
            seen_iend = True
            pos += 12 + length
            break
        pos += 12 + length
    if not ihdr or not seen_iend or pos != len(data):
        raise ValueError("missing IHDR/IEND or bytes after IEND")
    w, h, depth, ctype, _, _, interlace = ihdr
    chans = {0: 1, 2: 3, 4: 2, 6: 4}.get(ctype)
    if chans is None or depth not in (8, 16) or interlace != 0:
        raise ValueError("unexpected IHDR %r" % (ihdr,))
    bpp = chans * depth // 8
    raw = zlib.decompress(b"".join(idat))
    stride = w * bpp
    if len(raw) != h * (stride + 1):
        raise ValueError("image data is %d bytes, expected %d" % (len(raw), h * (stride + 1)))
    prev = bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        row = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if f > 4:
            raise ValueError("bad filter type %d on row %d" % (f, y))
        if f:  # unfilter, to prove the rows are well formed
            for i in range(stride):
                a = row[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                if f == 1:
                    p = a
                elif f == 2:
                    p = b
                elif f == 3:
                    p = (a + b) >> 1
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                row[i] = (row[i] + p) & 0xFF
        prev = row
    return w, h, depth, ctype


def cmd_pngcheck(a):
    bad = 0
    for name in a.files:
        try:
            with open(name, "rb") as f:
                info = png_decode(f.read())
            print("%s: %dx%d depth %d color type %d" % ((name,) + info))
        except (ValueError, zlib.error, OSError) as e:
            print("%s: BAD: %s" % (name, e))
            bad += 1
    return 1 if bad else 0


# ---------------------------------------------------------------- helpers
def connect(port, timeout=5.0):
    s = socket.create_connection((HOST, port), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def read_response(s, deadline):
    """Reads one HTTP/1.1 response with Content-Length. Returns
    (status or None, headers dict, body bytes, total bytes received, complete)."""
    buf = b""
    while b"\r\n\r\n" not in buf:
        s.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            chunk = s.recv(65536)
        except (socket.timeout, ConnectionError, OSError):
            return None, {}, b"", len(buf), False
        if not chunk:
            return None, {}, b"", len(buf), False
        buf += chunk
    head, body = buf.split(b"\r\n\r\n", 1)
    lines = head.decode("latin-1").split("\r\n")
    try:
        status = int(lines[0].split()[1])
    except (IndexError, ValueError):
        return None, {}, b"", len(buf), False
    headers = {}
    for line in lines[1:]:
        if ":" in line:
            k, v = line.split(":", 1)
            headers[k.strip().lower()] = v.strip()
    want = int(headers.get("content-length", "-1"))
    while want >= 0 and len(body) < want:
        s.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            chunk = s.recv(65536)
        except (socket.timeout, ConnectionError, OSError):
            break
        if not chunk:
            break
        body += chunk
    return status, headers, body, len(buf) + len(body), want >= 0 and len(body) == want


# ---------------------------------------------------------------- slowloris
def cmd_slowloris(a):
    body = b'{"sphere": {"radius": 1}, "image": {"width": 8, "height": 8}}'
    post = (b"POST /v1/render HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            b"Content-Length: %d\r\n\r\n" % (len(body) * 1000))
    hdrs = (b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 4096 + b"\r\n\r\n")
    conns = []  # dicts: sock, data, pos, kind, closed_at
    t0 = time.monotonic()
    failed_connect = 0
    for i in range(a.conns + a.idle):
        kind = "idle" if i >= a.conns else (
            a.mode if a.mode != "mixed" else ("headers" if i % 2 else "body"))
        try:
            s = socket.create_connection((HOST, a.port), timeout=2)
        except OSError:
            failed_connect += 1
            continue
        s.setblocking(False)
        if kind == "body":
            data = post + body * 1000
            first = len(post)  # headers at once, then the body a byte a second
        elif kind == "headers":
            data, first = hdrs, 1
        else:  # idle: half a request line, then silence
            data, first = b"POST /v1/render HTTP/1.1\r\nHost: 127", 30
        try:
            s.send(data[:first])
        except OSError:
            pass
        conns.append({"s": s, "data": data, "pos": first, "kind": kind, "closed": None})
    opened = time.monotonic() - t0
    end = t0 + a.seconds
    next_tick = time.monotonic() + 1.0
    responses = 0
    while time.monotonic() < end:
        live = [c for c in conns if c["closed"] is None]
        if not live:
            break
        poller = select.poll()  # poll, not select: hundreds of fds
        byfd = {}
        for c in live:
            poller.register(c["s"].fileno(), select.POLLIN | select.POLLERR | select.POLLHUP)
            byfd[c["s"].fileno()] = c
        ready = {fd for fd, _ in poller.poll(
            max(0.0, min(next_tick, end) - time.monotonic()) * 1000)}
        now = time.monotonic()
        for c in live:
            if c["s"].fileno() in ready:
                try:
                    d = c["s"].recv(4096)
                except OSError:
                    d = b""
                if d:
                    responses += 1  # a response (e.g. 408) then, usually, a close
                    continue
                c["closed"] = now - t0
                c["s"].close()
        if now >= next_tick:
            next_tick += 1.0
            for c in conns:
                if c["closed"] is None and c["kind"] != "idle" and c["pos"] < len(c["data"]):
                    try:
                        c["s"].send(c["data"][c["pos"]:c["pos"] + 1])
                        c["pos"] += 1
                    except OSError:
                        c["closed"] = now - t0
    res = {"opened": len(conns), "failed_connect": failed_connect, "open_seconds": round(opened, 3),
           "responses": responses}
    for kind in ("headers", "body", "idle"):
        cs = [c for c in conns if c["kind"] == kind]
        closed = [c["closed"] for c in cs if c["closed"] is not None]
        res[kind] = {"n": len(cs), "closed": len(closed),
                     "closed_min": round(min(closed), 3) if closed else None,
                     "closed_max": round(max(closed), 3) if closed else None}
    for c in conns:
        if c["closed"] is None:
            c["s"].close()
    out(res)
    return 0


# ---------------------------------------------------------------- big bodies
def cmd_bigbody(a):
    s = connect(a.port)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 65536)
    if a.mode == "declared":
        head = (b"POST /v1/render HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                b"Content-Length: %d\r\n\r\n" % a.size)
    else:
        head = (b"POST /v1/render HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                b"Transfer-Encoding: chunked\r\n\r\n")
    s.sendall(head)
    s.setblocking(False)
    piece = b'{"sphere": {}, "x": "' + b"a" * 16000
    piece = piece[:16384]
    chunk = (b"%x\r\n" % len(piece)) + piece + b"\r\n" if a.mode == "chunked" else piece
    sent, resp, reason = 0, b"", "limit"
    t0 = time.monotonic()
    deadline = t0 + a.seconds
    pending = b""
    while time.monotonic() < deadline:
        want_write = sent < a.size
        r, w, _ = select.select([s], [s] if want_write else [], [], 0.2)
        if r:
            try:
                d = s.recv(65536)
            except OSError as e:
                reason = "reset: %s" % e
                break
            if not d:
                reason = "closed"
                break
            resp += d
            if b"\r\n\r\n" in resp:
                reason = "response"
                break
        if w and want_write:
            if not pending:
                pending = chunk
            try:
                n = s.send(pending)
            except BlockingIOError:
                continue
            except OSError as e:
                reason = "send failed: %s" % e
                break
            pending = pending[n:]
            sent += n
        elif not want_write and not r:
            continue
    elapsed = time.monotonic() - t0
    # The status may still be on its way after a close/reset: one short read.
    if b"\r\n\r\n" not in resp:
        try:
            s.setblocking(True)
            s.settimeout(0.5)
            resp += s.recv(65536)
        except OSError:
            pass
    status = None
    if resp.startswith(b"HTTP/1."):
        try:
            status = int(resp.split(b" ", 2)[1])
        except (IndexError, ValueError):
            pass
    s.close()
    out({"mode": a.mode, "size": a.size, "sent": sent, "status": status, "end": reason,
         "seconds": round(elapsed, 3)})
    return 0


# ---------------------------------------------------------------- max connections
def cmd_maxconn(a):
    held = []
    for _ in range(a.hold):
        try:
            held.append(socket.create_connection((HOST, a.port), timeout=2))
        except OSError:
            break
    # let the server accept every held one (a busy machine is slow to; the
    # daemon's --timeout 30 keeps them open meanwhile)
    time.sleep(2.0)
    t0 = time.monotonic()
    outcome, status = "hang", None
    # 20 s against a hang: the answer or the close comes at once, or never
    try:
        s = connect(a.port, timeout=20)
        # not a probe: the probes are let through past --max-connections (issue 22)
        s.sendall(b"GET /v1/openapi.yaml HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        status, _, _, n, _ = read_response(s, t0 + 20.0)
        if status is not None:
            outcome = "status"
        elif time.monotonic() - t0 < 19.9:
            outcome = "closed"
        s.close()
    except OSError as e:
        outcome = "refused" if e.errno == errno.ECONNREFUSED else "error: %s" % e
    elapsed = time.monotonic() - t0
    # Once the held ones go away the server must serve again.
    for h in held:
        h.close()
    # the server sees the closes when it sees them: ask (not a probe, which
    # passes the limit) until a 200 (up to 20 s, against a hang), a 503
    # meanwhile being the held ones not yet gone
    after = None
    end = time.monotonic() + 20
    while after != 200 and time.monotonic() < end:
        time.sleep(0.1)
        try:
            s = connect(a.port)
            s.sendall(b"GET /v1/openapi.yaml HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            after, _, _, _, _ = read_response(s, time.monotonic() + 10.0)
            s.close()
        except OSError:
            pass
    out({"held": len(held), "outcome": outcome, "status": status, "seconds": round(elapsed, 3),
         "status_after": after})
    return 0


# ---------------------------------------------------------------- SIGTERM under load
def cmd_sigterm(a):
    with open(a.body, "rb") as f:
        body = f.read()
    with open(a.ref, "rb") as f:
        ref = f.read()
    req = (b"POST /v1/render HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
           b"Connection: close\r\nContent-Length: %d\r\n\r\n" % len(body)) + body
    lock = threading.Lock()
    stats = {"sent": 0, "ok": 0, "s503": 0, "refused": 0, "reset_no_bytes": 0, "truncated": 0,
             "wrong": 0, "other_status": {}}
    stop = threading.Event()

    def worker():
        while not stop.is_set():
            try:
                s = connect(a.port, timeout=10)
            except OSError:
                with lock:
                    stats["refused"] += 1
                time.sleep(0.05)
                if stop.is_set():
                    return
                continue
            try:
                s.sendall(req)
            except OSError:
                with lock:
                    stats["reset_no_bytes"] += 1
                s.close()
                continue
            with lock:
                stats["sent"] += 1
            status, headers, rbody, nbytes, complete = read_response(s, time.monotonic() + 20)
            s.close()
            with lock:
                if status is None and nbytes == 0:
                    stats["reset_no_bytes"] += 1
                elif status is None or not complete:
                    stats["truncated"] += 1
                elif status == 200:
                    if rbody == ref:
                        stats["ok"] += 1
                    else:
                        stats["wrong"] += 1
                elif status == 503:
                    stats["s503"] += 1
                else:
                    k = str(status)
                    stats["other_status"][k] = stats["other_status"].get(k, 0) + 1

    threads = [threading.Thread(target=worker, daemon=True) for _ in range(a.workers)]
    for t in threads:
        t.start()
    time.sleep(a.after)
    with lock:
        stats["ok_before_signal"] = stats["ok"]
    t_sig = time.monotonic()
    os.kill(a.pid, signal.SIGTERM)
    # The daemon's exit is watched by the shell; here: stop after it is gone.
    while time.monotonic() - t_sig < a.grace:
        try:
            os.kill(a.pid, 0)
        except OSError:
            break
        time.sleep(0.02)
    stats["exit_seconds"] = round(time.monotonic() - t_sig, 3)
    stop.set()
    for t in threads:
        t.join(timeout=25)
    out(stats)
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    q = sub.add_parser("slowloris")
    q.add_argument("port", type=int)
    q.add_argument("--conns", type=int, default=500)
    q.add_argument("--idle", type=int, default=20)
    q.add_argument("--seconds", type=float, default=6)
    q.add_argument("--mode", default="mixed", choices=["headers", "body", "mixed"])
    q = sub.add_parser("bigbody")
    q.add_argument("port", type=int)
    q.add_argument("--mode", default="declared", choices=["declared", "chunked"])
    q.add_argument("--size", type=int, default=64 << 20)
    q.add_argument("--seconds", type=float, default=10)
    q = sub.add_parser("maxconn")
    q.add_argument("port", type=int)
    q.add_argument("--hold", type=int, default=8)
    q = sub.add_parser("sigterm")
    q.add_argument("port", type=int)
    q.add_argument("--pid", type=int, required=True)
    q.add_argument("--body", required=True)
    q.add_argument("--ref", required=True)
    q.add_argument("--workers", type=int, default=16)
    q.add_argument("--after", type=float, default=1.0)
    q.add_argument("--grace", type=float, default=15.0)
    q = sub.add_parser("pngcheck")
    q.add_argument("files", nargs="+")
    a = p.parse_args()
    return {"slowloris": cmd_slowloris, "bigbody": cmd_bigbody, "maxconn": cmd_maxconn,
            "sigterm": cmd_sigterm, "pngcheck": cmd_pngcheck}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
