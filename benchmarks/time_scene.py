"""Time the steps of a saved scene: the public engine API only, so that any engine version runs it.

The scene is a snapshot (:func:`soilbin.engine.snapshot.save_scene`) whose metadata may hold
``timestep_factor``, ``gravity`` (3,) [m/s2], ``always_use_moment_law`` and ``bond`` (bond the
contacts after the first step, as a cohesive tool pass does). Prints one JSON line: wall and
CPU time per step, the CPU steal meanwhile (:mod:`host_load`), the scene's size and the
engine version::

    python benchmarks/time_scene.py pass.npz --threads 2 --steps 300 --warmup 50
"""
import argparse
import json
import os
import time

import numba

from soilbin.engine import ENGINE_VERSION, Simulation, core_budget
from soilbin.engine.snapshot import load_scene

from host_load import StealMeter

os.environ.setdefault(core_budget.ENV, "off")  # the thread count named, not a share


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scene", help="snapshot (.npz)")
    p.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    p.add_argument("--steps", type=int, default=300, help="timed steps")
    p.add_argument("--warmup", type=int, default=50, help="untimed steps first (compilation)")
    args = p.parse_args(argv)
    scene, meta = load_scene(args.scene)
    sim = Simulation(scene, timestep_factor=float(meta.get("timestep_factor", 0.1)),
                     gravity=tuple(meta.get("gravity", (0.0, 0.0, -9.81))), damping=0.0,
                     threads=args.threads,
                     always_use_moment_law=bool(meta.get("always_use_moment_law", False)))
    sim.run(1)
    if bool(meta.get("bond", False)):
        sim.set_cohesion_now()
    sim.run(args.warmup)
    with StealMeter() as steal:
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(args.steps)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(json.dumps(dict(scene=args.scene, engine=ENGINE_VERSION, threads=args.threads,
                          spheres=scene.n_spheres, contacts=sum(sim.n_contacts()),
                          steps=args.steps, ms_per_step=round(1e3 * wall / args.steps, 3),
                          cpu_ms_per_step=round(1e3 * cpu / args.steps, 3),
                          steal_pct=steal.percent)), flush=True)


if __name__ == "__main__":
    main()
