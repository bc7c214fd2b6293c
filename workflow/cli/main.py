"""The `soilbin` parser: verbs, their options and help; :func:`main` runs one."""
import argparse
import importlib
import sys
import tomllib
from pathlib import Path

from ..campaign.config import CommandError, ConfigError
from ..campaign.executor import SHARED_CACHE_CLUMPS
from ..discrepancy.causes import MECHANISMS
from ..discrepancy.effects import EFFECTS
from .logs import LEVELS, configure

_VERBS = tomllib.loads(Path(__file__).with_name("verbs.toml").read_text())


def _lab_argument(p):
    p.add_argument("--measured-lab", default=None, metavar="FILE",
                   help="measured lab strengths CSV (default: measured.lab_file)")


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
        p.add_argument("--replicates", type=int, default=None, metavar="K",
                       help="replicate beds per condition (sets base.replicates; the same "
                            "campaign, not a variant)")
    if matrix:
        p.add_argument("--tools", nargs="+", default=None, help="only these tools of the matrix")
        p.add_argument("--speeds", nargs="+", type=float, default=None,
                       help="only these speeds [m/s]")
        p.add_argument("--models", nargs="+", default=None, help="only these soil models")


def _execution_arguments(p):
    p.add_argument("--dry-run", action="store_true",
                   help="print the runs to do and to skip, the beds to settle, dt and steps "
                        "per run and an estimate of the wall time; run and write nothing")
    p.add_argument("--jobs", type=int, default=None,
                   help="parallel runs (default: one per core, or one at a time on all "
                        f"cores for beds of {SHARED_CACHE_CLUMPS:,} clumps or more; -1 with "
                        "--scheduler: all workers)")
    p.add_argument("--threads", type=int, default=None,
                   help="Numba threads per run (default: cores / jobs; 1 on Dask)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None,
                       help="address of a dask.distributed scheduler (e.g. tcp://host:8786)")
    where.add_argument("--cluster", choices=["slurm", "pbs"], default=None,
                       help="start Dask workers as batch jobs (dask-jobqueue; the execution: "
                            "block of the experiments file, or dask's configuration)")
    p.add_argument("--job-script", action="store_true",
                   help="with --cluster: print the batch script of a worker job and exit")


