#!/usr/bin/env python3
"""report.py -- writes tests/RELIABILITY.md from the figures the suites recorded.

Each reliability suite (tests/reliability/*.sh, tests/load/load.sh), the
fuzz runs of `make reliability-report` and `make memcheck` leave a file
$B/reliability/<name>.txt of "key value..." lines. This turns them into one
table per test plus a summary table. Usage:

    python3 tests/reliability/report.py BUILD_DIR OUT.md
    python3 tests/reliability/report.py BUILD_DIR OUT.md --only NAME...

--only rewrites the named suites' sections and summary rows in OUT.md from
their figures and leaves the rest of the file as it is (one suite rerun on a
branch; the whole file is `make reliability-report`'s, on the merged tree).
A named suite whose figures are not this tree's code is refused (exit 1).

Sections between "<!-- kept: NAME -->" and "<!-- /kept: NAME -->" in the
existing OUT.md (written by tests/reliability/section.py for the long runs,
make stress and make worstcase) are carried over.

Each figures file and each kept section says the commit, the code and the
machine it comes from (tests/reliability/stamp.py). A figures file recorded
on other code than this tree's (src/, include/, the Makefile and deps.txt
at HEAD, uncommitted changes included) is refused: left out of the tables, listed
under "Not current" with the command that records it again. A kept section
recorded on other code is kept (the long runs take an hour) but marked
stale at its top, with the command to rerun. Every refusal and mark is also
printed, and the exit status is 1 when there is one (0: every section shown
is current; one never recorded is listed, not an error).
"""
import glob
import os
import platform
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import stamp  # noqa: E402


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
    "cancel": "Cancellation in the core: how soon work stops (tests/unit/test_phong.c)",
    "tls": "TLS handshakes against the default priorities (tests/integration/daemon_tls.sh)",
    "auth-cache": "Tokens through nginx's cache (tests/scale/auth-scale.sh)",
    "hostile": "Hostile clients: probes under load, refusals, slow uploads and downloads (hostile.sh)",
}
ORDER = ["load", "loadtest", "slowloris", "slowloris-full", "abuse", "faults", "failalloc", "memcheck",
         "hostile", "deadline", "cancel", "tls", "auth-cache"]
# the command that records each figures file (or kept section) again
RERUN = {
    "load": "make reliability-report", "loadtest": "make loadtest", "slowloris": "make reliability-report",
    "slowloris-full": "make reliability-full", "abuse": "make reliability-report",
    "faults": "make reliability-report", "failalloc": "make reliability-report",
    "memcheck": "make memcheck", "deadline": "make reliability-report", "cancel": "make reliability-report",
    "tls": "make reliability-report", "auth-cache": "make reliability-report",
    "hostile": "make reliability-report",
    "stress": "make stress", "worstcase": "make worstcase", "cancel-outputs": "make cancel-report",
}
STAMP_KEYS = ("date", "suite", "commit", "code", "machine")
# kept sections written by hand once, now generated: "cancellation" is the
# "deadline" and "cancel" figures files
SUPERSEDED = {"cancellation"}


def machine():
    return stamp.machine()


def recorded(d):
    return "Recorded %s by `%s` at commit `%s` (code `%s`) on %s." % (
        d.get("date", "?"), d.get("suite", "?"), d.get("commit", "?"), d.get("code", "?"),
        d.get("machine", "an unrecorded machine"))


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


def only(bdir, outp, names):
    text = open(outp).read()
    code = stamp.code_id()
    st = 0
    for name in names:
        d = load(os.path.join(bdir, "reliability", name + ".txt"))
        if d.get("code") != code:
            print("report.py: refused %s (code %s, not %s): rerun %s" % (
                name, d.get("code", "none"), code, RERUN.get(name, "its suite")))
            st = 1
            continue
        title = TITLES.get(name, name)
        sec = "\n".join(["## " + title, "", recorded(d), "",
                         table([[k, v] for k, v in d.items() if k not in STAMP_KEYS], ["figure", "value"]), ""])
        a = text.find("## " + title + "\n")
        if a < 0:
            print("report.py: no section %s in %s" % (title, outp))
            st = 1
            continue
        b = text.find("\n## ", a + 1)
        text = text[:a] + sec + "\n" + (text[b + 1:] if b >= 0 else "")
        row = table([summary_row(name, d)], [""] * 7).split("\n")[2]
        text = re.sub(r"^\| " + re.escape(title) + r" \|.*$", lambda m: row, text, count=1, flags=re.M)
    open(outp, "w").write(text)
    return st


