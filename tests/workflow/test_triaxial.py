"""The virtual triaxial cell: its stress readings against a single sphere's analytic contact
force, its servo against the analytic equilibrium, the balance of a small consolidated
assembly, the peak and residual of a known series; and (slow) the Mohr-Coulomb parameters
of frictional and bonded assemblies."""
import math

import numpy as np
import pytest
import yaml

from soilbin.engine import Material, SceneBuilder, Simulation, core_budget
from soilbin.engine.packing import sphere_cloud
from soilbin.workflow.analysis.labtest import paired_cohesion_difference, shear_summary
from soilbin.workflow.campaign.config import Settling, load_experiments
from soilbin.workflow.campaign.labtest import execute_specimens, lab_dataset, lab_specimens
from soilbin.workflow.scenario import triaxial as tx

from tiny import tiny_config

E, R = 2.0e5, 0.01  # Pa, m
SOIL = Material(young=E, poisson=0.4, friction_angle=math.radians(30), density=2600)
K_WALL = 4.0 / 3.0 * E * R  # sphere-plane normal stiffness: E R and E 2R in series (Yade)


def _cell(spheres, size, top, threads=None):
    """Lone spheres (centres (n, 3), radii (n,)) of :data:`SOIL` in a cell of frictionless
    planes of footprint ``size`` with its top at ``top`` [m], gravity off."""
    b = SceneBuilder()
    soil = b.add_material(SOIL)
    plane = b.add_material(tx.frictionless(SOIL))
    b.add_box((0, 0, 0), (size, size, top), plane, open_top=False)
    for c, r in zip(*spheres):
        b.add_sphere(c, r, soil)
    return Simulation(b.build(), gravity=(0, 0, 0), damping=0.8, threads=threads)


def test_wall_stresses_of_one_sphere_pressed_between_floor_and_top():
    """A sphere between the floor and the top 2R - delta apart, at rest: both planes carry
    k delta / 2 with k = 4/3 E R, each wall's stiffness is k (to rounding)."""
    delta = 1e-3
    sim = _cell(([(0.05, 0.05, R)], [R]), 0.1, 2 * R - delta)
    sim.run(4000)
    stress, stiffness = tx.wall_stresses(sim.scene)
    force = stress * np.array([0.1 * 0.1, 0.1 * (2 * R - delta), 0.1 * (2 * R - delta),
                               0.1 * (2 * R - delta), 0.1 * (2 * R - delta), 0.1 * 0.1])
    assert force[[tx.FLOOR, tx.TOP]] == pytest.approx([K_WALL * delta / 2] * 2, rel=1e-6)
    assert force[list(tx.SIDES)] == pytest.approx([0.0] * 4, abs=1e-12)
    assert stiffness[[tx.FLOOR, tx.TOP]] == pytest.approx([K_WALL, K_WALL], rel=1e-12)


def test_the_servo_brings_the_top_to_the_analytic_equilibrium():
    """Top held at a force F: at rest the sphere overlaps each plane by F / k, so the top
    sits at 2R - 2F/k (within 0.1 % of the overlap)."""
    sim = _cell(([(0.05, 0.05, R)], [R]), 0.1, 2 * R + 2e-3)
    stress = 0.2 / 0.01  # 0.2 N on the 0.1 x 0.1 m top
    servo = tx.WallServo(sim, [tx.TOP], stress)
    for _ in range(3000):
        sim.run(tx.CONTROL_STEPS)
        servo.update()
    overlap = 0.2 / K_WALL
    assert sim.scene.walls.point[tx.TOP, 2] == pytest.approx(2 * R - 2 * overlap,
                                                             abs=1e-3 * overlap)


