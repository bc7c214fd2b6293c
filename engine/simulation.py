"""Python driver of a scene: settings, the compiled time loop, list growth, diagnostics."""
import contextlib

import numba
import numpy as np

from . import core_budget, diagnostics
from .contact.passes import (
    PARTNER_FEATURE,
    PARTNER_SPHERE,
    adhere_existing_contacts,
    bond_existing_contacts,
    count_bonds,
)
from .stepper import run_steps
from .state import (
    C_ADHESIONS_BROKEN,
    C_ADHESIONS_FORMED,
    C_BONDS_BROKEN,
    C_BONDS_CREATED,
    C_ITER,
    C_NEED_REBUILD,
    C_REBUILDS,
    C_REQUIRED,
    ACTIVE,
    E_ADHESION,
    E_DAMPING,
    E_ERASED,
    E_FRICTION,
    E_RUPTURE,
    E_TOOL_WORK,
    E_VISCOUS,
    N_SLOT_ENERGY,
    BIN_OVERFLOW,
    CANDIDATE_OVERFLOW,
    DIVERGED,
    OK,
    PAIR_OVERFLOW,
    TOOL_OVERFLOW,
    WALL_OVERFLOW,
    Settings,
    empty_contacts,
    empty_energy,
    empty_tool_bins,
    grown_contacts,
)


# the parallel loops are cut into chunks that the threads take as they finish. Numba's default
# gives each thread one equal share of the iterations, and the thread with the denser half of
# the bed (a tool pass leaves more contacts in one half than in the other), or the one the host
# slows down, then keeps the others waiting. Chunks are faster under TBB, which hands them out
# as threads finish; under OpenMP's layer, which deals them out up front, they change nothing
# (hence the dependency on tbb).
# A chunk is at most MAX_CHUNK iterations and at least CHUNKS_PER_THREAD chunks of bodies go
# to each thread. Results do not depend on the chunks: every write in a parallel loop has one
# owner
MAX_CHUNK = 1024
CHUNKS_PER_THREAD = 4