def main():
    bdir, outp = sys.argv[1], sys.argv[2]
    if len(sys.argv) > 3 and sys.argv[3] == "--only":
        return only(bdir, outp, sys.argv[4:])
    rel = os.path.join(bdir, "reliability")
    figs = {os.path.basename(p)[:-4]: load(p) for p in sorted(glob.glob(os.path.join(rel, "*.txt")))}
    # long runs that section.py puts in the file itself
    for n in ("stress", "worstcase", "cancel-outputs"):
        figs.pop(n, None)
    code = stamp.code_id()
    stale = {n: d for n, d in figs.items() if d.get("code") != code}
    figs = {n: d for n, d in figs.items() if n not in stale}
    fuzz = {k: v for k, v in figs.items() if k.startswith("fuzz-")}
    problems = []
    lines = ["# Reliability figures", "",
             "Generated by `make reliability-report` (tests/reliability/report.py) from the",
             "figures each suite recorded in `%s/reliability/`; do not edit by hand." % bdir,
             "Rerun: `make reliability-report` (short suites as in `make test`, fuzzers for",
             "`FUZZ_SECONDS` each); `make loadtest`, `make reliability-full`, `make memcheck`,",
             "`make stress` and `make worstcase` add theirs; `make reliability-all` runs them all.", "",
             "Generated at commit `%s` (code `%s`) on %s. Each section says the commit, the" % (
                 stamp.commit(), code, machine()),
             "code and the machine its figures come from; figures recorded on other code than",
             "this tree's are not shown (\"Not current\" below), and a kept section of a long",
             "run recorded on other code is marked stale.", ""]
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
        lines.append(recorded(d))
        lines.append("")
        lines.append(table([[k, v] for k, v in d.items() if k not in STAMP_KEYS],
                           ["figure", "value"]))
        lines.append("")
    lines.extend(DETERMINISM)
    if stale:
        lines.append("## Not current")
        lines.append("")
        lines.append("Recorded on other code than this tree's (code `%s`), so not shown:" % code)
        lines.append("")
        for n, d in sorted(stale.items()):
            what = TITLES.get(n) or ("Fuzzer `%s`" % n[5:] if n.startswith("fuzz-") else n)
            cmd = RERUN.get(n, "make reliability-report" if n.startswith("fuzz-") else "?")
            lines.append("- %s: recorded %s at commit `%s` (code `%s`); rerun `%s`." % (
                what, d.get("date", "?"), d.get("commit", "?"), d.get("code", "none"), cmd))
            problems.append("refused %s (code %s, not %s): rerun %s" % (n, d.get("code", "none"), code, cmd))
        lines.append("")
    missing = [n for n in ORDER if n not in figs and n not in stale]
    if missing:
        lines.append("Not recorded in this build directory yet: %s." % ", ".join(missing))
        lines.append("")
        print("report.py: not recorded in %s yet: %s" % (rel, ", ".join(missing)))
    # the kept sections (tests/reliability/section.py) of the file as it was,
    # marked stale when recorded on other code
    try:
        prev = open(outp).read()
    except OSError:
        prev = ""
    for m in re.finditer(r"<!-- kept: ([\w-]+) -->.*?<!-- /kept: \1 -->", prev, re.S):
        name, block = m.group(1), m.group(0)
        if name in TITLES or name in SUPERSEDED:
            continue  # now generated from its figures files (above)
        block = re.sub(r"\n> \*\*Stale:\*\*[^\n]*\n", "\n", block)
        cm = re.search(r"<!-- code: ([0-9a-f]+) -->", block)
        if not cm or cm.group(1) != code:
            cmd = RERUN.get(name, "?")
            note = "> **Stale:** recorded on code `%s`, not this tree's `%s`: the figures may no longer hold; rerun `%s`." % (
                cm.group(1) if cm else "unrecorded", code, cmd)
            block = re.sub(r"(\n## [^\n]*\n)", lambda t: t.group(1) + "\n" + note + "\n", block, count=1)
            problems.append("marked stale: kept section %s (code %s): rerun %s" % (
                name, cm.group(1) if cm else "unrecorded", cmd))
        lines.append(block)
        lines.append("")
    with open(outp, "w") as f:
        f.write("\n".join(lines))
    print("wrote %s (%d tests)" % (outp, len(rows)))
    for p in problems:
        print("report.py: %s" % p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