def test_a_consolidated_assembly_holds_every_wall_at_its_stress_and_balances():
    """120 frictional spheres consolidated to 2 kPa without gravity: every servo-controlled
    wall within the 2 % tolerance, the fixed floor carrying what the top does (within 2 %:
    the spheres at rest); then 2 % of axial strain: the floor still balances the top."""
    rng = np.random.default_rng(3)
    centres, radii = sphere_cloud(120, 0.008, 0.011, (0, 0, 0), (0.12, 0.12, 0.12), rng)
    sim = _cell((centres, radii), 0.12, float((centres[:, 2] + radii).max()) + 0.001)
    sim.damping = 0.2
    settling = Settling(unbalanced_force=0.01, max_steps=60_000, check_every=500)
    servo = tx.WallServo(sim, (*tx.SIDES, tx.TOP), 2000.0)
    steps, unbalanced, converged = tx.consolidate(sim, servo, settling)
    assert converged
    stress, _ = tx.wall_stresses(sim.scene)
    assert stress[[*tx.SIDES, tx.TOP]] == pytest.approx([2000.0] * 5, rel=tx.STRESS_TOLERANCE)
    assert stress[tx.FLOOR] == pytest.approx(stress[tx.TOP], rel=0.02)
    servo.rows = list(tx.SIDES)
    out = tx.compress(sim, servo, strain_rate=0.2, axial_strain=0.02, sample_strain=0.005)
    assert out["axial_strain"][-1] == pytest.approx(0.02, abs=0.0025)  # half a sample
    assert out["floor_stress"][-1] == pytest.approx(out["axial_stress"][-1], rel=0.05)
    assert out["lateral_stress"] == pytest.approx(np.full(len(out["lateral_stress"]), 2000.0),
                                                  rel=0.05)


def test_the_cell_gives_the_same_bits_on_one_and_two_threads(monkeypatch):
    """Consolidation and compression of 120 spheres, once per thread count: the servo reads
    the contact lists in their own order, so the series agree to the bit."""
    monkeypatch.setenv(core_budget.ENV, "off")  # the thread counts as asked
    series = []
    for threads in (1, 2):
        rng = np.random.default_rng(4)
        centres, radii = sphere_cloud(120, 0.008, 0.011, (0, 0, 0), (0.12, 0.12, 0.12), rng)
        sim = _cell((centres, radii), 0.12, float((centres[:, 2] + radii).max()) + 0.001,
                    threads=threads)
        servo = tx.WallServo(sim, (*tx.SIDES, tx.TOP), 2000.0)
        tx.consolidate(sim, servo, Settling(unbalanced_force=0.05, max_steps=5000,
                                            check_every=500))
        servo.rows = list(tx.SIDES)
        out = tx.compress(sim, servo, strain_rate=0.2, axial_strain=0.01, sample_strain=0.005)
        series.append(np.concatenate([out[k] for k in sorted(out)]))
    assert np.array_equal(series[0], series[1])


def test_peak_and_residual_of_a_known_series():
    strain = np.linspace(0.0, 0.4, 81)
    deviator = np.where(strain < 0.2, 1e4 * strain / 0.2, 1e4 - 2e4 * (strain - 0.2))
    deviator = np.maximum(deviator, 7e3)
    lateral = np.full_like(strain, 3e3)
    got = tx.peak_and_residual(strain, deviator, deviator + lateral, lateral, 0.3499)
    # the peak at 0.2 rises by 250 Pa a sample and falls by 100: the best 5 samples are
    # 39-43 (9750, 10000, 9900, 9800, 9700)
    assert got["peak_deviator"] == pytest.approx(9830.0)
    assert got["peak_strain"] == pytest.approx(0.205)
    assert got["residual_deviator"] == pytest.approx(7e3)
    assert got["residual_deviator_se"] == pytest.approx(0.0, abs=1e-9)
    assert got["residual_samples"] == 11  # 0.35 to 0.4, where the series is flat
    assert got["peak_at_end"] == 0
    rising = tx.peak_and_residual(strain, strain * 1e4, strain * 1e4 + lateral, lateral, 0.3)
    assert rising["peak_at_end"] == 1


# --- slow: Mohr-Coulomb parameters of DEM assemblies ------------------------------------

