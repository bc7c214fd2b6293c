"""How well `soilbin run --dry-run` predicts a campaign's wall time on this machine.

In a fresh results folder: runs the CI subset of the preset (medium sweep, 2 m/s: the history
the estimate learns its rate from, and the beds), asks `--dry-run` for the rest of the
campaign, runs it, and appends the predicted and the actual wall time to
``results/dry_run.jsonl``.

    python benchmarks/dry_run_accuracy.py --out /tmp/dry --preset smoke
"""
import argparse
import os
import re
import subprocess
import time
from pathlib import Path

from results_log import record

ROOT = Path(__file__).resolve().parents[1]


def seconds(text):
    """``4 min 2 s`` / ``1 h 5 min`` / ``42 s`` -> seconds."""
    units = dict(h=3600, min=60, s=1)
    return sum(float(n) * units[u] for n, u in re.findall(r"(\d+) (h|min|s)\b", text))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--preset", default="smoke")
    a = p.parse_args()
    results = Path(a.out) / "results"
    base = ["soilbin", "run", "--config", str(ROOT / "experiments.yaml"), "--preset", a.preset,
            "--results", str(results), "--no-report"]
    subprocess.run([*base, "--tools", "medium", "--speeds", "2"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    plan = subprocess.run([*base, "--dry-run"], check=True, capture_output=True, text=True)
    line = [s for s in plan.stdout.splitlines() if "estimated wall time" in s][0]
    predicted = seconds(line.split("estimated wall time")[1].split(",")[0])
    t0 = time.perf_counter()
    subprocess.run(base, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    actual = time.perf_counter() - t0
    record("dry_run", dict(preset=a.preset, predicted_s=predicted, actual_s=round(actual, 1),
                           ratio=round(predicted / actual, 3), plan=line.strip(),
                           host_load=os.getloadavg()[0]))


if __name__ == "__main__":
    main()
