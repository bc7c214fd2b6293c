"""The time loop: one compiled call runs many steps (rebuild when due, forces, integration)."""
from numba import njit

from .forces import sphere_pair_forces, sphere_wall_forces
from .integrator import integrate
from .neighbours import rebuild
from .state import C_BONDS_BROKEN, C_BONDS_CREATED, C_ITER, C_NEED_REBUILD, DIVERGED, OK
from .vec import JIT


@njit(**JIT)
def run_steps(bodies, spheres, walls, mats, mix, pairs, wall_contacts, hbuf, work, settings,
              counters, clock, n_steps):
    """Advance the scene by up to ``n_steps`` steps of ``settings.dt``.

    Returns ``(steps_done, status)``. A status other than OK stops the loop: a list overflow
    (the caller grows the list and calls again; the pending rebuild is retried) or DIVERGED
    (a non-finite position). ``clock[0]`` is the simulated time [s].
    """
    half_skin2 = 0.25 * settings.skin * settings.skin
    nb = bodies.mass.shape[0]
    for step in range(n_steps):
        if counters[C_NEED_REBUILD]:
            status = rebuild(bodies, spheres, walls, pairs, wall_contacts, hbuf, work, settings,
                             counters)
            if status != OK:
                return step, status
        broken, created = sphere_pair_forces(bodies, spheres, mats, mix, pairs, settings)
        broken_walls, _ = sphere_wall_forces(bodies, spheres, walls, mats, mix, wall_contacts,
                                             settings)
        counters[C_BONDS_BROKEN] += broken + broken_walls
        counters[C_BONDS_CREATED] += created
        integrate(bodies, spheres, pairs, wall_contacts, settings)
        counters[C_ITER] += 1
        clock[0] += settings.dt
        largest = 0.0
        for b in range(nb):
            d = bodies.disp[b]
            if d > largest:
                largest = d
            elif not d >= 0.0:  # NaN
                return step + 1, DIVERGED
        if largest > half_skin2:
            counters[C_NEED_REBUILD] = 1
    return n_steps, OK
