"""The analytic draught baseline: N-factors, wedge minimisation, 2-D limit, D497, magnitudes."""
import math
import time

import numpy as np
import pytest

from soilbin.workflow.analysis import analytic as an
from soilbin.workflow.analysis.analytic import (
    DEFAULT_RAKE,
    DRY_SAND,
    WET_SAND,
    AnalyticSoil,
    G,
    asabe_d497_draught,
    beta_max,
    crescent_angle,
    mckyes_ali,
    n_a,
    n_c,
    n_ca,
    n_gamma,
    n_q,
    predict_draught,
    reece_2d,
    rupture_distance,
)
from soilbin.workflow.scenario.sweep import SweepGeometry

deg = math.radians
SQ3 = math.sqrt(3.0)


def test_n_factors_hand_computed_2d_and_3d():
    # alpha = 30, beta = 45, phi = 30, delta = 0 deg: cot 30 = sqrt3, cot 45 = 1,
    # cot(beta + phi) = cot 75 = 2 - sqrt3, so the common denominator is
    # D = cos 30 + sin 30 cot 75 = sqrt3/2 + (2 - sqrt3)/2 = 1 exactly.
    a, b, phi, dl = deg(30), deg(45), deg(30), 0.0
    assert n_gamma(a, b, phi, dl) == pytest.approx((SQ3 + 1) / 2, rel=1e-12)
    assert n_q(a, b, phi, dl) == pytest.approx(SQ3 + 1, rel=1e-12)
    assert n_c(a, b, phi, dl) == pytest.approx(1 + (2 - SQ3), rel=1e-12)  # 1 + cot45 cot75
    assert n_ca(a, b, phi, dl) == pytest.approx(1 - SQ3 * (2 - SQ3), rel=1e-12)  # = 4 - 2 sqrt3
    # N_a = (tan45 + cot75) / (D (1 + tan45 cot30)) = (3 - sqrt3) / (1 + sqrt3) = 2 sqrt3 - 3
    assert n_a(a, b, phi, dl) == pytest.approx(2 * SQ3 - 3, rel=1e-12)
    # geometry at d = 0.2 m: r = 0.2 (sqrt3 + 1) = 0.54641 m; cos rho' = sqrt3 / (sqrt3 + 1)
    assert rupture_distance(0.2, a, b) == pytest.approx(0.2 * (SQ3 + 1), rel=1e-12)
    assert crescent_angle(a, b) == pytest.approx(math.acos(SQ3 / (SQ3 + 1)), rel=1e-12)
    # 3-D with d/w = 1/2: r/w = (sqrt3 + 1)/2 and sin rho' = sqrt(1 + 2 sqrt3)/(sqrt3 + 1),
    # so (r/w) sin rho' = sqrt(1 + 2 sqrt3)/2 = 1.056421
    s = math.sqrt(1 + 2 * SQ3) / 2
    assert n_gamma(a, b, phi, dl, 0.5) == pytest.approx((SQ3 + 1) / 2 * (1 + 2 / 3 * s),
                                                        rel=1e-12)  # 2.328091
    assert n_c(a, b, phi, dl, 0.5) == pytest.approx((3 - SQ3) * (1 + s), rel=1e-12)  # 2.607437
    assert n_q(a, b, phi, dl, 0.5) == pytest.approx((SQ3 + 1) * (1 + s), rel=1e-12)  # 5.618246
    assert (SQ3 + 1) / 2 * (1 + 2 / 3 * s) == pytest.approx(2.328091, abs=1e-6)


def test_closed_forms_for_a_vertical_smooth_wall():
    # alpha = 90, delta = 0: D = cot(beta + phi); phi = 0 gives N_gamma = 1/2, N_q = 1,
    # N_c = (1 + cot^2 beta) / cot beta = 2 / sin(2 beta), N_ca = tan beta, N_a = 1 / cos^2 beta
    a, b = deg(90), deg(40)
    assert n_gamma(a, b, 0.0, 0.0) == pytest.approx(0.5, rel=1e-12)
    assert n_q(a, b, 0.0, 0.0) == pytest.approx(1.0, rel=1e-12)
    assert n_c(a, b, 0.0, 0.0) == pytest.approx(2 / math.sin(2 * b), rel=1e-12)
    assert n_ca(a, b, 0.0, 0.0) == pytest.approx(math.tan(b), rel=1e-12)
    assert n_a(a, b, 0.0, 0.0) == pytest.approx(1 / math.cos(b) ** 2, rel=1e-12)
    # crescents of a vertical tool sweep a half circle (rho' = 90 deg) of radius r = d cot beta
    assert crescent_angle(a, b) == pytest.approx(math.pi / 2, rel=1e-12)


