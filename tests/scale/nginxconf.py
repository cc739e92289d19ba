#!/usr/bin/env python3
"""nginxconf.py -- deploy/nginx.conf made runnable in a test directory.

    nginxconf.py deploy/nginx.conf OUT.conf --prefix DIR --listen PORT \
                 --replica HOST:PORT [--replica HOST:PORT ...]

Rewrites only what a test must change: the listen port, the replica lines
between "# BEGIN replicas" and "# END replicas" (keeping their parameters),
pid/log paths into DIR, the temp and cache paths into DIR, and `user` (root when run as
root, so that the workers can write the temp directories of a private DIR;
dropped otherwise). Everything else -- keepalive, retries, limits, error
pages -- is the deployed file itself. Each rewrite must match exactly once:
if deploy/nginx.conf changes shape, this fails loudly instead of testing
something else.
"""
import argparse
import os
import re
import sys


def sub_once(pattern, repl, text, what):
    new, n = re.subn(pattern, repl, text, flags=re.M)
    if n != 1:
        sys.exit("nginxconf.py: expected exactly one %s in the config, found %d" % (what, n))
    return new


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("out")
    ap.add_argument("--prefix", required=True)
    ap.add_argument("--listen", required=True, type=int)
    ap.add_argument("--replica", action="append", required=True)
    a = ap.parse_args()
    d = os.path.abspath(a.prefix)
    text = open(a.src).read()

    m = re.search(r"^([ \t]*)# BEGIN replicas\n(.*?)^[ \t]*# END replicas\n", text, re.M | re.S)
    if not m:
        sys.exit("nginxconf.py: no '# BEGIN replicas' ... '# END replicas' block")
    indent, body = m.group(1), m.group(2)
    params = re.findall(r"^\s*server\s+\S+(.*?);", body, re.M)
    if not params:
        sys.exit("nginxconf.py: no server line between the replica markers")
    servers = "".join("%sserver %s%s;\n" % (indent, r, params[0]) for r in a.replica)
    text = text[:m.start()] + indent + "# BEGIN replicas\n" + servers + indent + "# END replicas\n" + text[m.end():]

    user = "user root;" if os.geteuid() == 0 else ""
    text = sub_once(r"^user\s+[^;]*;", user, text, "user directive")
    text = sub_once(r"^pid\s+[^;]*;", "pid %s/nginx.pid;" % d, text, "pid directive")
    text = sub_once(r"^error_log\s+\S+", "error_log %s/error.log" % d, text, "error_log directive")
    text = sub_once(r"^(\s*)access_log\s+\S+", r"\1access_log %s/access.log" % d, text,
                    "access_log directive")
    text = sub_once(r"^(\s*)listen\s+127\.0\.0\.1:\d+;", r"\g<1>listen 127.0.0.1:%d;" % a.listen, text,
                    "listen 127.0.0.1:PORT directive")
    text = sub_once(r"^(\s*)proxy_cache_path\s+\S+", r"\1proxy_cache_path %s/cache" % d, text,
                    "proxy_cache_path directive")
    temps = "".join("    %s_temp_path %s/%s;\n" % (k, d, k) for k in
                    ("client_body", "proxy", "fastcgi", "uwsgi", "scgi"))
    text = sub_once(r"^http\s*\{\n", "http {\n" + temps, text, "http block")
    with open(a.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
