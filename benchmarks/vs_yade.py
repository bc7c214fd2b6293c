"""The same soil-bin scene in Yade 2023.02a and in the engine, on the same machine.

Scene: the paper's settled bed (20,000 clumps in the 2 x 1 x 1 m bin; or ``--clumps N``: the
smoke preset's bin scaled in length and width so that N clumps make a bed of the same depth),
the medium sweep placed at working depth and moving at 2 m/s, the frictional soil model (or
``--model cohesion``: bonds set after the first step). The bed comes from the project's bed
cache (``results/.beds``, shared with campaigns; settled first when absent, which at the
paper's scale takes a long while). The scene is exported (sphere positions and radii, clump
membership, union masses, velocities, materials, walls, tool, time step, and the live
contacts with their shear forces, so that the bed starts settled in both codes, as in a
campaign's pass) to a Yade script (:mod:`soilbin.workflow.interop.yade_export`), then ``--warmup``
and ``--steps`` steps run in Yade (``yade -j2``) and in the engine (2 Numba threads); only
the ``--steps`` are timed (Yade: inside the script, around ``O.run``; the engine: around
``Simulation.run``, after its JIT warm-up). Both run ``--repeat`` times from the same
exported state, a Yade run and an engine run in turn (a slow spell of a shared machine then
hits both), and the medians are compared.

Prints one JSON line per engine (spheres, contacts at the end, steps, median seconds and
every repetition's with the CPU steal during it, sphere-steps per second, and the
milliseconds per step of each phase: Yade's engines as ``O.timingEnabled`` times them,
medians of the repetitions; the engine's phases from one more run through
``phases.timed_steps``, outside the ratio, whose calls from Python add tens of microseconds
each, so that a small bed's phases look slower than its compiled run) and one with the ratio
engine / Yade, overall and phase by phase (PHASE_PAIRS)::

    python benchmarks/vs_yade.py --clumps 1500 --steps 500
    python benchmarks/vs_yade.py            # the paper's bed

When Yade is not installed it says so and exits 0.
"""
import argparse
import copy
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from soilbin.engine import Simulation, core_budget
from soilbin.workflow.scenario.bed import GRAVITY, settled_bed
from soilbin.workflow.campaign.config import Base, load_experiments, resolve_base
from soilbin.workflow.campaign.run import bed_cache
from soilbin.workflow.scenario.tool_pass import prepare_pass, tool_geometry
from soilbin.workflow.interop.yade_export import Phase, Recording, export_script
from soilbin.workflow.interop.yade_records import run_script, yade_executable

from host_load import StealMeter
from phases import timed_steps

# the timings are of the thread counts named, not of a share of a busy machine
os.environ.setdefault(core_budget.ENV, "off")

ROOT = Path(__file__).resolve().parents[1]
SMOKE_CLUMPS = 1500
# the same work in both codes: (Yade's engines, the engine's phases); Yade's collider bins
# the tool's facets with the spheres, the engine's tool phase includes its tool-list rebuilds
PHASE_PAIRS = {
    "contacts": (("InteractionLoop",), ("pairs", "walls", "tool")),
    "integration": (("newton",), ("integrate",)),
    "collision_detection": (("InsertionSortCollider",), ("rebuild",)),
}


def scene_base(exp, clumps):
    """The paper preset, or the smoke preset scaled to ``clumps`` clumps."""
    if clumps is None:
        return resolve_base(exp, "paper")
    base = resolve_base(exp, "smoke").model_dump()
    k = float(np.sqrt(clumps / SMOKE_CLUMPS))
    base["particles"]["count"] = int(clumps)
    base["bin"]["length"] *= k
    base["bin"]["width"] = max(base["bin"]["width"] * k, 0.35)  # room for the 0.23 m sweep
    return Base.model_validate(base)


def warmed_up(scene, settings, cohesive, warmup):
    """A simulation of a copy of the exported scene after the first step, bonds if
    ``cohesive``, and the rest of the warm-up."""
    sim = Simulation(copy.deepcopy(scene), **settings)
    sim.run(1)  # (the JIT compiles here)
    if cohesive:
        sim.set_cohesion_now()
    sim.run(max(warmup - 1, 0))
    return sim


def engine_run(scene, settings, cohesive, warmup, steps):
    """The engine's timed run: ``steps`` after :func:`warmed_up`. Returns (simulation,
    seconds)."""
    sim = warmed_up(scene, settings, cohesive, warmup)
    t0 = time.perf_counter()
    sim.run(steps)
    return sim, time.perf_counter() - t0


def engine_phases(scene, settings, cohesive, warmup, steps):
    """Milliseconds per step of each of the engine's phases over ``steps`` after
    :func:`warmed_up` (``phases.timed_steps``: the kernels called one by one)."""
    times, _ = timed_steps(warmed_up(scene, settings, cohesive, warmup), steps)
    return {name: round(1e3 * t / steps, 3) for name, t in times.items()}


def yade_phases(timed_records):
    """Milliseconds per step of each of Yade's engines: medians over the repetitions'
    records of the timed phase."""
    return {name: round(1e3 * statistics.median(r["engine_seconds"][name] / r["steps"]
                                                for r in timed_records), 3)
            for name in timed_records[0]["engine_seconds"]}


