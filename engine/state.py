"""Structure-of-arrays containers passed to the compiled kernels.

Every container is a ``NamedTuple`` of NumPy arrays (float64 and int64, SI units), so that
Numba compiles one specialisation and kernels stay pure functions of arrays.

Conventions:
    * every particle is a rigid body; a lone sphere is a body with one member sphere;
    * members of body ``b`` are the spheres ``first[b] .. first[b] + count[b] - 1``;
    * quaternions are ``(w, x, y, z)`` and rotate the body frame into the world frame;
    * arrays are reordered spatially (Morton order) at neighbour rebuilds: ``ident`` keeps the
      id a body or sphere had when the scene was built, use it to address particles.
"""
from typing import NamedTuple

import numpy as np

# body flags
DYNAMIC = 1  # integrated; otherwise the body moves with its prescribed velocity
ASPHERICAL = 2  # principal inertia not all equal: Allen-Tildesley rotation

# contact flags
ACTIVE = 1  # the pair touches (a "real" interaction in Yade's words)
BONDED = 2  # cohesive bond intact

# columns of the contact history (one row per contact slot)
H_NORMAL = 0  # previous normal, 3 values
H_SHEAR = 3  # shear force Fs (Yade's sign: the force on body a is -Fn n - Fs), 3 values
H_ROLL = 6  # bending moment, 3 values
H_TWIST = 9  # twisting moment, 3 values
H_VECTOR_END = 12  # columns before this are vectors: they flip sign when a and b swap
H_ADHESION_N = 12  # normal adhesion [N]
H_ADHESION_S = 13  # shear adhesion [N]
H_UNP = 14  # plastic normal displacement [m]
H_DISSIPATED = 15  # plastic dissipation not yet in the energy totals [J] (0 between runs)
H_VISCOUS_N = 16  # normal force of the dashpot in the last step [N] (compressive positive)
N_HIST = 17

# columns of the per-step contact output of the wall and tool lists
O_FORCE = 0  # force on sphere a [N] (also the first columns of the pair list's output)
O_TORQUE_A = 3  # torque on sphere a [N m]
O_TORQUE_B = 6  # torque on b [N m]
N_OUT = 9
# columns of the pair list's output (the loads on a are summed by the force pass itself)
O_PAIR_TORQUE_B = 3  # torque on b [N m]
N_PAIR_OUT = 6

# counters
C_ITER = 0  # steps taken
C_REBUILDS = 1  # neighbour-list rebuilds
C_NEED_REBUILD = 2  # 1 when the next step must rebuild
C_REQUIRED = 3  # slots needed when a list overflowed
C_SORTS = 4  # spatial sorts done
C_BONDS_CREATED = 5  # cohesive bonds set
C_BONDS_BROKEN = 6  # cohesive bonds broken (in tension or shear)
C_TOOL_REBUILDS = 7  # rebuilds of the sphere-tool list
C_NEED_TOOL_REBUILD = 8  # 1 when the next step must rebuild the sphere-tool list
C_ADHESIONS_FORMED = 9  # adhesion bonds set on sphere-wall and sphere-tool contacts
C_ADHESIONS_BROKEN = 10  # adhesion bonds broken (or ended by a handover between triangles)
N_COUNTERS = 12

# energy terms [J]: columns of Energy.totals; the first N_SLOT_ENERGY are also the columns of
# the per-slot arrays Energy.pairs, .walls, .tool
E_FRICTION = 0  # plastic dissipation: Coulomb sliding, rolling/twisting caps, tensile yield
E_RUPTURE = 1  # elastic energy released by bonds breaking
E_ERASED = 2  # elastic energy of the shear and moment springs of contacts erased on separation
E_VISCOUS = 3  # contact dashpots (the viscous extension)
E_ADHESION = 4  # elastic energy released by adhesion bonds (sphere-wall, sphere-tool) ending
N_SLOT_ENERGY = 5
E_DAMPING = 5  # local damping
E_TOOL_WORK = 6  # work of the tool on the soil
N_ENERGY = 7

RADIX = 1 << 16  # digit range of the spatial radix sort

# status codes returned by the stepper
(OK, PAIR_OVERFLOW, WALL_OVERFLOW, DIVERGED, TOOL_OVERFLOW, BIN_OVERFLOW,
 CANDIDATE_OVERFLOW) = range(7)


class Bodies(NamedTuple):
    """Rigid bodies, ``nb`` of them.

    pos (nb, 3) [m] centre of mass; quat (nb, 4) orientation; vel (nb, 3) [m/s];
    angvel (nb, 3) [rad/s] world frame; angmom (nb, 3) [kg m2/s] world frame (aspherical bodies);
    mass (nb,) [kg]; inertia (nb, 3) [kg m2] principal; flags (nb,) DYNAMIC | ASPHERICAL;
    first, count (nb,) member range; ident (nb,) original id;
    force, torque (nb, 3) [N], [N m] contact force and torque of the last step (about pos);
    disp (nb,) [m^2] squared largest member displacement since the last rebuild;
    skin (nb,) [m] Verlet distance of the body's spheres in the current lists (set at each
    rebuild, see :func:`~.neighbours.assign_skins`).
    """

    pos: np.ndarray
    quat: np.ndarray
    vel: np.ndarray
    angvel: np.ndarray
    angmom: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    flags: np.ndarray
    first: np.ndarray
    count: np.ndarray
    ident: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    disp: np.ndarray
    skin: np.ndarray


