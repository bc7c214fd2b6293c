"""The heap-slope fit of the angle of repose on synthetic cones of known angle."""
import math

import numpy as np
import pytest

from soilbin.workflow.scenario.repose import cylinder_mesh, heap_slope, surface_columns

RADIUS = 0.015  # m, of the synthetic spheres (the model's member radii are 11-19 mm)


def _cone(angle_deg, height, n, rng, centre=(0.4, 0.4)):
    """``n`` sphere centres uniformly inside a cone of slope ``angle_deg`` and ``height``
    [m] standing on z = 0 (their tops at most the cone's surface), with their tops."""
    base = height / math.tan(math.radians(angle_deg))
    r = base * np.sqrt(rng.uniform(0, 1, 4 * n))
    theta = rng.uniform(0, 2 * math.pi, 4 * n)
    top = rng.uniform(0, height, 4 * n)
    inside = top <= height - r * math.tan(math.radians(angle_deg))
    r, theta, top = r[inside][:n], theta[inside][:n], top[inside][:n]
    return centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta), top


@pytest.mark.parametrize("angle", [24.0, 32.0, 40.0])
def test_the_slope_of_a_synthetic_cone_is_found_within_its_standard_error(angle):
    """A cone as tall as the model's heaps (about 0.25 m), densely filled: the fitted angle
    within 2 standard errors of the truth and within 1.5 deg (the column tops sit a part of
    a column below the surface all along the flank, which shifts the line, not its slope)."""
    x, y, top = _cone(angle, 0.25, 20000, np.random.default_rng(int(angle)))
    fit = heap_slope(x, y, top, (0.4, 0.4), cell=2 * RADIUS, sectors=8)
    assert abs(fit["angle_deg"] - angle) < 2 * fit["angle_se_deg"] + 0.2
    assert abs(fit["angle_deg"] - angle) < 1.5
    assert abs(fit["pooled_deg"] - angle) < 1.5
    assert 0 < fit["angle_se_deg"] < 1.5
    assert fit["height"] == pytest.approx(0.25, abs=2 * RADIUS)


def test_a_lopsided_heap_shows_in_the_sector_scatter():
    """Two half-cones of 28 and 36 deg: the mean of the sectors lies between them and its
    standard error holds the difference (the sectors disagree), unlike a perfect cone's."""
    rng = np.random.default_rng(5)
    x1, y1, t1 = _cone(28.0, 0.25, 20000, rng)
    x2, y2, t2 = _cone(36.0, 0.25, 20000, rng)
    x, y, top = np.concatenate([x1[x1 < 0.4], x2[x2 >= 0.4]]), np.concatenate(
        [y1[x1 < 0.4], y2[x2 >= 0.4]]), np.concatenate([t1[x1 < 0.4], t2[x2 >= 0.4]])
    fit = heap_slope(x, y, top, (0.4, 0.4), cell=2 * RADIUS, sectors=8)
    assert 29.0 < fit["angle_deg"] < 35.0
    assert fit["angle_se_deg"] > 1.0


def test_surface_columns_keep_the_highest_top_of_each_column():
    cx, cy, h = surface_columns([0.01, 0.02, 0.05], [0.01, 0.015, 0.01], [0.3, 0.5, 0.2], 0.04)
    assert sorted(zip(cx, cy, h)) == [(0.02, 0.02, 0.5), (0.06, 0.02, 0.2)]


def test_a_flat_layer_has_no_flank_to_fit():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 0.5, (2, 500))
    with pytest.raises(ValueError, match="too few surface columns"):
        heap_slope(x, y, np.full(500, 0.03), (0.25, 0.25), cell=0.03, sectors=8)


def test_the_cylinder_faces_lie_at_its_radius():
    vertices, triangles = cylinder_mesh(0.2, 0.5, sides=12)
    centres = vertices[triangles].mean(axis=1)
    mid_faces = vertices[triangles[:, :2]].mean(axis=1)  # the bottom edge's midpoint
    assert np.hypot(mid_faces[::1, 0], mid_faces[::1, 1])[:12] == pytest.approx(0.2, rel=1e-12)
    assert centres[:, 2].min() > 0 and centres[:, 2].max() < 0.5
