"""An engine scene as a Yade 2023.02a script (one job: scene -> script text).

The script rebuilds the scene exactly (floats written with ``repr``, i.e. the shortest string
that reads back to the same double), runs it through a list of :class:`Phase` with Yade's
engine list, and records what :class:`Recording` asks for into ``out_dir`` as plain text
files (``numpy.savetxt``, 17 significant digits) and one ``meta.json``; read them back with
:func:`soilbin.workflow.interop.yade_records.read_records`.

Mapping (the engine's semantics are Yade's, see ``reference/yade-physics.md``):
    * materials: ``"frict"`` -> ``FrictMat``, ``"cohfrict"`` -> ``CohFrictMat`` (every field,
      so no Yade default leaks in; Yade's negative cohesion defaults never appear);
    * lone spheres -> ``utils.sphere``; clumps -> ``O.bodies.appendClumped`` of the member
      spheres at their world positions (discretization 0). ``clump_mass="yade"`` leaves Yade's
      own mass and inertia (overlaps counted twice: the engine's ``mass_rule="yade"``);
      ``clump_mass="engine"`` (default) writes the engine's mass and inertia into the clump
      (the inertia tensor is expressed in the principal frame Yade chose), so both codes
      integrate the same rigid bodies whatever the engine's mass rule;
    * bodies with ``dynamic=False`` -> ``blockedDOFs='xyzXYZ'`` with their velocity, moved by
      Newton's ``x += v dt`` as the engine moves them;
    * walls (infinite two-sided planes with the facet's reference radius 2R) -> one facet
      per wall, a triangle so large that every sphere's projection is deep inside its face
      region: face contacts only, the plane's geometry exactly, no facet edge anywhere near;
    * the tool mesh -> one fixed facet per triangle with ``state.vel`` set to the tool's
      velocity (not a TranslationEngine, whose first step sees a zero velocity). Yade counts
      a sphere on an edge or vertex shared by facets once per facet; the engine once;
    * engines: ForceResetter, InsertionSortCollider(Bo1_Sphere_Aabb, Bo1_Facet_Aabb),
      InteractionLoop with Ig2_Sphere_Sphere_ScGeom(6D) + Ig2_Facet_Sphere_ScGeom(6D)
      (6D when a cohesive material exists), Ip2_FrictMat_FrictMat_FrictPhys
      (+ Ip2_CohFrictMat_CohFrictMat_CohFrictPhys), Law2_ScGeom_FrictPhys_CundallStrack
      (+ Law2_ScGeom6D_CohFrictPhys_CohesionMoment with ``useIncrementalForm=True``, the
      engine's moment form, and ``always_use_moment_law`` from the simulation),
      NewtonIntegrator(damping, gravity, dampGravity, exactAsphericalRot=True), and a
      PyRunner recorder last; ``O.dt`` is the simulation's dt (no GlobalStiffnessTimeStepper);
      detection factors stay 1 (bonds are set on touching contacts only);
    * :meth:`Simulation.set_cohesion_now` -> ``Ip2_CohFrict...setCohesionNow = True`` before
      a phase (Yade bonds during the phase's first step, the engine before it; the same
      contacts, plus any contact Yade creates in that very step);
    * live contacts -> interactions made before the first phase (``createInteraction``,
      sphere first for sphere pairs as the engine's a, the facet first for walls and the
      tool as in the engine's law) with the engine's history: the previous normal
      (``geom.normal``), the shear force and, on CohFrictPhys, the bending and twisting
      moments. A settled bed then starts settled in both codes (without its shear springs
      it slumps for hundreds of steps). A facet contact that no longer overlaps cannot be
      made (Yade's functor refuses it); the engine ends it in its next step anyway. The
      script counts them (``meta["contacts_missed"]``).

Not exported (they have no Yade counterpart, the exporter refuses them): contact dashpots
(``viscous_damping``), a non-zero ``unp_max``, and bonds or plastic normal displacement in
the history (bond in both codes with a ``cohesion_now`` phase instead, or drop the history
in the engine with :func:`drop_contact_history`).
"""
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from soilbin.engine.massprops import matrix_from_quaternion
from soilbin.engine.materials import (
    ADHESION_NORMAL,
    ADHESION_SHEAR,
    ALPHA_KR,
    ALPHA_KTW,
    DENSITY,
    ETA_ROLL,
    ETA_TWIST,
    FRAGILE,
    FRICTION_ANGLE,
    IS_COHESIVE,
    KIND,
    MOMENT_LAW,
    NORMAL_COHESION,
    POISSON,
    SHEAR_COHESION,
    VISCOUS_DAMPING,
    YOUNG,
)
from soilbin.engine.state import (
    ACTIVE,
    ASPHERICAL,
    BONDED,
    C_NEED_REBUILD,
    C_NEED_TOOL_REBUILD,
    DYNAMIC,
    H_NORMAL,
    H_ROLL,
    H_SHEAR,
    H_TWIST,
    H_UNP,
)

