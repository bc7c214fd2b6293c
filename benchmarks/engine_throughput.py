"""Engine throughput: sphere-steps per second of a dense, settled box of three-sphere clumps.

The bed is the paper's soil (Table 1: E = 2e5 Pa, ks/kn = 0.4, 30 deg, 2600 kg/m3; spheres
of 20-24 mm replaced by triangle clumps of equal volume) in a box whose footprint scales with
the number of clumps so that every bed is about as deep as the paper's (20,000 clumps in
2 m x 1 m). Beds are settled once (gravity, local damping 0.8) and cached under
``benchmarks/.cache``; the timing runs then continue from the cached state with local
damping 0 (the tool-pass setting), after a JIT warm-up, and time only the steps.

Prints one JSON line per (clumps, law, threads) and repetition (``ms_per_step`` wall time,
``cpu_ms_per_step`` CPU time of all threads: steadier on a shared machine; ``steal_pct`` the
share of the machine's CPU time the hypervisor took meanwhile, :mod:`host_load`), then, per
(clumps, threads), a summary line with the medians over the repetitions (runs are
interleaved, so that a slow spell of a shared machine hits both laws) and the cohesive law's
extra time per step over the frictional law's; with several bed sizes, a scaling line gives
the time per sphere-step of every size relative to the smallest::

    python benchmarks/engine_throughput.py --clumps 2000 5000 10000 20000 40000 \
        --threads 1 2 --law frictional cohesive --repeat 3

``--phases`` adds, per (clumps, law, threads), the share of the time in each phase of the
step (neighbour rebuild, sphere-pair forces, wall forces, tool list and tool forces,
integration, the rest), measured by running the stepper's kernels one by one from Python
(``phases.py``; its per-call overhead is included in "other").

``--paper`` times the paper's scene instead: the ``paper`` preset's settled bed (about
20,000 clumps of 2-4 spheres; cached under ``--beds``) with the medium sweep moving at 2 m/s,
as ``soilbin simulate`` runs it (the first ``--warmup`` steps of the pass are not timed)::

    python benchmarks/engine_throughput.py --paper --beds /tmp/perf-beds --threads 1 2 \
        --law frictional cohesive --phases
"""
import argparse
import functools
import hashlib
import json
import os
import statistics
import time
from pathlib import Path

import numba
import numpy as np

from soilbin.engine import ENGINE_VERSION, Material, SceneBuilder, Simulation, core_budget
from soilbin.engine.packing import add_clumps_for_spheres, default_templates, sphere_cloud
from soilbin.engine.snapshot import FORMAT as SNAPSHOT_FORMAT
from soilbin.engine.snapshot import load_scene, save_scene
from soilbin.engine.state import C_TOOL_REBUILDS

from host_load import StealMeter
from phases import timed_steps

# the timings are of the thread counts named, not of a share of a busy machine
os.environ.setdefault(core_budget.ENV, "off")

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / "benchmarks" / ".cache"
SOIL = dict(young=2e5, poisson=0.4, friction_angle=float(np.radians(30.0)), density=2600.0)
R_MIN, R_MAX = 0.020, 0.024
GRAVITY = (0.0, 0.0, -9.81)
PAPER_CLUMPS, PAPER_FOOTPRINT = 20_000, (2.0, 1.0)
PAPER_SPEED = 2.0  # m/s, the calibration condition


def footprint(n_clumps):
    """Box footprint (length, width) [m] with the paper's area per clump and a 2:1 aspect."""
    area = PAPER_FOOTPRINT[0] * PAPER_FOOTPRINT[1] * n_clumps / PAPER_CLUMPS
    width = np.sqrt(area / 2.0)
    return 2.0 * width, width


def bed_file(n_clumps, seed, threshold):
    key = json.dumps(dict(n=n_clumps, seed=seed, soil=SOIL, r=(R_MIN, R_MAX), tol=threshold,
                          engine=ENGINE_VERSION, format=SNAPSHOT_FORMAT), sort_keys=True)
    return CACHE / f"bed-{n_clumps}-{hashlib.sha256(key.encode()).hexdigest()[:12]}.npz"


