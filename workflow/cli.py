"""The `soilbin` command line."""
import argparse
import sys
from pathlib import Path


def _demo(args):
    from .demo import run_demo

    _, _, converged = run_demo(n_clumps=args.clumps, seed=args.seed, threshold=args.threshold,
                               max_steps=args.max_steps, threads=args.threads)
    return 0 if converged else 1


def _simulate(args):
    from tqdm import tqdm

    from .config import ConfigError, load_experiments, resolve_run
    from .run import execute_run

    try:
        exp = load_experiments(args.config)
        spec = resolve_run(exp, args.preset, args.tool, args.speed, args.model)
    except (ConfigError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    settle_bar = tqdm(desc="settling bed", unit="step", leave=False)
    pass_bar = tqdm(total=100, desc="tool pass", unit="%")

    def on_settle(steps, unbalanced):
        settle_bar.update(steps - settle_bar.n)
        settle_bar.set_postfix(unbalanced=f"{unbalanced:.4f}")

    def on_pass(fraction):
        pass_bar.update(round(100 * fraction) - pass_bar.n)

    path, ds = execute_run(spec, args.results, Path(args.config).parent, on_settle, on_pass)
    settle_bar.close()
    pass_bar.close()
    a = ds.attrs
    print(f"{args.tool} sweep, {args.speed:g} m/s, {args.model} model ({args.preset}): draught "
          f"{a['draught_mean']:.2f} +- {a['draught_std']:.2f} N (steady window, "
          f"n = {a['draught_n']} samples of {a['steps_per_sample'] * a['dt']:.4f} s); "
          f"{a['n_clumps']} clumps, {a['removed_clumps']} removed at placement, bonds broken "
          f"{a['bonds_broken']} of {a['bonds_created']}; {a['wall_time']:.1f} s\nwrote {path}")
    return 0


def _validate(args):
    from .config import ConfigError, load_experiments

    try:
        exp = load_experiments(args.file)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    n = len(exp.campaign.tools) * len(exp.campaign.speeds) * len(exp.campaign.models)
    print(f"{args.file}: valid; campaign {exp.name!r}: {n} runs per preset "
          f"({', '.join(exp.presets)}), studies: {', '.join(exp.studies) or 'none'}")
    return 0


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
    demo.set_defaults(func=_demo)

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
    sim.add_argument("--preset", default="paper", help="fidelity preset (default paper)")
    sim.add_argument("--config", default="experiments.yaml", help="experiments file")
    sim.add_argument("--results", default="results", help="results folder (default results)")
    sim.set_defaults(func=_simulate)

    val = sub.add_parser(
        "validate", help="check an experiments file without running anything",
        description="Validate an experiments file against the schema; errors name the file, "
                    "the key path, the value and what is allowed. Exit status 2 when invalid.",
        epilog="example: soilbin validate experiments.yaml",
    )
    val.add_argument("file", nargs="?", default="experiments.yaml")
    val.set_defaults(func=_validate)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
