"""Golden scenes: the whole state of four short runs, recorded to prove refactors bit for bit.

Each scene is built from a seed with the public engine API only and run for a few hundred
steps; :func:`record` turns the final state into arrays that do not depend on the engine's
internal layout: bodies and spheres in the order the builder numbered them, contacts as rows
sorted by (sphere, partner kind, partner id) with their history, force and bond flag, and the
energy ledger and tool force of the run. ``tests/engine/golden/<scene>.npz`` holds what the
engine gave on one thread when the scene was recorded (``python tests/engine/golden.py``
writes them); ``test_golden.py`` compares fresh runs on 1 and 2 threads with
``np.array_equal``.

Scenes (soft 300-clump beds in a 120 x 60 mm box, E = 1e5 Pa):
    ``frictional_box``: loose clumps falling and settling under gravity (rebuilds, sorts,
        Coulomb sliding, wall contacts);
    ``cohesive_box``: a settled bed bonded (Cn = Cs = 3 kPa, rolling and twisting moments),
        then sheared (its upper half pushed one way, the lower half the other): bonds break;
    ``dashpots``: the frictional bed with contact dashpots (beta = 0.3) and local damping 0.2;
    ``tool_pass``: a plate 30 mm wide, 15 mm deep, at 1 m/s through the cohesive bed with
        the walls of the box (sphere-wall and sphere-tool contacts, tool work).
"""
import math
import sys
from pathlib import Path

import numba
import numpy as np

from soilbin.engine import Material, Simulation
from soilbin.engine.mesh import distances_to_mesh, make_mesh
from soilbin.engine.scene import remove_bodies
from soilbin.engine.state import ACTIVE, BONDED

sys.path.insert(0, str(Path(__file__).resolve().parent))
from beds import soft_clump_box  # noqa: E402

FOLDER = Path(__file__).resolve().parent / "golden"
SCENES = ("frictional_box", "cohesive_box", "dashpots", "tool_pass")
THREADS = (1, 2)
G = 9.81
RHO = 2600.0
STEPS = 1500


def _bed():
    """300 clumps dropped into the box and settled for 3,000 steps (damping 0.8)."""
    scene, _ = soft_clump_box((0.12, 0.06, 0.3), seed=7, density=RHO)
    sim = Simulation(scene, gravity=(0, 0, -G), damping=0.8)
    sim.run(3000)
    return scene


def _cohesive(beta=0.0):
    return Material(1e5, 0.3, math.radians(30), RHO, kind="cohfrict", normal_cohesion=3e3,
                    shear_cohesion=3e3, eta_roll=0.05, moment_law=True, viscous_damping=beta)


def _switch(scene, soil):
    steel = Material(1e5, 0.3, math.radians(20), RHO)
    scene.set_materials([soil, steel])
    scene.walls.material[:] = 1


def scene_run(name, threads):
    """Build and run scene ``name`` on ``threads`` Numba threads; returns the simulation."""
    numba.set_num_threads(threads)
    if name == "frictional_box":
        scene, _ = soft_clump_box((0.12, 0.06, 0.3), seed=7, density=RHO)
        sim = Simulation(scene, gravity=(0, 0, -G), damping=0.2, threads=threads)
        sim.run(STEPS)
        return sim
    scene = _bed()
    if name == "dashpots":
        _switch(scene, Material(1e5, 0.3, math.radians(30), RHO, viscous_damping=0.3))
        sim = Simulation(scene, gravity=(0, 0, -G), damping=0.2, threads=threads)
        scene.bodies.vel[:, 0] += 0.05  # a push along the box: the dashpots work
        sim.run(STEPS)
        return sim
    _switch(scene, _cohesive())
    if name == "cohesive_box":
        sim = Simulation(scene, gravity=(0, 0, -G), damping=0.0, always_use_moment_law=True,
                         threads=threads)
        sim.run(1)
        sim.set_cohesion_now()
        z = scene.bodies.pos[:, 2]
        scene.bodies.vel[:, 0] = np.where(z > np.median(z), 0.3, -0.3)  # shear: bonds break
        sim.run(STEPS)
        return sim
    plate = np.array([[0, 0.015, 0.01], [0, 0.045, 0.01], [0, 0.045, 0.21], [0, 0.015, 0.21]])
    scene.mesh = make_mesh(plate, [[0, 1, 2], [0, 2, 3]], material=1, origin=(0.02, 0, 0),
                           velocity=(1.0, 0, 0))
    inside = distances_to_mesh(scene.mesh, scene.spheres.pos) < scene.spheres.radius
    remove = np.zeros(scene.n_bodies, bool)
    remove[scene.spheres.body[inside]] = True
    scene = remove_bodies(scene, remove)
    sim = Simulation(scene, gravity=(0, 0, -G), damping=0.0, always_use_moment_law=True,
                     threads=threads)
    sim.run(1)
    sim.set_cohesion_now()
    sim.run(STEPS)
    return sim


def _contacts(scene, lst, kind):
    """Active slots of one contact list as rows sorted by (sphere a, kind, partner)."""
    n = int(lst.n[0])
    live = np.flatnonzero(lst.flags[:n] & ACTIVE)
    a = scene.spheres.ident[lst.a[live]]
    b = scene.spheres.ident[lst.b[live]] if kind == 0 else lst.b[live]
    order = np.lexsort((b, a))
    live, a, b = live[order], a[order], b[order]
    out = lst.out[lst.out_row[live]]
    return dict(ids=np.stack([a, np.full_like(a, kind), b], axis=1),
                bonded=(lst.flags[live] & BONDED) != 0, hist=lst.hist[live], force=out)


def record(sim):
    """The final state of ``sim`` as a dict of arrays in builder order (see the module)."""
    sc = sim.scene
    bo, so = sc.body_order(), sc.sphere_order()
    arrays = {f"body_{k}": getattr(sc.bodies, k)[bo]
              for k in ("pos", "quat", "vel", "angvel", "angmom", "force", "torque")}
    arrays.update({f"sphere_{k}": getattr(sc.spheres, k)[so] for k in ("pos", "vel")})
    for kind, (name, lst) in enumerate((("pairs", sc.pairs), ("walls", sc.wall_contacts),
                                        ("tool", sc.tool_contacts))):
        for key, value in _contacts(sc, lst, kind).items():
            arrays[f"{name}_{key}"] = value
    e = sim.energy()
    arrays["energy_names"] = np.array(sorted(e))
    arrays["energy"] = np.array([e[k] for k in sorted(e)])
    arrays["tool_load"] = np.concatenate([sc.mesh.force, sc.mesh.torque, sc.mesh.origin])
    arrays["counters"] = np.array([sim.iteration, sim.rebuilds, sim.bonds_created,
                                   sim.bonds_broken])
    return arrays


def path(name):
    return FOLDER / f"{name}.npz"


def write_all():
    FOLDER.mkdir(exist_ok=True)
    for name in SCENES:
        np.savez_compressed(path(name), **record(scene_run(name, 1)))
        print("wrote", path(name))


if __name__ == "__main__":
    write_all()
