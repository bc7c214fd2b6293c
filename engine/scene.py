"""Building a scene: materials, spheres, clumps and walls into structure-of-arrays state.

Example::

    b = SceneBuilder()
    soil = b.add_material(Material(young=2e5, poisson=0.4, friction_angle=np.radians(30),
                                   density=2600))
    b.add_box((0, 0, 0), (1, 1, 1), soil)
    b.add_clump([[0.5, 0.5, 0.5], [0.52, 0.5, 0.5]], [0.02, 0.02], soil)
    scene = b.build()
"""
from dataclasses import dataclass, replace

import numpy as np

from .massprops import clump_mass_properties, matrix_from_quaternion, principal_frame
from .contact.registry import PairModels, pair_models
from .materials import Material, material_table
from .mesh import Mesh, empty_mesh, make_mesh
from .state import (
    ACTIVE,
    ASPHERICAL,
    C_NEED_REBUILD,
    DYNAMIC,
    N_COUNTERS,
    N_PAIR_OUT,
    Bodies,
    ContactList,
    Spheres,
    ToolBins,
    Walls,
    Workspace,
    empty_contacts,
    empty_tool_bins,
    empty_workspace,
)


@dataclass
class Scene:
    """Everything the kernels need, plus the counters of the run so far.

    The contact lists are replaced by larger ones when they overflow, so read them from the
    scene, not from a copy. ``mesh`` is the tool (a mesh without triangles when there is none).
    """

    bodies: Bodies
    spheres: Spheres
    walls: Walls
    materials: np.ndarray
    models: PairModels
    mesh: Mesh
    pairs: ContactList
    wall_contacts: ContactList
    tool_contacts: ContactList
    history_buffer: ContactList
    workspace: Workspace
    tool_bins: ToolBins
    counters: np.ndarray
    clock: np.ndarray

    def set_materials(self, materials):
        """Replace the material table by that of ``materials`` (a sequence of
        :class:`~.materials.Material`, indexed as the spheres' and walls' material ids), and
        the pairs' contact models with it."""
        self.materials = material_table(materials)
        self.models = pair_models(self.materials)

    @property
    def n_bodies(self):
        return self.bodies.mass.shape[0]

    @property
    def n_spheres(self):
        return self.spheres.radius.shape[0]

    def body_order(self):
        """Current index of every body id: ``bodies.pos[scene.body_order()]`` is in id order."""
        order = np.empty(self.n_bodies, np.int64)
        order[self.bodies.ident] = np.arange(self.n_bodies)
        return order

    def sphere_order(self):
        """Current index of every sphere id."""
        order = np.empty(self.n_spheres, np.int64)
        order[self.spheres.ident] = np.arange(self.n_spheres)
        return order


