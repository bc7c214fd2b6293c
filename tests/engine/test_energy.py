"""Energy terms of a run (Simulation.energy()) against analytic results and the balance
``tool_work = delta(kinetic + gravity_potential + elastic) + friction + bond_rupture +
adhesion_rupture + erased_elastic + viscous + damping``."""
import math
import os
import tempfile

import numba
import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.massprops import matrix_from_quaternion
from soilbin.engine.mesh import distances_to_mesh, make_mesh
from soilbin.engine.scene import remove_bodies
from soilbin.engine.snapshot import load_scene, save_scene

from beds import soft_clump_box

G = 9.81
E, R, RHO = 1e7, 0.01, 2600.0
LOSSES = ("friction_dissipated", "bond_rupture", "erased_elastic", "damping_dissipated",
          "viscous_dissipated", "adhesion_rupture")


def mechanical(e):
    return e["kinetic"] + e["gravity_potential"] + e["elastic"]


def imbalance(e0, e):
    """``tool_work - delta(mechanical) - losses`` between two energy() readings [J]."""
    losses = sum(e[k] - e0[k] for k in LOSSES)
    return (e["tool_work"] - e0["tool_work"]) - (mechanical(e) - mechanical(e0)) - losses


def test_kinetic_energy_of_a_spinning_clump_and_a_sphere():
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    w = np.array([3.0, -2.0, 5.0])
    b.add_clump([[0, 0, 0], [0.015, 0, 0], [0, 0.012, 0.003]], [0.01, 0.008, 0.006], m,
                velocity=(0.1, 0, 0.2), angular_velocity=w)
    b.add_sphere((1, 0, 0), R, m, velocity=(0, 0.3, 0))
    b.add_sphere((2, 0, 0), R, m, velocity=(5, 0, 0), dynamic=False)  # not counted
    scene = b.build()
    sim = Simulation(scene)
    bd = scene.bodies
    expected = 0.5 * bd.mass[0] * 0.05 + 0.5 * bd.mass[1] * 0.09
    w_body = matrix_from_quaternion(bd.quat[0]).T @ w
    expected += 0.5 * np.sum(bd.inertia[0] * w_body**2)
    assert sim.kinetic_energy() == pytest.approx(expected, rel=1e-13)
    assert sim.energy()["kinetic"] == sim.kinetic_energy()


def test_free_fall_with_local_damping_dissipates_the_lost_mechanical_energy():
    """A falling sphere with damping 0.2 accelerates at 0.8 g: the damping force 0.2 m g acts
    against the motion, so it takes 0.2 m g per metre of fall, a quarter of the kinetic energy
    gained, and exactly what kinetic plus potential energy lose."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    b.add_sphere((0, 0, 1.0), R, m)
    sim = Simulation(b.build(), gravity=(0, 0, -G), damping=0.2)
    e0 = sim.energy()
    sim.run(4000)
    e = sim.energy()
    lost = (e0["kinetic"] + e0["gravity_potential"]) - (e["kinetic"] + e["gravity_potential"])
    assert e["damping_dissipated"] > 0
    # the leapfrog's energy changes are exact: round-off only
    assert e["damping_dissipated"] == pytest.approx(lost, rel=1e-9)
    assert e["damping_dissipated"] == pytest.approx(0.25 * e["kinetic"], rel=1e-9)
    mass = sim.scene.bodies.mass[0]
    fall = 1.0 - sim.scene.bodies.pos[0, 2]
    # the dissipation is counted with each step's mean velocity, the positions with the
    # velocity at the half step: they differ by half the last step's drop
    last_step = sim.dt * abs(sim.scene.bodies.vel[0, 2]) / fall
    assert e["damping_dissipated"] == pytest.approx(0.2 * mass * G * fall, rel=last_step)
    assert e["friction_dissipated"] == e["elastic"] == e["tool_work"] == 0.0
    # and without damping there is none
    sim.damping = 0.0
    sim.reset_energy()
    sim.run(100)
    assert sim.energy()["damping_dissipated"] == 0.0


def impact(friction_angle, vy):
    """Two spheres colliding at 1 m/s (plus ``vy`` [m/s] sideways) without damping; returns
    the worst relative drift of kinetic + elastic + dissipated energy over the contact, the
    bound kn (v dt)^2 / 8 of the drift at its onset and at its end (relative), and the last
    energies."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, friction_angle, RHO))
    b.add_sphere((0, 0, 0), R, m, velocity=(0.5, vy, 0))
    b.add_sphere((2 * R + 1e-4, 0, 0), R, m, velocity=(-0.5, 0, 0))
    sim = Simulation(b.build(), damping=0.0)
    total0 = sim.energy()["kinetic"]
    onset_bound = 2 * (E * R * (1.0 * sim.dt) ** 2 / 8) / total0
    worst = peak = 0.0
    touched = False
    for _ in range(2000):
        sim.run(1)
        e = sim.energy()
        total = e["kinetic"] + e["elastic"] + e["friction_dissipated"] + e["erased_elastic"]
        worst = max(worst, abs(total / total0 - 1.0))
        if sim.n_contacts()[0]:
            touched = True
            peak = max(peak, e["elastic"] / total0)
        elif touched:
            break
    assert touched and not sim.n_contacts()[0]
    return worst, onset_bound, peak, e