def settled_bed(n_clumps, seed=1, threshold=0.01, max_steps=60_000):
    """Path of the cached settled bed, settling it first when absent."""
    path = bed_file(n_clumps, seed, threshold)
    if path.exists():
        return path
    length, width = footprint(n_clumps)
    lo, hi = np.zeros(3), np.array([length, width, 1.0])
    builder = SceneBuilder()
    soil = builder.add_material(Material(**SOIL))
    builder.add_box(lo, hi, soil)
    rng = np.random.default_rng(seed)
    centers, radii = sphere_cloud(n_clumps, R_MIN, R_MAX, lo, hi, rng)
    triangle = [t for t in default_templates() if t.name == "triangle"]
    add_clumps_for_spheres(builder, centers, radii, soil, SOIL["density"], triangle, [1.0], rng)
    sim = Simulation(builder.build(), gravity=GRAVITY, damping=0.8)
    t0 = time.perf_counter()

    def report(steps, unbalanced):
        print(f"# settling {n_clumps} clumps: step {steps}, unbalanced force {unbalanced:.4g}, "
              f"{time.perf_counter() - t0:.0f} s", flush=True)

    steps, unbalanced, converged = sim.settle(threshold, check_every=2000, max_steps=max_steps,
                                              progress=report)
    print(json.dumps(dict(event="settled", clumps=n_clumps, steps=steps, unbalanced=unbalanced,
                          converged=converged, seconds=round(time.perf_counter() - t0, 1))))
    save_scene(path, sim.scene)
    return path


def use_cohesive_law(scene):
    """Switch the bed to the study's cohesive model (CohFrictMat, Cn = 2 kPa, Cs = 1 kPa,
    etaRoll = 0.001, moment law); the caller then bonds the existing contacts."""
    soil = Material(**SOIL, kind="cohfrict", normal_cohesion=2e3, shear_cohesion=1e3,
                    eta_roll=0.001, moment_law=True)
    scene.set_materials([soil])


def bed_simulation(path, threads, law):
    """The cached bed ``path`` ready to time, local damping 0, under the ``frictional`` or
    ``cohesive`` law (the cohesive bed bonded)."""
    scene, _ = load_scene(path)
    if law == "cohesive":
        use_cohesive_law(scene)
    sim = Simulation(scene, gravity=GRAVITY, damping=0.0, threads=threads,
                     always_use_moment_law=law == "cohesive")
    if law == "cohesive":
        sim.run(1)
        sim.set_cohesion_now()
    return sim


def paper_simulation(beds, threads, law):
    """The paper preset's tool pass at its start: medium sweep at 2 m/s through the settled
    bed (cached in ``beds``), the frictional ("friction") or cohesive ("cohesion") model, as
    :func:`soilbin.workflow.scenario.tool_pass.run_pass` sets it up."""
    from soilbin.workflow.scenario.bed import GRAVITY as BED_GRAVITY
    from soilbin.workflow.scenario.bed import settled_bed as paper_bed
    from soilbin.workflow.campaign.config import load_experiments, resolve_base
    from soilbin.workflow.scenario.tool_pass import prepare_pass, tool_geometry

    exp = load_experiments(ROOT / "experiments.yaml")
    base = resolve_base(exp, "paper")
    scene, _ = paper_bed(base, beds)
    model = exp.models["friction" if law == "frictional" else "cohesion"]
    vertices, triangles = tool_geometry(exp.tools["medium"], ROOT)
    scene, _ = prepare_pass(scene, base, model, vertices, triangles, PAPER_SPEED)
    sim = Simulation(scene, timestep_factor=base.timestep_factor, gravity=BED_GRAVITY,
                     damping=0.0, threads=threads,
                     always_use_moment_law=base.contact.rolling_on_frictional)
    sim.run(1)
    if model.law == "cohfrict":
        sim.set_cohesion_now()
    return sim


def measure(make, threads, steps, law="frictional", warmup=100, phases=False):
    """Time ``steps`` steps of the simulation ``make(threads, law)`` after ``warmup`` steps;
    with ``phases``, as many more steps again through :func:`phases.timed_steps`."""
    sim = make(threads, law)
    scene = sim.scene
    sim.run(warmup)
    rebuilds0, tool0 = sim.rebuilds, int(scene.counters[C_TOOL_REBUILDS])
    with StealMeter() as steal:
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(steps)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    n_spheres = scene.n_spheres
    contacts = sum(sim.n_contacts())
    row = dict(law=law, clumps=scene.n_bodies, spheres=n_spheres, contacts=contacts,
               slots=int(scene.pairs.n[0]), bonds=sum(sim.n_bonds()), threads=threads,
               steps=steps, rebuilds=sim.rebuilds - rebuilds0,
               tool_rebuilds=int(scene.counters[C_TOOL_REBUILDS]) - tool0,
               ms_per_step=round(1e3 * seconds / steps, 3),
               cpu_ms_per_step=round(1e3 * cpu / steps, 3), steal_pct=steal.percent,
               sphere_steps_per_s=round(n_spheres * steps / seconds))
    if scene.mesh.triangles.shape[0] > 0:  # the recorder's call, once per sample
        sim.energy()  # (compiled or loaded from the cache before timing)
        t0 = time.perf_counter()
        sim.energy()
        row["energy_call_ms"] = round(1e3 * (time.perf_counter() - t0), 3)
    if phases:
        times, total = timed_steps(sim, steps)
        row["phase_ms_per_step"] = {k: round(1e3 * v / steps, 3) for k, v in times.items()}
        row["phase_share_pct"] = {k: round(100.0 * v / total, 1) for k, v in times.items()}
    return row