class SceneBuilder:
    """Collects particles and walls, then lays them out as arrays (:meth:`build`)."""

    def __init__(self):
        self._materials = []
        self._bodies = []
        self._walls = []
        self._mesh = None

    def add_material(self, material: Material) -> int:
        """Register a material; returns its index."""
        self._materials.append(material)
        return len(self._materials) - 1

    def _density(self, material):
        return self._materials[material].density

    def add_sphere(self, center, radius, material=0, velocity=(0, 0, 0), angular_velocity=(0, 0, 0),
                   dynamic=True) -> int:
        """A lone sphere (a one-member body); returns its body id."""
        mass = self._density(material) * 4.0 / 3.0 * np.pi * radius**3
        inertia = np.full(3, 0.4 * mass * radius**2)
        return self.add_rigid_body(center, (1.0, 0.0, 0.0, 0.0), mass, inertia, np.zeros((1, 3)),
                                   [radius], material, velocity, angular_velocity, dynamic)

    def add_clump(self, centers, radii, material=0, velocity=(0, 0, 0), angular_velocity=(0, 0, 0),
                  dynamic=True, mass_rule="union") -> int:
        """A rigid clump of spheres (centres (m, 3) [m], radii (m,) [m]); returns its body id.

        Mass and inertia follow ``mass_rule`` (see :mod:`.massprops`); the body frame is the
        principal frame, so the orientation is whatever makes the inertia diagonal.
        """
        centers = np.asarray(centers, float).reshape(-1, 3)
        radii = np.asarray(radii, float).reshape(-1)
        if len(radii) == 1:
            return self.add_sphere(centers[0], radii[0], material, velocity, angular_velocity,
                                   dynamic)
        mass, com, tensor = clump_mass_properties(radii, centers, self._density(material),
                                                  mass_rule)
        moments, quat = principal_frame(tensor)
        offsets = (centers - com) @ matrix_from_quaternion(quat)  # R^T (x - c), row-wise
        return self.add_rigid_body(com, quat, mass, moments, offsets, radii, material, velocity,
                                   angular_velocity, dynamic)

    def add_rigid_body(self, pos, quat, mass, inertia, offsets, radii, material=0,
                       velocity=(0, 0, 0), angular_velocity=(0, 0, 0), dynamic=True) -> int:
        """A body with given mass properties: centre of mass ``pos`` (3,) [m], orientation
        ``quat`` (w, x, y, z) of its principal frame, ``mass`` [kg], principal ``inertia`` (3,)
        [kg m2], member ``offsets`` (m, 3) [m] in the principal frame and ``radii`` (m,) [m]."""
        radii = np.asarray(radii, float).reshape(-1)
        offsets = np.asarray(offsets, float).reshape(-1, 3)
        if not 0 <= material < len(self._materials):
            raise ValueError(f"material index {material} not registered "
                             f"({len(self._materials)} materials)")
        if np.any(radii <= 0):
            raise ValueError(f"sphere radii must be > 0, got {radii}")
        self._bodies.append(dict(pos=np.asarray(pos, float), quat=np.asarray(quat, float),
                                 mass=float(mass), inertia=np.asarray(inertia, float),
                                 offsets=offsets, radii=radii, material=material,
                                 vel=np.asarray(velocity, float),
                                 angvel=np.asarray(angular_velocity, float),
                                 dynamic=bool(dynamic)))
        return len(self._bodies) - 1

    def add_wall(self, point, normal, material=0) -> int:
        """An infinite plane through ``point`` with unit ``normal`` (two-sided)."""
        n = np.asarray(normal, float)
        self._walls.append((np.asarray(point, float), n / np.linalg.norm(n), material))
        return len(self._walls) - 1

    def add_box(self, lo, hi, material=0, open_top=True):
        """Floor and four side walls of the box ``lo``-``hi`` [m] (and a lid unless open)."""
        lo = np.asarray(lo, float)
        hi = np.asarray(hi, float)
        ids = [self.add_wall(lo, (0, 0, 1), material)]
        for axis in (0, 1):
            n = np.zeros(3)
            n[axis] = 1.0
            ids.append(self.add_wall(lo, n, material))
            ids.append(self.add_wall(hi, -n, material))
        if not open_top:
            ids.append(self.add_wall(hi, (0, 0, -1), material))
        return ids

    def set_tool(self, vertices, triangles, material=0, origin=(0, 0, 0), velocity=(0, 0, 0)):
        """The scene's tool: a rigid triangle mesh (vertices (nv, 3) [m] relative to
        ``origin``, triangles (nt, 3)) translating at ``velocity`` [m/s]."""
        if not 0 <= material < len(self._materials):
            raise ValueError(f"tool material index {material} not registered")
        self._mesh = make_mesh(vertices, triangles, material, origin, velocity)

    def build(self) -> Scene:
        """Lay the collected objects out as arrays."""
        if not self._materials:
            raise ValueError("a scene needs at least one material")
        nb = len(self._bodies)
        counts = np.array([len(b["radii"]) for b in self._bodies], np.int64)
        ns = int(counts.sum())
        first = np.zeros(nb, np.int64)
        first[1:] = np.cumsum(counts)[:-1]

        def stack(key, width):
            return np.array([b[key] for b in self._bodies], float).reshape(nb, width)

        flags = np.zeros(nb, np.int64)
        inertia = stack("inertia", 3)
        quat = stack("quat", 4)
        angvel = stack("angvel", 3)
        angmom = np.zeros((nb, 3))
        for i, body in enumerate(self._bodies):
            flags[i] |= DYNAMIC if body["dynamic"] else 0
            if not (inertia[i, 0] == inertia[i, 1] == inertia[i, 2]):
                flags[i] |= ASPHERICAL
            rot = matrix_from_quaternion(quat[i])
            angmom[i] = rot @ (inertia[i] * (rot.T @ angvel[i]))
        bodies = Bodies(
            pos=stack("pos", 3), quat=quat, vel=stack("vel", 3), angvel=angvel, angmom=angmom,
            mass=np.array([b["mass"] for b in self._bodies], float).reshape(nb),
            inertia=inertia, flags=flags, first=first, count=counts,
            ident=np.arange(nb, dtype=np.int64), force=np.zeros((nb, 3)),
            torque=np.zeros((nb, 3)), disp=np.zeros(nb), skin=np.zeros(nb),
        )
        body_of = np.repeat(np.arange(nb, dtype=np.int64), counts)
        offsets = np.concatenate([b["offsets"] for b in self._bodies]).reshape(ns, 3)
        pos = np.empty((ns, 3))
        vel = np.empty((ns, 3))
        for i in range(nb):
            sl = slice(first[i], first[i] + counts[i])
            arm = offsets[sl] @ matrix_from_quaternion(quat[i]).T
            pos[sl] = bodies.pos[i] + arm
            vel[sl] = bodies.vel[i] + np.cross(angvel[i], arm)
        spheres = Spheres(
            body=body_of, radius=np.concatenate([b["radii"] for b in self._bodies]).reshape(ns),
            offset=offsets, pos=pos, vel=vel, pos_ref=pos.copy(),
            material=np.repeat(np.array([b["material"] for b in self._bodies], np.int64), counts),
            ident=np.arange(ns, dtype=np.int64), pair_load=np.zeros((ns, 6)),
        )
        nw = len(self._walls)
        walls = Walls(
            point=np.array([w[0] for w in self._walls], float).reshape(nw, 3),
            normal=np.array([w[1] for w in self._walls], float).reshape(nw, 3),
            material=np.array([w[2] for w in self._walls], np.int64).reshape(nw),
        )
        mats = material_table(self._materials)
        counters = np.zeros(N_COUNTERS, np.int64)
        counters[C_NEED_REBUILD] = 1
        capacity = 8 * ns + 16
        max_cells = 4 * ns + 64
        mesh = self._mesh if self._mesh is not None else empty_mesh()
        return Scene(
            bodies=bodies, spheres=spheres, walls=walls, materials=mats, models=pair_models(mats),
            mesh=mesh, pairs=empty_contacts(capacity, ns, N_PAIR_OUT),
            wall_contacts=empty_contacts(ns + 16, ns), tool_contacts=empty_contacts(256, ns),
            history_buffer=empty_contacts(capacity, ns),
            workspace=empty_workspace(nb, ns, max_cells),
            tool_bins=empty_tool_bins(max_cells, 64 * len(mesh.triangles) + 64),
            counters=counters, clock=np.zeros(1),
        )



