#!/usr/bin/env python3
"""report.py -- writes tests/RELIABILITY.md from the figures the suites recorded.

Each reliability suite (tests/reliability/*.sh, tests/load/load.sh), the
fuzz runs of `make reliability-report` and `make memcheck` leave a file
$B/reliability/<name>.txt of "key value..." lines. This turns them into one
table per test plus a summary table. Usage:

    python3 tests/reliability/report.py BUILD_DIR OUT.md

Sections between "<!-- kept: NAME -->" and "<!-- /kept: NAME -->" in the
existing OUT.md (written by tests/reliability/section.py for the long runs,
make stress and make worstcase) are carried over as they are.
"""
import glob
import os
import platform
import re
import subprocess
import sys


def load(path):
    d = {}
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            if not line:
                continue
            k, _, v = line.partition(" ")
            d[k] = v
    return d


TITLES = {
    "load": "Load, short (`make test`): wrk, mixed requests",
    "loadtest": "Load, full (`make loadtest`): wrk, mixed requests",
    "slowloris": "Slow clients (slowloris) and idle timeout, short (`make test`)",
    "slowloris-full": "Slow clients, full (`make reliability-full`): 500 connections, 20 s",
    "abuse": "Oversized bodies, pixel limit, connection limit",
    "faults": "SIGTERM under load, SIGKILL and restart",
    "failalloc": "Allocation failure on every path",
    "memcheck": "Integration suite under valgrind memcheck (`make memcheck`)",
    "deadline": "Deadline and a client that leaves (tests/integration/daemon_deadline.sh)",
}
ORDER = ["load", "loadtest", "slowloris", "slowloris-full", "abuse", "faults", "failalloc", "memcheck",
         "deadline"]


def machine():
    cpu = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return "%s, %d cores, %s" % (cpu or platform.processor(), os.cpu_count() or 0, platform.platform())


def summary_row(name, d):
    """(test, requests, errors by status, crashes, leaks, peak RSS, result)"""
    req = d.get("requests") or d.get("sigterm_sent") or d.get("inprocess_runs") or d.get("runs") or ""
    if name.startswith("slowloris"):
        req = "%s conns + %s probes" % (d.get("opened", "?"), d.get("healthz_probes", "?"))
    if name == "abuse":
        req = "2 x 64 MiB bodies, 4 giant images, 9 conns"
    if name == "failalloc":
        req = "%s in-process + %s/%s one-shot + %s daemon runs" % (
            d.get("inprocess_runs", "?"), d.get("oneshot_render_runs", "?"),
            d.get("oneshot_intensities_runs", "?"), d.get("daemon_runs", "?"))
    if name == "memcheck":
        req = "%s suites, %s processes" % (d.get("suites", "?"), d.get("processes", "?"))
    errs = d.get("statuses", "")
    if name.startswith("slowloris"):
        errs = "/healthz failed %s of %s, %s over 100 ms (p50 %s ms, max %s ms); idle closed %s after %s s" % (
            d.get("healthz_failed"), d.get("healthz_probes"), d.get("healthz_over_100ms", "?"),
            d.get("healthz_p50_ms"), d.get("healthz_max_ms"), d.get("idle_closed"),
            d.get("idle_closed_after_s"))
    if name == "abuse":
        errs = "declared: %s; chunked: %s; 9th connection: %s" % (
            d.get("bigbody_declared", "?").split(",")[0] + ", " + d.get("bigbody_declared_sent", "?") + " B sent before the answer",
            d.get("bigbody_chunked", "?").split(",")[0] + ", " + d.get("bigbody_chunked_sent", "?") + " B sent before the answer",
            d.get("maxconn", "?").split("the 9th: ")[-1])
    if name == "faults":
        errs = "200: %s, 503: %s, truncated: %s, wrong: %s" % (
            d.get("sigterm_ok"), d.get("sigterm_s503"), d.get("sigterm_truncated"), d.get("sigterm_wrong"))
    if name == "failalloc":
        errs = "500: %s in process, %s daemon; bad: %s/%s/%s" % (
            d.get("inprocess_500"), d.get("daemon_500_or_503"), d.get("oneshot_render_bad"),
            d.get("oneshot_intensities_bad"), d.get("daemon_bad"))
    if name == "memcheck":
        errs = "errors: %s" % d.get("errors")
    leaks = d.get("leaks", d.get("inprocess_leaks", "-"))
    rss = d.get("peak_rss_kb")
    rss = "%.1f MiB" % (int(rss) / 1024) if rss and rss.isdigit() and int(rss) > 0 else "-"
    return [TITLES.get(name, name), req, errs, d.get("crashes", "-"), leaks, rss,
            d.get("result", d.get("checks", ""))]


def table(rows, head):
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        out.append("| " + " | ".join(str(c).replace("|", "/") for c in r) + " |")
    return "\n".join(out)


