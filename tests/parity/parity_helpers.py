"""Parity with Yade 2023.02a: helpers shared by the test modules.

Every case builds a scene with the engine's :class:`SceneBuilder`, exports it with
:mod:`soilbin.workflow.interop.yade_export` *before* the engine runs it, runs the same phases in Yade
(``yade -n -x -j1``, one thread: the machine's two cores are shared) and in the engine, and
compares what both recorded. The suite is marked ``yade`` (excluded from the default run by
``addopts``) and skips with a clear reason when the ``yade`` command is absent.

Relative error of a history: ``max_t |engine - yade| / max_t |yade|`` over all components,
i.e. the worst deviation relative to the history's own peak (a pointwise relative error is
meaningless where a force crosses zero).
"""
import numpy as np

from soilbin.engine.state import ACTIVE, O_FORCE
from soilbin.workflow.interop.yade_export import Phase, Recording, export_script
from soilbin.workflow.interop.yade_records import SPHERE, run_script

YADE_REASON = ("Yade is not installed (no `yade` command): the parity suite needs the Debian "
               "package `yade` (apt-get install -y yade)")
YADE_TIMEOUT = 300  # s, for one script (the slowest case runs ~1 min), below CI's bound


def rel_err(engine, yade):
    """``max |engine - yade| / max |yade|`` (see the module docstring)."""
    engine = np.asarray(engine, float)
    yade = np.asarray(yade, float)
    assert engine.shape == yade.shape, (engine.shape, yade.shape)
    scale = np.abs(yade).max()
    return float(np.abs(engine - yade).max() / scale) if scale > 0 else float(
        np.abs(engine).max())


def record_engine(sim, recording, rows, step):
    """Append one row of the columns of :class:`Recording` (the script's ``record()``) for
    ``step``, the steps taken since the export (Yade's iterations start at 0)."""
    sc = sim.scene
    row = [step]
    order = sc.body_order()
    b = sc.bodies
    for bid in recording.bodies:
        i = order[bid]
        row += [*b.pos[i], *b.vel[i], *b.angvel[i], *b.force[i], *b.torque[i]]
    if recording.tool:
        row += list(sc.mesh.force)
    if recording.contacts:
        row += [sum(sim.n_contacts()), sum(sim.n_bonds())]
    rows.append(row)


def columns(recording):
    names = ["step"]
    for bid in recording.bodies:
        for q in ("pos", "vel", "angvel", "force", "torque"):
            names += [f"b{bid}_{q}_{c}" for c in "xyz"]
    if recording.tool:
        names += [f"tool_force_{c}" for c in "xyz"]
    if recording.contacts:
        names += ["contacts", "bonds"]
    return names


def as_series(names, rows):
    data = np.array(rows, float).reshape(-1, len(names))
    out = {n: data[:, k] for k, n in enumerate(names)}
    for n in names:
        if n.endswith("_x"):
            base = n[:-2]
            out[base] = np.column_stack([out[base + "_x"], out[base + "_y"], out[base + "_z"]])
    return out


def run_engine(sim, phases, recording, on_phase=None):
    """Run ``phases`` in the engine as the script runs them in Yade; returns
    ``(series, phase_info)`` with the recorder's columns and, per phase, its steps."""
    rows = []
    info = {}
    start = sim.iteration
    for k, ph in enumerate(phases):
        name = ph.name or f"phase{k}"
        if ph.cohesion_now:
            sim.set_cohesion_now()
        if ph.damping is not None:
            sim.damping = ph.damping
        it0 = sim.iteration
        if ph.settle_threshold is not None:
            sim.settle(ph.settle_threshold, ph.check_every, ph.steps)
        elif recording.every > 0:
            for _ in range(ph.steps):
                sim.run(1)
                if (sim.iteration - start) % recording.every == 0:
                    record_engine(sim, recording, rows, sim.iteration - start)
        else:
            sim.run(ph.steps)
        info[name] = dict(steps=sim.iteration - it0, unbalanced_force=sim.unbalanced_force())
        if on_phase is not None:
            on_phase(name, sim)
    return as_series(columns(recording), rows), info


def run_yade(scene, sim, phases, recording, work_dir, clump_mass="engine", threads=1,
             timeout=YADE_TIMEOUT):
    """Export ``scene`` (not yet run) with ``sim``'s settings and run it in Yade."""
    text = export_script(scene, sim, work_dir, phases, recording, clump_mass=clump_mass)
    return run_script(text, work_dir, threads=threads, timeout=timeout)


def both(make_sim, phases, recording, work_dir, clump_mass="engine"):
    """``(engine series, yade records, engine sim)``: ``make_sim()`` builds a fresh
    :class:`Simulation`; it is exported first, then run by the engine."""
    sim = make_sim()
    yade = run_yade(sim.scene, sim, phases, recording, work_dir, clump_mass)
    engine, _ = run_engine(sim, phases, recording)
    return engine, yade, sim


def engine_contact_forces(scene):
    """Active contacts of every list as ``{(kind, id1, id2): force on id2 [N]}`` in Yade's
    order: kind 0 (SPHERE) for a sphere pair, keyed by the two sphere ids (the builder's)
    smaller first; 1 (WALL) or 2 (TOOL) keyed by the wall or triangle, then the sphere."""
    ident = scene.spheres.ident
    out = {}
    for kind, lst in enumerate((scene.pairs, scene.wall_contacts, scene.tool_contacts)):
        n = int(lst.n[0])
        for k in np.flatnonzero(lst.flags[:n] & ACTIVE):
            a = int(ident[lst.a[k]])
            f_a = lst.out[lst.out_row[k], O_FORCE:O_FORCE + 3].copy()  # a copy: rows change later
            if kind == SPHERE:
                b = int(ident[lst.b[k]])
                out[(kind, a, b) if a < b else (kind, b, a)] = -f_a if a < b else f_a
            else:  # the output of a wall's or triangle's slot is the force on the sphere
                out[(kind, int(lst.b[k]), a)] = f_a
    return out


def yade_contact_forces(dump):
    """The same from a Yade dump (Yade's force on its body 2 is ``normalForce +
    shearForce``)."""
    out = {}
    for ka, ea, kb, eb, *f in dump["contacts"]:
        f2 = np.array(f[0:3]) + np.array(f[3:6])
        ka, ea, kb, eb = int(ka), int(ea), int(kb), int(eb)
        if ka == SPHERE and kb == SPHERE and ea > eb:
            out[(SPHERE, eb, ea)] = -f2
        else:
            out[(kb if ka == SPHERE else ka, ea, eb)] = f2
    return out


def contact_table(forces):
    """``(sphere, kind of the other side, its id, |force| [N])`` rows of a keyed contact dict
    (:func:`engine_contact_forces`, :func:`yade_contact_forces`)."""
    rows = [(i1, kind, i2) if kind == SPHERE else (i2, kind, i1) for kind, i1, i2 in forces]
    norms = [np.linalg.norm(f) for f in forces.values()]
    return np.column_stack([np.array(rows, float).reshape(-1, 3), norms])


__all__ = ["Phase", "Recording", "YADE_REASON", "both", "columns", "contact_table",
           "engine_contact_forces", "rel_err", "run_engine", "run_yade", "yade_contact_forces"]