def test_2d_rankine_passive_force_of_a_smooth_vertical_wall():
    # Rankine: phi = 30 deg gives Kp = tan^2(60) = 3, failure plane at 45 - phi/2 = 30 deg,
    # H = w (Kp gamma d^2 / 2 + 2 sqrt(Kp) c d + Kp q d), V = 0 (alpha + delta = 90 deg).
    # gamma = 16000 N/m3, c = 2000 Pa, q = 1000 Pa, d = 0.2 m, w = 1 m:
    # H = 1.5*16000*0.04 + 2*sqrt3*2000*0.2 + 3*1000*0.2 = 960 + 1385.64 + 600 = 2945.64 N
    sol = reece_2d(1.0, 0.2, deg(90), 16000.0, 2000.0, deg(30), 0.0, q=1000.0)
    assert sol.beta == pytest.approx(deg(30), abs=1e-6)
    assert sol.draught == pytest.approx(960 + 4 * SQ3 * 200 + 600, rel=1e-9)
    assert sol.draught == pytest.approx(2945.64, abs=0.01)
    assert sol.vertical == pytest.approx(0.0, abs=1e-9)
    assert sol.rupture_distance == pytest.approx(0.2 * SQ3, rel=1e-6)  # d cot 30


def test_3d_closed_forms_for_a_vertical_wall_in_purely_cohesive_soil():
    # alpha = 90, phi = delta = 0, gamma = 0: r = d cot beta, rho' = 90 deg, so with
    # t = tan beta and k = d/w: H / (c d w) = (t + 1/t)(1 + k/t) = t + k + 1/t + k/t^2.
    c, d, w = 5000.0, 0.15, 0.15  # k = 1
    # at beta = 30 deg (t = 1/sqrt3): 1/sqrt3 + sqrt3 + 1 + 3 = 6.309401
    fixed = mckyes_ali(w, d, deg(90), 0.0, c, 0.0, 0.0, beta=deg(30))
    assert fixed.draught == pytest.approx((1 / SQ3 + SQ3 + 4) * c * d * w, rel=1e-12)
    # Unbounded, the minimum would lie at t^3 - t - 2k = 0 (t = 1.5214, beta = 56.7 deg),
    # steeper than the Rankine limit pi/4 + phi/2 = 45 deg; H falls up to it, so the solution
    # is beta = 45 deg (t = 1): H = (2 + 2k) c d w = 4 c d w; in 2-D (k = 0) 2 c d w.
    t = max(r.real for r in np.roots([1.0, 0.0, -1.0, -2.0]) if abs(r.imag) < 1e-12)
    assert math.degrees(math.atan(t)) > 45.0
    sol = mckyes_ali(w, d, deg(90), 0.0, c, 0.0, 0.0)
    assert sol.beta == pytest.approx(math.pi / 4, abs=1e-9)
    assert sol.draught == pytest.approx(4 * c * d * w, rel=1e-9)
    assert reece_2d(w, d, deg(90), 0.0, c, 0.0, 0.0).draught == pytest.approx(2 * c * d * w,
                                                                            rel=1e-9)


def test_adhesion_enters_draught_and_vertical_force_explicitly():
    # alpha = 90 deg, phi = delta = 0, gamma = c = 0, beta = 30 deg: P = w d ca N_ca = w d ca
    # tan 30; H = P sin 90 + ca w d cot 90 = P; V = P cos 90 - ca w d = -ca w d (adhesion lifts)
    ca, d, w = 1000.0, 0.1, 0.5
    sol = reece_2d(w, d, deg(90), 0.0, 0.0, 0.0, 0.0, ca=ca, beta=deg(30))
    assert sol.force == pytest.approx(w * d * ca / SQ3, rel=1e-12)
    assert sol.draught == pytest.approx(w * d * ca / SQ3, rel=1e-9)
    assert sol.vertical == pytest.approx(-ca * w * d, rel=1e-9)


