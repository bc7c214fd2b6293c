"""Check a campaign dataset written by `soilbin run` (the CI smoke sweep)."""
import argparse
import sys

import numpy as np
import xarray as xr

parser = argparse.ArgumentParser()
parser.add_argument("path")
parser.add_argument("--tool", required=True)
parser.add_argument("--speed", type=float, required=True)
args = parser.parse_args()

with xr.open_dataset(args.path) as ds:
    run = ds.sel(tool=args.tool, speed=args.speed)
    problems = []
    if not np.all(run.status.values == "done"):
        problems.append(f"status {run.status.values}")
    if not np.all(run.draught_mean.values > 0):
        problems.append(f"draught_mean {run.draught_mean.values}")
    series = run.draught_series.values
    if not np.all(np.isfinite(series).sum(axis=-1) > 10):
        problems.append("draught series has fewer than 10 finite travel bins")
    others = ds.status.values[ds.status.values != "done"]
    if not np.all(others == "pending"):
        problems.append(f"runs outside the sweep are not pending: {set(others)}")
    k = int(ds.attrs.get("replicates", 1))
    if not (np.all(run.draught_se.values > 0) and np.all(run.draught_se_dof.values ==
                                                          (k - 1 if k > 1 else 4))):
        problems.append(f"draught_se {run.draught_se.values} with {k} replicate beds")
    for v in ("draught_mean", "draught_series", "run_id", "parameters", "draught_mean_replicate"):
        if v not in ds:
            problems.append(f"missing variable {v}")
    print(run.draught_mean.to_dataframe()[["draught_mean"]].to_string())
if problems:
    sys.exit(f"{args.path}: " + "; ".join(problems))
print(f"{args.path}: campaign dataset ok")
