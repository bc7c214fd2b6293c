"""Initial packings: a loose, overlap-free cloud of spheres and its replacement by clumps.

The cloud is a jittered cubic lattice: cell side ``a = 2 r_max (1 + gap)``, with ``r_max`` the
upper bound of the size distribution (:mod:`.sizes`); a sphere of radius ``r`` is displaced
at random by at most ``a/2 - r`` per axis, so it never leaves its cell and no two spheres
overlap, whatever the seed. Cells fill the box layer by layer from the floor;
the cloud grows upwards beyond the box top when it needs more room (it settles down).

Clump templates are made of equal spheres (relative radius 1):
    * ``pair``: two spheres 1.6 radii apart (centres at x = +-0.8);
    * ``triangle``: three spheres at the corners of an equilateral triangle of side 1.6;
    * ``tetrahedron``: four spheres at the corners of a regular tetrahedron of edge 1.6.
Each replaced sphere becomes a clump scaled so that the clump's true (union) volume equals
the sphere's, centred on the sphere's centre, with a random orientation.
"""
from dataclasses import dataclass

import numpy as np

from .massprops import clump_mass_properties, matrix_from_quaternion, principal_frame
from .sizes import UniformRadii
from .vec import qmul

_S = 1.6  # centre distance between touching-neighbour members, in member radii


@dataclass(frozen=True)
class ClumpTemplate:
    """A clump shape: member radii (m,) and centres (m, 3), in arbitrary (relative) units."""

    name: str
    radii: tuple
    centers: tuple

    def __post_init__(self):
        r = np.asarray(self.radii, float)
        c = np.asarray(self.centers, float).reshape(-1, 3)
        if len(r) < 1 or len(r) != len(c) or np.any(r <= 0):
            raise ValueError(f"clump template {self.name!r}: need >= 1 positive radius and one "
                             f"centre per radius")


def default_templates():
    """The pair, triangle and tetrahedron templates (see the module docstring)."""
    h = _S / 2.0
    tri_r = _S / np.sqrt(3.0)
    tet = _S / (2.0 * np.sqrt(2.0))
    return (
        ClumpTemplate("pair", (1.0, 1.0), ((-h, 0, 0), (h, 0, 0))),
        ClumpTemplate("triangle", (1.0, 1.0, 1.0), tuple(
            (tri_r * np.cos(a), tri_r * np.sin(a), 0.0)
            for a in (0.0, 2 * np.pi / 3, 4 * np.pi / 3))),
        ClumpTemplate("tetrahedron", (1.0,) * 4, (
            (tet, tet, tet), (tet, -tet, -tet), (-tet, tet, -tet), (-tet, -tet, tet))),
    )


SPHERE = ClumpTemplate("sphere", (1.0,), ((0.0, 0.0, 0.0),))


def sphere_cloud(n, r_min, r_max, lo, hi, rng, gap=0.05):
    """:func:`sized_cloud` of ``n`` spheres with radii uniform in ``[r_min, r_max]`` [m]."""
    return sized_cloud(n, UniformRadii(r_min, r_max), lo, hi, rng, gap)


def sized_cloud(n, sizes, lo, hi, rng, gap=0.05):
    """Centres (n, 3) [m] and radii (n,) [m] of ``n`` non-overlapping spheres.

    Radii are drawn from ``sizes`` (:mod:`.sizes`); the lattice cell is set by its upper
    bound and covers the footprint of the box ``lo``-``hi`` [m], rising from ``lo[2]`` as
    high as needed.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    a = 2.0 * sizes.upper * (1.0 + gap)
    nx = int((hi[0] - lo[0]) // a)
    ny = int((hi[1] - lo[1]) // a)
    if nx < 1 or ny < 1:
        raise ValueError(f"box footprint {hi[:2] - lo[:2]} m is smaller than one sphere cell {a} m")
    idx = np.arange(n)
    ix, iy, iz = idx % nx, (idx // nx) % ny, idx // (nx * ny)
    radii = sizes.sample(n, rng)
    slack = (a / 2.0 - radii)[:, None]
    jitter = rng.uniform(-1.0, 1.0, (n, 3)) * slack
    # centre the lattice in the footprint
    margin = np.array([(hi[0] - lo[0]) - nx * a, (hi[1] - lo[1]) - ny * a, 0.0]) / 2.0
    centers = lo + margin + (np.stack([ix, iy, iz], axis=1) + 0.5) * a + jitter
    return centers, radii


def template_counts(n, ratios):
    """Clumps per template for ``n`` spheres: largest-remainder rounding, sums to ``n``."""
    ratios = np.asarray(ratios, float)
    if np.any(ratios < 0) or not np.isclose(ratios.sum(), 1.0):
        raise ValueError(f"template ratios must be >= 0 and sum to 1, got {ratios.tolist()}")
    exact = ratios * n
    counts = np.floor(exact).astype(np.int64)
    short = n - int(counts.sum())
    order = np.argsort(-(exact - counts), kind="stable")
    counts[order[:short]] += 1
    return counts


@dataclass(frozen=True)
class UnitClump:
    """Mass properties of a template scaled to unit volume (density 1).

    inertia: principal moments (3,) [m5]; quat: principal frame of the template;
    offsets (m, 3) and radii (m,): members in the principal frame [m].
    """

    inertia: np.ndarray
    quat: np.ndarray
    offsets: np.ndarray
    radii: np.ndarray


def unit_clump(template, mass_rule="union"):
    radii = np.asarray(template.radii, float)
    centers = np.asarray(template.centers, float).reshape(-1, 3)
    vol, com, tensor = clump_mass_properties(radii, centers, 1.0, mass_rule)
    k = vol ** (-1.0 / 3.0)  # scale to unit volume
    moments, quat = principal_frame(tensor * k**5)
    offsets = ((centers - com) * k) @ matrix_from_quaternion(quat)
    return UnitClump(inertia=moments, quat=quat, offsets=offsets, radii=radii * k)


def random_quaternions(n, rng):
    """``n`` uniformly distributed rotations (n, 4)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def add_clumps_for_spheres(builder, centers, radii, material, density, templates, ratios, rng,
                           mass_rule="union"):
    """Replace every sphere (centres (n, 3), radii (n,)) by a clump of equal volume.

    Templates are assigned by :func:`template_counts` in a seeded random order; orientations
    are uniform. Returns the template index of every sphere (n,).
    """
    n = len(radii)
    counts = template_counts(n, ratios)
    kind = rng.permutation(np.repeat(np.arange(len(templates)), counts))
    orient = random_quaternions(n, rng)
    units = [unit_clump(t, mass_rule) for t in templates]
    for i in range(n):
        u = units[kind[i]]
        vol = 4.0 / 3.0 * np.pi * radii[i] ** 3
        s = vol ** (1.0 / 3.0)
        quat = np.array(qmul(tuple(orient[i]), tuple(u.quat)))
        builder.add_rigid_body(centers[i], quat, density * vol, density * vol * s**2 * u.inertia,
                               u.offsets * s, u.radii * s, material)
    return kind