class Spheres(NamedTuple):
    """Member spheres, ``ns`` of them.

    body (ns,) owning body; radius (ns,) [m]; offset (ns, 3) [m] position in the body frame;
    pos (ns, 3) [m] world position; vel (ns, 3) [m/s] velocity of the material point at the
    centre (body velocity plus w x arm); pos_ref (ns, 3) [m] position at the last rebuild;
    material (ns,) row of the material table; ident (ns,) original id; pair_load (ns, 6)
    force [N] and torque [N m] on the sphere in the last force pass from the pair slots of
    its own row (where it is a), then its wall and tool slots (the integrator adds the pair
    slots where it is b).
    """

    body: np.ndarray
    radius: np.ndarray
    offset: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    pos_ref: np.ndarray
    material: np.ndarray
    ident: np.ndarray
    pair_load: np.ndarray


class Walls(NamedTuple):
    """Infinite planes, ``nw`` of them, two-sided like Yade's facets.

    point (nw, 3) [m] a point of the plane; normal (nw, 3) unit normal; material (nw,).
    """

    point: np.ndarray
    normal: np.ndarray
    material: np.ndarray


class ContactList(NamedTuple):
    """Candidate contacts (a Verlet list) with their persistent history.

    Slots ``0 .. n[0]-1`` are used. ``a`` is a sphere; ``b`` a sphere, a wall or a triangle.
    flags (cap,) ACTIVE | BONDED; hist (cap, N_HIST); out forces of the last step, zero in
    every row whose slot is not ACTIVE: (cap, N_OUT) columns O_* for walls and the tool, (cap,
    N_PAIR_OUT) columns O_FORCE, O_PAIR_TORQUE_B for sphere pairs; out_row (cap,) the row of
    ``out`` that holds slot ``k``'s output; row (ns + 1,) CSR of slots by ``a``.

    In the wall and tool lists ``out_row[k]`` is ``k``. In the sphere-pair list the rows of
    ``out`` are in the order of the slots by ``b`` and tr_row (ns + 1,) is their CSR: the
    integrator then reads the loads on each sphere b in turn instead of gathering them. In
    the rebuild's history buffer, out_row holds the slot every saved entry came from.
    """

    a: np.ndarray
    b: np.ndarray
    flags: np.ndarray
    hist: np.ndarray
    out: np.ndarray
    out_row: np.ndarray
    row: np.ndarray
    tr_row: np.ndarray
    n: np.ndarray


class Workspace(NamedTuple):
    """Scratch arrays of the rebuild, allocated once.

    cell_start (max_cells + 1,), cell_items (ns,), sphere_cell (ns,), counts (ns + 1,),
    key, key2, perm, perm2, inv (max(nb, ns),), ibuf (max(nb, ns) + 1,) int64;
    fbuf (max(nb, ns), 4) float64;
    (fbuf and ibuf are scratch: of the spatial sort, then the spheres' centres, radii and bodies
    in cell order for the pair search, then the counts of the history carry-over);
    radix (RADIX + 1,) int64 digit counts of the radix sort; grid (4,) origin and cell size
    [m] of the last sphere binning, dims (3,) its cell counts; candidates (ns, width) int64
    candidate partners per sphere found by the pair search.
    """

    cell_start: np.ndarray
    cell_items: np.ndarray
    sphere_cell: np.ndarray
    counts: np.ndarray
    key: np.ndarray
    key2: np.ndarray
    perm: np.ndarray
    perm2: np.ndarray
    inv: np.ndarray
    ibuf: np.ndarray
    fbuf: np.ndarray
    radix: np.ndarray
    grid: np.ndarray
    dims: np.ndarray
    candidates: np.ndarray


class ToolBins(NamedTuple):
    """Triangles binned in the sphere cell grid: cell ``c`` holds
    ``items[start[c]:start[c+1]]``; ``n[0]`` items used."""

    start: np.ndarray
    items: np.ndarray
    n: np.ndarray