def test_elastic_impact_conserves_kinetic_plus_elastic():
    """Head-on, kinetic plus elastic energy is conserved at every step of the contact: the
    energies are reported at one time level (the springs' energy is moved to the velocities'
    half step), where the leapfrog's exchange is exact for linear springs; what remains is
    the contact's onset and end inside a step, at most kn (v dt)^2 / 8 each (0.24 %)."""
    worst, bound, peak, _ = impact(0.0, 0.0)
    assert peak > 0.9  # the springs took the energy
    assert bound < 3e-3
    assert worst < bound  # 7.7e-4 measured


def test_oblique_frictional_impact_conserves_energy_with_friction():
    """Sideways at 1.5 m/s with friction: the spheres slide, then roll off each other. The
    drift stays below 0.2 % (8.8e-4 measured): besides the onset and the end of the contact,
    Yade's incident velocity for sphere pairs moves the shear spring with the ratcheting
    correction (R1 + R2) / (R1 + R2 - un) and full radii while the forces act at arms
    R - un/2, a mismatch of order un / R (~1 %) of the shear spring's work (a variant with
    consistent kinematics drifts by 1.8e-4)."""
    worst, _, peak, e = impact(math.radians(30), 1.5)
    assert peak > 0.1
    assert e["friction_dissipated"] > 0.0 and e["erased_elastic"] > 0.0
    assert worst < 2e-3


def test_block_sliding_on_a_plane_dissipates_mu_m_g_d():
    """A flat clump of four spheres rests on a frictional floor, is pushed at 0.5 m/s and
    slides to rest: friction dissipates the kinetic energy it had, mu m g d over the slide
    distance d = v^2 / (2 mu g). The block is wide (members 8 R apart) so that the friction
    below the centre of mass barely rocks it."""
    phi = math.radians(30)
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, phi, RHO))
    b.add_wall((0, 0, 0), (0, 0, 1), m)
    b.add_clump([[x, y, R] for x in (-4 * R, 4 * R) for y in (-4 * R, 4 * R)], [R] * 4, m)
    scene = b.build()
    sim = Simulation(scene, gravity=(0, 0, -G), damping=0.8)
    sim.run(3000)  # settle on the floor
    assert sim.kinetic_energy() < 1e-20
    sim.damping = 0.0
    v0 = 0.5
    scene.bodies.vel[0] = (v0, 0, 0)
    scene.spheres.vel[:] = scene.bodies.vel[scene.spheres.body]
    sim.reset_energy()
    e0 = sim.energy()
    x0 = scene.bodies.pos[0, 0]
    while scene.bodies.vel[0, 0] > 0:
        sim.run(10)
    sim.run(100)
    e = sim.energy()
    mass = scene.bodies.mass[0]
    mu = math.tan(phi)
    d = scene.bodies.pos[0, 0] - x0
    assert d == pytest.approx(v0**2 / (2 * mu * G), rel=1e-3)
    friction = e["friction_dissipated"]
    assert friction == pytest.approx(0.5 * mass * v0**2, rel=1e-3)
    assert friction == pytest.approx(e0["kinetic"] - e["kinetic"], rel=1e-3)
    assert friction == pytest.approx(mu * mass * G * d, rel=1e-3)
    # the balance closes to Yade's slip formula at the start of sliding, which counts the
    # first step's slip at the full Coulomb force (the springs saturate within one step)
    assert abs(imbalance(e0, e)) < 5e-4 * friction


