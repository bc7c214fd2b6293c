"""The time loop: one compiled call runs many steps.

Each step: rebuild the sphere lists when due (then the tool list), rebuild the tool list when
the tool or the spheres moved too far, forces (sphere pairs, walls, tool), integration, the
load on the tool and the tool's motion (``x += v dt``, after the spheres, as Yade's Newton
moves a kinematic facet).
"""
import math

from numba import njit

from .forces import sphere_pair_forces, sphere_wall_forces
from .integrator import integrate
from .neighbours import rebuild
from .state import (
    C_BONDS_BROKEN,
    C_BONDS_CREATED,
    C_ITER,
    C_NEED_REBUILD,
    C_NEED_TOOL_REBUILD,
    DIVERGED,
    OK,
)
from .tool_contacts import rebuild_tool_list, sphere_tool_forces, sum_tool_load
from .vec import JIT


@njit(**JIT)
def _largest_displacement(bodies):
    """Largest member displacement since the last rebuild [m]; NaN if any is not finite."""
    largest = 0.0
    for b in range(bodies.mass.shape[0]):
        d = bodies.disp[b]
        if d > largest:
            largest = d
        elif not d >= 0.0:
            return math.nan
    return math.sqrt(largest)


@njit(**JIT)
def run_steps(bodies, spheres, walls, mesh, mats, mix, pairs, wall_contacts, tool_contacts,
              hbuf, work, bins, settings, counters, clock, n_steps):
    """Advance the scene by up to ``n_steps`` steps of ``settings.dt``.

    Returns ``(steps_done, status)``. A status other than OK stops the loop: a list overflow
    (the caller grows the list and calls again; the pending rebuild is retried) or DIVERGED
    (a non-finite position). ``clock[0]`` is the simulated time [s].
    """
    has_tool = mesh.triangles.shape[0] > 0
    largest = _largest_displacement(bodies)
    for step in range(n_steps):
        if counters[C_NEED_REBUILD]:
            status = rebuild(bodies, spheres, walls, pairs, wall_contacts, tool_contacts, hbuf,
                             work, settings, counters)
            if status != OK:
                return step, status
            largest = 0.0
        if has_tool and counters[C_NEED_TOOL_REBUILD]:
            status = rebuild_tool_list(spheres, mesh, tool_contacts, hbuf, work, bins, settings,
                                       counters, largest)
            if status != OK:
                return step, status
        broken, created = sphere_pair_forces(bodies, spheres, mats, mix, pairs, settings)
        broken_walls, _ = sphere_wall_forces(bodies, spheres, walls, mats, mix, wall_contacts,
                                             settings)
        broken_tool = 0
        if has_tool:
            broken_tool = sphere_tool_forces(bodies, spheres, mats, mix, mesh, tool_contacts,
                                             settings)
        counters[C_BONDS_BROKEN] += broken + broken_walls + broken_tool
        counters[C_BONDS_CREATED] += created
        integrate(bodies, spheres, pairs, wall_contacts, tool_contacts, settings)
        if has_tool:
            sum_tool_load(mesh, tool_contacts)
            for c in range(3):
                mesh.impulse[c] += settings.dt * mesh.force[c]
                mesh.impulse[3 + c] += settings.dt * mesh.torque[c]
                mesh.origin[c] += settings.dt * mesh.velocity[c]
        counters[C_ITER] += 1
        clock[0] += settings.dt
        largest = _largest_displacement(bodies)
        if not largest >= 0.0:
            return step + 1, DIVERGED
        if largest > 0.5 * settings.skin:
            counters[C_NEED_REBUILD] = 1
        if has_tool:
            moved = math.sqrt((mesh.origin[0] - mesh.ref[0]) ** 2
                              + (mesh.origin[1] - mesh.ref[1]) ** 2
                              + (mesh.origin[2] - mesh.ref[2]) ** 2)
            if moved + largest + mesh.ref[3] > 0.5 * settings.tool_skin:
                counters[C_NEED_TOOL_REBUILD] = 1
    return n_steps, OK
