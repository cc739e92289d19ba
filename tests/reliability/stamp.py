#!/usr/bin/env python3
"""stamp.py -- where a figure comes from: the commit, the code and the machine.

    python3 tests/reliability/stamp.py            prints three figure lines:
        commit 1a2b3c4d5e6f        (HEAD; "+dirty" when src/ or include/ differ from it)
        code 0123456789ab          the code the figures describe (below)
        machine AMD EPYC ..., 2 cores, Linux-...
    python3 tests/reliability/stamp.py --code     prints the code id alone

Every writer of $B/reliability/*.txt (tests/reliability/rellib's figures,
daemon_deadline.sh, memcheck-run, report-run, stress-run, worstcase-run) and
section.py put these lines in, and report.py compares a section's code with
the tree's: a section recorded on other code is stale.

The code is what the figures measure: src/ and include/ (the daemon, the
one-shot commands, the core), the Makefile (the flags everything is built
with) and deps.txt (the libraries). mk/ is left out: its fragments are
mostly test and report targets, and a change to one of them would stale
every figure; a per-object flag changed there (-O3) is not seen.
Its id is a hash of the git trees of those paths at HEAD, and of the diff
of the work tree against HEAD in them when there is one, so that an
uncommitted change is other code too. Outside a git work tree the id is a
hash of the files' contents. A change to a test, to a document or to this
report does not make the figures stale; a change to the code does, even
one that cannot change a figure (the report cannot tell).
"""
import hashlib
import os
import platform
import subprocess
import sys

CODE_PATHS = ["src", "include", "Makefile", "deps.txt"]


def _git(*args):
    r = subprocess.run(["git"] + list(args), capture_output=True)
    if r.returncode != 0:
        raise OSError(r.stderr.decode(errors="replace"))
    return r.stdout


def commit():
    """HEAD's abbreviated hash, "+dirty" when the code differs from it; "none" outside git."""
    try:
        h = _git("rev-parse", "--short=12", "HEAD").decode().strip()
        dirty = _git("status", "--porcelain", "--", *CODE_PATHS).strip()
        return h + ("+dirty" if dirty else "")
    except OSError:
        return "none"


def code_id():
    h = hashlib.sha1()
    try:
        for p in CODE_PATHS:
            h.update(_git("rev-parse", "HEAD:" + p).strip() + b"\n")
        h.update(_git("diff", "HEAD", "--", *CODE_PATHS))
        # files git does not know yet are code too
        for f in _git("ls-files", "--others", "--exclude-standard", "--", *CODE_PATHS).split(b"\n"):
            if f:
                h.update(f + b"\n")
                with open(f, "rb") as fh:
                    h.update(fh.read())
    except OSError:
        h = hashlib.sha1()
        for p in CODE_PATHS:
            if not os.path.exists(p):
                continue
            for d, subdirs, files in sorted(os.walk(p)) if os.path.isdir(p) else [("", [], [p])]:
                subdirs.sort()
                for f in sorted(files):
                    path = os.path.join(d, f)
                    h.update(path.encode() + b"\n")
                    with open(path, "rb") as fh:
                        h.update(fh.read())
    return h.hexdigest()[:12]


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
    return "%s, %d cores, %s" % (cpu or platform.processor() or "?", os.cpu_count() or 0, platform.platform())


def main():
    if sys.argv[1:] == ["--code"]:
        print(code_id())
        return 0
    print("commit %s" % commit())
    print("code %s" % code_id())
    print("machine %s" % machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