def test_3d_reduces_to_the_2d_limit_for_a_very_wide_tool():
    cases = [
        dict(alpha=deg(20), gamma=1550 * G, c=0.0, phi=deg(35), delta=deg(22), speed=1.0),
        dict(alpha=deg(30), gamma=1600 * G, c=3000.0, phi=deg(33), delta=deg(22), ca=500.0,
             q=200.0, speed=2.0),
        dict(alpha=deg(90), gamma=16000.0, c=2000.0, phi=deg(30), delta=0.0),
    ]
    for kw in cases:
        wide = mckyes_ali(1e6, 0.15, **kw)
        flat = reece_2d(1.0, 0.15, **kw)
        assert wide.draught / 1e6 == pytest.approx(flat.draught, rel=1e-5)
        assert wide.vertical / 1e6 == pytest.approx(flat.vertical, rel=1e-5)
        assert wide.beta == pytest.approx(flat.beta, abs=1e-3)
        # per unit width the crescents only add resistance, less so the wider the tool
        per_width = [mckyes_ali(w, 0.15, **kw).draught / w for w in (0.1, 0.3, 1.0, 10.0)]
        assert all(x > y for x, y in zip(per_width, per_width[1:]))
        assert per_width[-1] > flat.draught
    # and the N-factors with d/w = 0 are the 2-D ones: alpha = beta = 45 deg, phi = delta = 0,
    # D = cos45 + sin45 cot45 = sqrt2, N_gamma = (1 + 1)/(2 sqrt2) = 1/sqrt2
    assert n_gamma(deg(45), deg(45), 0.0, 0.0, 0.0) == pytest.approx(1 / math.sqrt(2), rel=1e-12)


def _draught_on_grid(betas, width, depth, alpha, gamma, c, phi, delta, ca=0.0, q=0.0, speed=0.0,
                     three_d=True):
    k = depth / width if three_d else 0.0
    p = width * depth * (gamma * depth * n_gamma(alpha, betas, phi, delta, k)
                         + c * n_c(alpha, betas, phi, delta, k)
                         + ca * n_ca(alpha, betas, phi, delta)
                         + q * n_q(alpha, betas, phi, delta, k)
                         + gamma / G * speed ** 2 * n_a(alpha, betas, phi, delta))
    return p * math.sin(alpha + delta) + ca * depth * width / math.tan(alpha)


@pytest.mark.parametrize("kw", [
    dict(width=0.23, depth=0.15, alpha=DEFAULT_RAKE, gamma=DRY_SAND.gamma, c=0.0,
         phi=DRY_SAND.phi, delta=DRY_SAND.delta, speed=2.0),
    dict(width=0.30, depth=0.15, alpha=DEFAULT_RAKE, gamma=DRY_SAND.gamma, c=0.0,
         phi=DRY_SAND.phi, delta=DRY_SAND.delta, speed=0.5),
    dict(width=0.23, depth=0.15, alpha=deg(20), gamma=1550 * G, c=0.0, phi=deg(35),
         delta=deg(22), speed=1.0),
    dict(width=0.10, depth=0.15, alpha=deg(30), gamma=1600 * G, c=3000.0, phi=deg(33),
         delta=deg(22), ca=2000.0, q=500.0, speed=1.5),
    dict(width=0.23, depth=0.15, alpha=DEFAULT_RAKE, gamma=WET_SAND.gamma, c=WET_SAND.c,
         phi=WET_SAND.phi, delta=WET_SAND.delta, speed=1.0),
    dict(width=0.05, depth=0.20, alpha=deg(90), gamma=15000.0, c=1000.0, phi=deg(40),
         delta=deg(25), speed=2.0),
])
@pytest.mark.parametrize("three_d", [True, False])
def test_minimiser_finds_the_brute_force_minimum(kw, three_d):
    sol = (mckyes_ali if three_d else reece_2d)(**kw)
    betas = np.linspace(1e-3, beta_max(kw["alpha"], kw["phi"], kw["delta"]), 200001)
    h = _draught_on_grid(betas, **kw, three_d=three_d)
    i = int(np.argmin(h))
    assert sol.draught <= h[i] * (1 + 1e-9)
    assert sol.draught >= h[i] * (1 - 1e-6)
    assert sol.beta == pytest.approx(betas[i], abs=2e-3)
    assert sol.rupture_distance == pytest.approx(rupture_distance(kw["depth"], kw["alpha"],
                                                                  sol.beta), rel=1e-12)


