"""The soil-bin scenario: generation, clumps, sweeps, STL, placement, a short run."""
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from soilbin.engine import SceneBuilder
from soilbin.engine.mesh import distances_to_mesh
from soilbin.engine.packing import (
    add_clumps_for_spheres,
    default_templates,
    sphere_cloud,
    template_counts,
    unit_clump,
)
from soilbin.workflow.campaign.config import load_experiments, resolve_run
from soilbin.workflow.scenario.steady_window import stationarity
from soilbin.workflow.scenario.stl import read_stl, write_stl
from soilbin.workflow.scenario.sweep import SWEEPS, SweepGeometry, sweep_mesh, wing_points

from tiny import tiny_config

ROOT = Path(__file__).resolve().parents[2]


def test_cloud_has_no_overlaps_and_respects_radius_bounds():
    rng = np.random.default_rng(3)
    c, r = sphere_cloud(2000, 0.020, 0.024, (0, 0, 0), (0.8, 0.5, 0.45), rng)
    assert r.min() >= 0.020 and r.max() <= 0.024
    from scipy.spatial import cKDTree

    pairs = cKDTree(c).query_pairs(2 * 0.024)
    gaps = [np.linalg.norm(c[i] - c[j]) - r[i] - r[j] for i, j in pairs]
    assert min(gaps) > 0.0
    assert c[:, 0].min() - r.max() >= 0 and c[:, 0].max() + r.max() <= 0.8


@pytest.mark.parametrize("n", [1, 10, 11, 999, 20000])
def test_template_counts_sum_to_n(n):
    counts = template_counts(n, [0.05, 0.90, 0.05])
    assert counts.sum() == n
    assert np.all(np.abs(counts - n * np.array([0.05, 0.9, 0.05])) < 1)


def test_n10_with_paper_ratios_does_not_overshoot():
    # Yade rounds each count (1 + 9 + 1 = 11 > 10) and crashes; largest remainder gives 10
    assert template_counts(10, [0.05, 0.90, 0.05]).tolist() in ([1, 9, 0], [0, 9, 1], [0, 10, 0])


@pytest.mark.parametrize("template", default_templates(), ids=lambda t: t.name)
def test_clump_volume_equals_the_replaced_sphere(template):
    b = SceneBuilder()
    from soilbin.engine import Material

    m = b.add_material(Material(young=2e5, poisson=0.4, friction_angle=0.5, density=2600.0))
    rng = np.random.default_rng(0)
    radii = np.array([0.020, 0.022, 0.024])
    centers = np.array([[0.1, 0.1, 0.1], [0.3, 0.1, 0.1], [0.5, 0.1, 0.1]])
    add_clumps_for_spheres(b, centers, radii, m, 2600.0, [template], [1.0], rng)
    scene = b.build()
    sphere_mass = 2600.0 * 4 / 3 * math.pi * radii**3
    np.testing.assert_allclose(scene.bodies.mass, sphere_mass, rtol=1e-12)
    # the union volume of the scaled members equals the sphere volume within 0.5 %
    from soilbin.engine.massprops import clump_mass_properties

    for i in range(3):
        sl = slice(scene.bodies.first[i], scene.bodies.first[i] + scene.bodies.count[i])
        vol, com, _ = clump_mass_properties(scene.spheres.radius[sl], scene.spheres.pos[sl], 1.0)
        assert vol == pytest.approx(4 / 3 * math.pi * radii[i] ** 3, rel=5e-3)
        # centred on the sphere it replaces (to the column quadrature's 1e-4 r resolution)
        np.testing.assert_allclose(com, centers[i], atol=1e-4 * radii[i])


def test_member_radius_range_of_the_paper_particles():
    units = {t.name: unit_clump(t) for t in default_templates()}
    r_lo = min(u.radii.min() for u in units.values()) * (4 / 3 * math.pi) ** (1 / 3) * 0.020
    r_hi = max(u.radii.max() for u in units.values()) * (4 / 3 * math.pi) ** (1 / 3) * 0.024
    # documented range of our templates (the study's clumps gave 10.88-19.26 mm)
    assert 0.012 < r_lo < r_hi < 0.0195


