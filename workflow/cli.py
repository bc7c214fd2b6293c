"""The `soilbin` command line."""
import argparse
import sys


def _demo(args):
    from .demo import run_demo

    _, _, converged = run_demo(n_clumps=args.clumps, seed=args.seed, threshold=args.threshold,
                               max_steps=args.max_steps, threads=args.threads)
    return 0 if converged else 1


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
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
