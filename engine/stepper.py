"""The time loop: one compiled call runs many steps.

Each step: rebuild the sphere lists when due (then the tool list), rebuild the tool list when
the tool or the spheres moved too far, forces (sphere pairs, walls, tool), integration, the
load on the tool and the tool's motion (``x += v dt``, after the spheres, as Yade's Newton
moves a kinematic facet).

Energy: the force and integration kernels add what each contact and each body dissipated to
rows of their own (see :class:`~.state.Energy`); the loop adds the rows to the totals in slot
and body order (so that the thread count does not matter) before it returns.
"""
import math

from numba import njit

from .contact.passes import (
    add_row_loads,
    sphere_pair_forces,
    sphere_tool_forces,
    sphere_wall_forces,
    sum_tool_load,
)
from .integrator import integrate
from .neighbours.rebuild import rebuild
from .state import (
    ACTIVE,
    C_ADHESIONS_BROKEN,
    C_ADHESIONS_FORMED,
    C_BONDS_BROKEN,
    C_BONDS_CREATED,
    C_ITER,
    C_NEED_REBUILD,
    C_NEED_TOOL_REBUILD,
    DIVERGED,
    E_DAMPING,
    E_FRICTION,
    E_TOOL_WORK,
    H_DISSIPATED,
    N_SLOT_ENERGY,
    OK,
)
from .neighbours.tool import rebuild_tool_list
from .vec import JIT


@njit(**JIT)
def largest_displacement(bodies):
    """``(largest, due)``: the largest member displacement since the last rebuild [m] (NaN if
    any is not finite) and whether a body has moved more than half its skin."""
    largest = 0.0
    due = False
    for b in range(bodies.mass.shape[0]):
        d = bodies.disp[b]
        if not d >= 0.0:
            return math.nan, True
        largest = max(largest, d)
        due |= d > 0.25 * bodies.skin[b] * bodies.skin[b]
    return math.sqrt(largest), due


@njit(**JIT)
def mark_rebuilds(bodies, mesh, settings, counters, has_tool):
    """After a step: flag the sphere lists for a rebuild when a body has moved more than half
    its skin, and the tool list when the tool's displacement plus the spheres' (bounded by
    the largest since the sphere rebuild, plus that at the tool list's rebuild) exceeds half
    the tool skin. Returns the largest displacement [m] (NaN: a position is not finite)."""
    largest, due = largest_displacement(bodies)
    if due:
        counters[C_NEED_REBUILD] = 1
    if has_tool:
        moved = math.sqrt((mesh.origin[0] - mesh.ref[0]) ** 2
                          + (mesh.origin[1] - mesh.ref[1]) ** 2
                          + (mesh.origin[2] - mesh.ref[2]) ** 2)
        if moved + largest + mesh.ref[3] > 0.5 * settings.tool_skin:
            counters[C_NEED_TOOL_REBUILD] = 1
    return largest


@njit(**JIT)
def _collect(lst, lost, reach, totals):
    """Add the pending energies of ``lst`` (live contacts' dissipation in their history rows,
    then rows ``0 .. reach-1`` of ``lost``) to ``totals`` in slot order, and clear them."""
    for k in range(lst.n[0]):
        if lst.flags[k] & ACTIVE:
            totals[E_FRICTION] += lst.hist[k, H_DISSIPATED]
            lst.hist[k, H_DISSIPATED] = 0.0
    for k in range(reach):
        for c in range(N_SLOT_ENERGY):
            totals[c] += lost[k, c]
            lost[k, c] = 0.0


@njit(**JIT)
def collect_energy(energy, pairs, wall_contacts, tool_contacts, reach):
    """Move the pending energies into ``energy.totals``; ``reach`` holds the largest slot
    counts of the (pair, wall, tool) lists since the last collection."""
    totals = energy.totals
    _collect(pairs, energy.pairs, reach[0], totals)
    _collect(wall_contacts, energy.walls, reach[1], totals)
    _collect(tool_contacts, energy.tool, reach[2], totals)
    for b in range(energy.bodies.shape[0]):
        totals[E_DAMPING] += energy.bodies[b]
        energy.bodies[b] = 0.0