@pytest.mark.parametrize("name", ["small", "medium", "large"])
def test_sweep_width_and_angles_match_parameters(name):
    g = SWEEPS[name]
    v, _ = sweep_mesh(g)
    assert v[:, 1].max() - v[:, 1].min() == pytest.approx(g.width, abs=1e-15)
    assert v[:, 2].min() == 0.0
    nose, tip, trail_tip, _ = wing_points(g, 1.0)
    edge = tip - nose
    assert math.atan2(edge[1], -edge[0]) == pytest.approx(g.wing_angle, abs=1e-12)
    rise = trail_tip - tip
    assert np.dot(rise, edge) == pytest.approx(0.0, abs=1e-15)  # chord normal to the edge
    assert np.linalg.norm(rise) == pytest.approx(g.chord, rel=1e-12)
    assert math.asin(rise[2] / np.linalg.norm(rise)) == pytest.approx(g.rake_angle, abs=1e-12)


def test_sweep_rejects_impossible_geometry():
    with pytest.raises(ValueError, match="wing_angle"):
        SweepGeometry(width=0.2, wing_angle=0.0)
    with pytest.raises(ValueError, match="chord"):
        SweepGeometry(width=0.05, chord=0.2)


@pytest.mark.parametrize("binary", [True, False])
def test_stl_write_then_read_returns_the_same_triangles(tmp_path, binary):
    v, t = sweep_mesh(SWEEPS["medium"])
    path = tmp_path / "tool.stl"
    write_stl(path, v, t, binary=binary)
    v2, t2 = read_stl(path)
    assert len(t2) == len(t)
    # STL stores float32: the triangles agree to float32 rounding
    np.testing.assert_allclose(v2[t2], v[t], atol=1e-7)
    v3, _ = read_stl(path, units="mm", shift=(1.0, 0, 0))
    np.testing.assert_allclose(v3.min(axis=0), v2.min(axis=0) * 1e-3 + [1.0, 0, 0], atol=1e-9)
    with pytest.raises(ValueError, match="units"):
        read_stl(path, units="furlong")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from soilbin.workflow.scenario.bed import settled_bed

    tmp = tmp_path_factory.mktemp("tiny")
    exp = load_experiments(tiny_config(tmp))
    spec = resolve_run(exp, "tiny", "medium", 2.0, "cohesion")
    scene, info = settled_bed(spec.base, tmp / "beds")
    return tmp, exp, spec, scene, info


def test_tool_placement_removes_overlaps_and_sets_the_depth(tiny_run):
    from soilbin.workflow.scenario.tool_pass import prepare_pass, tool_geometry

    _, _, spec, scene, info = tiny_run
    v, t = tool_geometry(spec.tool)
    placed, place = prepare_pass(scene, spec.base, spec.model, v, t, spec.speed)
    d = distances_to_mesh(placed.mesh, placed.spheres.pos)
    assert np.all(d >= placed.spheres.radius)
    assert place["removed_clumps"] > 0
    lowest = placed.mesh.origin[2] + placed.mesh.vertices[:, 2].min()
    assert lowest == pytest.approx(place["surface_height"] - spec.base.depth, abs=1e-12)
    assert place["surface_height"] == pytest.approx(info.surface_height, abs=1e-12)


def test_short_run_writes_a_file_whose_axes_match_its_claims(tiny_run):
    from soilbin.workflow.campaign.run import execute_run

    tmp, _, spec, _, _ = tiny_run
    path, _ = execute_run(spec, tmp / "results")
    with xr.open_dataset(path) as ds:
        a = ds.attrs
        assert a["run_complete"] == 1
        step = a["steps_per_sample"] * a["dt"]
        np.testing.assert_allclose(np.diff(ds.time.values), step, rtol=1e-9)
        np.testing.assert_allclose(np.diff(ds.travel.values), spec.speed * step, rtol=1e-9)
        assert ds.draught.attrs["units"] == "N"
        steady = ds.steady.values.astype(bool)
        assert a["draught_n"] == steady.sum() > 3
        assert a["draught_mean"] == pytest.approx(float(ds.draught.values[steady].mean()))
        assert a["draught_mean"] > 0
        assert ds.profile_after.shape == ds.profile_before.shape
        # the stationarity of the window is that of the file's own series
        window = stationarity([(ds.travel.values[steady], ds.draught.values[steady])])
        for key, value in window.items():
            assert a[key] == pytest.approx(value, rel=1e-12, nan_ok=True), key
        assert a["non_stationary"] in (0, 1)
        # overlaps pooled over the window's samples: ordered statistics, no fewer contacts
        # than samples, a maximum no smaller than any sample's 95th percentile
        for kind in ("soil", "tool"):
            p95 = ds[f"{kind}_overlap_p95"].values
            assert ds[f"{kind}_overlap_p95"].attrs["units"] == "1"
            assert 0 < a[f"overlap_{kind}_mean"] <= a[f"overlap_{kind}_p95"] <= a[
                f"overlap_{kind}_max"] < 1
            assert a[f"overlap_{kind}_n"] >= steady.sum()
            assert a[f"overlap_{kind}_max"] >= np.nanmax(p95[steady])