def phase_ratios(yade_ms, engine_ms):
    """Yade's time over the engine's for each pair of PHASE_PAIRS."""
    return {key: round(sum(yade_ms[n] for n in yade_names)
                       / sum(engine_ms[n] for n in engine_names), 2)
            for key, (yade_names, engine_names) in PHASE_PAIRS.items()}


def timing(seconds, steal, sphere_steps):
    """JSON fields of repeated runs: median and all seconds, the CPU steal during each run [%]
    (:mod:`host_load`), sphere-steps per second."""
    median = statistics.median(seconds)
    return dict(repeat=len(seconds), seconds=round(median, 3),
                runs_seconds=[round(x, 3) for x in seconds], runs_steal_pct=steal,
                sphere_steps_per_s=round(sphere_steps / median))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="example: python benchmarks/vs_yade.py --clumps 1500")
    p.add_argument("--clumps", type=int, default=None,
                   help="clumps of a smaller bed (default: the paper's 20,000-clump bed)")
    p.add_argument("--model", choices=("friction", "cohesion"), default="friction")
    p.add_argument("--steps", type=int, default=500, help="timed steps (default 500)")
    p.add_argument("--warmup", type=int, default=20, help="untimed steps first (default 20)")
    p.add_argument("--timeout", type=float, default=3600.0,
                   help="give up on Yade after this many seconds (default 3600)")
    p.add_argument("--threads", type=int, default=2, help="engine threads and yade -j")
    p.add_argument("--repeat", type=int, default=3,
                   help="runs of each engine, in turn; their medians are compared (default 3)")
    p.add_argument("--results", default=str(ROOT / "results"), help="where the bed cache is")
    args = p.parse_args(argv)
    if args.repeat < 1 or args.steps < 1:
        p.error(f"--repeat and --steps must be at least 1 (got {args.repeat}, {args.steps})")
    yade = yade_executable()
    if yade is None:
        print("vs_yade: Yade is not installed (no `yade` command; Debian: apt-get install "
              "yade); nothing to compare, exiting.")
        return 0
    exp = load_experiments(ROOT / "experiments.yaml")
    base = scene_base(exp, args.clumps)
    t0 = time.perf_counter()
    scene, info = settled_bed(base, bed_cache(args.results),
                              lambda s, u: print(f"# settling: step {s}, unbalanced {u:.3g}, "
                                                 f"{time.perf_counter() - t0:.0f} s",
                                                 file=sys.stderr, flush=True))
    vertices, triangles = tool_geometry(exp.tools["medium"], ROOT)
    model = exp.models[args.model]
    scene, _ = prepare_pass(scene, base, model, vertices, triangles, 2.0)
    settings = dict(timestep_factor=base.timestep_factor, gravity=GRAVITY, damping=0.0,
                    always_use_moment_law=base.contact.rolling_on_frictional,
                    threads=args.threads)
    cohesive = model.law == "cohfrict"
    # the first step places the contacts; bonds are set before the rest of the warm-up
    phases = [Phase(1, name="first")]
    if args.warmup > 1:
        phases.append(Phase(args.warmup - 1, name="warmup", cohesion_now=cohesive))
    phases.append(Phase(args.steps, name="timed", cohesion_now=cohesive and args.warmup <= 1,
                        timing=True))
    yade_timed, engine_seconds, yade_steal, engine_steal = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="vs_yade_") as tmp:
        text = export_script(scene, Simulation(copy.deepcopy(scene), **settings), tmp, phases,
                             Recording(every=0))
        for _ in range(args.repeat):
            with StealMeter() as steal:
                rec = run_script(text, tmp, threads=args.threads, yade=yade,
                                 timeout=args.timeout)
            yade_timed.append(rec.phase("timed"))
            yade_steal.append(steal.percent)
            with StealMeter() as steal:
                sim, seconds = engine_run(scene, settings, cohesive, args.warmup, args.steps)
            engine_seconds.append(seconds)
            engine_steal.append(steal.percent)
    engine_ms = engine_phases(scene, settings, cohesive, args.warmup, args.steps)
    yade_ms = yade_phases(yade_timed)
    timed = yade_timed[-1]
    n_spheres = scene.n_spheres
    lines = [
        dict(engine="soilbin", version="numba " + numba.__version__,
             threads=args.threads, model=args.model, spheres=n_spheres,
             clumps=scene.n_bodies, contacts=int(sum(sim.n_contacts())), steps=args.steps,
             **timing(engine_seconds, engine_steal, n_spheres * args.steps),
             phase_ms_per_step=engine_ms),
        dict(engine="yade", version=rec.meta["yade_version"], threads=args.threads,
             model=args.model, spheres=n_spheres, clumps=scene.n_bodies,
             contacts=int(timed["contacts"]), steps=int(timed["steps"]),
             **timing([r["seconds"] for r in yade_timed], yade_steal,
                      n_spheres * int(timed["steps"])),
             phase_ms_per_step=yade_ms),
    ]
    for line in lines:
        print(json.dumps(line))
    print(json.dumps(dict(ratio_engine_over_yade=round(
        lines[0]["sphere_steps_per_s"] / lines[1]["sphere_steps_per_s"], 2),
        phase_ratios=phase_ratios(yade_ms, engine_ms),
        spheres=n_spheres, steps=args.steps, bed_clumps=info.n_clumps)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