@njit(**JIT)
def run_steps(bodies, spheres, walls, mesh, mats, models, pairs, wall_contacts, tool_contacts,
              hbuf, work, bins, settings, counters, clock, energy, n_steps):
    """Advance the scene by up to ``n_steps`` steps of ``settings.dt``.

    Returns ``(steps_done, status)``. A status other than OK stops the loop: a list overflow
    (the caller grows the list and calls again; the pending rebuild is retried) or DIVERGED
    (a non-finite position). ``clock[0]`` is the simulated time [s]; ``energy`` (an
    :class:`~.state.Energy` whose per-slot arrays match the lists' capacities) accumulates the
    dissipated energies and the tool's work.
    """
    has_tool = mesh.triangles.shape[0] > 0
    largest, _ = largest_displacement(bodies)
    reach = (pairs.n[0], wall_contacts.n[0], tool_contacts.n[0])  # slots written so far
    for step in range(n_steps):
        if counters[C_NEED_REBUILD]:
            status = rebuild(bodies, spheres, walls, pairs, wall_contacts, tool_contacts, hbuf,
                             work, settings, counters)
            if status != OK:
                collect_energy(energy, pairs, wall_contacts, tool_contacts, reach)
                return step, status
            reach = (max(reach[0], pairs.n[0]), max(reach[1], wall_contacts.n[0]), reach[2])
            largest = 0.0
        if has_tool and counters[C_NEED_TOOL_REBUILD]:
            status = rebuild_tool_list(spheres, mesh, tool_contacts, hbuf, work, bins, settings,
                                       counters, largest)
            if status != OK:
                collect_energy(energy, pairs, wall_contacts, tool_contacts, reach)
                return step, status
            reach = (reach[0], reach[1], max(reach[2], tool_contacts.n[0]))
        broken, created = sphere_pair_forces(bodies, spheres, mats, models, pairs, settings,
                                             energy.pairs)
        broken_walls, adhesions_broken, adhesions_formed = sphere_wall_forces(
            bodies, spheres, walls, mats, models, wall_contacts, settings, energy.walls)
        add_row_loads(wall_contacts, spheres.pair_load)
        broken_tool = 0
        if has_tool:
            broken_tool, tool_adhesions_broken, tool_adhesions_formed = sphere_tool_forces(
                bodies, spheres, mats, models, mesh, tool_contacts, settings, energy.tool)
            add_row_loads(tool_contacts, spheres.pair_load)
            adhesions_broken += tool_adhesions_broken
            adhesions_formed += tool_adhesions_formed
        counters[C_BONDS_BROKEN] += broken + broken_walls + broken_tool
        counters[C_BONDS_CREATED] += created
        counters[C_ADHESIONS_BROKEN] += adhesions_broken
        counters[C_ADHESIONS_FORMED] += adhesions_formed
        integrate(bodies, spheres, pairs, settings, energy.bodies)
        if has_tool:
            energy.totals[E_TOOL_WORK] += sum_tool_load(mesh, tool_contacts, settings.dt)
            for c in range(3):
                mesh.impulse[c] += settings.dt * mesh.force[c]
                mesh.impulse[3 + c] += settings.dt * mesh.torque[c]
                mesh.origin[c] += settings.dt * mesh.velocity[c]
        counters[C_ITER] += 1
        clock[0] += settings.dt
        largest = mark_rebuilds(bodies, mesh, settings, counters, has_tool)
        if not largest >= 0.0:
            collect_energy(energy, pairs, wall_contacts, tool_contacts, reach)
            return step + 1, DIVERGED
    collect_energy(energy, pairs, wall_contacts, tool_contacts, reach)
    return n_steps, OK