def _tolerance_arguments(p):
    p.add_argument("--rtol", type=float, default=0.0,
                   help="relative tolerance on the mean draught (default 0)")
    p.add_argument("--sigma", type=float, default=2.0,
                   help="tolerance in standard errors of the difference (default 2)")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="soilbin",
        description="Soil-bin tillage experiments with a fast, Yade-compatible DEM engine.",
        epilog="example: soilbin demo --clumps 1500",
    )
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print the versions of soilbin and its engine, and exit")
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("-v", "--verbose", action="count", default=0,
                       help="say more (debug messages)")
    noise.add_argument("-q", "--quiet", action="store_true",
                       help="only warnings and errors, no progress bars")
    parser.add_argument("--log-level", type=str.upper, choices=LEVELS, default=None,
                        help="the level of the messages by name (overrides -v and -q)")
    parser.add_argument("--log-file", default=None, metavar="FILE",
                        help="also write the messages to FILE")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = _verb_parser(sub, "demo")
    demo.add_argument("--clumps", type=int, default=1500, help="number of clumps (default 1500)")
    demo.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    demo.add_argument("--threshold", type=float, default=0.01,
                      help="target unbalanced force (default 0.01)")
    demo.add_argument("--max-steps", type=int, default=40_000, help="step cap (default 40000)")
    demo.add_argument("--threads", type=int, default=None, help="Numba threads (default: all)")

    sim = _verb_parser(sub, "simulate")
    sim.add_argument("--tool", required=True, help="tool name from experiments.yaml")
    sim.add_argument("--speed", type=float, required=True, help="speed [m/s]")
    sim.add_argument("--model", required=True, help="soil model name from experiments.yaml")
    _campaign_arguments(sim)
    sim.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                     help="override a parameter of the run (repeatable; base keys may leave out "
                          "'base.', e.g. recording.frames.interval=0.05)")
    sim.add_argument("--checkpoint-every", type=float, default=None, metavar="SECONDS",
                     help="wall time between checkpoints of the pass (default 60; 0: after "
                          "every sample); a rerun resumes from the last one")

    run = _verb_parser(sub, "run")
    _campaign_arguments(run, matrix=True, variant=True)
    _execution_arguments(run)
    run.add_argument("--no-report", action="store_true", help="do not write the report")
    run.add_argument("--baseline", default=None, metavar="FILE",
                     help="then compare the campaign with this baseline campaign.nc (exit 1 "
                          "when a condition differs; see `soilbin compare`)")
    _tolerance_arguments(run)

    status = _verb_parser(sub, "status")
    _campaign_arguments(status, matrix=True)

    listing = _verb_parser(sub, "list")
    _campaign_arguments(listing)
    gc = _verb_parser(sub, "gc")
    _campaign_arguments(gc)
    gc.add_argument("--dry-run", action="store_true", help="list what would go; remove nothing")

    show = _verb_parser(sub, "show-config")
    _campaign_arguments(show)
    show.add_argument("--run", default=None, metavar="TOOL/SPEED/MODEL",
                      help="one condition (default: the preset's base and every run)")
    show.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                      help="an override, as on `run` (repeatable)")
    show.add_argument("--json", action="store_true", help="print JSON")
    schema = _verb_parser(sub, "schema")
    schema.add_argument("--out", default=None, metavar="FILE",
                        help="write the schema here (default: print it)")
    completion = _verb_parser(sub, "completion")
    completion.add_argument("shell", choices=["bash", "zsh", "tcsh"], help="the shell")

    export = _verb_parser(sub, "export")
    export.add_argument("format", choices=["vtk"], help="the file format")
    export.add_argument("run", help="a run file (netCDF) with frames")
    export.add_argument("--every", type=int, default=1, metavar="N",
                        help="every N-th frame (default 1: all)")
    export.add_argument("--region", default=None, metavar="X0,X1,Y0,Y1,Z0,Z1",
                        help="only the spheres inside this box [m]")
    export.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default: <run>_vtk beside the run file)")

    _analysis_parsers(sub)

    lab = _verb_parser(sub, "labtest")
    lab.add_argument("test", choices=["shear", "repose"], help="which test")
    lab.add_argument("--models", nargs="+", default=None,
                     help="soil models (default: the campaign's; the first is the reference "
                          "of the cohesion differences)")
    _lab_argument(lab)
    _campaign_arguments(lab)
    lab.add_argument("--jobs", type=int, default=1,
                     help="specimens at a time, in worker processes (default 1)")
    lab.add_argument("--threads", type=int, default=None,
                     help="Numba threads per specimen (default: Numba's, or cores / jobs)")

    val = _verb_parser(sub, "validate")
    val.add_argument("file", nargs="?", default="experiments.yaml")
    return parser


class _Version(argparse.Action):
    """``--version``: imports the engine (Numba; for its code digest) only when asked."""

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        from soilbin.engine import ENGINE_VERSION

        try:
            version = metadata.version("soilbin")
        except metadata.PackageNotFoundError:
            version = "unknown"
        print(f"soilbin {version} (engine {ENGINE_VERSION})")
        parser.exit()


def _verb_parser(sub, name):
    """The parser of verb ``name`` with its texts from ``verbs.toml``; its handler is the
    function ``name`` (``-`` read as ``_``, or the entry's ``handler``) of ``cli/<module>.py``,
    imported when the verb runs: ``soilbin --help`` and the parser stay free of Numba, xarray
    and matplotlib (seconds to import)."""
    texts = dict(_VERBS[name])
    module = texts.pop("module")
    function = texts.pop("handler", name.replace("-", "_"))

    def handler(args):
        return getattr(importlib.import_module(f".{module}", __package__), function)(args)

    parser = sub.add_parser(name, **texts)
    parser.set_defaults(func=handler)
    return parser