class Settings(NamedTuple):
    """Scalars of a run phase (all SI).

    dt [s]; damping: Cundall local damping coefficient [-]; gravity (gx, gy, gz) [m/s2];
    damp_gravity: 1 to damp gravity with the contact forces (Yade's default);
    skin, max_skin [m]: smallest and largest Verlet distance of a body; skin_horizon [s]: a
    body gets room for this long at its fastest member's speed and its acceleration (see
    :func:`~.neighbours.assign_skins`); a rebuild happens when a sphere moved more than half
    its body's skin; sort_interval: Morton sort every that many rebuilds (0 = never);
    always_moment: apply the moment law to unbonded cohesive-law contacts too
    (Yade's always_use_moment_law); bond_new_contacts: bond contacts as they form (Yade's
    setCohesionOnNewContacts); unp_max [m]: largest plastic tensile displacement of a
    non-fragile bond (< 0: unlimited; Yade's default 0 breaks it at the first yield);
    tool_skin [m]: Verlet distance of the sphere-tool list; per_triangle: 1 for Yade's
    one contact per triangle (a sphere on an edge or vertex shared by several triangles
    feels each of them), 0 for one contact per touching feature (the engine's rule).
    """

    dt: float
    damping: float
    gx: float
    gy: float
    gz: float
    damp_gravity: int
    skin: float
    max_skin: float
    skin_horizon: float
    sort_interval: int
    always_moment: int
    bond_new_contacts: int
    unp_max: float
    tool_skin: float
    per_triangle: int


class Energy(NamedTuple):
    """Cumulative energy terms of a run [J], kept by the driver (not part of the scene).

    totals (N_ENERGY,) columns E_*. Pending terms, added to ``totals`` in a fixed order (so
    that the thread count does not matter) and cleared when the time loop returns: the
    plastic dissipation of a live contact in its history row (column H_DISSIPATED: in cache
    with the rest of the row, and carried with the contact through rebuilds); pairs, walls,
    tool (capacity of the list, N_SLOT_ENERGY) what the slot's contacts released by ruptures
    and erasures, with the dissipation of the contacts that ended (columns E_FRICTION,
    E_RUPTURE, E_ERASED, E_VISCOUS, E_ADHESION); bodies (nb,) the local damping of each body.
    """

    totals: np.ndarray
    pairs: np.ndarray
    walls: np.ndarray
    tool: np.ndarray
    bodies: np.ndarray


def empty_energy(n_bodies, pair_capacity, wall_capacity, tool_capacity):
    """An :class:`Energy` ledger with zero totals."""
    return Energy(totals=np.zeros(N_ENERGY), pairs=np.zeros((pair_capacity, N_SLOT_ENERGY)),
                  walls=np.zeros((wall_capacity, N_SLOT_ENERGY)),
                  tool=np.zeros((tool_capacity, N_SLOT_ENERGY)), bodies=np.zeros(n_bodies))


def empty_contacts(capacity, n_spheres, out_width=N_OUT):
    """A :class:`ContactList` able to hold ``capacity`` slots (``out_width``: N_OUT, or
    N_PAIR_OUT for the sphere-pair list)."""
    capacity = max(int(capacity), 16)
    return ContactList(
        a=np.zeros(capacity, np.int64),
        b=np.zeros(capacity, np.int64),
        flags=np.zeros(capacity, np.int64),
        hist=np.zeros((capacity, N_HIST)),
        out=np.zeros((capacity, out_width)),
        out_row=np.arange(capacity, dtype=np.int64),
        row=np.zeros(n_spheres + 1, np.int64),
        tr_row=np.zeros(n_spheres + 1, np.int64),
        n=np.zeros(1, np.int64),
    )


def grown_contacts(old, capacity):
    """A copy of ``old`` with room for ``capacity`` slots (used slots preserved)."""
    new = empty_contacts(capacity, old.row.shape[0] - 1, old.out.shape[1])
    n = int(old.n[0])
    for name in ("a", "b", "flags", "hist", "out", "out_row"):
        getattr(new, name)[:n] = getattr(old, name)[:n]
    new.row[:] = old.row
    new.tr_row[:] = old.tr_row
    new.n[0] = n
    return new


def empty_workspace(n_bodies, n_spheres, max_cells, candidate_width=16):
    m = max(n_bodies, n_spheres, 1)
    return Workspace(
        cell_start=np.zeros(max_cells + 1, np.int64),
        cell_items=np.zeros(max(n_spheres, 1), np.int64),
        sphere_cell=np.zeros(max(n_spheres, 1), np.int64),
        counts=np.zeros(n_spheres + 1, np.int64),
        key=np.zeros(m, np.int64),
        key2=np.zeros(m, np.int64),
        perm=np.zeros(m, np.int64),
        perm2=np.zeros(m, np.int64),
        inv=np.zeros(m, np.int64),
        ibuf=np.zeros(m + 1, np.int64),
        fbuf=np.zeros((m, 4)),
        radix=np.zeros(RADIX + 1, np.int64),
        grid=np.zeros(4),
        dims=np.zeros(3, np.int64),
        candidates=np.zeros((max(n_spheres, 1), candidate_width), np.int64),
    )


def empty_tool_bins(max_cells, capacity):
    return ToolBins(start=np.zeros(max_cells + 1, np.int64),
                    items=np.zeros(max(int(capacity), 16), np.int64), n=np.zeros(1, np.int64))
