"""Per-phase timing of the engine's step, for the throughput benchmark.

:func:`timed_steps` advances a :class:`~soilbin.engine.Simulation` by calling the compiled
kernels of :func:`soilbin.engine.stepper.run_steps` one at a time from Python, in the
stepper's order and with its rebuild triggers, and adds the wall time of every call to its
phase. The state it produces is the stepper's (the benchmark checks this). The cost of each
call from Python (unboxing the scene's arrays, waking the threads) lands in the phase it
calls, so the small phases (walls, tool) read larger than their kernels take.
"""
import time

from soilbin.engine import stepper
from soilbin.engine.contact.passes import (
    add_row_loads,
    sphere_pair_forces,
    sphere_tool_forces,
    sphere_wall_forces,
    sum_tool_load,
)
from soilbin.engine.integrator import integrate
from soilbin.engine.neighbours.rebuild import rebuild
from soilbin.engine.neighbours.tool import rebuild_tool_list
from soilbin.engine.state import C_ITER, C_NEED_REBUILD, C_NEED_TOOL_REBUILD, E_TOOL_WORK, OK

PHASES = ("rebuild", "pairs", "walls", "tool", "integrate", "other")


def _step_growing_lists(sim, energy, reach):
    """After a rebuild overflowed: collect the pending energies, let ``sim.run(1)`` grow the
    list and take the step; returns the new ``(energy, largest displacement, reach)``."""
    sc = sim.scene
    stepper.collect_energy(energy, sc.pairs, sc.wall_contacts, sc.tool_contacts, reach)
    sim.run(1)
    return (sim._energy, stepper.largest_displacement(sc.bodies)[0],
            (sc.pairs.n[0], sc.wall_contacts.n[0], sc.tool_contacts.n[0]))


def timed_steps(sim, n_steps):
    """Advance ``sim`` by ``n_steps`` steps; returns ``{phase: seconds}`` (PHASES) and the
    total wall time. The kernels run with the simulation's threads and chunks
    (``Simulation.parallel_loops``). A step whose list rebuild overflows is taken by
    ``sim.run(1)``, which grows the list (its time counts as rebuild)."""
    with sim.parallel_loops():
        return _timed_steps(sim, n_steps)


def _timed_steps(sim, n_steps):
    sc = sim.scene
    settings = sim.settings()
    sim.run(0)  # sizes the energy ledger
    energy = sim._energy
    times = dict.fromkeys(PHASES, 0.0)
    has_tool = sc.mesh.triangles.shape[0] > 0
    clock = time.perf_counter
    t_start = clock()
    largest, _ = stepper.largest_displacement(sc.bodies)
    reach = (sc.pairs.n[0], sc.wall_contacts.n[0], sc.tool_contacts.n[0])
    step = 0
    while step < n_steps:
        t0 = clock()
        if sc.counters[C_NEED_REBUILD]:
            if rebuild(sc.bodies, sc.spheres, sc.walls, sc.pairs, sc.wall_contacts,
                       sc.tool_contacts, sc.history_buffer, sc.workspace, settings,
                       sc.counters) != OK:
                energy, largest, reach = _step_growing_lists(sim, energy, reach)
                times["rebuild"] += clock() - t0
                step += 1
                continue
            reach = (max(reach[0], sc.pairs.n[0]), max(reach[1], sc.wall_contacts.n[0]),
                     reach[2])
            largest = 0.0
        t1 = clock()
        if has_tool and sc.counters[C_NEED_TOOL_REBUILD]:
            if rebuild_tool_list(sc.spheres, sc.mesh, sc.tool_contacts, sc.history_buffer,
                                 sc.workspace, sc.tool_bins, settings, sc.counters,
                                 largest) != OK:
                energy, largest, reach = _step_growing_lists(sim, energy, reach)
                times["tool"] += clock() - t1
                step += 1
                continue
            reach = (reach[0], reach[1], max(reach[2], sc.tool_contacts.n[0]))
        t2 = clock()
        sphere_pair_forces(sc.bodies, sc.spheres, sc.materials, sc.models, sc.pairs, settings,
                           energy.pairs)
        t3 = clock()
        sphere_wall_forces(sc.bodies, sc.spheres, sc.walls, sc.materials, sc.models,
                           sc.wall_contacts, settings, energy.walls)
        add_row_loads(sc.wall_contacts, sc.spheres.pair_load)
        t4 = clock()
        if has_tool:
            sphere_tool_forces(sc.bodies, sc.spheres, sc.materials, sc.models, sc.mesh,
                               sc.tool_contacts, settings, energy.tool)
            add_row_loads(sc.tool_contacts, sc.spheres.pair_load)
        t5 = clock()
        integrate(sc.bodies, sc.spheres, sc.pairs, settings, energy.bodies)
        t6 = clock()
        mesh = sc.mesh
        if has_tool:
            energy.totals[E_TOOL_WORK] += sum_tool_load(mesh, sc.tool_contacts, settings.dt)
            mesh.impulse[:3] += settings.dt * mesh.force
            mesh.impulse[3:] += settings.dt * mesh.torque
            mesh.origin[:] += settings.dt * mesh.velocity
        sc.counters[C_ITER] += 1
        sc.clock[0] += settings.dt
        largest = stepper.mark_rebuilds(sc.bodies, mesh, settings, sc.counters, has_tool)
        t7 = clock()
        times["rebuild"] += t1 - t0
        times["tool"] += (t2 - t1) + (t5 - t4)
        times["pairs"] += t3 - t2
        times["walls"] += t4 - t3
        times["integrate"] += t6 - t5
        times["other"] += t7 - t6
        step += 1
    t0 = clock()
    stepper.collect_energy(energy, sc.pairs, sc.wall_contacts, sc.tool_contacts, reach)
    times["other"] += clock() - t0
    return times, clock() - t_start
