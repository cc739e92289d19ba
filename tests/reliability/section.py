#!/usr/bin/env python3
"""section.py -- puts one suite's figures into tests/RELIABILITY.md as a kept section.

    section.py OUT.md NAME "Title" < FIGURES.txt

FIGURES.txt holds "key value..." lines (the format of $B/reliability/*.txt).
The section is written between "<!-- kept: NAME -->" and "<!-- /kept: NAME -->"
(replacing a section of that name), and report.py carries every kept section
over when it regenerates the file: the figures of the long runs (make stress,
make worstcase) survive a `make reliability-report` that did not rerun them.
The section says the commit and machine its figures come from, and carries
the code id (stamp.py: the "commit", "code" and "machine" lines of
FIGURES.txt, or the tree's own when they are missing) in a
"<!-- code: ID -->" line, by which report.py marks it stale once the code
has changed.
"""
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import stamp  # noqa: E402


def main():
    out, name, title = sys.argv[1], sys.argv[2], sys.argv[3]
    rows = []
    for line in sys.stdin:
        line = line.rstrip("\n")
        if line:
            k, _, v = line.partition(" ")
            rows.append((k, v))
    d = dict(rows)
    code = d.get("code") or stamp.code_id()
    body = ["<!-- kept: %s -->" % name, "<!-- code: %s -->" % code, "## %s" % title, "",
            "Recorded %s by `%s` at commit `%s` (code `%s`) on %s; kept by report.py." % (
                d.get("date", "?"), d.get("suite", "?"), d.get("commit") or stamp.commit(), code,
                d.get("machine") or stamp.machine()), "",
            "| figure | value |", "|---|---|"]
    body += ["| %s | %s |" % (k, v.replace("|", "/")) for k, v in rows
             if k not in ("date", "suite", "commit", "code", "machine")]
    body += ["<!-- /kept: %s -->" % name]
    block = "\n".join(body)
    try:
        text = open(out).read()
    except OSError:
        text = ""
    pat = re.compile(r"<!-- kept: %s -->.*?<!-- /kept: %s -->" % (re.escape(name), re.escape(name)), re.S)
    if pat.search(text):
        text = pat.sub(lambda m: block, text)
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    with open(out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