def _renumber(ident):
    """Ids 0..n-1 in the order of the given ids."""
    new = np.empty_like(ident)
    new[np.argsort(ident, kind="stable")] = np.arange(len(ident))
    return new


def remove_bodies(scene: Scene, remove) -> Scene:
    """A copy of ``scene`` without the bodies flagged in ``remove`` (nb,) bool.

    Surviving bodies and spheres keep their order and are renumbered 0..n-1 (``ident``); the
    surviving contacts keep their history; the lists are rebuilt at the next step.
    """
    remove = np.asarray(remove, bool)
    keep_b = ~remove
    b = scene.bodies
    keep_s = keep_b[scene.spheres.body]
    new_body = np.cumsum(keep_b) - 1
    new_sphere = np.where(keep_s, np.cumsum(keep_s) - 1, -1)
    count = b.count[keep_b]
    first = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    bodies = Bodies(**{f: getattr(b, f)[keep_b].copy() for f in Bodies._fields})
    bodies = bodies._replace(first=first, ident=_renumber(bodies.ident))
    sp = scene.spheres
    spheres = Spheres(**{f: getattr(sp, f)[keep_s].copy() for f in Spheres._fields})
    spheres = spheres._replace(body=new_body[sp.body[keep_s]], ident=_renumber(spheres.ident))
    ns, nb = spheres.radius.shape[0], bodies.mass.shape[0]

    def carry(lst, b_is_sphere):
        n = int(lst.n[0])
        a = new_sphere[lst.a[:n]]
        ok = (a >= 0) & ((lst.flags[:n] & ACTIVE) != 0)
        bb = lst.b[:n]
        if b_is_sphere:
            bb = new_sphere[bb]
            ok &= bb >= 0
        new = empty_contacts(lst.a.shape[0], ns, lst.out.shape[1])
        order = np.flatnonzero(ok)[np.argsort(a[ok], kind="stable")]  # rows by a, as rebuilds leave them
        m = order.size
        new.a[:m], new.b[:m] = a[order], bb[order]
        new.flags[:m], new.hist[:m] = lst.flags[:n][order], lst.hist[:n][order]
        new.out[:m] = lst.out[lst.out_row[:n][order]]  # (the new list's out_row[k] is k)
        new.row[:] = np.searchsorted(new.a[:m], np.arange(ns + 1))
        new.n[0] = m
        return new

    counters = scene.counters.copy()
    counters[C_NEED_REBUILD] = 1
    return replace(
        scene, bodies=bodies, spheres=spheres, pairs=carry(scene.pairs, True),
        wall_contacts=carry(scene.wall_contacts, False),
        tool_contacts=carry(scene.tool_contacts, False),
        history_buffer=empty_contacts(scene.history_buffer.a.shape[0], ns),
        workspace=empty_workspace(nb, ns, max_cells=4 * ns + 64),
        tool_bins=empty_tool_bins(4 * ns + 64, scene.tool_bins.items.shape[0]),
        counters=counters,
    )