# Fixed text: what made the same request give other bytes, and what keeps it
# from coming back. Written once by hand (issue 12), kept by every rerun.
DETERMINISM = [
    "## Same bytes for the same request (issue 12)",
    "",
    "Cause. The same pixels sometimes deflated to other (valid) bytes, e.g. the 3 x 2 image",
    "of issue 12 as 75 and as 77 bytes, decoded rows identical. It was not stale heap",
    "contents: filling every reused block with garbage never changed an output, and valgrind",
    "memcheck reported nothing. It was the *address* of the `isal_zstream`: with ASLR off",
    "(`setarch -R`) an in-process harness was repeatable, and with the stream placed in each",
    "64 KiB window of a mapping, the 3 x 2 image gave other bytes in 32 of 1024 windows, the",
    "choice set by the address bits above the 16th. Stepping two encodes (gdb, streams 64 KiB",
    "apart) showed where: ISA-L 2.30's level 1-2 body loop (`isal_deflate_icf_body_hash_hist_04`,",
    "`igzip_icf_body_h1_gr_bt.asm`), entered without history, takes a first-byte path that",
    "computes the third position's hash from `rcx` (still the stream pointer, shifted right",
    "by 16) instead of the input bytes. That position is filed in a bucket chosen by the",
    "stream's heap address, which depends on what the process allocated before, the thread's",
    "arena and ASLR; small images, whose hash table ISA-L shrinks to the input, were hit",
    "most. Every candidate is still compared, so the output always decoded to the same pixels,",
    "and memcheck could not see it (the register holds a defined value).",
    "",
    "Fix (`src/pngout.c`, `squeeze()`): each ISA-L stream's first 8 bytes are deflated on",
    "their own with a sync flush. ISA-L skips the body loop for so short an input and its",
    "finish code hashes the first byte correctly and records the history, so the body never",
    "starts without it. Cost: 7 to 9 bytes per deflate part (3 x 2 image 75 -> 82 bytes,",
    "512 x 512 sphere 46696 -> 46716).",
    "",
    "Checks. `tests/unit/test_pngdet.c` supplies the allocator, puts the stream in each 64 KiB",
    "window of a large mapping and fills other blocks with garbage: without the priming 19 of",
    "its 44 checks fail, with it none. `tests/integration/daemon_determinism.sh` renders 350",
    "random scenes 8 times each, shuffled, 4 at a time, on three daemons in turn, and compares",
    "every answer with the first daemon's first: with the daemon before the fix it failed in",
    "7 of 10 runs on this machine, with the fix in none of 10. `tests/scale` keeps both bodies",
    "of any mismatching 200 under `build/test-logs/scale-mismatch/` and says whether the",
    "decoded pixels differ or only the bytes.",
    "",
]


def main():
    bdir, outp = sys.argv[1], sys.argv[2]
    rel = os.path.join(bdir, "reliability")
    figs = {os.path.basename(p)[:-4]: load(p) for p in sorted(glob.glob(os.path.join(rel, "*.txt")))}
    fuzz = {k: v for k, v in figs.items() if k.startswith("fuzz-")}
    lines = ["# Reliability figures", "",
             "Generated by `make reliability-report` (tests/reliability/report.py) from the",
             "figures each suite recorded in `%s/reliability/`; do not edit by hand." % bdir,
             "Rerun: `make reliability-report` (short suites as in `make test`, fuzzers for",
             "`FUZZ_SECONDS` each); `make loadtest` and `make memcheck` add their rows.", "",
             "Machine: %s." % machine(), ""]
    rows = [summary_row(n, figs[n]) for n in ORDER if n in figs]
    for k, d in sorted(fuzz.items()):
        rows.append(["Fuzzer `%s`" % k[5:], "%s executions in %s s" % (d.get("runs"), d.get("seconds")),
                     "crash inputs: %s" % d.get("crashes"), d.get("crashes"), d.get("leaks", "0"),
                     "%s MiB" % d.get("rss_mb", "-"), d.get("result", "")])
    lines.append("## Summary")
    lines.append("")
    lines.append(table(rows, ["test", "requests / runs", "errors by status", "crashes", "leaks",
                              "peak RSS", "checks"]))
    lines.append("")
    for n in ORDER + sorted(fuzz):
        if n not in figs:
            continue
        d = figs[n]
        lines.append("## %s" % (TITLES.get(n) or "Fuzzer `%s`" % n[5:]))
        lines.append("")
        lines.append("Recorded %s by `%s`." % (d.get("date", "?"), d.get("suite", "?")))
        lines.append("")
        lines.append(table([[k, v] for k, v in d.items() if k not in ("date", "suite")],
                           ["figure", "value"]))
        lines.append("")
    lines.extend(DETERMINISM)
    missing = [n for n in ORDER if n not in figs]
    if missing:
        lines.append("Not recorded in this build directory yet: %s." % ", ".join(missing))
        lines.append("")
    # the kept sections (tests/reliability/section.py) of the file as it was
    try:
        prev = open(outp).read()
    except OSError:
        prev = ""
    for m in re.finditer(r"<!-- kept: ([\w-]+) -->.*?<!-- /kept: \1 -->", prev, re.S):
        lines.append(m.group(0))
        lines.append("")
    with open(outp, "w") as f:
        f.write("\n".join(lines))
    print("wrote %s (%d tests)" % (outp, len(rows)))


if __name__ == "__main__":
    main()