STIFF = {"contact.young": 2.0e7, "walls.young": 2.0e7, "settling.max_steps": 800000}
LAB = dict(shear=dict(size=0.3, count=400, axial_strain=0.2, strain_rate=0.2,
                      sample_strain=0.001, residual_from=0.75, replicates=2))


@pytest.fixture(scope="module")
def stiff_lab(tmp_path_factory):
    """A tiny campaign with stiff soils (E = 2e7 Pa: overlaps below 0.5 % of a radius at
    9 kPa, the rigid-grain limit), frictional and bonded at three bond strengths a decade
    apart (Cs = Cn / 2, the Table 1 ratio), and its results folder."""
    tmp = tmp_path_factory.mktemp("stiff_lab")
    models = {"stiff": dict(law="frict", base_overrides=STIFF)}
    for name, cn in (("bond_1e4", 1e4), ("bond_1e5", 1e5), ("bond_1e6", 1e6)):
        models[name] = dict(law="cohfrict", normal_cohesion=cn, shear_cohesion=cn / 2,
                            base_overrides=STIFF)
    config = tiny_config(tmp, extra_models=models)
    raw = yaml.safe_load(config.read_text())
    raw["labtests"] = LAB
    config.write_text(yaml.safe_dump(raw))
    return load_experiments(config), tmp / "results"


def _dataset(exp, results, model):
    specs = lab_specimens(exp, "smoke", "shear", [model])
    execute_specimens(specs, results, threads=2)
    return lab_dataset(specs, results)


@pytest.mark.slow
def test_a_frictional_assembly_has_no_cohesion_and_a_friction_angle_of_clumps(stiff_lab):
    """Without bonds and gravity, and with contacts stiff enough that the overlaps do not
    change the grains' shape, the only stress scale is the confinement: the strength is
    proportional to it, c = 0. Asserted: c within 2 standard errors of 0 (six specimens,
    dof 4), and phi in 25-45 deg: spheres with a contact friction of 30 deg reach about
    23-25 deg at the critical state (Thornton 2000; Estrada et al. 2008), and the clumps'
    interlocking and the moment springs add to it, up to the 40-45 deg of dense non-spherical
    assemblies (the band the literature gives for clumps, 25-40 deg, widened by 5 deg at the
    top for the peak of these uncapped twisting springs)."""
    exp, results = stiff_lab
    fits = shear_summary(_dataset(exp, results, "stiff"))
    for kind, f in fits.items():
        assert abs(f.c) < 2 * f.c_se, (kind, f)
        assert 25.0 < f.phi_deg < 45.0, (kind, f)


@pytest.mark.slow
def test_bond_strength_raises_the_cohesion_monotonically(stiff_lab):
    """Three bond strengths a decade apart on the same beds: the peak c never falls with Cn
    (no step below -2 of its standard errors) and rises beyond 2 of them once the bonds are
    stronger than the contact forces (Cn 1e6 Pa: Cn R^2 = 120-360 N against about 6-17 N at
    3-9 kPa), beyond the frictional assembly's too. Fragile bonds break at a shear
    displacement of Cs R^2 / ks (a tenth of a millimetre at Cn 1e5 Pa), long before the peak,
    so between 1e4 and 1e5 Pa they add little (nothing measurable with six specimens). Steps
    measured paired: jackknife over the six specimens that share beds."""
    exp, results = stiff_lab
    bonded = [_dataset(exp, results, name) for name in ("bond_1e4", "bond_1e5", "bond_1e6")]
    steps = [paired_cohesion_difference(low, high, "peak")
             for low, high in zip(bonded, bonded[1:])]
    assert all(pairs == 6 and step > -2 * se for step, se, pairs in steps), steps
    step, se, _ = steps[-1]
    assert step > 2 * se, steps
    step, se, _ = paired_cohesion_difference(_dataset(exp, results, "stiff"), bonded[-1], "peak")
    assert step > 2 * se, (step, se)
