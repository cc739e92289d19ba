#!/usr/bin/env python3
"""section.py -- puts one suite's figures into tests/RELIABILITY.md as a kept section.

    section.py OUT.md NAME "Title" < FIGURES.txt

FIGURES.txt holds "key value..." lines (the format of $B/reliability/*.txt).
The section is written between "<!-- kept: NAME -->" and "<!-- /kept: NAME -->"
(replacing a section of that name), and report.py carries every kept section
over when it regenerates the file: the figures of the long runs (make stress,
make worstcase) survive a `make reliability-report` that did not rerun them.
"""
import re
import sys


def main():
    out, name, title = sys.argv[1], sys.argv[2], sys.argv[3]
    rows = []
    for line in sys.stdin:
        line = line.rstrip("\n")
        if line:
            k, _, v = line.partition(" ")
            rows.append((k, v))
    d = dict(rows)
    body = ["<!-- kept: %s -->" % name, "## %s" % title, "",
            "Recorded %s by `%s`; kept by report.py." % (d.get("date", "?"), d.get("suite", "?")), "",
            "| figure | value |", "|---|---|"]
    body += ["| %s | %s |" % (k, v.replace("|", "/")) for k, v in rows if k not in ("date", "suite")]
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
