"""A short tool pass through the smoke bed, against Yade: mean draught and tool ordering.

Scene: the smoke preset's settled bed (the project's own settled bed, cached), the sweep
placed at working depth by :func:`soilbin.workflow.scenario.tool_pass.prepare_pass` (clumps overlapping
it removed, soil model applied, local damping 0), dragged at 2 m/s for ``RUN_IN + WINDOW``
of travel; both soil models (frictional with rolling friction on every contact; cohesive
with bonds set by setCohesionNow after the first step). Yade receives the settled bed's
contacts with their history (shear forces) and the engine's union clump masses, so both
start from the state a campaign's pass starts from.

The engine uses Yade's per-facet rule for the tool here (``tool_contacts_per_triangle``), so
that the comparison is of the same model.

Compared: the mean draught (``-Fx`` on the tool) over the window after the run-in, medium
sweep within 10 % for each model (the issue's bound), every pass within 2 %, and the same
ordering small < medium < large in both codes. Measured: 0.0 to 0.1 % on all six passes
(0.0 to 0.4 % when both started from the bed without its contact history).

Why statistics and why 10 %: the pass is a granular flow of thousands of clumps, chaotic
from the first collisions, so force series diverge particle by particle within a few hundred
steps; only their means are reproducible. A mean over a short window (0.1 m, about two
clump diameters of advance per 4 cm, i.e. a few dozen force chains building and failing in
front of the blade) would carry a sampling error of several per cent between independent
flows (the steady-window draught's coefficient of variation is ~25 % with ~10 independent
samples in the window). Over these 739 steps the two flows have not yet separated much
(round-off grows from 1e-16), hence the measured 0.1 % and the 2 % bound on every pass,
which would catch a subtle difference of the tool contacts; a wrong law moves the draught by
tens of per cent (e.g. the facet's reference radius 2R: x4/3 on every tool contact).
"""
from pathlib import Path

import numpy as np
import pytest

from parity_helpers import Phase, Recording, run_engine, run_yade
from soilbin.engine import Simulation
from soilbin.workflow.scenario.bed import GRAVITY, settled_bed
from soilbin.workflow.campaign.config import load_experiments, resolve_base
from soilbin.workflow.scenario.tool_pass import prepare_pass, tool_geometry

pytestmark = pytest.mark.yade

ROOT = Path(__file__).resolve().parents[2]
SPEED = 2.0
RUN_IN, WINDOW = 0.12, 0.10  # m of travel
TOOLS = ("small", "medium", "large")
MODELS = ("friction", "cohesion")
TOL = 0.10  # the bound, medium sweep
TOL_EVERY = 0.02  # every pass (0.1 % measured)


@pytest.fixture(scope="module")
def smoke(request):
    exp = load_experiments(ROOT / "experiments.yaml")
    base = resolve_base(exp, "smoke")
    cache = Path(request.config.cache.mkdir("soilbin-parity-beds"))
    settled_bed(base, cache)  # settle once (cached across runs)
    return exp, base, cache


def one_pass(exp, base, cache, tool, model, work_dir):
    """Mean draught [N] in the window, engine and Yade, and their step counts."""
    scene, _ = settled_bed(base, cache)
    vertices, triangles = tool_geometry(exp.tools[tool], ROOT)
    scene, place = prepare_pass(scene, base, exp.models[model], vertices, triangles, SPEED)
    # Yade's per-facet rule for the tool, so that the tolerance covers sampling only (the
    # engine's own rule drops the second contact of a sphere on a shared edge)
    sim = Simulation(scene, timestep_factor=base.timestep_factor, gravity=GRAVITY, damping=0.0,
                     always_use_moment_law=base.contact.rolling_on_frictional, threads=2,
                     tool_contacts_per_triangle=True)
    steps = int(np.ceil((RUN_IN + WINDOW) / (SPEED * sim.dt)))
    cohesive = exp.models[model].law == "cohfrict"
    phases = [Phase(1), Phase(steps - 1, cohesion_now=cohesive, name="pass")]
    rec = Recording(every=1, tool=True)
    yade = run_yade(scene, sim, phases, rec, work_dir)
    engine, _ = run_engine(sim, phases, rec)
    travel = engine["step"] * SPEED * sim.dt
    window = travel >= RUN_IN
    assert np.all(yade.series["step"] == engine["step"])
    return dict(engine=float(-engine["tool_force"][window, 0].mean()),
                yade=float(-yade.series["tool_force"][window, 0].mean()),
                steps=steps, bonds_yade=yade.phase("pass")["bonds"],
                yade_seconds=round(yade.seconds, 1), spheres=scene.n_spheres)


@pytest.fixture(scope="module")
def draughts(smoke, tmp_path_factory):
    exp, base, cache = smoke
    out = {}
    for model in MODELS:
        for tool in TOOLS:
            out[model, tool] = one_pass(exp, base, cache, tool, model,
                                        tmp_path_factory.mktemp(f"pass_{model}_{tool}"))
            d = out[model, tool]
            print(f"\nPARITY tool pass {model}/{tool}: engine {d['engine']:.4g} N, yade "
                  f"{d['yade']:.4g} N, difference {100 * (d['engine'] / d['yade'] - 1):+.1f} % "
                  f"({d['steps']} steps, {d['spheres']} spheres, Yade {d['yade_seconds']} s)")
    return out


@pytest.mark.parametrize("model", MODELS)
def test_medium_sweep_mean_draught_within_10_percent(draughts, model):
    d = draughts[model, "medium"]
    assert d["yade"] > 0 and d["engine"] > 0
    assert abs(d["engine"] / d["yade"] - 1.0) < TOL, d


def test_every_pass_within_2_percent(draughts):
    off = {k: d["engine"] / d["yade"] - 1.0 for k, d in draughts.items()}
    assert all(abs(v) < TOL_EVERY for v in off.values()), off


@pytest.mark.parametrize("model", MODELS)
def test_same_tool_ordering(draughts, model):
    for code in ("engine", "yade"):
        values = [draughts[model, tool][code] for tool in TOOLS]
        assert values[0] < values[1] < values[2], f"{code} {model}: {dict(zip(TOOLS, values))}"