def cohesive(**kw):
    base = dict(young=E, poisson=0.3, friction_angle=math.radians(30), density=1000.0,
                kind="cohfrict", normal_cohesion=1e5, shear_cohesion=1e5)
    base.update(kw)
    return Material(**base)


def kinematic_pair(material, gap, velocity, dt=1e-5):
    """Sphere a fixed at the origin, sphere b at distance 2R - gap on +x moving at
    ``velocity``; both kinematic, so that displacements are exact."""
    b = SceneBuilder()
    m = b.add_material(material)
    b.add_sphere((0, 0, 0), R, m, dynamic=False)
    b.add_sphere((2 * R - gap, 0, 0), R, m, velocity=velocity, dynamic=False)
    sim = Simulation(b.build(), dt=dt, damping=0.0, sort_interval=0)
    sim.run(1)
    assert sim.set_cohesion_now() == 1
    return sim


def test_bond_pulled_apart_releases_fn_squared_over_2_kn():
    v = 1e-3  # m/s: the force grows by kn v dt = 1e-3 N per step, the strength is 10 N
    sim = kinematic_pair(cohesive(), 1e-4, (v, 0, 0))
    kn = E * R
    adhesion = 1e5 * R * R
    before = None
    while sim.bonds_broken == 0:
        before = sim.energy()
        sim.run(1)
    e = sim.energy()
    # the bond breaks in the first step whose force exceeds the strength, by less than a
    # step's increment: the released energy is Fn^2/(2 kn) at that force
    low, high = adhesion**2 / (2 * kn), (adhesion + kn * v * sim.dt) ** 2 / (2 * kn)
    assert low < e["bond_rupture"] <= high
    assert high / low - 1 < 1e-3
    assert before["elastic"] == pytest.approx(low, rel=1e-3)  # stored until the break
    assert e["elastic"] == 0.0 and sum(sim.n_contacts()) == 0
    assert e["friction_dissipated"] == e["erased_elastic"] == 0.0


def test_bond_broken_in_shear_releases_the_spring_above_the_friction_cap():
    """A bond sheared at constant overlap breaks when |Fs| exceeds Cs R^2 + Fn tan(phi); the
    contact goes on frictional with |Fs| = Fn tan(phi), so the bond releases
    ((Cs R^2 + Fn tan(phi))^2 - (Fn tan(phi))^2) / (2 ks)."""
    v = 1e-2  # shear increment ks v dt = 3e-3 N per step
    sim = kinematic_pair(cohesive(shear_cohesion=2e4), 1e-4, (0, v, 0))
    kn, ks = E * R, 0.3 * E * R
    pos = sim.scene.bodies.pos
    while sim.bonds_broken == 0:
        fn = kn * (2 * R - np.linalg.norm(pos[1] - pos[0]))  # the overlap the step sees
        sim.run(1)
    e = sim.energy()
    cap = fn * math.tan(math.radians(30))
    strength = 2e4 * R * R + cap
    low = (strength**2 - cap**2) / (2 * ks)
    high = ((strength + ks * v * sim.dt) ** 2 - cap**2) / (2 * ks)
    assert low < e["bond_rupture"] <= high
    assert high / low - 1 < 1e-2
    assert e["friction_dissipated"] == 0.0  # the breaking step's excess goes to the rupture
    assert sim.n_contacts()[0] == 1  # the contact goes on, frictional


RHO_SOIL = 2600.0


@pytest.fixture(scope="module")
def small_bed():
    """300 soft clumps (r <= 4 mm, E = 1e5 Pa) settled in a 120 x 60 mm box, 25 mm deep."""
    scene, _ = soft_clump_box((0.12, 0.06, 0.3), seed=3, density=RHO_SOIL)
    sim = Simulation(scene, gravity=(0, 0, -G), damping=0.8)
    sim.run(15_000)
    return scene


