"""The virtual lab tests' figures: `soilbin labtest shear` (and `repose`) on a preset's soil
models, one JSON line per model and test in ``benchmarks/results/labtest.jsonl``: the
Mohr-Coulomb c and phi (peak, residual) with their standard errors, the cohesion difference
of each model against the first (paired over the common beds, with its jackknife error), the
angle of repose, and what it cost (the specimens' summed wall time without their beds, the
command's wall time, the steal of the host while it ran).

Specimens already done in ``--results`` are reused (their ids are their parameters), so the
script also records the figures of a run made earlier with the same settings.

    python benchmarks/labtest.py --preset smoke --models friction cohesion --tests shear
"""
import argparse
import datetime
import socket
import subprocess
import sys
import time

import xarray as xr

from host_load import StealMeter
from results_log import record

from soilbin.workflow.analysis.labtest import (
    KINDS,
    paired_cohesion_difference,
    repose_summary,
    shear_summary,
)
from soilbin.workflow.campaign.config import load_experiments
from soilbin.workflow.campaign.labtest import lab_dataset_path


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="experiments.yaml")
    p.add_argument("--preset", default="smoke")
    p.add_argument("--results", default="results")
    p.add_argument("--models", nargs="+", default=["friction", "cohesion"])
    p.add_argument("--tests", nargs="+", default=["shear", "repose"], choices=["shear", "repose"])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--label", default="")
    args = p.parse_args(argv)
    exp = load_experiments(args.config)
    common = dict(label=args.label, preset=args.preset, host=socket.gethostname(),
                  date=datetime.datetime.now().isoformat(timespec="seconds"))
    for test in args.tests:
        start = time.perf_counter()
        with StealMeter() as steal:
            subprocess.run([sys.executable, "-m", "soilbin.workflow.cli", "labtest", test,
                            "--config", args.config, "--preset", args.preset, "--results",
                            args.results, "--threads", str(args.threads), "--models",
                            *args.models], check=True)
        datasets = {}
        for model in args.models:
            path = lab_dataset_path(args.results, exp.name, args.preset, test, model)
            with xr.open_dataset(path, engine="netcdf4") as ds:
                datasets[model] = ds.load()
        for model, ds in datasets.items():
            line = dict(common, event="labtest", test=test, model=model,
                        specimens=ds.sizes["specimen"], steal_pct=steal.percent,
                        specimens_wall_s=round(float(ds.wall_time.sum()), 1),
                        command_wall_s=round(time.perf_counter() - start, 1),
                        settings=getattr(exp.labtests, test).model_dump())
            if test == "shear":
                fits = shear_summary(ds)
                for kind in KINDS:
                    line.update({k: round(v, 4) if isinstance(v, float) else v
                                 for k, v in fits[kind].as_dict(f"{kind}_").items()})
                    dc, se, _ = paired_cohesion_difference(datasets[args.models[0]], ds, kind)
                    line[f"{kind}_c_minus_{args.models[0]}_paired"] = [round(dc, 1), round(se, 1)]
                line["peak_strain"] = [round(float(x), 3) for x in ds.peak_strain.values]
            else:
                line.update({k: round(v, 3) for k, v in repose_summary(ds).items()})
            record("labtest", line)


if __name__ == "__main__":
    main()
