"""A scene with live contacts, exported with their history, against Yade: contact by contact.

Scene: the smoke preset's settled bed with the frictional soil model (rolling resistance on
every contact: CohFrictPhys with moment springs) and the medium sweep at 2 m/s, after
``ENGINE_STEPS`` steps of the pass in the engine, so that all three lists (sphere pairs,
walls, tool triangles) hold live contacts with shear forces and bending and twisting
moments. The exporter gives Yade every live contact with its history
(``createInteraction``, then the previous normal, shear force and moments); both codes then
run ``STEPS`` steps and Yade dumps its interactions.

Compared, contact by contact: the contact force (normal plus shear) after the first step,
relative to the largest, within 1e-6 as for the single contacts of ``test_contacts`` (the
same operations in another order differ by ~1e-13; a lost shear spring would differ by its
whole magnitude, the mean shear force being ~40 % of the mean normal force), and the tool
force over the steps, which sums the moments' effect on the spheres' rotation. The engine
uses Yade's per-facet rule for the tool, so that the two lists have the same contacts.
"""
from pathlib import Path

import numpy as np
import pytest

from parity_helpers import (
    Phase,
    Recording,
    engine_contact_forces,
    rel_err,
    run_engine,
    run_yade,
    yade_contact_forces,
)
from soilbin.engine import Simulation
from soilbin.engine.state import ACTIVE, H_ROLL, H_SHEAR
from soilbin.workflow.scenario.bed import GRAVITY, settled_bed
from soilbin.workflow.campaign.config import load_experiments, resolve_base
from soilbin.workflow.scenario.tool_pass import prepare_pass, tool_geometry

pytestmark = pytest.mark.yade

ROOT = Path(__file__).resolve().parents[2]
ENGINE_STEPS = 200  # the tool engages the soil; moments build up
STEPS = 5
TOL = 1e-6


@pytest.fixture(scope="module")
def exported(request, tmp_path_factory):
    exp = load_experiments(ROOT / "experiments.yaml")
    base = resolve_base(exp, "smoke")
    cache = Path(request.config.cache.mkdir("soilbin-parity-beds"))
    scene, _ = settled_bed(base, cache)
    vertices, triangles = tool_geometry(exp.tools["medium"], ROOT)
    scene, _ = prepare_pass(scene, base, exp.models["friction"], vertices, triangles, 2.0)
    sim = Simulation(scene, timestep_factor=base.timestep_factor, gravity=GRAVITY, damping=0.0,
                     always_use_moment_law=base.contact.rolling_on_frictional, threads=2,
                     tool_contacts_per_triangle=True)
    sim.run(ENGINE_STEPS)
    before = history_norms(sim.scene)
    phases = [Phase(1, name="first", dump=True), Phase(STEPS - 1, name="rest", timing=True)]
    rec = Recording(every=1, tool=True)
    yade = run_yade(sim.scene, sim, phases, rec, tmp_path_factory.mktemp("history_yade"))
    snapshots = {}

    def keep_first(name, s):
        if name == "first":
            snapshots[name] = engine_contact_forces(s.scene)

    engine, _ = run_engine(sim, phases, rec, on_phase=keep_first)
    return before, snapshots["first"], engine, yade


def history_norms(scene):
    """``(kinds, |shear force| [N], |bending moment| [N m])`` of every active contact."""
    kinds, shear, bending = [], [], []
    for kind, lst in enumerate((scene.pairs, scene.wall_contacts, scene.tool_contacts)):
        n = int(lst.n[0])
        h = lst.hist[:n][(lst.flags[:n] & ACTIVE) != 0]
        kinds += [kind] * len(h)
        shear.append(np.linalg.norm(h[:, H_SHEAR:H_SHEAR + 3], axis=1))
        bending.append(np.linalg.norm(h[:, H_ROLL:H_ROLL + 3], axis=1))
    return set(kinds), np.concatenate(shear), np.concatenate(bending)


def test_the_export_carries_shear_forces_and_moments_on_every_list(exported):
    (kinds, shear, bending), _, _, yade = exported
    assert kinds == {0, 1, 2}, kinds
    assert np.mean(shear > 0) > 0.9 and np.mean(bending > 0) > 0.5
    assert yade.meta["contacts_missed"] <= 0.001 * len(shear), yade.meta["contacts_missed"]


def test_contact_forces_after_the_first_step_match_yade(exported):
    _, first, _, yade = exported
    y = yade_contact_forces(yade.dumps["first"])
    common = sorted(set(first) & set(y))
    only = set(first) ^ set(y)
    print(f"\nPARITY history export: {len(common)} contacts in both, {len(only)} in one only")
    assert len(only) <= 0.001 * len(common), sorted(only)[:10]
    e = np.array([first[k] for k in common])
    f = np.array([y[k] for k in common])
    err = rel_err(e, f)
    print(f"PARITY history export: contact forces, largest error {err:.2e} of the largest")
    assert err < TOL


def test_tool_force_matches_yade_over_the_steps(exported):
    _, _, engine, yade = exported
    err = rel_err(engine["tool_force"], yade.series["tool_force"])
    print(f"\nPARITY history export: tool force over {STEPS} steps, error {err:.2e}")
    assert err < TOL


def test_a_timed_phase_records_the_time_of_every_yade_engine(exported):
    yade = exported[3]
    rest = yade.phase("rest")
    seconds = rest["engine_seconds"]
    print(f"\nPARITY history export: Yade's engines over {rest['steps']} steps: {seconds}")
    assert set(seconds) == {"ForceResetter", "InsertionSortCollider", "InteractionLoop",
                            "newton", "recorder"}
    assert seconds["InteractionLoop"] > 0.0 and seconds["newton"] > 0.0
    # the engines run inside the phase's O.run, which its wall time brackets
    assert sum(seconds.values()) <= rest["seconds"]
    assert "engine_seconds" not in yade.phase("first")
