#!/usr/bin/env python3
"""mancheck.py PAGE.txt HELP.txt [--env]

Holds a man page (as `man -l` prints it, plain text) to a program's --help:
every option --help names (any -x or --word token) appears in the page as a
word; with --env, each long option's entry (its term line and the indented
lines below it) names its PHONGD_* variable; and when --help ends an
option's description with a parenthesized remark ("(8M)", "(off)", "(2G =
2^31)"), or lists "Defaults: --opt N ...", the entry holds that default.
Prints one "PASS ..." or "FAIL ..." line per check (tests/lib.sh's count)."""
import re
import sys

page_path, help_path = sys.argv[1], sys.argv[2]
want_env = "--env" in sys.argv[3:]
page = open(page_path, encoding="utf-8").read()
helptext = open(help_path, encoding="utf-8").read()
# man's hyphenation and its Unicode hyphen: undo them so words compare
page = page.replace("\u2010", "-").replace("\u2011", "-")
lines = page.split("\n")

tok = re.compile(r"(?<![\w/*-])(--?[a-z][a-z0-9-]*)")
opts = []
for m in tok.finditer(helptext):
    o = m.group(1)
    if o not in opts:
        opts.append(o)
if not opts:
    print("FAIL --help names no option at all")
    sys.exit(0)


def entry(opt):
    """The term line that starts with opt, and the lines indented under it."""
    for i, l in enumerate(lines):
        s = l.lstrip()
        ind = len(l) - len(s)
        if re.match(re.escape(opt) + r"(?![\w-])", s):
            out = [s]
            for k in lines[i + 1:]:
                ks = k.lstrip()
                if ks and len(k) - len(ks) <= ind:
                    break
                out.append(ks)
            return " ".join(out)
    return None


# the help's defaults: an option's description blocks, then its last (...)
defaults = {}
cur = None
for l in helptext.split("\n"):
    m = re.match(r"^  (--[a-z-]+)\b", l)
    if m:
        cur = m.group(1)
    elif not l.startswith("   "):
        cur = None
    if cur:
        d = re.search(r"\(([^()]*)\)\s*:?\s*$", l)
        if d:
            defaults[cur] = d.group(1).split(" = ")[0].strip()
for m in re.finditer(r"Defaults?:((?:\s+--[a-z-]+ \S+?)+)\.?$", helptext, re.M):
    for o, v in re.findall(r"(--[a-z-]+) (\S+?)(?=\s|\.?$)", m.group(1)):
        defaults[o] = v.rstrip(".")

word = lambda o: re.compile(r"(?<![\w-])" + re.escape(o) + r"(?![\w-])")
for o in opts:
    if word(o).search(page):
        print(f"PASS {o} is in the man page")
    else:
        print(f"FAIL {o} (from --help) is not in the man page")
        continue
    e = entry(o)
    if want_env and o.startswith("--") and o not in ("--help", "--version", "--output"):
        var = "PHONGD_" + o[2:].upper().replace("-", "_")
        if e and var in e:
            print(f"PASS {o}'s entry names {var}")
        else:
            print(f"FAIL {o}'s entry names {var}: {e!r}")
    if o in defaults:
        d = defaults[o]
        if e and d.lower() in e.lower():
            print(f"PASS {o}'s entry gives --help's default or remark '{d}'")
        else:
            print(f"FAIL {o}'s entry gives --help's default or remark '{d}': {e!r}")