from .yade_records import SPHERE, TOOL, WALL

CLUMP_MASS = ("engine", "yade")


@dataclass(frozen=True)
class Phase:
    """One stretch of the run.

    steps: steps to run (the cap when settling); name: label of the phase's dump;
    cohesion_now: bond the existing cohesive contacts first (Yade's setCohesionNow);
    damping: new local damping from this phase on (None: unchanged);
    settle_threshold: run in chunks of ``check_every`` steps until Yade's
    ``unbalancedForce()`` is below it (the engine's :meth:`Simulation.settle`);
    dump: write the state after the phase (spheres, bodies, contacts);
    timing: time Yade's engines in this phase (``O.timingEnabled``): the phase's record gets
    ``engine_seconds``, {engine label, or class name when unlabelled: seconds}. The engine
    side ignores it.
    """

    steps: int
    name: str = ""
    cohesion_now: bool = False
    damping: float | None = None
    settle_threshold: float | None = None
    check_every: int = 500
    dump: bool = False
    timing: bool = False

    def __post_init__(self):
        # Yade's O.run(0) sets no stop iteration: it would run forever
        if self.steps < 1:
            raise ValueError(f"Phase.steps must be >= 1, got {self.steps}")


@dataclass(frozen=True)
class Recording:
    """What the recorder writes every ``every`` steps (0: no series).

    bodies: engine body ids whose position, velocity, angular velocity, contact force and
    torque are recorded; tool: the total contact force on the tool's facets; contacts: the
    number of contacts and bonds and the force and moments of the first contact (small
    scenes: the recorder visits every interaction).
    """

    every: int = 1
    bodies: tuple = ()
    tool: bool = False
    contacts: bool = False


def _f(x):
    """A float as the exact decimal Python reads back to the same double."""
    return repr(float(x))


def _vec(v):
    return "(" + ", ".join(_f(x) for x in v) + ")"


def drop_contact_history(scene):
    """Forget every contact of ``scene`` (in place): the next step finds them again without
    history, as Yade does when it starts from an exported scene."""
    for lst in (scene.pairs, scene.wall_contacts, scene.tool_contacts):
        lst.flags[:] = 0
        lst.hist[:] = 0.0
        lst.out[:] = 0.0
        lst.n[0] = 0
    scene.counters[C_NEED_REBUILD] = 1
    scene.counters[C_NEED_TOOL_REBUILD] = 1