def test_run_file_records_the_energy_balance_of_the_pass(tiny_run):
    """The energy ledger of the pass is in the file: the tool's work goes into kinetic,
    potential and spring energy and the dissipated terms, and the recorded imbalance closes
    to within 5 %: -3.3 % measured at the preset's time step, -2.4 % at half of it (a part of
    order dt, and the -1 % of Yade's ratcheting-corrected shear kinematics, see
    tests/engine/test_energy.py)."""
    from soilbin.workflow.campaign.run import execute_run
    from soilbin.workflow.scenario.pass_energy import DISSIPATED, ENERGY_SERIES, energy_attribute

    tmp, _, spec, _, _ = tiny_run
    path, _ = execute_run(spec, tmp / "results")
    with xr.open_dataset(path) as ds:
        a = ds.attrs
        for name in ENERGY_SERIES:
            assert ds[name].attrs["units"] == "J"
            assert a[energy_attribute(name)] == pytest.approx(float(ds[name].values[-1]))
        work = ds.tool_work.values
        assert work[-1] > 0 and np.all(np.diff(work) > -1e-9 * work[-1])
        assert a["energy_dissipated"] == pytest.approx(
            sum(a[energy_attribute(k)] for k in DISSIPATED), rel=1e-12)
        assert a["energy_friction_dissipated"] > 0.3 * work[-1]
        assert a["energy_damping_dissipated"] == 0.0  # the pass is undamped
        travel = float(ds.travel.values[-1])
        assert a["dissipated_per_metre"] == pytest.approx(a["energy_dissipated"] / travel,
                                                          rel=1e-12)
        assert a["work_per_metre"] == pytest.approx(work[-1] / travel, rel=1e-12)
        assert abs(a["energy_imbalance"]) < 0.05
        assert a["work_per_metre"] == pytest.approx(a["draught_mean"], rel=0.5)  # run-in lower


def test_a_pass_with_an_adhesive_tool_and_walls_books_the_adhesion(tiny_run):
    """The tool (soil-metal friction 20 deg) and the walls adhere to the soil with 5 kPa:
    the pass bonds the soil's wall contacts and every new tool contact, the tool breaks
    its bonds as it goes, and the run file books their rupture apart from the soil's bonds;
    the energy still closes to within 5 %."""
    from soilbin.workflow.campaign.config import resolve_run
    from soilbin.workflow.campaign.run import execute_run

    tmp, exp, spec, _, _ = tiny_run
    keys = {f"base.{surface}.adhesion_{kind}": 5e3 for surface in ("walls", "tool_material")
            for kind in ("normal", "shear")}
    sticky = resolve_run(exp, "tiny", "medium", 2.0, "cohesion",
                         {**keys, "base.tool_material.friction_angle_deg": 20.0})
    path, _ = execute_run(sticky, tmp / "results")
    with xr.open_dataset(path) as ds:
        a = ds.attrs
        assert a["adhesions_formed"] > a["adhesions_broken"] > 0
        assert a["energy_adhesion_rupture"] > 0
        assert float(ds.adhesion_rupture_energy.values[-1]) == a["energy_adhesion_rupture"]
        assert a["bonds_broken"] > 0  # the soil's own bonds, counted apart
        assert abs(a["energy_imbalance"]) < 0.05
