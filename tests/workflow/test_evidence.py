"""The cause from evidence (workflow.discrepancy.evidence) on analytic soils.

The truth is written here, independently of the code under test: each mechanism changes the
draught by a closed-form law of the kind the tillage literature gives (a passive-earth-pressure
factor for the soil's friction, a Coulomb face for the soil-metal friction, an adhesion force
on the face area, bonds whose share of the draught grows as the sweep narrows, a rate term for
the dashpots, a stiffness term that matters more at speed). None of them is a quadratic on the
search axis, so the signatures' three-point quadratic is an approximation, as with DEM runs.
Signature runs and the simulation carry bed-to-bed scatter; the measurements come from other
beds and a gamma replicate noise (not the diagnosis's Gaussian), and the hidden values are
drawn over the physical range, off the signature points.
"""
import math

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from scipy.stats import multivariate_normal

from soilbin.workflow.analysis.conditions import common_bed_variance
from soilbin.workflow.discrepancy.causes import MECHANISMS
from soilbin.workflow.discrepancy.evidence import (NO_ERROR, NONE, _gauss, evidence,
                                                   explain_evidence)
from soilbin.workflow.discrepancy.signatures import signature_points

TOOLS = dict(small=0.10, medium=0.23, large=0.30)
SPEEDS = (0.5, 1.0, 2.0)
MODELS = dict(frictional=2.0, cohesive=15.0)
DEPTH = 0.15
RAKE = math.radians(20.0)
BEDS = 4
CURRENT = dict(contact_stiffness=2.0e5, friction_angle=30.0, soil_metal_friction=30.0,
               tool_adhesion=0.0, bond_strength=1.0, contact_damping=0.0)


def conditions():
    rows = [dict(tool=t, width_m=w, speed_m_s=v, model=m, moisture_pct=p)
            for m, p in MODELS.items() for t, w in TOOLS.items() for v in SPEEDS]
    return pd.DataFrame(rows)


def base_draught(c):
    """Draught [N] of the campaign's model: width, speed squared, wet soil heavier."""
    wet = (c.model == "cohesive").to_numpy()
    return (900.0 * c.width_m * (1.0 + 0.15 * c.speed_m_s**2) * np.where(wet, 1.4, 1.0)
            ).to_numpy()


def ln_change(name, value, c):
    """ln S(value) - ln S(campaign's value) (N,) of the analytic soil."""
    w, v = c.width_m.to_numpy(), c.speed_m_s.to_numpy()
    wet = (c.model == "cohesive").to_numpy()
    v0 = CURRENT[name]
    if name == "contact_stiffness":
        return 0.12 * (v / 2.0) * np.tanh(np.log(value / v0)) + 0.02 * np.log(value / v0)
    if name == "friction_angle":
        kp = lambda phi: math.tan(math.radians(45.0 + phi / 2.0)) ** 2  # noqa: E731
        return (0.45 + 0.02 / w) * math.log(kp(value) / kp(v0))
    if name == "soil_metal_friction":
        face = lambda d: math.sin(RAKE) + math.tan(math.radians(d)) * math.cos(RAKE)  # noqa
        return (0.6 + 0.1 * v) * math.log(face(value) / face(v0))
    if name == "tool_adhesion":
        area = w * DEPTH / math.sin(RAKE)
        return np.where(wet, np.log1p((value - v0) * area / base_draught(c)), 0.0)
    if name == "bond_strength":
        share = 0.2 * (0.7 + 0.03 / w)
        return np.where(wet, np.log1p(share * (value**0.7 - v0**0.7)), 0.0)
    if name == "contact_damping":
        return 0.35 * (1.0 - np.exp(-3.0 * (value - v0))) * v / 2.0
    raise KeyError(name)


def signatures(c, rng, names=tuple(CURRENT)):
    """A signature dataset as `soilbin signatures` writes it, from the analytic soil: each bed
    has its own scatter of ln S per condition (shared by the three points: the same bed) and a
    smaller scatter per run."""
    n = len(c)
    ln_s, u, centres = [], [], []
    for name in names:
        mech = MECHANISMS[name]
        values, centre = signature_points(mech, CURRENT[name])
        bed = 0.03 * rng.standard_normal((n, BEDS))
        ln_s.append([np.log(base_draught(c))[:, None] + ln_change(name, x, c)[:, None] + bed
                     + 0.01 * rng.standard_normal((n, BEDS)) for x in values])
        u.append([mech.to_unit(x) for x in values])
        centres.append(centre)
    return as_signatures(c, names, ln_s, u, centres)


def as_signatures(c, names, ln_s, u, centres):
    """The variables of a signature file that :mod:`.evidence` reads: ``ln_s`` (mechanism,
    point, condition, bed), ``u`` (mechanism, point), ``centres`` (mechanism,) on the
    conditions ``c``."""
    return xr.Dataset(
        dict(ln_draught=(("mechanism", "point", "condition", "replicate"), np.array(ln_s)),
             u=(("mechanism", "point"), np.array(u)),
             centre=(("mechanism",), np.array(centres))),
        coords=dict(mechanism=list(names), tool=("condition", c.tool.to_numpy()),
                    model=("condition", c.model.to_numpy()),
                    speed_m_s=("condition", c.speed_m_s.to_numpy(float))))