def test_failure_plane_bound_and_the_narrow_tool_artefact_it_removes():
    s = DRY_SAND
    args = (0.15, DEFAULT_RAKE, s.gamma, 0.0, s.phi, s.delta)
    # bound: Rankine active angle pi/4 + phi/2 = 60 deg, or where the wedge stops closing
    assert beta_max(DEFAULT_RAKE, s.phi, s.delta) == pytest.approx(deg(60), rel=1e-12)
    assert beta_max(deg(90), deg(30), deg(22)) == pytest.approx(deg(180 - 142), abs=1e-5)
    # the 2-D optimum of the study's soils lies far below it (33-48 deg), so it does not act
    for soil in (DRY_SAND, WET_SAND):
        for v in (0.0, 2.0):
            flat = reece_2d(0.23, 0.15, DEFAULT_RAKE, soil.gamma, soil.c, soil.phi, soil.delta,
                            speed=v)
            assert flat.beta < deg(50)
    # 100 mm sweep (d/w = 1.5): H keeps falling towards beta = 90 deg, where the crescents
    # vanish and H drops to the 2-D force of the same plane; the bound stops at 60 deg
    h = [mckyes_ali(0.10, *args, speed=1.0, beta=deg(b)).draught for b in (50, 60, 70, 80, 89)]
    assert all(x > y for x, y in zip(h, h[1:]))
    steep = mckyes_ali(0.10, *args, speed=1.0, beta=math.pi / 2 - 1e-9)
    assert steep.draught == pytest.approx(
        reece_2d(0.10, *args, speed=1.0, beta=math.pi / 2 - 1e-9).draught, rel=1e-3)
    assert mckyes_ali(0.10, *args, speed=1.0).beta == pytest.approx(deg(60), abs=1e-9)


def test_draught_increases_with_depth_width_speed_and_cohesion():
    s = DRY_SAND
    base = dict(width=0.23, depth=0.15, alpha=DEFAULT_RAKE, gamma=s.gamma, c=0.0, phi=s.phi,
                delta=s.delta, speed=1.0)

    def series(name, values):
        return [mckyes_ali(**{**base, name: x}).draught for x in values]

    for name, values in [("depth", [0.05, 0.1, 0.15, 0.2, 0.3]),
                         ("width", [0.05, 0.1, 0.23, 0.3, 1.0]),
                         ("speed", [0.0, 0.5, 1.0, 2.0, 3.0]),
                         ("c", [0.0, 1e3, 3e3, 1e4])]:
        h = series(name, values)
        assert all(x < y for x, y in zip(h, h[1:])), (name, h)
    widths = predict_draught(np.array([0.1, 0.23, 0.3]), 1.0, 0.15, WET_SAND)
    assert np.all(np.diff(widths) > 0)


def test_inertial_term_is_quadratic_in_speed():
    # at fixed beta the speed adds rho v^2 d w N_a sin(alpha + delta); alpha = 30, beta = 45,
    # phi = 30, delta = 0 deg: N_a = 2 sqrt3 - 3 (see above), sin 30 = 1/2
    gamma, d, w = 15000.0, 0.15, 0.23
    kw = dict(alpha=deg(30), gamma=gamma, c=1000.0, phi=deg(30), delta=0.0, beta=deg(45))
    h0 = reece_2d(w, d, speed=0.0, **kw).draught
    for v in (0.5, 1.0, 2.0):
        extra = reece_2d(w, d, speed=v, **kw).draught - h0
        assert extra == pytest.approx(gamma / G * v ** 2 * d * w * (2 * SQ3 - 3) / 2, rel=1e-9)
    # minimised over beta the plane flattens a little with speed, so the increase is at most
    # quadratic (the minimum of functions affine in v^2 is concave in v^2) but close to it
    s = DRY_SAND
    h = [mckyes_ali(0.23, 0.15, DEFAULT_RAKE, s.gamma, 0.0, s.phi, s.delta, speed=v).draught
         for v in (0.0, 1.0, 2.0)]
    assert 3.5 < (h[2] - h[0]) / (h[1] - h[0]) <= 4.0 + 1e-9