def tool_pass(bed, threads, damping, steps, beta=0.0, adhesion=0.0):
    """The bed switched to the cohesive law (bonds, rolling resistance, elastic twist), a
    plate 30 mm wide reaching 15 mm into it and moving at 0.2 m/s, contact dashpots of
    damping ratio ``beta``, the soil's adhesion to the plate and the walls ``adhesion``
    [Pa] (normal and shear); returns the simulation and the energies just after bonding."""
    with tempfile.TemporaryDirectory() as tmp:  # a private copy of the bed
        path = os.path.join(tmp, "bed.npz")
        save_scene(path, bed)
        scene, _ = load_scene(path)
    soil = Material(1e5, 0.3, math.radians(30), RHO_SOIL, kind="cohfrict",
                    normal_cohesion=3e3, shear_cohesion=3e3, eta_roll=0.05, moment_law=True,
                    viscous_damping=beta)
    steel = Material(1e5, 0.3, math.radians(20), RHO_SOIL, adhesion_normal=adhesion,
                     adhesion_shear=adhesion)
    scene.set_materials([soil, steel])
    scene.walls.material[:] = 1
    plate = np.array([[0, 0.015, 0.01], [0, 0.045, 0.01], [0, 0.045, 0.21], [0, 0.015, 0.21]])
    scene.mesh = make_mesh(plate, [[0, 1, 2], [0, 2, 3]], material=1, origin=(0.02, 0, 0),
                           velocity=(0.2, 0, 0))
    inside = distances_to_mesh(scene.mesh, scene.spheres.pos) < scene.spheres.radius
    remove = np.zeros(scene.n_bodies, bool)
    remove[scene.spheres.body[inside]] = True
    scene = remove_bodies(scene, remove)
    sim = Simulation(scene, gravity=(0, 0, -G), damping=damping, always_use_moment_law=True,
                     threads=threads)
    sim.run(1)
    assert sim.set_cohesion_now() > 300
    assert (sim.set_adhesion_now() > 10) == (adhesion > 0)  # the bed on the walls
    sim.reset_energy()
    e0 = sim.energy()
    sim.run(steps)
    return sim, e0


@pytest.mark.parametrize("damping, beta, adhesion",
                         [(0.0, 0.0, 0.0), (0.2, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 3e3)])
def test_tool_pass_energy_balance(small_bed, damping, beta, adhesion):
    """The tool's work equals the change of kinetic, potential and elastic energy plus the
    dissipated energies, within 1.5 % (0.4 to 0.5 % measured). The residual has two parts:
    about -0.8 % that does not change with dt, from Yade's incident velocity for sphere pairs
    (the shear spring moves with the ratcheting correction (R1 + R2) / (R1 + R2 - un) and
    full radii while the forces act at arms R - un/2; with consistent kinematics this part
    vanishes), and a part of order dt (+0.3 % here, +1.3 % for the frictional law: contacts
    that start and end inside a step, Yade's slip formula at the onset of sliding, the first
    order rotation of the contact history). Without the erased_elastic term (mostly the
    elastic twist springs of separating contacts) the imbalance would be 2.5 to 5 %. With
    dashpots (beta 0.3) they take their share and the balance still closes, and so it does
    with the soil adhering to the plate and the walls (3 kPa, as strong as the soil's
    bonds): the adhesion bonds that break take theirs."""
    numba_threads = numba.get_num_threads()
    try:
        sim, e0 = tool_pass(small_bed, 1, damping, 4000, beta, adhesion)
    finally:
        numba.set_num_threads(numba_threads)
    e = sim.energy()
    work = e["tool_work"]
    assert work > 1e-3
    assert sim.bonds_broken > 100
    for key in LOSSES[:3]:
        assert e[key] > 0.02 * work, key  # every term takes part
    assert (e["damping_dissipated"] > 0.1 * work) == (damping > 0)
    assert (e["viscous_dissipated"] > 0.05 * work) == (beta > 0)
    assert (e["adhesion_rupture"] > 0.02 * work) == (adhesion > 0)
    assert (sim.adhesions_broken > 10) == (adhesion > 0)
    assert abs(imbalance(e0, e)) < 0.015 * work


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_energies_do_not_depend_on_the_thread_count(small_bed, exact_threads):
    previous = numba.get_num_threads()
    try:
        runs = [tool_pass(small_bed, threads, 0.2, 500)[0].energy() for threads in (1, 2)]
    finally:
        numba.set_num_threads(previous)
    assert runs[0] == runs[1]
    assert runs[0]["tool_work"] > 0
