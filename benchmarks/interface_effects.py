"""The tool-soil interface on a campaign: the relative change of each sweep's draught.

Runs the campaign of the experiments file and its variants with the tool's adhesion (wet soil
only: ``models.<cohesive>.base.tool_material.adhesion_*``, fragile as the keys' default and
sliding at its cap as the cause catalogue's ``tool_adhesion``) and with a soil-metal friction
angle (both soils), all on the same replicate beds. Per tool, soil model and variant: the
change of ln(draught) against the base campaign, bed by bed (the same seeds, so the bed's
realisation cancels) and averaged over the speeds, with its mean and standard error over the
beds (K - 1 degrees of freedom); and the wet soil's width contrast, the change of the large
sweep's ln(draught) minus the mean of the small and medium sweeps', with its standard error.
A variant with a contrast within two standard errors of zero acts as a scale on the sweeps.
One line per invocation goes to ``benchmarks/results/interface.jsonl``::

    python benchmarks/interface_effects.py --config experiments.yaml --preset smoke \
        --results /tmp/iface --label "..."
"""
import argparse
import datetime
import socket
import time
from pathlib import Path

import numpy as np

from results_log import record

from soilbin.workflow.analysis.conditions import tool_widths
from soilbin.workflow.campaign.config import load_experiments
from soilbin.workflow.campaign.dataset import campaign_dataset
from soilbin.workflow.campaign.executor import campaign_specs, execute_campaign


def variants(cohesive, strengths, delta):
    """{label: overrides} of the interface variants of a campaign whose wet soil is the model
    ``cohesive``."""
    out = {}
    for pa in strengths:
        for fragile in (True, False):
            key = f"models.{cohesive}.base.tool_material"
            out[f"adhesion {pa / 1000:g} kPa {'fragile' if fragile else 'sliding'}"] = {
                f"{key}.adhesion_normal": pa, f"{key}.adhesion_shear": pa,
                f"{key}.adhesion_fragile": fragile}
    out[f"soil-metal friction {delta:g} deg"] = {"base.tool_material.friction_angle_deg": delta}
    return out


def log_draughts(specs, results):
    """ln of the mean draught per bed: an array (tool, speed, model, replicate) with its
    coordinates."""
    ds = campaign_dataset(specs, results)
    return np.log(ds.draught_mean_replicate.transpose("tool", "speed", "model", "replicate"))


def mean_se(per_bed):
    """Mean and standard error over the beds (the last axis) of ``per_bed``."""
    k = per_bed.shape[-1]
    return per_bed.mean(-1), per_bed.std(-1, ddof=1) / np.sqrt(k)


def effects(base, variant, widths):
    """Per tool and model the relative change [%] of the draught (mean over speeds) with its
    standard error, and per model the width contrast (largest sweep against the others) of the
    change of ln(draught) with its standard error."""
    change = (variant - base).mean("speed")  # (tool, model, replicate)
    tools = [str(t) for t in change.tool.values]
    order = sorted(tools, key=lambda t: widths[t])
    out = {}
    for model in change.model.values:
        per_bed = change.sel(model=model).to_numpy()  # (tool, replicate)
        mean, se = mean_se(per_bed)
        large = per_bed[tools.index(order[-1])]
        rest = np.mean([per_bed[tools.index(t)] for t in order[:-1]], axis=0)
        c_mean, c_se = mean_se(large - rest)
        out[str(model)] = dict(
            tools={t: dict(change_pct=round(100 * float(np.expm1(mean[i])), 2),
                           se_pct=round(100 * float(np.exp(mean[i]) * se[i]), 2))
                   for i, t in enumerate(tools)},
            width_contrast=round(float(c_mean), 4), width_contrast_se=round(float(c_se), 4))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True)
    p.add_argument("--preset", required=True)
    p.add_argument("--results", required=True)
    p.add_argument("--cohesive", default="cohesion", help="the wet soil's model")
    p.add_argument("--adhesion", type=float, action="append", help="Pa; default 2000, 5000")
    p.add_argument("--delta", type=float, default=20.0, help="soil-metal friction, deg")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--label", default="")
    args = p.parse_args()
    config, results = Path(args.config), Path(args.results)
    exp = load_experiments(config)
    widths = tool_widths(exp, config.parent)
    start = time.time()
    base_specs = campaign_specs(exp, args.preset, str(config))
    execute_campaign(base_specs, results, config.parent, args.jobs, args.threads)
    base = log_draughts(base_specs, results)
    table = {}
    for label, overrides in variants(args.cohesive, args.adhesion or [2000.0, 5000.0],
                                     args.delta).items():
        specs = campaign_specs(exp, args.preset, str(config), overrides)
        execute_campaign(specs, results, config.parent, args.jobs, args.threads)
        table[label] = effects(base, log_draughts(specs, results), widths)
        print(label, table[label], flush=True)
    record("interface", dict(
        label=args.label, preset=args.preset, host=socket.gethostname(),
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        replicates=int(base.sizes["replicate"]), speeds=[float(v) for v in base.speed.values],
        wall_s=round(time.time() - start, 1), effects=table))


if __name__ == "__main__":
    main()
