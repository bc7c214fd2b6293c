"""Parametric sweep (duckfoot) tools as triangle meshes.

Tool frame (SI, metres): ``x`` is the direction of travel, ``y`` lateral, ``z`` up; the nose
of the blade (the foremost point of the cutting edge) is at the origin and the whole cutting
edge lies in ``z = 0``, the lowest plane of the tool.

Blade: two wings whose straight cutting edges run from the nose backwards and outwards at the
wing angle ``alpha`` to the direction of travel, ending at ``y = +-W/2`` (so the working
width is exactly ``W``). Each wing is a flat plate of chord ``c`` (measured on the plate,
perpendicular to its cutting edge) that rises from the edge at the rake angle ``beta``
(measured in the vertical plane perpendicular to the edge). The wings are clipped at the
centre plane ``y = 0``, where they meet in a ridge. Shank: a rectangular bar of thickness
``t`` (along y) and length ``l`` (along x) just behind the rear end of the ridge, from half
the ridge's height up to ``height``.

Defaults (small / medium / large): the study gives only the widths (100, 230 and 300 mm,
Gürsoy et al. 2017 sweeps); wing angle 35 deg (a 70 deg included angle, typical of duckfoot
sweeps), rake 20 deg, chords 35 / 60 / 70 mm growing with the width as in commercial
sweeps, and a rigid tine 25 mm x 50 mm. Replace them with the scanned STL geometry when it is
available.
"""
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SweepGeometry:
    """Sweep parameters (SI: m, rad)."""

    width: float
    wing_angle: float = math.radians(35.0)
    rake_angle: float = math.radians(20.0)
    chord: float = 0.06
    shank_thickness: float = 0.025
    shank_length: float = 0.05
    height: float = 0.45

    def __post_init__(self):
        def need(ok, name, allowed):
            if not ok:
                raise ValueError(f"SweepGeometry.{name} must be {allowed}, "
                                 f"got {getattr(self, name)!r}")

        need(self.width > 0, "width", "> 0 m")
        need(0 < self.wing_angle < math.pi / 2, "wing_angle", "in (0, pi/2) rad")
        need(0 <= self.rake_angle < math.pi / 2, "rake_angle", "in [0, pi/2) rad")
        need(self.chord > 0, "chord", "> 0 m")
        need(self.shank_thickness > 0, "shank_thickness", "> 0 m")
        need(self.shank_length > 0, "shank_length", "> 0 m")
        # the wing must reach the centre plane behind the nose
        need(self.chord * math.cos(self.rake_angle) * math.cos(self.wing_angle)
             < self.width / 2, "chord", "shorter than the wing (c cos(beta) cos(alpha) < W/2)")
        need(self.height > self.chord * math.sin(self.rake_angle), "height",
             "above the blade's trailing edge")


SWEEPS = {
    "small": SweepGeometry(width=0.100, chord=0.035),
    "medium": SweepGeometry(width=0.230, chord=0.060),
    "large": SweepGeometry(width=0.300, chord=0.070),
}


def _box(lo, hi):
    """Vertices (8, 3) and outward triangles (12, 3) of an axis-aligned box."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    t = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return v, t


def wing_points(g: SweepGeometry, side=1.0):
    """Corners (4, 3) of one wing: nose, wing tip, trailing tip, trailing point on y = 0."""
    a, b, c = g.wing_angle, g.rake_angle, g.chord
    edge_len = g.width / (2.0 * math.sin(a))
    nose = np.zeros(3)
    tip = np.array([-edge_len * math.cos(a), side * edge_len * math.sin(a), 0.0])
    # rising direction: horizontal normal to the edge, pointing back and inwards, tilted up
    back = np.array([-math.sin(a), -side * math.cos(a), 0.0])
    rise = math.cos(b) * back + np.array([0.0, 0.0, math.sin(b)])
    trail_tip = tip + c * rise
    # trailing edge from trail_tip towards nose + c*rise, cut at y = 0
    trail_nose = nose + c * rise
    s = trail_tip[1] / (trail_tip[1] - trail_nose[1])
    ridge_end = trail_tip + s * (trail_nose - trail_tip)
    return np.array([nose, tip, trail_tip, ridge_end])


def sweep_mesh(g: SweepGeometry):
    """Vertices (nv, 3) [m] and triangles (nt, 3) of the sweep and its shank (tool frame)."""
    verts = []
    tris = []
    for side in (1.0, -1.0):
        p = wing_points(g, side)
        base = len(verts)
        verts.extend(p)
        tris.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]])
    ridge_end = wing_points(g, 1.0)[3]
    # the shank rises from the rear end of the ridge, entirely behind it, to above the soil
    x_back = ridge_end[0]
    z_base = ridge_end[2] * 0.5
    bv, bt = _box((x_back - g.shank_length, -g.shank_thickness / 2, z_base),
                  (x_back, g.shank_thickness / 2, g.height))
    tris.extend((bt + len(verts)).tolist())
    verts.extend(bv)
    vertices, triangles = np.array(verts, float), np.array(tris, np.int64)
    return merge_vertices(vertices, triangles)


def merge_vertices(vertices, triangles, tol=1e-12):
    """Merge vertices closer than ``tol`` [m] so that shared edges are shared in the mesh."""
    key = np.round(np.asarray(vertices, float) / tol).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return np.asarray(vertices, float)[first], inverse.reshape(-1)[np.asarray(triangles)]
