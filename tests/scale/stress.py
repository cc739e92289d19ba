#!/usr/bin/env python3
"""stress.py -- the drain scenario of tests/scale, repeated (make stress).

    stress.py --phongd BIN --ref URL --lb URL --a-port P --b-url URL --alone-port Q
              --rounds N [--seed S] [--per-round 16] [--threads 4] [--keep DIR]

Each round has two halves:
  nginx:  renders in flight through nginx (two replicas A and B, B never
          signalled); replica A gets SIGTERM after a few answers, drains and
          must exit 0; it is restarted on its port for the next round.
  alone:  renders in flight straight to one daemon that gets SIGTERM after a
          few answers, drains, exits 0 and is restarted.
Every 200 is compared byte for byte with the answer of the reference daemon
(never signalled). Through nginx every request must be a 200 (nginx retries
on the other replica). To the daemon alone a request may instead find the
connection refused or closed before any byte of an answer (sent after the
listening socket closed), or get a 503 -- never a wrong or truncated 200.
Mismatching bodies are kept in --keep. Prints "# " lines and, at the end,
one "ok - " / "FAIL - " per claim and "FIGURES k v" lines for the report.
"""
import argparse
import http.client
import os
import random
import signal
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scale  # noqa: E402  (rand_scene, post, Client)


def start(phongd, port, log):
    # no response cache: every repeat of a scene is rendered (stress-run says why)
    p = subprocess.Popen([phongd, "--port", str(port), "--quiet", "--cache-bytes", "0"], stdout=subprocess.PIPE,
                         stderr=log, text=True)
    line = p.stdout.readline()
    if "listening on" not in line:
        p.kill()
        raise RuntimeError("phongd on port %d did not start: %r" % (port, line))
    return p


def one(base, rq):
    """A request on its own connection (so that what the drain does to one
    request never reaches another): (status, body) or an exception."""
    u = base.split("//", 1)[1]
    host, port = u.split(":")
    c = http.client.HTTPConnection(host, int(port), timeout=60)
    try:
        c.request(rq["method"], rq["path"], body=rq["body"], headers={"Content-Type": rq["ctype"]})
        r = c.getresponse()
        return r.status, r.read()
    finally:
        c.close()


