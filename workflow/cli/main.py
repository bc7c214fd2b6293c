"""The `soilbin` parser: verbs, their options and help; :func:`main` runs one."""
import argparse
import importlib
import sys

from ..campaign.config import CommandError, ConfigError
from ..campaign.executor import SHARED_CACHE_CLUMPS
from ..discrepancy.causes import EXTENSIONS
from ..discrepancy.effects import EFFECTS


def _campaign_arguments(p, matrix=False, measured=False, variant=False):
    p.add_argument("--preset", default=None,
                   help="fidelity preset (default: default_preset of the experiments file)")
    p.add_argument("--config", default="experiments.yaml", help="experiments file")
    p.add_argument("--results", default="results", help="results folder (default results)")
    if measured:
        p.add_argument("--measured", default=None,
                       help="measured-data CSV (default: measured.file of the experiments file)")
    if variant:
        p.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                       help="a variant of the campaign with this override (repeatable)")
    if matrix:
        p.add_argument("--tools", nargs="+", default=None, help="only these tools of the matrix")
        p.add_argument("--speeds", nargs="+", type=float, default=None,
                       help="only these speeds [m/s]")
        p.add_argument("--models", nargs="+", default=None, help="only these soil models")


def _execution_arguments(p, cluster=True):
    p.add_argument("--jobs", type=int, default=None,
                   help="parallel runs (default: one per core, or one at a time on all "
                        f"cores for beds of {SHARED_CACHE_CLUMPS:,} clumps or more; -1 with "
                        "--scheduler: all workers)")
    p.add_argument("--threads", type=int, default=None,
                   help="Numba threads per run (default: cores / jobs; 1 on Dask)")
    if cluster:
        p.add_argument("--scheduler", default=None,
                       help="address of a dask.distributed scheduler (e.g. tcp://host:8786)")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="soilbin",
        description="Soil-bin tillage experiments with a fast, Yade-compatible DEM engine.",
        epilog="example: soilbin demo --clumps 1500",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="settle a box of clumps and print the final unbalanced force",
        description="A box of clumps (the paper's soil and particle size) settling under "
                    "gravity with local damping 0.8, with a progress display.",
        epilog="example: soilbin demo --clumps 3000 --threads 2",
    )
    demo.add_argument("--clumps", type=int, default=1500, help="number of clumps (default 1500)")
    demo.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    demo.add_argument("--threshold", type=float, default=0.01,
                      help="target unbalanced force (default 0.01)")
    demo.add_argument("--max-steps", type=int, default=40_000, help="step cap (default 40000)")
    demo.add_argument("--threads", type=int, default=None, help="Numba threads (default: all)")
    demo.set_defaults(func=_verb("campaign", "demo"))

    sim = sub.add_parser(
        "simulate", help="run one condition (tool, speed, soil model) and write its netCDF",
        description="Settle (or reuse) the bed, drag one tool through it at one speed with one "
                    "soil model, write results/<campaign>/<preset>/runs/<run>.nc and print the "
                    "steady-window draught.",
        epilog="example: soilbin simulate --tool medium --speed 2 --model cohesion --preset smoke",
    )
    sim.add_argument("--tool", required=True, help="tool name from experiments.yaml")
    sim.add_argument("--speed", type=float, required=True, help="speed [m/s]")
    sim.add_argument("--model", required=True, help="soil model name from experiments.yaml")
    _campaign_arguments(sim)
    sim.set_defaults(func=_verb("campaign", "simulate"))

    run = sub.add_parser(
        "run", help="run a campaign (tool x speed x model) in parallel, resumably",
        description="Run every run of the campaign matrix that is not done yet (failed runs are "
                    "retried), then write results/<campaign>/<preset>/campaign.nc. A failing "
                    "run is recorded with its reason and log and the others go on; the exit "
                    "status is 1 if any run failed, 2 for a configuration error.",
        epilog="examples: soilbin run --preset smoke | soilbin run --jobs 2 --threads 1 | "
               "soilbin run --scheduler tcp://10.0.0.1:8786",
    )
    _campaign_arguments(run, matrix=True, variant=True)
    _execution_arguments(run)
    run.add_argument("--no-report", action="store_true", help="do not write the report")
    run.set_defaults(func=_verb("campaign", "run"))

    status = sub.add_parser(
        "status", help="list the campaign's runs: done, failed (with the reason) or pending",
        epilog="example: soilbin status --preset smoke",
    )
    _campaign_arguments(status, matrix=True)
    status.set_defaults(func=_verb("campaign", "status"))

    _analysis_parsers(sub)

    val = sub.add_parser(
        "validate", help="check an experiments file without running anything",
        description="Validate an experiments file against the schema; errors name the file, "
                    "the key path, the value and what is allowed. Exit status 2 when invalid.",
        epilog="example: soilbin validate experiments.yaml",
    )
    val.add_argument("file", nargs="?", default="experiments.yaml")
    val.set_defaults(func=_verb("campaign", "validate"))
    return parser