def test_asabe_d497_sweep_plow_hand_computed():
    # F = 0.65 (coarse), S = 3.6 km/h, W = 0.23 m, T = 15 cm:
    # 0.65 * (390 + 19 * 3.6) * 0.23 * 15 = 0.65 * 458.4 * 3.45 = 1027.962 N (notes sec. 4.1)
    assert asabe_d497_draught(0.23, 1.0, 0.15) == pytest.approx(1027.962, rel=1e-9)
    # fine soil, 2 m/s = 7.2 km/h, 0.3 m, 15 cm: 1.0 * (390 + 136.8) * 0.3 * 15 = 2370.6 N
    assert asabe_d497_draught(0.3, 2.0, 0.15, texture="fine") == pytest.approx(2370.6, rel=1e-9)
    # medium, 0.5 m/s = 1.8 km/h, 0.1 m, 10 cm: 0.85 * (390 + 34.2) * 0.1 * 10 = 360.57 N
    assert asabe_d497_draught(0.1, 0.5, 0.10, texture="medium") == pytest.approx(360.57,
                                                                                 rel=1e-9)
    table = asabe_d497_draught(np.array([[0.1], [0.23], [0.3]]), np.array([0.5, 1.0, 2.0]), 0.15)
    assert table.shape == (3, 3)
    assert table[1, 1] == pytest.approx(1027.962, rel=1e-9)
    assert an.D497_TEXTURE_FACTORS["coarse"] == 0.65 and an.D497_SWEEP_PLOW_PRIMARY == (390, 19, 0)


def test_wedge_reproduces_the_literature_notes_table():
    # notes sec. 4.2 (McKyes-Ali + McKyes inertia, independent script), w = 0.23 m, d = 0.15 m
    dry = [mckyes_ali(0.23, 0.15, deg(20), 1550 * G, 0.0, deg(35), deg(22), speed=v).draught
           for v in (0.5, 1.0, 2.0)]
    assert dry == pytest.approx([236, 246, 288], abs=1.0)
    coh = [mckyes_ali(0.23, 0.15, deg(30), 1600 * G, c, deg(33), deg(22), speed=v).draught
           for c in (3e3, 8e3) for v in (0.5, 1.0, 2.0)]
    assert coh == pytest.approx([492, 514, 597, 949, 971, 1057], abs=1.0)
    # the 2-D wedge alone: 111 N static, 164 N at 2 m/s
    flat = [reece_2d(0.23, 0.15, deg(20), 1550 * G, 0.0, deg(35), deg(22), speed=v).draught
            for v in (0.0, 2.0)]
    assert flat == pytest.approx([111, 164], abs=1.0)


def test_study_sweep_magnitudes_fall_in_the_literature_brackets():
    # notes sec. 4.3 for a 230 mm sweep at 0.15 m: roughly 200-500 N dry, 500-1200 N moist,
    # +10-40 % from 0.5 to 2 m/s, V of similar size pulling down. "Roughly": the lower edges
    # are widened, to 180 N dry and, wet, to 400 N (the notes' own c = 3 kPa rows of sec. 4.2
    # start at 444 N; the wet default has c = 3 kPa and phi = 30 deg instead of 33 deg).
    speeds = [0.5, 1.0, 2.0]
    for soil, lo, hi in [(DRY_SAND, 180.0, 500.0), (WET_SAND, 400.0, 1200.0)]:
        h = predict_draught(0.23, np.array(speeds), 0.15, soil)
        assert np.all((h > lo) & (h < hi)), (soil, h)
        assert 1.10 <= h[-1] / h[0] <= 1.40
        for v, hv in zip(speeds, h):
            sol = mckyes_ali(0.23, 0.15, DEFAULT_RAKE, soil.gamma, soil.c, soil.phi, soil.delta,
                             speed=v)
            assert sol.draught == pytest.approx(hv, rel=1e-12)
            assert 0.5 < sol.vertical / sol.draught < 2.0  # downward, cot(42 deg) = 1.11
    assert predict_draught(0.23, 1.0, 0.15, WET_SAND) > predict_draught(0.23, 1.0, 0.15, DRY_SAND)