def data(c, rng, true_ln_change, cv=0.08, n=5, bed_effect=0.0):
    """The diagnosis's table: the simulation (mean and standard error over BEDS beds of the
    campaign, each bed with its own error of every condition, of sd ``bed_effect``, beside the
    scatter of each run) and measurements of the truth on other beds, replicates with gamma
    noise."""
    ln_s = np.log(base_draught(c))
    ln_sim = ln_s[:, None] + 0.03 * rng.standard_normal((len(c), BEDS))
    if bed_effect:
        ln_sim = ln_sim + bed_effect * rng.standard_normal(BEDS)
    sim = np.exp(ln_sim)
    truth = np.exp(ln_s + true_ln_change + 0.03 * rng.standard_normal(len(c)))
    shape = 1.0 / cv**2
    reps = rng.gamma(shape, truth[:, None] / shape, size=(len(c), n))
    out = c.copy()
    out["simulated_N"] = sim.mean(axis=1)
    out["simulated_se_N"] = sim.std(axis=1, ddof=1) / math.sqrt(BEDS)
    out["measured_N"] = reps.mean(axis=1)
    out["measured_std_N"] = reps.std(axis=1, ddof=1)
    out["measured_n"] = n
    out["simulated_common_var"] = common_bed_variance(np.log(sim))
    return out


# hidden values over the physical range, between the signature points and beyond them, never
# on a point, and inside the trust range (the points widened by one step): beyond it the
# answer is a bound, which test_a_value_beyond_the_trust_range_is_flagged_as_a_bound checks;
# (low, high) of the draw
HIDDEN = dict(contact_stiffness=(3.2e5, 3.8e5), friction_angle=(34.0, 39.0),
              soil_metal_friction=(16.0, 22.0), tool_adhesion=(3000.0, 7000.0),
              bond_strength=(1.6, 2.6), contact_damping=(0.2, 0.35))
TRIALS = 5


def _trial(name, seed):
    rng = np.random.default_rng(seed)
    c = conditions()
    value = rng.uniform(*HIDDEN[name])
    ev = evidence(data(c, rng, ln_change(name, value, c)), signatures(c, rng))
    return value, ev


@pytest.fixture(scope="module")
def confusion():
    table = {name: [] for name in HIDDEN}
    for k, name in enumerate(HIDDEN):
        for t in range(TRIALS):
            table[name].append(_trial(name, 1000 * k + t))
    return table


def _named(ev, name):
    """The hidden mechanism ranks first, or its indistinguishable rival ranks first with it."""
    return ev.best.name == name or name in [d["rival"] for d in ev.indistinct]


def test_the_hidden_mechanism_ranks_first_in_4_of_5(confusion):
    diagonal = {name: sum(ev.best.name == name for _, ev in trials)
                for name, trials in confusion.items()}
    named = {name: sum(_named(ev, name) for _, ev in trials)
             for name, trials in confusion.items()}
    assert all(n >= 4 for n in named.values()), (diagonal, named)
    assert sum(diagonal.values()) >= 0.8 * len(HIDDEN) * TRIALS, diagonal


def test_the_hidden_value_is_recovered_inside_its_trust_range(confusion):
    for name, trials in confusion.items():
        for value, ev in trials:
            h = next(h for h in ev.hypotheses if h.name == name)
            e = h.estimates[name]
            assert not e["at_bound"], (name, value, e)
            assert abs(e["value"] - value) <= 0.25 * abs(value), (name, value, e)
            assert e["low"] < e["value"] < e["high"]


def test_the_parameters_are_the_mechanisms_key_paths(confusion):
    _, ev = confusion["tool_adhesion"][0]
    causes = ev.causes()
    assert [c["posterior"] for c in causes] == sorted((c["posterior"] for c in causes),
                                                      reverse=True)
    assert math.isclose(sum(c["posterior"] for c in causes), 1.0, rel_tol=1e-9)
    adhesion = next(c for c in causes if c["mechanism"] == "tool_adhesion")
    assert adhesion["parameters"] == ["base.tool_material.adhesion_normal",
                                      "base.tool_material.adhesion_shear"]
    assert next(c for c in causes if c["mechanism"] == NONE)["parameters"] == []
    assert "tool_adhesion" in explain_evidence(ev)


def test_an_error_of_the_medium_sweep_alone_is_none_of_these():
    hits = 0
    for seed in range(TRIALS):
        rng = np.random.default_rng(50 + seed)
        c = conditions()
        size = rng.uniform(0.15, 0.35) * rng.choice([-1.0, 1.0])
        ev = evidence(data(c, rng, np.where(c.tool == "medium", size, 0.0)), signatures(c, rng))
        hits += ev.best.name == NONE
    assert hits >= 4


