"""Is the steady window steady? The stationarity of a campaign's draught, per condition.

Runs the campaign of the experiments file (``--tools``/``--speeds`` narrow it) with the
overrides ``--set KEY.PATH=VALUE`` and records, per condition, the campaign dataset's
``non_stationary`` flag, the ratio of the window's last to its first third (mean over the
beds) and the slope of draught against travel with its 95 % interval, beside the mean
draught; one line per invocation to ``benchmarks/results/steadiness.jsonl``::

    python benchmarks/steadiness.py --config experiments.yaml --preset smoke \
        --results /tmp/steady --speeds 2 --set base.bin.width=1.0 --label "..."
"""
import argparse
import datetime
import socket
import time
from pathlib import Path

import numpy as np

from results_log import record

from soilbin.workflow.campaign.config import load_experiments, parse_overrides
from soilbin.workflow.campaign.dataset import campaign_dataset
from soilbin.workflow.campaign.executor import campaign_specs, execute_campaign


def conditions(ds):
    """One dict per condition of the campaign dataset ``ds`` that has a mean draught."""
    out = []
    for tool in ds.tool.values:
        for speed in ds.speed.values:
            for model in ds.model.values:
                at = ds.sel(tool=tool, speed=speed, model=model)
                if not np.isfinite(float(at.draught_mean)):
                    continue
                out.append(dict(
                    tool=str(tool), speed_m_s=float(speed), model=str(model),
                    draught_N=round(float(at.draught_mean), 1),
                    non_stationary=int(at.non_stationary),
                    thirds_ratio=round(float(at.draught_thirds_ratio), 3),
                    slope_N_m=round(float(at.draught_slope), 1),
                    slope_low_N_m=round(float(at.draught_slope_low), 1),
                    slope_high_N_m=round(float(at.draught_slope_high), 1)))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True)
    p.add_argument("--preset", required=True)
    p.add_argument("--results", required=True)
    p.add_argument("--tools", nargs="*")
    p.add_argument("--speeds", nargs="*", type=float)
    p.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--label", default="")
    args = p.parse_args()
    config, results = Path(args.config), Path(args.results)
    exp = load_experiments(config)
    overrides = parse_overrides(args.set)
    start = time.time()
    specs = [s for s in campaign_specs(exp, args.preset, str(config), overrides)
             if (not args.tools or s.tool_name in args.tools)
             and (not args.speeds or any(abs(s.speed - v) < 1e-9 for v in args.speeds))]
    execute_campaign(specs, results, config.parent, args.jobs, args.threads)
    rows = conditions(campaign_dataset(specs, results))
    record("steadiness", dict(
        label=args.label, preset=args.preset, overrides=overrides, host=socket.gethostname(),
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        replicates=len({s.base.seed for s in specs}), wall_s=round(time.time() - start, 1),
        not_steady=sum(r["non_stationary"] == 1 for r in rows), conditions=len(rows),
        rows=rows))


if __name__ == "__main__":
    main()