def _live_contacts(scene):
    """The live contacts of every list with the history Yade can receive.

    Returns ``(rows, moments)``: rows (n, 9) ``[kind, id1, id2, normal (3), shear force (3)]``
    in Yade's order (kind SPHERE: both sphere idents; WALL or TOOL: the wall or triangle,
    then the sphere's ident), and (n, 6) ``[bending, twisting]`` moments [N m], or None when
    every moment is zero. Raises ValueError for bonds and plastic normal displacement.
    """
    ident = scene.spheres.ident
    rows, moments = [], []
    for kind, lst in ((SPHERE, scene.pairs), (WALL, scene.wall_contacts),
                      (TOOL, scene.tool_contacts)):
        n = int(lst.n[0])
        live = (lst.flags[:n] & ACTIVE) != 0
        hist = lst.hist[:n][live]
        if np.any(lst.flags[:n][live] & BONDED) or np.any(hist[:, H_UNP] != 0.0):
            raise ValueError("the scene has bonded contacts (or plastic normal displacement) "
                             "whose state the exporter cannot give Yade: bond in both codes "
                             "with Phase(cohesion_now=True), or drop_contact_history(scene)")
        a, b = ident[lst.a[:n][live]], lst.b[:n][live]
        first, second = (a, ident[b]) if kind == SPHERE else (b, a)
        rows.append(np.column_stack([np.full(len(a), kind), first, second,
                                     hist[:, H_NORMAL:H_NORMAL + 3],
                                     hist[:, H_SHEAR:H_SHEAR + 3]]))
        moments.append(np.column_stack([hist[:, H_ROLL:H_ROLL + 3],
                                        hist[:, H_TWIST:H_TWIST + 3]]))
    rows, moments = np.concatenate(rows), np.concatenate(moments)
    return rows, (moments if np.any(moments != 0.0) else None)


def _exact_table(a):
    """Python source reading back the float array ``a`` (n, m) exactly: one string of
    ``repr`` floats (compiled in a blink, unlike a nested literal of a million numbers)."""
    if a is None:
        return "None"
    text = " ".join(map(_f, np.asarray(a, float).ravel()))
    return f"numpy.array({text!r}.split(), float).reshape({a.shape[0]}, {a.shape[1]})"


def _material(row):
    kind = "cohfrict" if row[KIND] == 1 else "frict"
    m = dict(kind=kind, young=row[YOUNG], poisson=row[POISSON], frictionAngle=row[FRICTION_ANGLE],
             density=row[DENSITY])
    if kind == "cohfrict":
        m.update(isCohesive=bool(row[IS_COHESIVE]), normalCohesion=row[NORMAL_COHESION],
                 shearCohesion=row[SHEAR_COHESION], fragile=bool(row[FRAGILE]),
                 etaRoll=row[ETA_ROLL], etaTwist=row[ETA_TWIST], alphaKr=row[ALPHA_KR],
                 alphaKtw=row[ALPHA_KTW], momentRotationLaw=bool(row[MOMENT_LAW]))
    return m


def _plane_axes(n):
    """Unit in-plane axes (u, v) of a plane of unit normal ``n``; exact coordinate axes when
    the plane is axis-aligned."""
    e = np.zeros(3)
    e[int(np.argmin(np.abs(n)))] = 1.0
    u = np.cross(n, e)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def wall_triangle(point, normal, center, half):
    """Vertices (3, 3) of a triangle in the wall's plane containing the square of half side
    ``half`` around the projection of ``center`` with a margin of ``half`` all round."""
    n = np.asarray(normal, float)
    u, v = _plane_axes(n)
    p = np.asarray(point, float)
    d = np.asarray(center, float) - p
    c = p + (d @ u) * u + (d @ v) * v
    return np.array([c - 2 * half * u - 2 * half * v, c + 6 * half * u - 2 * half * v,
                     c - 2 * half * u + 6 * half * v])


def _bodies(scene, clump_mass):
    """Per body (in id order): the data the script needs to rebuild it."""
    b, sp = scene.bodies, scene.spheres
    s_order = np.empty(scene.n_spheres, np.int64)
    s_order[sp.ident] = np.arange(scene.n_spheres)
    out = []
    for bid, i in enumerate(scene.body_order()):
        members = range(b.first[i], b.first[i] + b.count[i])
        rows = [(*sp.pos[s], sp.radius[s], int(sp.material[s]), int(sp.ident[s])) for s in members]
        rows.sort(key=lambda r: r[-1])
        rot = matrix_from_quaternion(b.quat[i])
        tensor = rot @ np.diag(b.inertia[i]) @ rot.T
        if len(rows) > 1 and clump_mass == "engine":
            r3 = np.array([r[3] for r in rows]) ** 3
            com = (r3[:, None] * np.array([r[:3] for r in rows])).sum(0) / r3.sum()
            # the union's centre comes from quadrature (~1e-6 r off the exact one): accept
            # that, refuse a real offset (unequal overlapping members)
            if np.linalg.norm(com - b.pos[i]) > 1e-5 * min(r[3] for r in rows):
                raise ValueError(
                    f"body {bid}: the engine's centre of mass {b.pos[i]} differs from the "
                    f"member-volume centroid {com} Yade puts the clump at; clump_mass='engine' "
                    f"can only transfer mass and inertia when they coincide (equal or "
                    f"non-overlapping members)")
        out.append(dict(id=bid, dynamic=bool(b.flags[i] & DYNAMIC),
                        aspherical=bool(b.flags[i] & ASPHERICAL), members=rows,
                        vel=tuple(b.vel[i]), angvel=tuple(b.angvel[i]), angmom=tuple(b.angmom[i]),
                        mass=float(b.mass[i]), inertia=tuple(b.inertia[i]),
                        tensor=tuple(map(tuple, tensor)), pos=tuple(b.pos[i])))
    return out