def test_default_soils_and_rake():
    assert DEFAULT_RAKE == SweepGeometry(width=0.23).rake_angle
    assert DRY_SAND.rho == 1424.12 and DRY_SAND.c == 0.0
    assert DRY_SAND.phi == pytest.approx(deg(30)) and DRY_SAND.delta == pytest.approx(deg(22))
    assert WET_SAND.rho == pytest.approx(1574.12) and WET_SAND.c == 3000.0
    assert DRY_SAND.gamma == pytest.approx(1424.12 * 9.81)


def test_predict_draught_broadcasts_and_is_fast():
    an._cached_draught.cache_clear()
    widths, speeds = np.array([0.1, 0.23, 0.3]), np.array([0.5, 1.0, 2.0])
    t0 = time.perf_counter()
    table = predict_draught(widths[:, None], speeds[None, :], 0.15, DRY_SAND)
    wet = predict_draught(widths[:, None], speeds[None, :], 0.15, WET_SAND)
    elapsed = time.perf_counter() - t0
    assert table.shape == wet.shape == (3, 3)
    assert elapsed < 18 * 0.02  # a few ms per condition, uncached
    assert isinstance(predict_draught(0.23, 1.0, 0.15, DRY_SAND), float)
    assert table[1, 2] == predict_draught(0.23, 2.0, 0.15, DRY_SAND)


@pytest.mark.parametrize("change, name", [
    (dict(width=-0.1), "width"), (dict(width=0.0), "width"), (dict(depth=-0.15), "depth"),
    (dict(phi=-0.1), "phi"), (dict(phi=math.pi / 2), "phi"), (dict(phi=2.0), "phi"),
    (dict(alpha=0.0), "alpha"), (dict(delta=-0.2), "delta"), (dict(c=-1.0), "c"),
    (dict(speed=-1.0), "speed"), (dict(gamma=-1.0), "gamma"), (dict(beta=1.7), "beta"),
])
def test_bad_wedge_input_names_the_argument(change, name):
    kw = dict(width=0.23, depth=0.15, alpha=deg(20), gamma=14000.0, c=0.0, phi=deg(30),
              delta=deg(22))
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        mckyes_ali(**{**kw, **change})
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        reece_2d(**{**kw, **change})


def test_bad_input_elsewhere_names_the_argument():
    with pytest.raises(ValueError, match="^width_m must be"):
        predict_draught(-0.23, 1.0, 0.15, DRY_SAND)
    with pytest.raises(ValueError, match="^depth_m must be"):
        predict_draught(0.23, 1.0, np.array([0.15, -0.1]), DRY_SAND)
    with pytest.raises(ValueError, match="^speed_m_s must be"):
        predict_draught(0.23, -1.0, 0.15, DRY_SAND)
    with pytest.raises(TypeError, match="soil"):
        predict_draught(0.23, 1.0, 0.15, "dry")
    with pytest.raises(ValueError, match=r"^AnalyticSoil\.phi must be"):
        AnalyticSoil(phi=deg(95))
    with pytest.raises(ValueError, match=r"^AnalyticSoil\.c must be"):
        AnalyticSoil(c=-5.0)
    with pytest.raises(ValueError, match="^width_m must be"):
        asabe_d497_draught(-0.1, 1.0, 0.15)
    with pytest.raises(ValueError, match="^texture must be"):
        asabe_d497_draught(0.1, 1.0, 0.15, texture="sandy")
    with pytest.raises(ValueError, match=r"^alpha \+ delta \+ phi must be"):
        mckyes_ali(0.23, 0.15, deg(90), 14000.0, 0.0, deg(89), deg(89))
