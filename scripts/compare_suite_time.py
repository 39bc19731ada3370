"""Is the test suite slower than at an earlier commit? Interleaved timing of the tests both share.

Clones this repository at `--base` into a scratch folder, collects the test ids of both trees,
keeps the ids they share, runs each tree once to warm its numba cache (numba keys its cache by
source path, so the clone compiles once), then `--rounds` interleaved rounds (base, head, base,
head, ...) with `--junitxml`, and sums the per-test times (collection and imports excluded).
Run it on a quiet machine; the spread between rounds of the same tree is the noise.

    python scripts/compare_suite_time.py --base 4fd85c0 --rounds 2 --out results/suite_time.md
"""
from __future__ import annotations

import argparse
import collections
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def collect_ids(tree: Path) -> set[str]:
    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-p", "no:cacheprovider"], cwd=tree,
                         capture_output=True, text=True).stdout
    return {line.strip() for line in out.splitlines() if "::" in line and not line.startswith(" ")}


def timed_run(tree: Path, ids: list[str], junit: Path) -> dict[str, float]:
    """Per-file sums of the junit test times of one run of `ids` in `tree`."""
    result = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q",
                             f"--junitxml={junit}", *ids], cwd=tree, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"compare_suite_time: tests failed in {tree}:\n{result.stdout[-2000:]}")
    per_file: dict[str, float] = collections.Counter()
    for case in ET.parse(junit).getroot().iter("testcase"):
        per_file[case.get("classname").split(".")[-1]] += float(case.get("time"))
    return dict(per_file)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", required=True, help="the earlier commit")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--limit", type=int, default=0, help="time only the first N shared ids (a pipeline check)")
    parser.add_argument("--out", help="Markdown file to write (default: print)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    with tempfile.TemporaryDirectory(prefix="suite-time-") as scratch:
        base = Path(scratch) / "base"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(base)], check=True)
        checkout = subprocess.run(["git", "checkout", "-q", args.base], cwd=base, capture_output=True, text=True)
        if checkout.returncode != 0:
            print(f"compare_suite_time: --base {args.base!r}: {checkout.stderr.strip()}", file=sys.stderr)
            return 2
        ids = sorted(collect_ids(base) & collect_ids(ROOT))
        if args.limit:
            ids = ids[:args.limit]
        trees = {"base": base, "head": ROOT}
        for name, tree in trees.items():  # warm-up: compiles, not timed
            timed_run(tree, ids, Path(scratch) / f"warm-{name}.xml")
        runs = {name: [] for name in trees}
        for round_index in range(args.rounds):
            for name, tree in trees.items():
                runs[name].append(timed_run(tree, ids, Path(scratch) / f"{name}-{round_index}.xml"))
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    totals = {name: [sum(run.values()) for run in rounds] for name, rounds in runs.items()}
    mean = {name: sum(values) / len(values) for name, values in totals.items()}
    lines = ["# Test-suite time against an earlier commit", "",
             f"Written by `python scripts/compare_suite_time.py --base {args.base} --rounds {args.rounds}"
             + (f" --limit {args.limit}" if args.limit else "") + (f" --out {args.out}" if args.out else "") + "`: "
             f"the {len(ids)} test ids both trees share, summed junit test times [s] (collection excluded), "
             f"after one warm-up run each, rounds interleaved base, head, ...", "",
             "| tree | commit | rounds [s] | mean [s] |", "|---|---|---|---|",
             f"| base | {args.base} | {' / '.join(f'{t:.1f}' for t in totals['base'])} | {mean['base']:.1f} |",
             f"| head | {head.strip()} | {' / '.join(f'{t:.1f}' for t in totals['head'])} | {mean['head']:.1f} |", "",
             f"Head / base: {mean['head'] / mean['base']:.3f}; the spread between rounds of one tree is the noise.", "",
             "Largest per-file changes (mean head − mean base) [s]:", "", "| file | base | head | change |",
             "|---|---|---|---|"]
    files = {f: (sum(r.get(f, 0.0) for r in runs["base"]) / args.rounds,
                 sum(r.get(f, 0.0) for r in runs["head"]) / args.rounds) for f in runs["base"][0]}
    for name, (old, new) in sorted(files.items(), key=lambda item: -abs(item[1][1] - item[1][0]))[:8]:
        lines.append(f"| {name} | {old:.1f} | {new:.1f} | {new - old:+.1f} |")
    text = "\n".join(lines) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
