"""Measured lab strengths beside the draughts (workflow.discrepancy.lab_evidence) on the
analytic soils of test_evidence.

The lab truth is written here: a Mohr-Coulomb soil whose macroscopic friction angle follows
the contact friction (15 deg + 0.6 of it) and whose cohesion grows with the bonds' strength
in the wet soil (800 Pa times the bond factor to the 0.7); the contact stiffness, the tool's
friction and adhesion and the dashpots leave it alone. Virtual specimens carry a scatter per
bed, measured strengths a gamma noise.
"""
import math

import numpy as np
import pandas as pd
import xarray as xr

from soilbin.workflow.discrepancy.causes import MECHANISMS
from soilbin.workflow.discrepancy.blocks import EvidenceBlock
from soilbin.workflow.discrepancy.curves import Curve, curves, trust_range
from soilbin.workflow.discrepancy.evidence import evidence
from soilbin.workflow.discrepancy.lab_evidence import bed_strengths
from soilbin.workflow.discrepancy.protocol import fit
from soilbin.workflow.discrepancy.signatures import signature_points

from test_evidence import (CURRENT, HIDDEN, MODELS, conditions, data, ln_change,
                           signatures)

STRESSES = (3000.0, 6000.0, 9000.0)
LAB_BEDS = 3
LAB_SEEN = ("friction_angle", "bond_strength")


def shear_strength(model, sigma, friction_angle=30.0, bond_strength=1.0):
    """tau [Pa] of the analytic soil at normal stress ``sigma`` [Pa]."""
    phi = math.radians(15.0 + 0.6 * friction_angle)
    c = 800.0 * bond_strength**0.7 if model == "cohesive" else 300.0
    return c + np.asarray(sigma) * math.tan(phi)


def lab_rows():
    return pd.DataFrame([dict(model=m, strength="peak", normal_stress_Pa=s)
                         for m in MODELS for s in STRESSES])


def ln_tau(rows, values):
    return np.log([shear_strength(r.model, r.normal_stress_Pa, **values)
                   for r in rows.itertuples()])


def lab_block(rng, truth, cv=0.08, n=3):
    """A lab block of measurements of the truth ``truth`` {mechanism: value} and virtual
    specimens on LAB_BEDS beds, with the lab curves of the mechanisms the test sees."""
    rows = lab_rows()
    j = len(rows)
    bed = 0.03 * rng.standard_normal((LAB_BEDS, j))  # a bed's own strength, at every point
    centre = ln_tau(rows, {}) + bed
    seen = {k: v for k, v in truth.items() if k in LAB_SEEN}
    shape = 1.0 / cv**2
    reps = rng.gamma(shape, np.exp(ln_tau(rows, seen))[:, None] / shape, size=(j, n))
    measured, std = reps.mean(axis=1), reps.std(axis=1, ddof=1)
    sim = np.exp(centre)
    r = np.log(sim.mean(axis=0) / measured)
    var = std**2 / n / measured**2 + sim.var(axis=0, ddof=1) / LAB_BEDS / sim.mean(axis=0)**2
    block = EvidenceBlock("lab", rows.assign(shear_strength_Pa=measured), r, var)
    for name in LAB_SEEN:
        mech = MECHANISMS[name]
        values, c = signature_points(mech, CURRENT[name])
        y = np.stack([ln_tau(rows, {name: v}) + bed for v in values], axis=1)  # (K, 3, J)
        u = np.array([mech.to_unit(v) for v in values])
        block.curves[name] = Curve(name, u, c, y - y[:, c:c + 1], *trust_range(mech, u))
    return block


def test_bed_strengths_are_each_beds_mohr_coulomb_line():
    rows = pd.DataFrame(dict(normal_stress_Pa=[2000.0, 5000.0, 12000.0]))
    c, phi = np.array([500.0, 900.0]), np.radians([31.0, 35.0])
    n = (1 + np.sin(phi)) / (1 - np.sin(phi))
    s3 = np.tile(STRESSES, 2)
    k = np.repeat([0, 1], 3)
    s1 = n[k] * s3 + 2 * c[k] * np.sqrt(n[k])
    ds = xr.Dataset(dict(peak_lateral_stress=("specimen", s3),
                         peak_axial_stress=("specimen", s1), replicate=("specimen", k)))
    got = bed_strengths(ds, rows, "peak")
    want = np.log(c[:, None] + rows.normal_stress_Pa.to_numpy()[None] * np.tan(phi)[:, None])
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_a_mechanism_the_shear_test_does_not_see_changes_no_lab_row():
    block = lab_block(np.random.default_rng(0), {})
    mean, var = block.change("tool_adhesion", np.linspace(0.0, 1e4, 7))
    assert mean.shape == (7, len(block.r)) and not mean.any() and not var.any()


def _posteriors(name, value, seed, with_lab):
    rng = np.random.default_rng(seed)
    c = conditions()
    table = data(c, rng, ln_change(name, value, c))
    sig = signatures(c, rng)
    lab = lab_block(rng, {name: value})
    ev = evidence(table, sig, lab if with_lab else None)
    return {h.name: h.posterior for h in ev.hypotheses}, ev.best.name


def test_lab_strengths_tell_the_bonds_from_the_tools_adhesion():
    """Bonds stronger over test_evidence's hidden range: both act on the wet soil alone, and
    the draughts alone leave the tool's adhesion a rival (it ranks first in one trial of
    five); the lab's higher cohesion rules it out in every trial and puts bond_strength
    first in 4 of 5."""
    first = 0
    for t in range(5):
        value = np.random.default_rng(70 + t).uniform(*HIDDEN["bond_strength"])
        without, _ = _posteriors("bond_strength", value, 300 + t, False)
        with_lab, best = _posteriors("bond_strength", value, 300 + t, True)
        assert with_lab["tool_adhesion"] <= without["tool_adhesion"], (value, with_lab)
        assert with_lab["tool_adhesion"] < 0.05, (value, with_lab)
        first += best == "bond_strength"
    assert first >= 4


def test_unchanged_lab_strengths_leave_the_tools_adhesion_first():
    """The wet soil adheres to the tool, which no shear test sees: lab strengths as
    simulated keep tool_adhesion first and give the bonds no weight."""
    for t in range(5):
        value = np.random.default_rng(80 + t).uniform(*HIDDEN["tool_adhesion"])
        with_lab, best = _posteriors("tool_adhesion", value, 400 + t, True)
        assert best == "tool_adhesion" and with_lab["bond_strength"] < 0.05, with_lab


def test_lab_strengths_add_to_the_calibration_of_a_lab_mechanism():
    rng = np.random.default_rng(5)
    c = conditions()
    value = 34.5
    table = data(c, rng, ln_change("friction_angle", value, c))
    found, _ = curves(signatures(c, rng), c)
    lab = lab_block(rng, {"friction_angle": value})
    r = np.log(table.simulated_N / table.measured_N).to_numpy()
    var = (table.measured_std_N / table.measured_N) ** 2 / table.measured_n + (
        table.simulated_se_N / table.simulated_N) ** 2
    alone = fit([found["friction_angle"]], r, var.to_numpy())
    both = fit([found["friction_angle"]], r, var.to_numpy(), blocks=[lab])
    assert both.se_u[0] < alone.se_u[0], (both.se_u, alone.se_u)  # information adds
    assert abs(MECHANISMS["friction_angle"].from_unit(both.u[0]) - value) < 4 * both.se_u[0]
