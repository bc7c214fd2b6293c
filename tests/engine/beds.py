"""Small granular scenes shared by the engine tests."""
import math

import numpy as np

from soilbin.engine import Material, SceneBuilder
from soilbin.engine.packing import add_clumps_for_spheres, default_templates, sphere_cloud

SOFT_YOUNG = 1e5  # Pa: a soft material, so that a few thousand steps compact a heap


def soft_clump_box(hi, seed, density, n=300, r=0.004):
    """``n`` clumps (pairs, triangles, tetrahedra 0.2 : 0.5 : 0.3) replacing spheres of radius
    0.7 r .. r [m] placed without overlap in an open box from the origin to ``hi`` (3,) [m],
    soft frictional material (E = 1e5 Pa, ks/kn 0.3, 30 deg) of ``density`` [kg/m3].

    Returns ``(scene, rng)``: the generator after building, for further draws.
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.zeros(3), np.asarray(hi, float)
    centers, radii = sphere_cloud(n, 0.7 * r, r, lo, hi, rng)
    b = SceneBuilder()
    m = b.add_material(Material(SOFT_YOUNG, 0.3, math.radians(30), density))
    b.add_box(lo, hi, m)
    add_clumps_for_spheres(b, centers, radii, m, density, default_templates(), (0.2, 0.5, 0.3),
                           rng)
    return b.build(), rng
