"""Rigid triangle meshes (tools) that move with a prescribed velocity.

A mesh is stored in its own frame (vertices relative to ``origin``) and translates: the world
position of vertex ``v`` is ``origin + vertices[v]``. Triangles are two-sided, as Yade's
facets are.

Contacts between a sphere and a mesh are resolved per triangle by the closest point of the
triangle (Ericson, Real-Time Collision Detection, 5.1.5), classified by region: the face,
one of its three edges, or one of its three vertices. A sphere whose closest point lies on an
edge or vertex shared by several triangles gets one contact, not one per triangle (Yade
counts one per facet): an edge contact is kept only by the lowest-numbered triangle that sees
the sphere on that edge and only when no triangle of the edge sees it in its face region or
on another edge; a vertex contact is kept only by the lowest-numbered triangle around the vertex and only
when every triangle around it sees the sphere at that vertex.
"""
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .vec import JIT, dot, sub

# closest-point regions of a triangle (a, b, c)
FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERTEX_A, VERTEX_B, VERTEX_C = range(7)


class Mesh(NamedTuple):
    """A rigid, translating triangle mesh.

    vertices (nv, 3) [m] relative to ``origin``; triangles (nt, 3) vertex indices;
    tri_edges (nt, 3) edge ids of the edges ab, bc, ca; edge_start (ne + 1,), edge_tri CSR of
    the triangles of every edge; vert_start (nv + 1,), vert_tri CSR of the triangles around
    every vertex; origin (3,) [m] and velocity (3,) [m/s] (mutable); material (1,);
    force (3,) [N], torque (3,) [N m] on the mesh about ``origin`` in the last step.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    tri_edges: np.ndarray
    edge_start: np.ndarray
    edge_tri: np.ndarray
    vert_start: np.ndarray
    vert_tri: np.ndarray
    origin: np.ndarray
    velocity: np.ndarray
    material: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    impulse: np.ndarray
    ref: np.ndarray


def _csr(groups, n):
    start = np.zeros(n + 1, np.int64)
    for key, _ in groups:
        start[key + 1] += 1
    np.cumsum(start, out=start)
    items = np.zeros(start[-1], np.int64)
    fill = start[:-1].copy()
    for key, value in groups:
        items[fill[key]] = value
        fill[key] += 1
    return start, items


def make_mesh(vertices, triangles, material=0, origin=(0, 0, 0), velocity=(0, 0, 0)):
    """Build a :class:`Mesh` (shared vertices merged exactly as given; degenerate triangles
    rejected). ``vertices`` (nv, 3) [m] relative to ``origin``; ``triangles`` (nt, 3)."""
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.ascontiguousarray(triangles, dtype=np.int64).reshape(-1, 3)
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise ValueError("mesh triangle refers to a vertex that does not exist")
    area2 = np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1)
    if np.any(area2 <= 1e-14 * max(1.0, float(np.abs(v).max()) ** 2)):
        raise ValueError(f"mesh has {int(np.sum(area2 <= 0))} degenerate (zero-area) triangles")
    edge_id = {}
    tri_edges = np.zeros_like(t)
    for i, (a, b, c) in enumerate(t):
        for j, (p, q) in enumerate(((a, b), (b, c), (c, a))):
            key = (min(p, q), max(p, q))
            tri_edges[i, j] = edge_id.setdefault(key, len(edge_id))
    edge_start, edge_tri = _csr([(e, i) for i in range(len(t)) for e in tri_edges[i]], len(edge_id))
    vert_start, vert_tri = _csr([(int(p), i) for i in range(len(t)) for p in t[i]], len(v))
    return Mesh(vertices=v, triangles=t, tri_edges=tri_edges, edge_start=edge_start,
                edge_tri=edge_tri, vert_start=vert_start, vert_tri=vert_tri,
                origin=np.asarray(origin, float).copy(), velocity=np.asarray(velocity, float).copy(),
                material=np.array([material], np.int64), force=np.zeros(3), torque=np.zeros(3),
                impulse=np.zeros(6), ref=np.zeros(4))


def empty_mesh():
    """A mesh without triangles (scenes without a tool)."""
    return Mesh(vertices=np.zeros((0, 3)), triangles=np.zeros((0, 3), np.int64),
                tri_edges=np.zeros((0, 3), np.int64), edge_start=np.zeros(1, np.int64),
                edge_tri=np.zeros(0, np.int64), vert_start=np.zeros(1, np.int64),
                vert_tri=np.zeros(0, np.int64), origin=np.zeros(3), velocity=np.zeros(3),
                material=np.zeros(1, np.int64), force=np.zeros(3), torque=np.zeros(3),
                impulse=np.zeros(6), ref=np.zeros(4))


@njit(**JIT)
def _vertex_or_edge(p, a, e, f, v, d_a, o_a, vertex, edge):
    """Ericson's test of the point ``p`` against vertex ``v = a + e`` of a triangle and its
    edge ``(a, v)``; ``f`` is the triangle's other edge from ``a``, ``d_a``, ``o_a`` the dot
    products of ``e`` and ``f`` with ``p - a``. Returns ``(region, point, w, d_v, o_v)``:
    the region (-1 when the point lies in neither), the closest point, the edge's barycentric
    weight and the dot products of ``e`` and ``f`` with ``p - v``."""
    vp = sub(p, v)
    d_v = dot(e, vp)
    o_v = dot(f, vp)
    w = d_a * o_v - d_v * o_a
    if d_v >= 0.0 and o_v <= d_v:
        return vertex, v, w, d_v, o_v
    if w <= 0.0 and d_a >= 0.0 and d_v <= 0.0:
        s = d_a / (d_a - d_v)
        return edge, (a[0] + s * e[0], a[1] + s * e[1], a[2] + s * e[2]), w, d_v, o_v
    return -1, v, w, d_v, o_v


@njit(**JIT)
def closest_on_triangle(p, a, b, c):
    """Closest point of triangle (a, b, c) to ``p`` and its region (FACE, EDGE_*, VERTEX_*)."""
    ab = sub(b, a)
    ac = sub(c, a)
    ap = sub(p, a)
    d1 = dot(ab, ap)
    d2 = dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return a, VERTEX_A
    region, point, vc, d3, d4 = _vertex_or_edge(p, a, ab, ac, b, d1, d2, VERTEX_B, EDGE_AB)
    if region >= 0:
        return point, region
    region, point, vb, d6, d5 = _vertex_or_edge(p, a, ac, ab, c, d2, d1, VERTEX_C, EDGE_CA)
    if region >= 0:
        return point, region
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (b[0] + s * (c[0] - b[0]), b[1] + s * (c[1] - b[1]), b[2] + s * (c[2] - b[2])), \
            EDGE_BC
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return (a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w,
            a[2] + ab[2] * v + ac[2] * w), FACE


@njit(**JIT)
def _corner(mesh, t, i):
    v = mesh.triangles[t, i]
    return (mesh.vertices[v, 0], mesh.vertices[v, 1], mesh.vertices[v, 2])


@njit(**JIT)
def triangle_closest(mesh, t, p):
    """Closest point (mesh frame) of triangle ``t`` to ``p`` (mesh frame) and its region."""
    return closest_on_triangle(p, _corner(mesh, t, 0), _corner(mesh, t, 1), _corner(mesh, t, 2))


@njit(**JIT)
def _region_vertex(mesh, t, region):
    """Vertex id of a VERTEX_* region of triangle ``t``."""
    return mesh.triangles[t, region - VERTEX_A]


@njit(**JIT)
def _region_edge(mesh, t, region):
    """Edge id of an EDGE_* region of triangle ``t``."""
    return mesh.tri_edges[t, region - EDGE_AB]


@njit(**JIT)
def region_of_edge(mesh, t, e):
    """The EDGE_* region of triangle ``t`` that is edge ``e`` (-1 if none)."""
    for j in range(3):
        if mesh.tri_edges[t, j] == e:
            return EDGE_AB + j
    return -1


@njit(**JIT)
def _on_closed_edge(mesh, t2, region2, e):
    """Whether region ``region2`` of triangle ``t2`` is edge ``e`` or one of its end vertices."""
    if region2 == FACE:
        return False
    if region2 <= EDGE_CA:
        return _region_edge(mesh, t2, region2) == e
    # vertex k of t2 ends its edges k (k -> k+1) and k+2 (k-1 -> k): e must be one of them
    k = region2 - VERTEX_A
    return mesh.tri_edges[t2, k] == e or mesh.tri_edges[t2, (k + 2) % 3] == e


@njit(**JIT)
def owns_contact(mesh, t, region, p):
    """Whether the contact of point ``p`` (mesh frame) with triangle ``t`` in ``region`` is
    counted by this triangle (see the module docstring)."""
    if region == FACE:
        return True
    if region <= EDGE_CA:
        e = _region_edge(mesh, t, region)
        for q in range(mesh.edge_start[e], mesh.edge_start[e + 1]):
            t2 = mesh.edge_tri[q]
            if t2 != t:
                _, r2 = triangle_closest(mesh, t2, p)
                if not _on_closed_edge(mesh, t2, r2, e):
                    return False
                if t2 < t and r2 == region_of_edge(mesh, t2, e):
                    return False  # a lower triangle sees the same edge contact
        return True
    v = _region_vertex(mesh, t, region)
    for q in range(mesh.vert_start[v], mesh.vert_start[v + 1]):
        t2 = mesh.vert_tri[q]
        if t2 < t:
            return False
        if t2 != t:
            _, r2 = triangle_closest(mesh, t2, p)
            if r2 < VERTEX_A or _region_vertex(mesh, t2, r2) != v:
                return False
    return True


@njit(parallel=True, **JIT)
def distances_to_mesh(mesh, points):
    """Distance [m] from each world point (n, 3) to the mesh (n,)."""
    n = points.shape[0]
    out = np.empty(n)
    for i in prange(n):
        p = (points[i, 0] - mesh.origin[0], points[i, 1] - mesh.origin[1],
             points[i, 2] - mesh.origin[2])
        best = np.inf
        for t in range(mesh.triangles.shape[0]):
            q, _ = triangle_closest(mesh, t, p)
            d = sub(p, q)
            best = min(best, dot(d, d))
        out[i] = np.sqrt(best)
    return out