def check_phases(make, steps=50):
    """Whether :func:`phases.timed_steps` and the compiled stepper give the same state."""
    a, b = make(None, "frictional"), make(None, "frictional")
    a.run(steps)
    timed_steps(b, steps)
    return all(np.array_equal(x, y) for x, y in
               ((a.scene.spheres.pos, b.scene.spheres.pos),
                (a.scene.bodies.vel, b.scene.bodies.vel),
                (a.scene.pairs.out[: a.scene.pairs.n[0]], b.scene.pairs.out[: b.scene.pairs.n[0]])))


def summary(n_clumps, threads, runs):
    """Medians of the repeated runs of every law at one thread count, and the cohesive law's
    extra time per step over the frictional one [%] when both ran."""
    out = dict(event="summary", clumps=n_clumps, threads=threads)
    for law, rows in runs.items():
        for key in ("ms_per_step", "cpu_ms_per_step"):
            out[f"{law}_{key}"] = round(statistics.median(r[key] for r in rows), 3)
        out[f"{law}_sphere_steps_per_s"] = round(
            statistics.median(r["sphere_steps_per_s"] for r in rows))
    if len(runs) == 2:
        for key in ("ms_per_step", "cpu_ms_per_step"):
            extra = out[f"cohesive_{key}"] / out[f"frictional_{key}"] - 1.0
            out[f"cohesive_overhead_{key.split('_')[0]}_pct"] = round(100.0 * extra, 1)
    return out


def scaling(rows):
    """Time per sphere-step [ns] of every (clumps, threads) summary and its ratio to the
    smallest bed's at the same thread count (flat scaling: ratios near 1)."""
    out = []
    for law in sorted({k.split("_")[0] for r in rows for k in r if k.endswith("_ms_per_step")
                       and not k.endswith("cpu_ms_per_step")}):
        key = f"{law}_sphere_steps_per_s"
        for threads in sorted({r["threads"] for r in rows}):
            mine = [r for r in rows if r["threads"] == threads and key in r]
            if len(mine) < 2:
                continue
            ref = 1e9 / mine[0][key]
            out.append(dict(event="scaling", law=law, threads=threads,
                            ns_per_sphere_step={r["clumps"]: round(1e9 / r[key], 1)
                                                for r in mine},
                            relative={r["clumps"]: round(1e9 / r[key] / ref, 2) for r in mine}))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clumps", type=int, nargs="+", default=[2000, 5000, 20000])
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--warmup", type=int, default=100, help="untimed steps before timing")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--law", nargs="+", default=["frictional"], choices=["frictional", "cohesive"],
                   help="contact laws to time (cohesive: bonded bed, rolling resistance)")
    p.add_argument("--repeat", type=int, default=1, help="interleaved repetitions (medians)")
    p.add_argument("--phases", action="store_true", help="per-phase time shares")
    p.add_argument("--paper", action="store_true",
                   help="the paper's bed with the medium sweep moving at 2 m/s")
    p.add_argument("--beds", default="/tmp/perf-beds", help="cache of the paper bed")
    args = p.parse_args(argv)
    threads = [t for t in args.threads if t <= numba.config.NUMBA_NUM_THREADS]
    if args.paper:
        cases = [("paper", functools.partial(paper_simulation, args.beds))]
    else:
        cases = [(n, functools.partial(bed_simulation, settled_bed(n, args.seed)))
                 for n in args.clumps]
    if args.phases:
        print(json.dumps(dict(event="phase_driver_matches_stepper",
                              value=check_phases(cases[0][1]))), flush=True)
    summaries = []
    for n, make in cases:
        runs = {t: {law: [] for law in args.law} for t in threads}
        for _ in range(args.repeat):
            for law in args.law:
                for t in threads:
                    row = measure(make, t, args.steps, law, args.warmup, args.phases)
                    runs[t][law].append(row)
                    print(json.dumps(row), flush=True)
        for t in threads:
            summaries.append(summary(runs[t][args.law[0]][0]["clumps"], t, runs[t]))
            print(json.dumps(summaries[-1]), flush=True)
    for row in scaling(summaries):
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
