"""Fair sharing: a campaign alone, then several copies of it at once on the same machine.

Each copy is a real ``soilbin run`` of one preset (a subset of its matrix with ``--tools``,
``--speeds``, ``--models``) into a results folder of its own. The settled beds are made once
first (that run also compiles the engine) and copied into every folder, so that the timed
campaigns do the same work: the passes. Prints one JSON line per timed campaign and a summary
line: ``slowdown`` is the wall time of the slowest copy beside the others over the time alone;
the fair share of ``copies`` campaigns on one machine is ``copies``. Appends every line to
``benchmarks/results/sharing.jsonl`` with the date, host and CPU steal::

    python benchmarks/sharing.py --preset smoke --copies 2 --repeat 2
    python benchmarks/sharing.py --preset smoke --jobs 1 --threads 2   # as a paper campaign runs
"""
import argparse
import datetime
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from host_load import StealMeter
from results_log import record

ROOT = Path(__file__).resolve().parent.parent


def campaign_command(args, results):
    cmd = [sys.executable, "-m", "soilbin.workflow.cli", "run", "--preset", args.preset,
           "--config", str(args.config), "--results", str(results), "--no-report"]
    for flag in ("tools", "speeds", "models"):
        if getattr(args, flag):
            cmd += [f"--{flag}", *getattr(args, flag)]
    for flag in ("jobs", "threads"):
        if getattr(args, flag):
            cmd += [f"--{flag}", str(getattr(args, flag))]
    return cmd


def start(args, results):
    log = open(Path(results).with_suffix(".log"), "w")
    return subprocess.Popen(campaign_command(args, results), stdout=log,
                            stderr=subprocess.STDOUT, cwd=ROOT), log


def timed(args, folders):
    """Start one campaign per folder at once; returns their wall times [s] and the steal."""
    t0 = time.perf_counter()
    walls = [None] * len(folders)
    with StealMeter() as steal:
        procs = [start(args, f) for f in folders]
        while any(w is None for w in walls):
            for i, (p, log) in enumerate(procs):
                if walls[i] is None and p.poll() is not None:
                    walls[i] = time.perf_counter() - t0
                    log.close()
                    if p.returncode != 0:
                        sys.exit(f"campaign in {folders[i]} exited {p.returncode}: see "
                                 f"{Path(folders[i]).with_suffix('.log')}")
            time.sleep(0.2)
    return walls, steal.percent


def fresh(work, name, beds):
    folder = Path(work) / name
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(beds, folder / ".beds")
    return folder


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="smoke")
    p.add_argument("--config", default=ROOT / "experiments.yaml", type=Path)
    p.add_argument("--tools", nargs="+")
    p.add_argument("--speeds", nargs="+")
    p.add_argument("--models", nargs="+")
    p.add_argument("--jobs", type=int, help="runs at a time in each campaign (soilbin run)")
    p.add_argument("--threads", type=int, help="Numba threads per run (soilbin run)")
    p.add_argument("--copies", type=int, default=2, help="campaigns at once (default 2)")
    p.add_argument("--repeat", type=int, default=1, help="alternations of alone and together")
    p.add_argument("--label", default="", help="a name for this configuration in the results")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="soilbin-sharing-") as work:
        warm = Path(work) / "warm-up"
        subprocess.run(campaign_command(args, warm), check=True, cwd=ROOT,
                       stdout=subprocess.DEVNULL)
        beds = warm / ".beds"
        common = dict(event="sharing", label=args.label, preset=args.preset,
                      subset={k: getattr(args, k) for k in ("tools", "speeds", "models")},
                      jobs=args.jobs, threads=args.threads,
                      host=platform.node(), cpus=os.cpu_count(),
                      date=datetime.datetime.now().isoformat(timespec="seconds"),
                      numba_threading_layer=os.environ.get("NUMBA_THREADING_LAYER", ""))
        alone, together = [], []
        for r in range(args.repeat):
            walls, steal = timed(args, [fresh(work, "alone", beds)])
            alone.append(walls[0])
            record("sharing", dict(common, mode="alone", repetition=r,
                                   wall_s=[round(w, 1) for w in walls], steal_pct=steal))
            walls, steal = timed(args, [fresh(work, f"copy{i}", beds)
                                        for i in range(args.copies)])
            together.append(max(walls))
            record("sharing", dict(common, mode="together", copies=args.copies, repetition=r,
                                   wall_s=[round(w, 1) for w in walls], steal_pct=steal))
        a, t = statistics.median(alone), statistics.median(together)
        record("sharing", dict(common, mode="summary", copies=args.copies,
                               alone_s=round(a, 1), together_slowest_s=round(t, 1),
                               slowdown=round(t / a, 2), fair_share=args.copies))


if __name__ == "__main__":
    main()
