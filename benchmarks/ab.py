"""Interleaved A/B timing of two source trees of soilbin on the same machine.

Runs a benchmark command (a Python script printing JSON lines) once per round under each
tree, alternating which goes first, with ``PYTHONPATH`` pointing at the tree's ``engine/`` and
``workflow/`` as ``soilbin.engine`` and ``soilbin.workflow``; ``{side}`` in the command becomes
``a`` or ``b`` (for inputs each tree reads in its own format). The last JSON line of each run
gives the metric. Records every run and a summary (medians, the ratio B/A of the medians and
the median of the per-round ratios, the CPU steal) in ``benchmarks/results/ab.jsonl``::

    python benchmarks/ab.py --a /tmp/old-tree --b . --rounds 5 --label "contact slots" -- \
        benchmarks/time_scene.py /tmp/pass_{side}.npz --threads 2 --steps 300
"""
import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from results_log import record

ROOT = Path(__file__).resolve().parent.parent


def shim(tree, folder):
    """A folder whose ``soilbin/`` package holds links to ``tree``'s engine and workflow."""
    package = Path(folder) / "soilbin"
    package.mkdir(parents=True)
    for part in ("engine", "workflow"):
        source = Path(tree).resolve() / part
        if not (source / "__init__.py").exists():
            raise SystemExit(f"error: {tree} has no {part}/ package (is it a soilbin tree?)")
        (package / part).symlink_to(source, target_is_directory=True)
    return str(folder)


def run(path, command, side, metric):
    """The last JSON line of ``command`` run with ``PYTHONPATH=path``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([path, str(ROOT / "benchmarks")]))
    argv = [sys.executable] + [c.replace("{side}", side) for c in command]
    out = subprocess.run(argv, env=env, cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"error: side {side} failed ({' '.join(argv)}):\n{out.stderr[-2000:]}")
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    if not rows or metric not in rows[-1]:
        raise SystemExit(f"error: side {side} printed no JSON line with {metric!r}")
    return rows[-1]


def revision(tree):
    """The git revision of ``tree`` (with ``+dirty`` when it has uncommitted changes), or None."""
    try:
        head = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--",
                                "engine", "workflow"], capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--a", required=True, help="tree A (the reference)")
    p.add_argument("--b", required=True, help="tree B")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--metric", default="ms_per_step", help="JSON field compared (lower is better)")
    p.add_argument("--label", default="", help="a name for this comparison in the results")
    p.add_argument("command", nargs="+", help="the benchmark script and its arguments")
    args = p.parse_args(argv)
    common = dict(event="ab", label=args.label, command=args.command, a=str(args.a),
                  b=str(args.b), a_revision=revision(args.a), b_revision=revision(args.b),
                  host=platform.node(), cpus=os.cpu_count(),
                  date=datetime.datetime.now().isoformat(timespec="seconds"))
    values = {"a": [], "b": []}
    with tempfile.TemporaryDirectory(prefix="soilbin-ab-") as work:
        paths = {side: shim(getattr(args, side), Path(work) / side) for side in "ab"}
        for r in range(args.rounds):
            for side in ("ab" if r % 2 == 0 else "ba"):
                row = run(paths[side], args.command, side, args.metric)
                values[side].append(row[args.metric])
                record("ab", dict(common, side=side, round=r, value=row[args.metric],
                                  steal_pct=row.get("steal_pct"), run=row))
    a, b = statistics.median(values["a"]), statistics.median(values["b"])
    record("ab", dict(common, side="summary", metric=args.metric, median_a=a, median_b=b,
                      ratio_b_over_a=round(b / a, 4),
                      median_round_ratio=round(statistics.median(
                          y / x for x, y in zip(values["a"], values["b"])), 4),
                      a_values=values["a"], b_values=values["b"]))


if __name__ == "__main__":
    main()
