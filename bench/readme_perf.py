#!/usr/bin/python3
"""readme_perf.py PERFORMANCE.md README.md -- puts the benchmark's Performance
section (written by report.py) into the README in place of the old one: from
its "## Performance" heading through the speed-vs-error image line. `make
bench` runs it, so that the README's figures are always those of the last
full run."""
import sys


def main(perf_path, readme_path):
    perf = [l for l in open(perf_path, encoding="utf-8").read().splitlines() if not l.startswith("<!--")]
    lines = open(readme_path, encoding="utf-8").read().splitlines()
    try:
        start = lines.index("## Performance")
        end = next(i for i in range(start, len(lines)) if lines[i].startswith("![speed against error]"))
    except (ValueError, StopIteration):
        sys.exit("readme_perf: no '## Performance' ... '![speed against error]' block in " + readme_path)
    while perf and not perf[0].strip():
        perf.pop(0)
    while perf and not perf[-1].strip():
        perf.pop()
    out = lines[:start] + perf + lines[end + 1:]
    with open(readme_path, "w", encoding="utf-8") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