def _literal(obj):
    """Python source of nested lists/tuples/dicts of numbers, strings and bools, with floats
    written exactly."""
    if isinstance(obj, dict):
        return "{" + ", ".join(f"{k!r}: {_literal(v)}" for k, v in obj.items()) + "}"
    if isinstance(obj, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_literal(v) for v in obj) + "]"
    if isinstance(obj, (bool, np.bool_)):
        return repr(bool(obj))
    if isinstance(obj, (int, np.integer)):
        return repr(int(obj))
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    if obj is None or isinstance(obj, str):
        return repr(obj)
    raise TypeError(f"cannot write {type(obj)} into the script")


def export_script(scene, sim, out_dir, phases, recording=Recording(), clump_mass="engine"):
    """The Yade script (text) that rebuilds ``scene`` with its live contacts and the
    settings of ``sim`` (a :class:`~soilbin.engine.Simulation`: dt, gravity, damping,
    damp_gravity, always_use_moment_law, bond_new_contacts), runs ``phases`` and records into
    ``out_dir``. Export the scene *before* the engine runs it."""
    if clump_mass not in CLUMP_MASS:
        raise ValueError(f"clump_mass must be one of {CLUMP_MASS}, got {clump_mass!r}")
    mats = scene.materials
    if np.any(mats[:, VISCOUS_DAMPING] > 0):
        raise ValueError("contact dashpots (Material.viscous_damping > 0) have no Yade "
                         "counterpart in FrictPhys/CohFrictPhys")
    if np.any(mats[:, [ADHESION_NORMAL, ADHESION_SHEAR]] > 0):
        raise ValueError("adhesion of walls or the tool (Material.adhesion_normal, "
                         "adhesion_shear > 0) has no Yade counterpart in FrictPhys/CohFrictPhys")
    cohesive = bool(np.any(mats[:, KIND] == 1))
    if cohesive and sim.unp_max != 0.0 and np.any((mats[:, KIND] == 1) & (mats[:, FRAGILE] == 0)):
        raise ValueError("unp_max != 0 is a per-interaction attribute in Yade (CohFrictPhys."
                         "unpMax); not exported")
    contacts, moments = _live_contacts(scene)
    bodies = _bodies(scene, clump_mass)
    sp = scene.spheres
    lo = sp.pos.min(axis=0) - sp.radius.max()
    hi = sp.pos.max(axis=0) + sp.radius.max()
    half = 2.0 * float(np.linalg.norm(hi - lo)) + 1.0
    walls = [dict(vertices=wall_triangle(scene.walls.point[w], scene.walls.normal[w],
                                         0.5 * (lo + hi), half),
                  material=int(scene.walls.material[w])) for w in range(len(scene.walls.material))]
    mesh = scene.mesh
    tool = dict(triangles=[mesh.origin + mesh.vertices[t] for t in mesh.triangles],
                material=int(mesh.material[0]), velocity=tuple(mesh.velocity))
    settings = dict(dt=sim.dt, gravity=tuple(sim.gravity), damping=sim.damping,
                    damp_gravity=sim.damp_gravity, always_moment=sim.always_use_moment_law,
                    bond_new=sim.bond_new_contacts, cohesive=cohesive, clump_mass=clump_mass)
    data = dict(OUT=str(Path(out_dir).resolve()), MATERIALS=[_material(r) for r in mats],
                WALLS=walls, TOOL=tool, BODIES=bodies, SETTINGS=settings,
                PHASES=[asdict(p) for p in phases], RECORD=asdict(recording))
    head = "\n".join(f"{k} = {_literal(v)}" for k, v in data.items())
    head += f"\nCONTACTS = {_exact_table(contacts)}\nMOMENTS = {_exact_table(moments)}"
    return _HEADER + head + "\n" + _BODY