def _analysis_parsers(sub):
    synth = _verb_parser(sub, "synth")
    _campaign_arguments(synth, variant=True)
    synth.add_argument("--out", required=True, help="CSV to write")
    synth.add_argument("--source", choices=["campaign", "analytic"], default="campaign",
                       help="the truth (default: the campaign dataset)")
    synth.add_argument("--effect", default="none",
                       help=f"hidden effect: one of {', '.join(EFFECTS)}, or tool=<name> (one "
                            f"tool's conditions alone)")
    synth.add_argument("--magnitude", type=float, default=0.0,
                       help="change of ln(draught) across the effect's factor range (for "
                            "offset: a force in N added to every condition)")
    synth.add_argument("--cv", type=float, default=0.10,
                       help="replicate coefficient of variation (default 0.10)")
    synth.add_argument("--n", type=int, default=5, help="replicates per condition (default 5)")
    synth.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    synth.add_argument("--vertical-cv", type=float, default=None,
                       help="also measure the vertical force, its error per replicate this "
                            "fraction of the draught (default: not measured)")

    table = _verb_parser(sub, "table")
    _campaign_arguments(table, measured=True, variant=True)

    study = _verb_parser(sub, "study")
    report = _verb_parser(sub, "report")
    _campaign_arguments(report, measured=True, variant=True)

    diag = _verb_parser(sub, "diagnose")
    _campaign_arguments(diag, measured=True, variant=True)
    _lab_argument(diag)
    diag.add_argument("--json", default=None, help="also write the diagnosis JSON to this file")

    sig = _verb_parser(sub, "signatures")
    _campaign_arguments(sig)
    sig.add_argument("--mechanism", action="append", default=None, choices=sorted(MECHANISMS),
                     help="only this mechanism of the catalogue (repeatable; default: all)")
    sig.add_argument("--lab", action="store_true",
                     help="also run the shear specimens (soilbin labtest shear) at the "
                          "signature points of the mechanisms the shear test sees, for "
                          "measured lab strengths to weigh in the causes")
    _execution_arguments(sig)

    cal = _verb_parser(sub, "calibrate")
    _campaign_arguments(cal, measured=True)
    cal.add_argument("--param", action="append", required=True, metavar="KEY.PATH",
                     help="parameter to fit (once or twice)")
    cal.add_argument("--bounds", action="append", nargs=2, type=float, metavar=("LOWER", "UPPER"),
                     help="bounds of the matching --param (default: the catalogue's)")
    cal.add_argument("--log", action="store_true", help="search on a log scale")
    cal.add_argument("--on", action="append", required=True, metavar="TOOL/SPEED/MODEL",
                     help="a calibration condition (repeatable)")
    cal.add_argument("--json", default=None, help="also write the calibration JSON to this file")
    _execution_arguments(cal)

    imp = _verb_parser(sub, "improve")
    _campaign_arguments(imp, measured=True)
    _lab_argument(imp)
    imp.add_argument("--extension", action="append", default=None, metavar="MECH[+MECH...]",
                     help="calibrate this candidate (up to 4 mechanisms jointly, joined by '+'; "
                          f"repeatable; replaces the evidence's choice): {', '.join(MECHANISMS)}")
    imp.add_argument("--candidates", type=int, default=3,
                     help="how many of the evidence's best hypotheses to try (default 3)")
    imp.add_argument("--json", default=None, help="also write the result JSON to this file")
    _execution_arguments(imp)

    comp = _verb_parser(sub, "compare")
    comp.add_argument("a", metavar="A.nc", help="the baseline campaign dataset")
    comp.add_argument("b", metavar="B.nc", help="the campaign dataset to check")
    _tolerance_arguments(comp)

    study.add_argument("name", help="study name (under studies: in the experiments file)")
    _campaign_arguments(study)
    _execution_arguments(study)


def main(argv=None):
    """Parse ``argv`` and run the verb; returns the exit status (2 for a user error, printed
    as ``error: ...``)."""
    args = build_parser().parse_args(argv)
    try:
        configure(args.verbose, args.quiet, args.log_level, args.log_file)
    except OSError as e:
        print(f"error: --log-file {args.log_file}: {e.strerror or e}", file=sys.stderr)
        return 2
    try:
        status = args.func(args)
    except (CommandError, ConfigError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0 if status is None else status


if __name__ == "__main__":
    sys.exit(main())