def test_no_error_is_no_discrepancy():
    hits = 0
    for seed in range(TRIALS):
        rng = np.random.default_rng(70 + seed)
        c = conditions()
        ev = evidence(data(c, rng, np.zeros(len(c))), signatures(c, rng))
        hits += ev.best.name == NO_ERROR
    assert hits >= 4


def test_a_value_beyond_the_trust_range_is_flagged_as_a_bound():
    rng = np.random.default_rng(7)
    c = conditions()
    # the truth sits far beyond the signature points (friction 44 deg, points 25-35)
    ev = evidence(data(c, rng, ln_change("friction_angle", 44.9, c)), signatures(c, rng))
    e = next(h for h in ev.hypotheses if h.name == "friction_angle").estimates["friction_angle"]
    assert e["at_bound"] and e["value"] <= e["trust_range"][1]


def test_a_condition_without_a_signature_is_refused():
    rng = np.random.default_rng(3)
    c = conditions()
    sig = signatures(c, rng).isel(condition=slice(1, None))
    with pytest.raises(ValueError, match="no signature of the conditions"):
        evidence(data(c, rng, np.zeros(len(c))), sig)


def test_the_rank_one_density_is_the_multivariate_normal():
    rng = np.random.default_rng(11)
    r, var = rng.normal(0, 0.1, (3, 18)), rng.uniform(0.002, 0.01, (3, 18))
    for common in (0.0, 0.004):
        dense = [multivariate_normal(np.zeros(18), np.diag(v) + common).logpdf(x)
                 for x, v in zip(r, var)]
        assert np.allclose(_gauss(r, var, common), dense, rtol=1e-12, atol=1e-9)


def test_the_common_bed_variance_is_that_of_the_beds_shared_error():
    """Two-way data ln S_ib = mu_i + a_b + e_ib (a_b sd 0.1 over 3 beds, e sd 0.07, 18
    conditions with their own levels): the estimate of var(a) / K is unbiased within the
    sampling error of 4000 draws, and 0 on average within it without a bed effect."""
    rng = np.random.default_rng(12)

    def draw(sd_bed):
        return [common_bed_variance(rng.normal(0, sd_bed, 3) + rng.normal(0, 0.07, (18, 3))
                                    + rng.normal(0, 1.0, (18, 1))) for _ in range(4000)]

    shared = np.array(draw(0.1))
    assert abs(shared.mean() - 0.01 / 3) < 3 * shared.std() / np.sqrt(len(shared)) + 2e-4
    assert np.mean(draw(0.0)) < 2e-4
    assert common_bed_variance(np.zeros((1, 3))) == 0.0 == common_bed_variance(np.ones((5, 1)))


def test_a_common_error_of_the_simulated_beds_is_no_discrepancy():
    """The simulation's beds each err alike on every condition (sd 0.12, as the smoke beds'
    +0.03, +0.09, -0.12 on all 18 conditions) and nothing else is wrong: with the variance the
    conditions share, the evidence reads the level as the beds' and ranks no discrepancy first
    in 3 of 4 trials, and in at least 3 more than when it weighs the conditions as
    independent (then it takes the beds' common error for a cause)."""
    first, independent, trials = 0, 0, 4 * TRIALS
    for seed in range(trials):
        rng = np.random.default_rng(90 + seed)
        c = conditions()
        d = data(c, rng, np.zeros(len(c)), bed_effect=0.12)
        sig = signatures(c, rng)
        first += evidence(d, sig).best.name == NO_ERROR
        independent += evidence(d.drop(columns="simulated_common_var"), sig).best.name == NO_ERROR
    assert first >= 0.75 * trials and first >= independent + 3, (first, independent)


def test_a_mechanism_alike_the_best_is_reported_as_not_told_apart_whatever_the_odds():
    """A twin of the soil's friction (bed_density here, its signature the friction's shape of
    the draught over the conditions times a factor of its value) can only be told from it by
    how far each reaches inside its trust range: the evidence says the design cannot tell
    the two apart, with their correlation, whichever ranks first."""
    rng = np.random.default_rng(7)
    c = conditions()
    shape = ln_change("friction_angle", 36.0, c)
    mech = MECHANISMS["bed_density"]
    values, centre = signature_points(mech, 30.0)
    twin = [np.log(base_draught(c))[:, None] + (0.1 * (30.0 - x) * shape)[:, None]
            + 0.005 * rng.standard_normal((len(c), BEDS)) for x in values]
    sig = signatures(c, rng, ("friction_angle",))
    both = as_signatures(
        c, ["friction_angle", "bed_density"],
        [sig.ln_draught.values[0], np.array(twin)],
        [sig.u.values[0], [mech.to_unit(x) for x in values]], [int(sig.centre[0]), centre])
    ev = evidence(data(c, rng, ln_change("friction_angle", 37.0, c)), both)
    assert {ev.best.name} < {"friction_angle", "bed_density"}
    rival = ({"friction_angle", "bed_density"} - {ev.best.name}).pop()
    told = [d for d in ev.indistinct if d["rival"] == rival]
    assert told and abs(told[0]["alike_correlation"]) > 0.95
    assert "alike signatures" in explain_evidence(ev)