def parallel_chunk(n_bodies, threads):
    """Iterations per chunk of the parallel loops for a scene of ``n_bodies`` bodies."""
    return max(1, min(MAX_CHUNK, n_bodies // (CHUNKS_PER_THREAD * max(1, threads))))


class SimulationDiverged(RuntimeError):
    """A position became non-finite."""


class Simulation:
    """Runs a :class:`~.scene.Scene` with Yade's semantics.

    Args:
        scene: the scene (modified in place).
        dt: time step [s]; default ``timestep_factor * PWaveTimeStep``.
        timestep_factor: safety factor on the P-wave time step when ``dt`` is not given.
        gravity: (3,) [m/s2] (Yade's default is zero).
        damping: Cundall local damping coefficient (Yade's default 0.2).
        damp_gravity: damp gravity together with contact forces (Yade's default True).
        skin: smallest Verlet distance of a body [m] (default 0.1 x the smallest radius);
            lists are rebuilt when a sphere moved more than half its body's skin.
        max_skin: largest Verlet distance of a body [m] (default 2.5 x the smallest radius,
            at least ``skin``; ``skin`` gives every body the same). At each rebuild a body
            gets ``2 (v H + a H^2 / 2)``, ``H = skin_steps dt``, for its fastest member's
            speed ``v`` and its acceleration ``a`` in the last step, clamped to
            ``[skin, max_skin]``: the bodies a tool pushes then no longer force a rebuild
            every few steps, and the bulk at rest keeps short lists.
        skin_steps: steps of motion at its current speed and acceleration a body's skin
            makes room for.
        sort_interval: Morton-sort particles every this many rebuilds (0 = never).
        threads: Numba threads for this simulation's steps (default: Numba's setting).
        always_use_moment_law: rolling/twisting moments on unbonded cohesive-law contacts too.
        bond_new_contacts: bond cohesive contacts as they form (Yade's
            setCohesionOnNewContacts); see :meth:`set_cohesion_now` for the usual way.
        unp_max: plastic tensile displacement limit of non-fragile bonds [m] (< 0: unlimited;
            Yade's default 0 breaks a non-fragile bond at its first tensile yield).
        tool_skin: Verlet distance of the sphere-tool list [m] (default: ``2 max_skin``, so
            that the tool's own motion rarely rebuilds the list between sphere rebuilds).
        tool_contacts_per_triangle: Yade's rule for the tool mesh, one contact per triangle
            (a sphere on an edge shared by two triangles is pushed twice); a parity option.
            Default False: one contact per touching face, edge or vertex (DESIGN: a shared
            edge or vertex is one feature of the tool's surface, not two).
    """

    def __init__(self, scene, dt=None, timestep_factor=0.1, gravity=(0.0, 0.0, 0.0),
                 damping=0.2, damp_gravity=True, skin=None, max_skin=None, skin_steps=60,
                 sort_interval=10, threads=None,
                 always_use_moment_law=False, bond_new_contacts=False, unp_max=0.0,
                 tool_skin=None, tool_contacts_per_triangle=False):
        self.scene = scene
        if dt is None:
            dt = timestep_factor * self.pwave_timestep()
        self.dt = float(dt)
        self.gravity = np.asarray(gravity, float).reshape(3)
        self.damping = float(damping)
        self.damp_gravity = bool(damp_gravity)
        rmin = float(scene.spheres.radius.min())
        self.skin = float(0.1 * rmin if skin is None else skin)
        self.max_skin = float(max(self.skin, 2.5 * rmin) if max_skin is None else max_skin)
        self.skin_steps = float(skin_steps)
        if not (self.max_skin >= self.skin > 0.0 and self.skin_steps >= 0.0):
            raise ValueError(f"need max_skin >= skin > 0 and skin_steps >= 0; got "
                             f"skin={self.skin}, max_skin={self.max_skin}, "
                             f"skin_steps={self.skin_steps}")
        self.sort_interval = int(sort_interval)
        self.threads = threads
        self.always_use_moment_law = bool(always_use_moment_law)
        self.bond_new_contacts = bool(bond_new_contacts)
        self.unp_max = float(unp_max)
        self.tool_skin = float(2.0 * self.max_skin if tool_skin is None else tool_skin)
        self.tool_contacts_per_triangle = bool(tool_contacts_per_triangle)
        self._energy = empty_energy(scene.n_bodies, scene.pairs.a.shape[0],
                                    scene.wall_contacts.a.shape[0], scene.tool_contacts.a.shape[0])
        for lst in (scene.pairs, scene.wall_contacts, scene.tool_contacts):
            # the kernels keep the output of idle slots zero; a scene saved by an older engine
            # may hold stale rows there
            n = int(lst.n[0])
            lst.out[lst.out_row[:n][(lst.flags[:n] & ACTIVE) == 0]] = 0.0

    # --- settings -------------------------------------------------------------------------
    def settings(self):
        g = self.gravity
        return Settings(self.dt, self.damping, float(g[0]), float(g[1]), float(g[2]),
                        int(self.damp_gravity), self.skin, self.max_skin,
                        self.skin_steps * self.dt,
                        self.sort_interval, int(self.always_use_moment_law),
                        int(self.bond_new_contacts), self.unp_max, self.tool_skin,
                        int(self.tool_contacts_per_triangle))

    # --- running --------------------------------------------------------------------------
    @contextlib.contextmanager
    def parallel_loops(self):
        """Context for calling the kernels: sets Numba's thread count (``threads``, if given;
        process-wide and left so), runs the loops on this process's share of the machine's
        cores when the opt-in budget is on (:mod:`.core_budget`; the count is restored on
        exit) and sets this thread's chunk size of parallel loops (:func:`parallel_chunk`,
        restored on exit)."""
        if self.threads is not None:
            numba.set_num_threads(int(self.threads))
        wanted = numba.get_num_threads()
        with core_budget.share(wanted) as threads:
            numba.set_num_threads(threads)
            previous = numba.set_parallel_chunksize(parallel_chunk(self.scene.n_bodies, threads))
            try:
                yield
            finally:
                numba.set_parallel_chunksize(previous)
                numba.set_num_threads(wanted)

    def run(self, n_steps):
        """Advance ``n_steps`` steps; grows contact lists as needed."""
        with self.parallel_loops():
            self._run(int(n_steps))

    def _run(self, left):
        sc = self.scene
        settings = self.settings()
        while left > 0:
            self._fit_energy()
            done, status = run_steps(sc.bodies, sc.spheres, sc.walls, sc.mesh, sc.materials,
                                     sc.models, sc.pairs, sc.wall_contacts, sc.tool_contacts,
                                     sc.history_buffer, sc.workspace, sc.tool_bins, settings,
                                     sc.counters, sc.clock, self._energy, left)
            left -= done
            if status == OK:
                continue
            if status == DIVERGED:
                raise SimulationDiverged(
                    f"non-finite position at step {int(sc.counters[C_ITER])}")
            required = int(sc.counters[C_REQUIRED])
            capacity = int(1.25 * required) + 64
            if status == PAIR_OVERFLOW:
                sc.pairs = grown_contacts(sc.pairs, capacity)
            elif status == WALL_OVERFLOW:
                sc.wall_contacts = grown_contacts(sc.wall_contacts, capacity)
            elif status == TOOL_OVERFLOW:
                sc.tool_contacts = grown_contacts(sc.tool_contacts, capacity)
            elif status == BIN_OVERFLOW:
                sc.tool_bins = empty_tool_bins(sc.tool_bins.start.shape[0] - 1, capacity)
            elif status == CANDIDATE_OVERFLOW:
                w = sc.workspace
                sc.workspace = w._replace(candidates=np.zeros((w.candidates.shape[0], required + 4),
                                                              np.int64))
            else:
                raise RuntimeError(f"unknown stepper status {status}")
            need = max(sc.pairs.a.shape[0], sc.wall_contacts.a.shape[0],
                       sc.tool_contacts.a.shape[0])
            if sc.history_buffer.a.shape[0] < need:
                sc.history_buffer = empty_contacts(need, sc.n_spheres)

    def _fit_energy(self):
        """Give the energy ledger's per-slot and per-body arrays the current list capacities
        (they hold nothing between calls of the time loop, so resizing loses nothing)."""
        sc, e = self.scene, self._energy
        sizes = dict(pairs=sc.pairs.a.shape[0], walls=sc.wall_contacts.a.shape[0],
                     tool=sc.tool_contacts.a.shape[0])
        changed = {name: np.zeros((size, N_SLOT_ENERGY)) for name, size in sizes.items()
                   if getattr(e, name).shape[0] != size}
        if e.bodies.shape[0] != sc.n_bodies:
            changed["bodies"] = np.zeros(sc.n_bodies)
        if changed:
            self._energy = e._replace(**changed)

    def settle(self, threshold=1e-3, check_every=200, max_steps=200_000, progress=None):
        """Run until the unbalanced force is below ``threshold`` or ``max_steps`` were taken.

        ``progress(steps, unbalanced)`` is called at every check. Returns
        ``(steps, unbalanced, converged)``; reaching the cap is reported, never silent.
        """
        steps = 0
        unbalanced = float("nan")
        while steps < max_steps:
            n = min(check_every, max_steps - steps)
            self.run(n)
            steps += n
            unbalanced = self.unbalanced_force()
            if progress is not None:
                progress(steps, unbalanced)
            if unbalanced < threshold:
                return steps, unbalanced, True
        return steps, unbalanced, False

    def set_cohesion_now(self, with_walls=False, with_tool=False):
        """Bond every existing contact between cohesive materials (Yade's setCohesionNow):
        adhesions ``Cn min(R1, R2)^2`` and ``Cs min(R1, R2)^2`` (R = 2R on the wall or tool
        side). Sphere pairs only unless ``with_walls`` / ``with_tool``. Returns bonds set."""
        sc = self.scene
        n = int(bond_existing_contacts(sc.spheres, sc.models, sc.pairs,
                                       sc.spheres.material, PARTNER_SPHERE))
        if with_walls:
            n += int(bond_existing_contacts(sc.spheres, sc.models, sc.wall_contacts,
                                            sc.walls.material, PARTNER_FEATURE))
        if with_tool:
            n += int(bond_existing_contacts(sc.spheres, sc.models, sc.tool_contacts,
                                            np.full(len(sc.mesh.triangles), sc.mesh.material[0]),
                                            PARTNER_FEATURE))
        sc.counters[C_BONDS_CREATED] += n
        return n

    def set_adhesion_now(self):
        """Bond every existing, unbonded sphere-wall and sphere-tool contact whose materials
        adhere (``adhesion_normal`` or ``adhesion_shear`` of a wall or tool material; see
        :mod:`.contact.adhesion`): contacts that form later bond as they form, these were
        there before the adhesion was switched on (the settled bed on adhesive walls).
        Returns the bonds set."""
        sc = self.scene
        n = int(adhere_existing_contacts(sc.spheres, sc.models, sc.wall_contacts,
                                         sc.walls.material))
        n += int(adhere_existing_contacts(sc.spheres, sc.models, sc.tool_contacts,
                                          np.full(len(sc.mesh.triangles), sc.mesh.material[0])))
        sc.counters[C_ADHESIONS_FORMED] += n
        return n

    def request_rebuild(self):
        """Force a neighbour-list rebuild before the next step."""
        self.scene.counters[C_NEED_REBUILD] = 1

    # --- diagnostics ----------------------------------------------------------------------
    @property
    def iteration(self):
        return int(self.scene.counters[C_ITER])

    @property
    def time(self):
        """Simulated time [s]."""
        return float(self.scene.clock[0])

    @property
    def rebuilds(self):
        return int(self.scene.counters[C_REBUILDS])

    def pwave_timestep(self):
        sp = self.scene.spheres
        return diagnostics.pwave_timestep(sp.radius, sp.material, self.scene.materials)

    def unbalanced_force(self):
        g = self.gravity
        return float(diagnostics.unbalanced_force(self.scene.bodies, self.scene.pairs,
                                                  self.scene.wall_contacts, g[0], g[1], g[2]))

    def kinetic_energy(self):
        """Translational plus rotational kinetic energy of the dynamic bodies [J]."""
        return float(diagnostics.kinetic_energy(self.scene.bodies))

    def energy(self):
        """Energy terms of the run [J], as a dict.

        State terms, at the time of the velocities (half a step before :attr:`time`):
            ``kinetic``: translational and rotational, dynamic bodies;
            ``gravity_potential``: ``-sum m g . x`` over dynamic bodies (zero at the origin);
            ``elastic``: the contact springs, ``Fn^2/(2 kn) + |Fs|^2/(2 ks)`` plus
            ``|M|^2/(2 k)`` of the bending and twisting springs where they act.
        Cumulative terms, since the simulation was made or :meth:`reset_energy`:
            ``friction_dissipated``: plastic dissipation of capped springs (Coulomb sliding,
            rolling and twisting caps, tensile yield of non-fragile bonds), Yade's
            ``|F_capped| (|F_trial| - |F_capped|) / k``;
            ``bond_rupture``: elastic energy released by breaking bonds;
            ``adhesion_rupture``: the same for the bonds of adhesion to walls and the tool
            (:mod:`.contact.adhesion`), including those that end when a sphere slides from
            one triangle of the tool to the next;
            ``erased_elastic``: shear and moment spring energy of contacts erased on
            separation (Yade drops it silently);
            ``viscous_dissipated``: work taken by the contact dashpots (:mod:`.contact.damping`);
            ``damping_dissipated``: work taken by local damping;
            ``tool_work``: work of the tool on the soil, ``-sum dt F_tool . v_tool``.
        Balance: ``tool_work = delta(kinetic + gravity_potential + elastic) +
        friction_dissipated + bond_rupture + adhesion_rupture + erased_elastic +
        viscous_dissipated + damping_dissipated``; bodies moved with a prescribed velocity
        (``dynamic=False``) do work that is not counted. ``elastic`` is moved back half a step
        with the power of all contact forces, dashpots included: an O(dt) error that does not
        accumulate.
        """
        sc = self.scene
        g = self.gravity
        kinetic, gravity, power = diagnostics.body_energies(sc.bodies, sc.mesh, g[0], g[1], g[2],
                                                            self.dt)
        springs = diagnostics.elastic_energy(sc.spheres, sc.walls, sc.mesh, sc.materials, sc.models,
                                             sc.pairs, sc.wall_contacts, sc.tool_contacts,
                                             int(self.always_use_moment_law))
        t = self._energy.totals
        return dict(kinetic=float(kinetic), gravity_potential=float(gravity),
                    elastic=float(springs - 0.5 * self.dt * power),
                    friction_dissipated=float(t[E_FRICTION]), bond_rupture=float(t[E_RUPTURE]),
                    adhesion_rupture=float(t[E_ADHESION]),
                    erased_elastic=float(t[E_ERASED]), viscous_dissipated=float(t[E_VISCOUS]),
                    damping_dissipated=float(t[E_DAMPING]), tool_work=float(t[E_TOOL_WORK]))

    def reset_energy(self):
        """Restart the cumulative energy terms of :meth:`energy` from zero."""
        self._energy.totals[:] = 0.0

    def energy_totals(self):
        """A copy of the cumulative energy terms (the ledger's totals, (N_ENERGY,) [J]): what
        a checkpoint keeps of the simulation beside its scene."""
        return self._energy.totals.copy()

    def restore_energy_totals(self, totals):
        """Continue the cumulative energy terms from :meth:`energy_totals` of a saved run."""
        self._energy.totals[:] = totals

    @property
    def bonds_created(self):
        return int(self.scene.counters[C_BONDS_CREATED])

    @property
    def bonds_broken(self):
        return int(self.scene.counters[C_BONDS_BROKEN])

    @property
    def adhesions_formed(self):
        """Bonds of adhesion set on sphere-wall and sphere-tool contacts so far."""
        return int(self.scene.counters[C_ADHESIONS_FORMED])

    @property
    def adhesions_broken(self):
        """Bonds of adhesion broken so far (or ended by a handover between triangles)."""
        return int(self.scene.counters[C_ADHESIONS_BROKEN])

    def n_bonds(self):
        """Intact bonds (sphere-sphere, sphere-wall, sphere-tool; of adhesion or not)."""
        sc = self.scene
        return (int(count_bonds(sc.pairs)), int(count_bonds(sc.wall_contacts)),
                int(count_bonds(sc.tool_contacts)))

    def relative_overlaps(self):
        """Overlaps of the active (sphere-sphere, sphere-wall, sphere-tool) contacts relative
        to the smaller radius, three arrays in slot order: ``Fn / (kn min(Ra, Rb))`` of the
        last force pass, with the sphere's radius against a wall or the tool (see
        :func:`.diagnostics.relative_overlaps`)."""
        sc = self.scene
        with self.parallel_loops():
            return tuple(diagnostics.relative_overlaps(sc.spheres, sc.walls, sc.mesh,
                                                       sc.materials, lst, on_sphere, on_wall)
                         for lst, on_sphere, on_wall in ((sc.pairs, True, False),
                                                         (sc.wall_contacts, False, True),
                                                         (sc.tool_contacts, False, False)))

    def n_contacts(self):
        """Active (sphere-sphere, sphere-wall, sphere-tool) contacts."""
        sc = self.scene
        return tuple(int(np.count_nonzero(lst.flags[: lst.n[0]] & ACTIVE))
                     for lst in (sc.pairs, sc.wall_contacts, sc.tool_contacts))