def run_round(base, reqs, threads, after, pid):
    """Sends reqs threads at a time, SIGTERM to pid after `after` answers."""
    res = [None] * len(reqs)
    nxt = [0]
    done = [0]
    lock = threading.Lock()
    signalled = [False]

    def worker():
        while True:
            with lock:
                i = nxt[0]
                nxt[0] += 1
            if i >= len(reqs):
                return
            try:
                res[i] = one(base, reqs[i][1])
            except Exception as e:  # noqa: BLE001
                res[i] = e
            with lock:
                done[0] += 1
                if done[0] == after and not signalled[0]:
                    os.kill(pid, signal.SIGTERM)
                    signalled[0] = True

    ts = [threading.Thread(target=worker) for _ in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(300)
    if not signalled[0]:
        os.kill(pid, signal.SIGTERM)
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--phongd", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--lb", required=True)
    ap.add_argument("--a-port", type=int, required=True)
    ap.add_argument("--alone-port", type=int, required=True)
    ap.add_argument("--rounds", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=int(os.environ.get("SEED", "0")) or int(time.time()))
    ap.add_argument("--per-round", type=int, default=16)
    ap.add_argument("--threads", type=int, default=4)
    ap.add_argument("--pool", type=int, default=96)
    ap.add_argument("--keep", default="build/test-logs/stress")
    ap.add_argument("--log", default="/dev/null")
    ap.add_argument("--a-rest", type=float, default=1.1,
                    help="seconds from replica A's restart to the next nginx half (nginx's fail_timeout)")
    a = ap.parse_args()
    print("# seed %d (SEED=%d reproduces the scenes and the order)" % (a.seed, a.seed), flush=True)
    r = random.Random(a.seed)
    # a pool of scenes, small to mid-sized, each with its reference answer
    sizes = [(64, 48), (128, 128), (256, 256), (320, 200), (200, 300), (3, 2), (512, 384)]
    pool = []
    for _ in range(a.pool):
        s = scale.rand_scene(r, sizes)
        if r.random() < 0.5:
            s["image"]["samples"] = r.randint(1, 4)
        rq = scale.post("/v1/render", s)
        st, body = one(a.ref, rq)
        if st != 200:
            print("FAIL - the reference answered %d to a pool scene" % st)
            return 1
        pool.append((rq, body))
    log = open(a.log, "ab")
    stats = {"nginx_200": 0, "nginx_wrong": 0, "nginx_failed": 0, "alone_200": 0, "alone_wrong": 0,
             "alone_503": 0, "alone_refused": 0, "alone_other": 0, "exit_nonzero": 0,
             "rounds": 0}
    a_proc = start(a.phongd, a.a_port, log)
    a_pid = a_proc.pid
    wait_served(lb_url := a.lb, a.a_port)
    alone = start(a.phongd, a.alone_port, log)
    alone_url = "http://127.0.0.1:%d" % a.alone_port
    kept = 0
    t0 = time.time()

    def keep(tag, i, got, want):
        nonlocal kept
        if kept >= 20:
            return
        os.makedirs(a.keep, exist_ok=True)
        for name, data in (("got", got), ("want", want)):
            with open(os.path.join(a.keep, "%s-%d.%s.png" % (tag, i, name)), "wb") as f:
                f.write(data)
        kept += 1

    a_started = time.time()
    for rnd in range(a.rounds):
        # -- through nginx: SIGTERM replica A mid-run, once nginx has had
        # time to take it back after the last round's failure
        rest = a_started + a.a_rest - time.time()
        if rest > 0:
            time.sleep(rest)
        reqs = [(k, pool[k][0]) for k in (r.randrange(len(pool)) for _ in range(a.per_round))]
        after = r.randint(1, a.per_round // 2)
        res = run_round(lb_url, reqs, a.threads, after, a_pid)
        for (k, _), v in zip(reqs, res):
            if isinstance(v, Exception) or v[0] != 200:
                stats["nginx_failed"] += 1
                if stats["nginx_failed"] <= 5:
                    print("# round %d via nginx: %s" % (rnd, v if isinstance(v, Exception) else "status %d: %s" % (v[0], v[1][:200])), flush=True)
            elif v[1] != pool[k][1]:
                stats["nginx_wrong"] += 1
                keep("nginx-r%d" % rnd, k, v[1], pool[k][1])
            else:
                stats["nginx_200"] += 1
        # wait for A to drain, restart it on its port
        st = wait_pid(a_pid, 40)
        if st != 0:
            stats["exit_nonzero"] += 1
            print("# round %d: replica A exit status %r" % (rnd, st), flush=True)
        a_proc = start(a.phongd, a.a_port, log)
        a_pid = a_proc.pid
        a_started = time.time()
        # -- the daemon alone: SIGTERM it mid-run
        reqs = [(k, pool[k][0]) for k in (r.randrange(len(pool)) for _ in range(a.per_round))]
        after = r.randint(1, a.per_round // 2)
        res = run_round(alone_url, reqs, a.threads, after, alone.pid)
        for (k, _), v in zip(reqs, res):
            if isinstance(v, (ConnectionRefusedError, ConnectionResetError, http.client.RemoteDisconnected,
                              BrokenPipeError)):
                stats["alone_refused"] += 1
            elif isinstance(v, Exception):
                stats["alone_other"] += 1
                print("# round %d alone: %r" % (rnd, v), flush=True)
            elif v[0] == 503:
                stats["alone_503"] += 1
            elif v[0] != 200:
                stats["alone_other"] += 1
                print("# round %d alone: status %d" % (rnd, v[0]), flush=True)
            elif v[1] != pool[k][1]:
                stats["alone_wrong"] += 1
                keep("alone-r%d" % rnd, k, v[1], pool[k][1])
            else:
                stats["alone_200"] += 1
        try:
            st = alone.wait(40)
        except subprocess.TimeoutExpired:
            st = "timeout"
            alone.kill()
            alone.wait()
        if st != 0:
            stats["exit_nonzero"] += 1
            print("# round %d: the daemon alone exit status %r" % (rnd, st), flush=True)
        alone = start(a.phongd, a.alone_port, log)
        stats["rounds"] = rnd + 1
        if (rnd + 1) % 50 == 0:
            print("# %d rounds in %.0f s: %s" % (rnd + 1, time.time() - t0,
                                                 " ".join("%s=%d" % kv for kv in sorted(stats.items()))), flush=True)
    for p in (alone, a_proc):
        p.send_signal(signal.SIGTERM)
        p.wait(40)
    secs = time.time() - t0
    wrong = stats["nginx_wrong"] + stats["alone_wrong"]
    print("%s - %d drain rounds (each: SIGTERM of a replica behind nginx and of the daemon alone): "
          "%d wrong 200s of %d" % ("ok" if wrong == 0 else "FAIL", stats["rounds"], wrong,
                                   stats["nginx_200"] + stats["alone_200"] + wrong))
    print("%s - through nginx every request was answered 200 (%d failed)" % (
        "ok" if stats["nginx_failed"] == 0 else "FAIL", stats["nginx_failed"]))
    print("%s - to the daemon alone nothing but 200, 503 or a refused connection (%d other)" % (
        "ok" if stats["alone_other"] == 0 else "FAIL", stats["alone_other"]))
    print("%s - every drained daemon exited 0 (%d did not)" % (
        "ok" if stats["exit_nonzero"] == 0 else "FAIL", stats["exit_nonzero"]))
    for k, v in sorted(stats.items()):
        print("FIGURES %s %s" % (k, v))
    print("FIGURES seconds %.0f" % secs)
    print("FIGURES seed %d" % a.seed)
    return 0


def wait_pid(pid, seconds):
    """The exit status of our child pid, or "timeout"."""
    end = time.time() + seconds
    while time.time() < end:
        got, st = os.waitpid(pid, os.WNOHANG)
        if got == pid:
            return os.waitstatus_to_exitcode(st)
        time.sleep(0.005)
    return "timeout"


def wait_served(lb, port):
    """Until nginx reaches the replica on port (it may still hold it as failed)."""
    end = time.time() + 15
    while time.time() < end:
        try:
            st, _ = one(lb, {"method": "GET", "path": "/healthz", "body": None, "ctype": "text/plain"})
            if st == 200:
                return
        except OSError:
            pass
        time.sleep(0.05)


if __name__ == "__main__":
    sys.exit(main())