_HEADER = '''# Yade 2023.02a script written by soilbin.workflow.interop.yade_export: the engine's scene, its
# settings and phases; records into OUT (read with soilbin.workflow.interop.yade_records).
# Run headless: yade -n -x -j1 THIS_FILE
import json, os, sys, time, traceback
import numpy
from yade import timing as yade_timing
'''

_BODY = r'''

def make_material(m):
    common = dict(young=m['young'], poisson=m['poisson'], frictionAngle=m['frictionAngle'],
                  density=m['density'])
    if m['kind'] == 'frict':
        return FrictMat(**common)
    return CohFrictMat(isCohesive=m['isCohesive'], normalCohesion=m['normalCohesion'],
                       shearCohesion=m['shearCohesion'], fragile=m['fragile'],
                       etaRoll=m['etaRoll'], etaTwist=m['etaTwist'], alphaKr=m['alphaKr'],
                       alphaKtw=m['alphaKtw'], momentRotationLaw=m['momentRotationLaw'],
                       **common)


def build():
    O.reset()
    mat_ids = [O.materials.append(make_material(m)) for m in MATERIALS]
    kind = {}  # yade id -> (0 sphere | 1 wall | 2 tool, engine id)
    wall_ids = []
    for w, wall in enumerate(WALLS):
        i = O.bodies.append(facet([Vector3(*v) for v in wall['vertices']],
                                  material=mat_ids[wall['material']], fixed=True))
        kind[i] = (1, w)
        wall_ids.append(i)
    tool_ids = []
    for t, tri in enumerate(TOOL['triangles']):
        i = O.bodies.append(facet([Vector3(*v) for v in tri], material=mat_ids[TOOL['material']],
                                  fixed=True))
        O.bodies[i].state.vel = Vector3(*TOOL['velocity'])
        kind[i] = (2, t)
        tool_ids.append(i)
    body_yid = []
    sphere_yid = {}
    engine_mass = SETTINGS['clump_mass'] == 'engine'
    for body in BODIES:
        members = body['members']
        spheres = [sphere(Vector3(*m[:3]), m[3], material=mat_ids[m[4]], fixed=False)
                   for m in members]
        if len(members) == 1:
            yid = O.bodies.append(spheres[0])
            mids = [yid]
            b = O.bodies[yid]
            if engine_mass:
                b.state.mass = body['mass']
                b.state.inertia = Vector3(*body['inertia'])
        else:
            yid, mids = O.bodies.appendClumped(spheres, discretization=0)
            b = O.bodies[yid]
            if engine_mass:
                b.state.mass = body['mass']
                rot = b.state.ori.toRotationMatrix()
                r = numpy.array([[rot[i, j] for j in range(3)] for i in range(3)])
                local = r.T @ numpy.array(body['tensor']) @ r
                off = numpy.abs(local - numpy.diag(numpy.diag(local))).max()
                if off > 1e-4 * numpy.abs(local).max():  # quadrature tilts the union axes ~1e-6
                    raise RuntimeError('body %d: the engine inertia is not diagonal in the '
                                       'principal frame Yade chose (%g)' % (body['id'], off))
                b.state.inertia = Vector3(*numpy.diag(local))
                b.aspherical = body['aspherical']
        for m, mid in zip(members, mids):
            sphere_yid[m[5]] = mid
            kind[mid] = (0, m[5])
        b.state.vel = Vector3(*body['vel'])
        b.state.angVel = Vector3(*body['angvel'])
        if len(members) > 1:  # what Newton's first step would give (the forces need it)
            for mid in mids:
                ms = O.bodies[mid].state
                ms.vel = b.state.vel + b.state.angVel.cross(ms.pos - b.state.pos)
                ms.angVel = b.state.angVel
        if len(members) > 1 and b.aspherical:
            b.state.angMom = Vector3(*body['angmom'])
        if not body['dynamic']:
            b.state.blockedDOFs = 'xyzXYZ'
        body_yid.append(yid)
    return kind, wall_ids, tool_ids, body_yid, [sphere_yid[s] for s in range(len(sphere_yid))]


KIND, WALL_YID, TOOL_IDS, BODY_YID, SPHERE_YID = build()
S = SETTINGS
if S['cohesive']:
    ig2 = [Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Facet_Sphere_ScGeom6D()]
    ip2 = [Ip2_FrictMat_FrictMat_FrictPhys(),
           Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionOnNewContacts=S['bond_new'],
                                                    label='cohesion_ip2')]
    law2 = [Law2_ScGeom_FrictPhys_CundallStrack(),
            Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=True,
                                                      always_use_moment_law=S['always_moment'])]
else:
    ig2 = [Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()]
    ip2 = [Ip2_FrictMat_FrictMat_FrictPhys()]
    law2 = [Law2_ScGeom_FrictPhys_CundallStrack()]
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
    InteractionLoop(ig2, ip2, law2),
    NewtonIntegrator(damping=S['damping'], gravity=Vector3(*S['gravity']),
                     dampGravity=S['damp_gravity'], exactAsphericalRot=True, label='newton'),
    PyRunner(iterPeriod=1, initRun=True, command='record()', label='recorder'),
]
O.dt = S['dt']


def restore_contacts():
    """The engine's live contacts as interactions with their history (the engines must be
    set: createInteraction runs their functors). Returns how many Yade could not make."""
    first_ids = (SPHERE_YID, WALL_YID, TOOL_IDS)
    missed = 0
    for k, row in enumerate(CONTACTS):
        kind, id1, id2 = int(row[0]), int(row[1]), int(row[2])
        try:
            i = createInteraction(first_ids[kind][id1], SPHERE_YID[id2])
        except RuntimeError:  # a facet the sphere no longer touches
            missed += 1
            continue
        i.iterMadeReal = O.iter - 1  # not fresh: the laws zero a fresh contact's shear force
        i.geom.normal = Vector3(*row[3:6])
        i.phys.shearForce = Vector3(*row[6:9])
        if MOMENTS is not None and MOMENTS[k].any():
            if not hasattr(i.phys, 'moment_bending'):
                raise RuntimeError('contact %d has moments but %s has no moment springs'
                                   % (k, type(i.phys).__name__))
            i.phys.moment_bending = Vector3(*MOMENTS[k, :3])
            i.phys.moment_twist = Vector3(*MOMENTS[k, 3:])
    return missed


COLUMNS = ['step']
for bid in RECORD['bodies']:
    for q in ('pos', 'vel', 'angvel', 'force', 'torque'):
        COLUMNS += ['b%d_%s_%s' % (bid, q, c) for c in 'xyz']
if RECORD['tool']:
    COLUMNS += ['tool_force_%s' % c for c in 'xyz']
if RECORD['contacts']:
    COLUMNS += ['contacts', 'bonds']
    for q in ('fn', 'fs', 'mb', 'mt'):
        COLUMNS += ['first_%s_%s' % (q, c) for c in 'xyz']
ROWS = []


def record():
    step = O.iter + 1  # the recorder runs after Newton, before the iteration count advances
    every = RECORD['every']
    if every <= 0 or step % every:
        return
    row = [step]
    for bid in RECORD['bodies']:
        yid = BODY_YID[bid]
        st = O.bodies[yid].state
        row += list(st.pos) + list(st.vel) + list(st.angVel) + list(O.forces.f(yid)) \
            + list(O.forces.t(yid))
    if RECORD['tool']:
        f = Vector3.Zero
        for i in TOOL_IDS:
            f = f + O.forces.f(i)
        row += list(f)
    if RECORD['contacts']:
        n = bonds = 0
        first = None
        for i in O.interactions:
            if not i.isReal:
                continue
            n += 1
            if getattr(i.phys, 'cohesionBroken', True) is False:
                bonds += 1
            if first is None:
                first = i
        row += [n, bonds]
        if first is None:
            row += [0.0] * 12
        else:
            p = first.phys
            row += list(p.normalForce) + list(p.shearForce)
            row += list(getattr(p, 'moment_bending', Vector3.Zero))
            row += list(getattr(p, 'moment_twist', Vector3.Zero))
    ROWS.append([float(x) for x in row])


def dump(name):
    spheres = []
    for sid, yid in enumerate(SPHERE_YID):
        b = O.bodies[yid]
        spheres.append([sid] + list(b.state.pos) + [b.shape.radius])
    bodies = []
    for bid, yid in enumerate(BODY_YID):
        st = O.bodies[yid].state
        bodies.append([bid] + list(st.pos) + list(st.vel) + [st.mass])
    contacts = []
    for i in O.interactions:
        if not i.isReal:
            continue
        ka, ea = KIND[i.id1]
        kb, eb = KIND[i.id2]
        p = i.phys
        bonded = getattr(p, 'cohesionBroken', True) is False
        contacts.append([ka, ea, kb, eb] + list(p.normalForce) + list(p.shearForce)
                        + [float(bonded)])
    header = dict(spheres='sphere x y z radius', bodies='body x y z vx vy vz mass',
                  contacts='kind_a id_a kind_b id_b fn_x fn_y fn_z fs_x fs_y fs_z bonded')
    for key, rows in (('spheres', spheres), ('bodies', bodies), ('contacts', contacts)):
        arr = numpy.array(rows, dtype=float).reshape(-1, len(header[key].split()))
        numpy.savetxt(os.path.join(OUT, '%s_%s.txt' % (name, key)), arr, fmt='%.17g',
                      header=header[key])


try:
    from yade.config import version as YADE_VERSION
except Exception:
    YADE_VERSION = 'unknown'
META = dict(yade_version=YADE_VERSION, phases=[], done=False, columns=COLUMNS)
try:
    os.makedirs(OUT, exist_ok=True)
    META['contacts_missed'] = restore_contacts()
    for k, ph in enumerate(PHASES):
        name = ph['name'] or 'phase%d' % k
        if ph['cohesion_now']:
            cohesion_ip2.setCohesionNow = True
        if ph['damping'] is not None:
            newton.damping = ph['damping']
        if ph['timing']:
            yade_timing.reset()
            O.timingEnabled = True
        t0 = time.time()
        it0 = O.iter
        if ph['settle_threshold'] is None:
            O.run(ph['steps'], True)
        else:
            while O.iter - it0 < ph['steps']:
                O.run(min(ph['check_every'], ph['steps'] - (O.iter - it0)), True)
                if unbalancedForce() < ph['settle_threshold']:
                    break
        seconds = time.time() - t0
        extra = {}  # fields of the phase's record (not `record`: the recorder's function)
        if ph['timing']:
            O.timingEnabled = False
            extra['engine_seconds'] = {e.label or type(e).__name__: 1e-9 * e.execTime
                                        for e in O.engines}
        if ph['dump']:
            dump(name)
        real = [i for i in O.interactions if i.isReal]
        META['phases'].append(dict(
            name=name, steps=O.iter - it0, seconds=seconds, iteration=O.iter,
            unbalanced_force=float(unbalancedForce()), contacts=len(real),
            bonds=sum(1 for i in real if getattr(i.phys, 'cohesionBroken', True) is False),
            **extra))
    numpy.savetxt(os.path.join(OUT, 'series.txt'),
                  numpy.array(ROWS, dtype=float).reshape(-1, len(COLUMNS)), fmt='%.17g',
                  header=' '.join(COLUMNS))
    META['done'] = True
except Exception:
    META['error'] = traceback.format_exc()
    print(META['error'], file=sys.stderr)
with open(os.path.join(OUT, 'meta.json'), 'w') as fh:
    json.dump(META, fh, indent=1)
sys.stdout.flush()
'''