def _verb(module, name):
    """The handler ``name`` of ``cli/<module>.py``, imported when the verb runs: ``soilbin
    --help`` and the parser stay free of Numba, xarray and matplotlib (seconds to import)."""

    def handler(args):
        return getattr(importlib.import_module(f".{module}", __package__), name)(args)

    return handler


def _analysis_parsers(sub):
    synth = sub.add_parser(
        "synth", help="write a synthetic measured-data CSV (labelled synthetic in its header)",
        description="Make measured data from a truth: a finished campaign (or a variant of it, "
                    "--set KEY=VALUE, run first with `soilbin run --set`), or the analytic "
                    "McKyes-Ali model; optionally hide an effect of a catalogue shape "
                    "(draught x exp(magnitude x shape)) and add replicate noise. The file says "
                    "in its header that it is synthetic and how it was made.",
        epilog="example: soilbin synth --preset smoke --effect speed_linear --magnitude -0.3 "
               "--out data/synthetic.csv",
    )
    _campaign_arguments(synth, variant=True)
    synth.add_argument("--out", required=True, help="CSV to write")
    synth.add_argument("--source", choices=["campaign", "analytic"], default="campaign",
                       help="the truth (default: the campaign dataset)")
    synth.add_argument("--effect", choices=EFFECTS, default="none", help="hidden effect")
    synth.add_argument("--magnitude", type=float, default=0.0,
                       help="change of ln(draught) across the effect's factor range")
    synth.add_argument("--cv", type=float, default=0.10,
                       help="replicate coefficient of variation (default 0.10)")
    synth.add_argument("--n", type=int, default=5, help="replicates per condition (default 5)")
    synth.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    synth.set_defaults(func=_verb("analysis", "synth"))

    table = sub.add_parser(
        "table", help="the relative-error table (the study's Table 2 layout)",
        description="Signed per-condition error 100 (S - M)/M by tool, model and speed, and the "
                    "unsigned RE of eq. (1) per row, per model and overall, for the DEM and the "
                    "analytic baseline; printed as Markdown and written to "
                    "results/<campaign>/<preset>/table.{md,csv,nc}.",
        epilog="example: soilbin table --preset smoke --measured data/example_measured_smoke.csv",
    )
    _campaign_arguments(table, measured=True, variant=True)
    table.set_defaults(func=_verb("analysis", "table"))

    study = sub.add_parser(
        "study", help="run a sensitivity study of experiments.yaml (one-at-a-time or Morris)",
        description="Run every point of the study on its conditions (resumable, in parallel), "
                    "write results/<campaign>/<preset>/studies/<name>.nc and print each point "
                    "with its draught and its cost (dt, steps, settling and pass wall time; dt "
                    "depends on Young's modulus). Morris studies also print mu*, sigma.",
        epilog="examples: soilbin study young_modulus | soilbin study screening --jobs 2",
    )
    report = sub.add_parser(
        "report", help="write results/<campaign>/<preset>/report.md and report.html",
        description="The campaign report: the relative-error table (with measured data), the "
                    "figures, the studies, the diagnosis and the provenance; the HTML is "
                    "self-contained (figures embedded).",
        epilog="example: soilbin report --preset smoke",
    )
    _campaign_arguments(report, measured=True, variant=True)
    report.set_defaults(func=_verb("analysis", "report"))

    diag = sub.add_parser(
        "diagnose", help="what the simulation gets wrong: the effect in ln(S/M), its cause",
        description="Residuals ln(S/M) per condition with their uncertainties; the candidate "
                    "effects (scale, speed_linear, speed_quadratic, width, moisture, "
                    "width_x_moisture, none) selected by BIC with a bootstrap test against "
                    "noise; the verdict with its estimate, 95 %% interval, cause and model "
                    "extensions. Writes results/<campaign>/<preset>/diagnosis.json (or --json).",
        epilog="example: soilbin diagnose --preset smoke --measured data/example_measured_smoke.csv",
    )
    _campaign_arguments(diag, measured=True, variant=True)
    diag.add_argument("--json", default=None, help="where to write the diagnosis JSON")
    diag.set_defaults(func=_verb("analysis", "diagnose"))

    cal = sub.add_parser(
        "calibrate", help="fit one or two parameters (key paths) to chosen conditions",
        description="A grid over the bounds evaluated in parallel, then (one parameter) "
                    "regula falsi on the mean log residual where it changes sign, or the "
                    "vertex of a quadratic fit, verified: at most 7 evaluations for one "
                    "parameter, 10 for two. "
                    "Objective: mean ln(S/M)^2 over the conditions. Prints every evaluated "
                    "point (the error surface) and the fitted values.",
        epilog="example: soilbin calibrate --preset smoke --param base.contact.friction_angle_deg "
               "--bounds 20 40 --on medium/2/friction --on medium/2/cohesion",
    )
    _campaign_arguments(cal, measured=True)
    cal.add_argument("--param", action="append", required=True, metavar="KEY.PATH",
                     help="parameter to fit (once or twice)")
    cal.add_argument("--bounds", action="append", nargs=2, type=float, metavar=("LOWER", "UPPER"),
                     help="bounds of the matching --param (default: the catalogue's)")
    cal.add_argument("--log", action="store_true", help="search on a log scale")
    cal.add_argument("--on", action="append", required=True, metavar="TOOL/SPEED/MODEL",
                     help="a calibration condition (repeatable)")
    cal.add_argument("--json", default=None, help="where to write the calibration JSON")
    _execution_arguments(cal, cluster=False)
    cal.set_defaults(func=_verb("analysis", "calibrate"))

    imp = sub.add_parser(
        "improve", help="extend the model for the diagnosed effect and measure the gain",
        description="Diagnose; for each catalogue extension of the verdict, calibrate its "
                    "parameter on a calibration subset (the medium sweep at 2 m/s plus what the "
                    "effect needs), re-run the matrix with it, and report the relative error "
                    "before and after on the held-out conditions and the re-diagnosis.",
        epilog="example: soilbin improve --preset smoke --measured data/example_measured_smoke.csv",
    )
    _campaign_arguments(imp, measured=True)
    imp.add_argument("--on", action="append", default=None, metavar="TOOL/SPEED/MODEL",
                     help="a calibration condition (repeatable; replaces the default subset; "
                          "extensions of the cohesive model keep its conditions only)")
    imp.add_argument("--extension", action="append", default=None, choices=sorted(EXTENSIONS),
                     help="try this catalogue extension (repeatable; replaces the catalogue's "
                          "choice for the verdict)")
    imp.add_argument("--json", default=None, help="where to write the result JSON")
    _execution_arguments(imp, cluster=False)
    imp.set_defaults(func=_verb("analysis", "improve"))

    study.add_argument("name", help="study name (under studies: in the experiments file)")
    _campaign_arguments(study)
    _execution_arguments(study)
    study.set_defaults(func=_verb("analysis", "study"))


def main(argv=None):
    """Parse ``argv`` and run the verb; returns the exit status (2 for a user error, printed
    as ``error: ...``)."""
    args = build_parser().parse_args(argv)
    try:
        status = args.func(args)
    except (CommandError, ConfigError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0 if status is None else status


if __name__ == "__main__":
    sys.exit(main())
