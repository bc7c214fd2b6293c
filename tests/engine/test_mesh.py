"""Sphere-triangle contacts: face, edge, vertex, and one contact per shared feature."""
import math

import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.mesh import (
    EDGE_AB,
    EDGE_BC,
    EDGE_CA,
    FACE,
    VERTEX_A,
    VERTEX_B,
    VERTEX_C,
    closest_on_triangle,
    distances_to_mesh,
    make_mesh,
)

E, R = 1e7, 0.01
MAT = Material(young=E, poisson=0.3, friction_angle=0.5, density=1000.0)
KN_FACET = 4.0 / 3.0 * E * R  # sphere-facet: reference radius 2R on the facet side


def press(vertices, triangles, center, velocity=(0, 0, 0)):
    """A fixed sphere at ``center`` against a mesh; returns the force on the tool and the
    number of sphere-tool contacts after one step."""
    b = SceneBuilder()
    m = b.add_material(MAT)
    b.add_sphere(center, R, m, dynamic=False)
    b.set_tool(vertices, triangles, m, velocity=velocity)
    sim = Simulation(b.build(), damping=0.0, sort_interval=0)
    sim.run(1)
    return sim.scene.mesh.force.copy(), sim.n_contacts()[2]


def test_closest_point_regions():
    a, b, c = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    cases = [((0.2, 0.2, 1.0), FACE, (0.2, 0.2, 0.0)), ((-1, -1, 0), VERTEX_A, a),
             ((2, -0.5, 0), VERTEX_B, b), ((-0.5, 2, 0), VERTEX_C, c),
             ((0.5, -1, 0), EDGE_AB, (0.5, 0, 0)), ((-1, 0.5, 0), EDGE_CA, (0, 0.5, 0)),
             ((1, 1, 0), EDGE_BC, (0.5, 0.5, 0))]
    for p, region, q in cases:
        got, r = closest_on_triangle(p, a, b, c)
        assert r == region
        np.testing.assert_allclose(got, q, atol=1e-15)


def test_face_contact_force_matches_sphere_facet_stiffness():
    overlap = 1e-4
    v = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float)
    f, n = press(v, [[0, 1, 2]], (0, 0, R - overlap))
    assert n == 1
    np.testing.assert_allclose(f, [0, 0, -KN_FACET * overlap], rtol=1e-12)


def test_shared_edge_of_coplanar_triangles_gives_one_contact():
    overlap = 1e-4
    single, _ = press(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float), [[0, 1, 2]],
                      (0, 0, R - overlap))
    v = np.array([[0, -1, 0], [0, 1, 0], [1, 0, 0], [-1, 0, 0]], float)
    tris = [[0, 1, 2], [1, 0, 3]]  # shared edge on x = 0
    for x in (0.0, 1e-4, -1e-4):  # on the edge and either side of it
        f, n = press(v, tris, (x, 0.2, R - overlap))
        assert n == 1
        np.testing.assert_allclose(f, single, rtol=1e-12, atol=1e-12 * KN_FACET * overlap)


def test_vertex_shared_by_six_triangles_gives_one_contact():
    overlap = 1e-4
    ang = np.arange(6) * np.pi / 3
    v = np.vstack([[0, 0, 0], np.c_[np.cos(ang), np.sin(ang), np.zeros(6)]])
    tris = [[0, 1 + i, 1 + (i + 1) % 6] for i in range(6)]
    single, _ = press(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float), [[0, 1, 2]],
                      (0, 0, R - overlap))
    for offset in ((0, 0), (1e-4, 5e-5), (-1e-4, 0)):
        f, n = press(v, tris, (offset[0], offset[1], R - overlap))
        assert n == 1
        np.testing.assert_allclose(f, single, rtol=1e-12, atol=1e-12 * KN_FACET * overlap)


def test_convex_edge_and_vertex_contacts_push_along_the_normal_to_the_feature():
    # a box corner: faces x=0, y=0, z=0 of the unit cube seen from outside (-,-,-)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, 0, 1], [0, 1, 1]],
                 float)
    tris = [[0, 1, 4], [0, 4, 2], [0, 3, 5], [0, 5, 1], [0, 2, 6], [0, 6, 3]]
    d = R - 1e-4
    # vertex region: the sphere centre on the diagonal outside the corner
    c = -np.ones(3) * d / math.sqrt(3)
    f, n = press(v, tris, c)
    assert n == 1
    # the tool is pushed away from the sphere, along the corner's diagonal
    np.testing.assert_allclose(f, KN_FACET * 1e-4 * (-c / d), rtol=1e-9)
    # edge region: outside the edge along x (y<0, z<0)
    c = np.array([0.5, -d / math.sqrt(2), -d / math.sqrt(2)])
    f, n = press(v, tris, c)
    assert n == 1
    np.testing.assert_allclose(f, KN_FACET * 1e-4 * np.array([0, 1, 1]) / math.sqrt(2),
                               rtol=1e-9)


def test_moving_tool_shears_from_the_first_step():
    v = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float)
    speed = 0.1
    f, _ = press(v, [[0, 1, 2]], (0, 0, R - 1e-4), velocity=(speed, 0, 0))
    ks = 0.3 * KN_FACET
    # the sphere sees the tool slide by v dt in the first step: the tool feels -ks v dt ...
    dt = 0.1 * R * math.sqrt(1000.0 / E)
    assert f[0] == pytest.approx(-ks * speed * dt, rel=1e-9)


def test_distances_to_mesh():
    m = make_mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), [[0, 1, 2]],
                  origin=(1.0, 2.0, 3.0))
    pts = np.array([[1.2, 2.2, 4.0], [0.0, 2.0, 3.0]])
    np.testing.assert_allclose(distances_to_mesh(m, pts), [1.0, 1.0], rtol=1e-12)


def test_degenerate_triangle_is_rejected():
    with pytest.raises(ValueError, match="degenerate"):
        make_mesh(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float), [[0, 1, 2]])
