"""One contact's step: the slots of its material pair applied in turn, the same for every pass.

:func:`resolve` opens a fresh contact (and bonds it if asked), moves the frame, applies the
pair's models (:mod:`.registry`) in the order normal and cohesion in tension, tangential (and
a bond breaking in shear), rolling, twisting, damping, and erases the contact when the law
ends it. Contact life cycle (Yade's): a pair becomes a contact when the overlap ``un >= 0``;
the law decides when it ends (without cohesion: as soon as ``un < 0``; with a bond: see
:mod:`.cohesion`). A contact's history is erased with it.

Energy: the slots add what a contact dissipates by sliding and capped moments to its history
row (H_DISSIPATED, moved to the slot's row of a per-slot array ``lost`` when the contact ends)
and what ruptures, erasures and dashpots release to that row of ``lost`` (columns E_RUPTURE,
E_ERASED, E_VISCOUS, E_ADHESION); the elastic energy is not tracked per step but recomputed on
demand (:func:`contact_elastic_energy`).
"""
from numba import njit

from ..state import (
    ACTIVE,
    BONDED,
    DYNAMIC,
    E_ERASED,
    E_FRICTION,
    E_VISCOUS,
    H_ADHESION_S,
    H_DISSIPATED,
    H_NORMAL,
    H_ROLL,
    H_SHEAR,
    H_VISCOUS_N,
    N_HIST,
)
from ..jit import INLINE, JIT
from ..vec import add, dot
from .adhesion import adhere_contact, rupture_column
from .cohesion import bond_contact, tension
from .damping import add_dashpots, dashpot_coefficients
from .geometry import ZERO, frame_motion, shear_increment
from .normal import contact_stiffness, hooke_force
from .registry import (
    C_FRAGILE,
    COULOMB,
    DASHPOT,
    NONE,
    P_DAMPING_RATIO,
    P_TAN_PHI,
    S_COHESION,
    S_DAMPING,
    S_ROLLING,
    S_TANGENTIAL,
    S_TWISTING,
)
from .rolling import bending_moment, bending_spring
from .springs import spring_energy, stored_energy, stored_shear_energy
from .tangential import adhesive_coulomb, coulomb, trial_shear
from .twisting import twisting_moment, twisting_spring


@njit(**JIT)
def open_contact(hist, flags, k):
    """A fresh contact: ACTIVE, no history."""
    flags[k] = ACTIVE
    for c in range(H_ROLL, N_HIST):
        hist[k, c] = 0.0


@njit(**JIT)
def end_contact(hist, flags, out, out_k, lost, k):
    """Erase contact ``k``: its output row ``out_k`` becomes zero (the integrator sums slots
    without looking at their flags) and its pending dissipation moves to the slot's ``lost``
    row (a rebuild carries the history of live contacts only)."""
    flags[k] = 0
    for c in range(out.shape[1]):
        out[out_k, c] = 0.0
    lost[k, E_FRICTION] += hist[k, H_DISSIPATED]


@njit(**INLINE)
def has_dashpots(models, ma, mb):
    """Whether contacts between materials ``ma`` and ``mb`` have dashpots."""
    return models.choice[ma, mb, S_DAMPING] == DASHPOT


@njit(**JIT)
def reduced_mass(bodies, ba, bb):
    """Effective mass [kg] of a contact between bodies ``ba`` and ``bb``: the reduced mass,
    or the dynamic body's own mass against a body that moves as prescribed (infinite mass,
    like a wall or the tool); 0 if neither is dynamic."""
    da = (bodies.flags[ba] & DYNAMIC) != 0
    db = (bodies.flags[bb] & DYNAMIC) != 0
    ma, mb = bodies.mass[ba], bodies.mass[bb]
    if da and db:
        return ma * mb / (ma + mb)
    return ma if da else (mb if db else 0.0)


@njit(**INLINE)
def moment_springs(mats, models, ma, ra, mb, rb, ks, rolling, twisting):
    """``(kr, max_roll, ktw, max_twist)`` of the pair's rolling and twisting models (ids;
    zero stiffness and no cap where a slot is ``none``)."""
    kr, max_roll, ktw, max_twist = 0.0, -1.0, 0.0, -1.0
    if rolling != NONE:
        kr, max_roll = bending_spring(mats, models, ma, ra, mb, rb, ks)
    if twisting != NONE:
        ktw, max_twist = twisting_spring(mats, models, ma, ra, mb, rb, ks)
    return kr, max_roll, ktw, max_twist


@njit(**INLINE)
def pair_choice(models, ma, mb):
    """The model ids of the pair's slots and its flags, read once per contact:
    ``(tangential, rolling, twisting, damping, cohesion, fragile)`` (the normal slot has one
    model)."""
    c = models.choice
    return (c[ma, mb, S_TANGENTIAL], c[ma, mb, S_ROLLING], c[ma, mb, S_TWISTING],
            c[ma, mb, S_DAMPING], c[ma, mb, S_COHESION], c[ma, mb, C_FRAGILE])


@njit(**INLINE)
def _store_frame(hist, k, fs, n):
    """Keep the shear force and the normal of this step in contact ``k``'s history."""
    for c in range(3):
        hist[k, H_SHEAR + c] = fs[c]
        hist[k, H_NORMAL + c] = n[c]


@njit(inline="always", **JIT)
def _spring_force(fn, fs, n):
    """Force on body a [N] of the normal force ``fn`` [N] and the shear force ``fs`` (3,)."""
    return (-fn * n[0] - fs[0], -fn * n[1] - fs[1], -fn * n[2] - fs[2])


@njit(**INLINE)
def _frictional_shear(hist, k, fresh, kn, ks, tan_phi, un, n, shear_inc, orth, twist):
    """The shear of a pair whose slots are ``normal=hooke, tangential=coulomb`` and nothing
    else (Yade's Cundall-Strack law: a frict soil, and the walls and the tool against any
    soil): a path without the moment and bond branches. Returns ``(fn, fs)``."""
    fn = hooke_force(kn, un, 0.0)
    fs, slip = coulomb(trial_shear(hist, k, fresh, orth, twist, ks, shear_inc), fn, tan_phi, ks)
    _store_frame(hist, k, fs, n)
    hist[k, H_DISSIPATED] += slip
    return fn, fs


@njit(**INLINE)
def _composed(mats, models, ma, ra, mb, rb, ids, hist, flags, k, fresh, kn, ks, tan_phi, un, n,
              shear_inc, orth, twist, dw, settings, lost):
    """Any other pair: the slots in turn (normal and cohesion in tension, tangential and a
    bond breaking in shear, rolling, twisting); ``ids`` from :func:`pair_choice`. Bonds of
    either cohesion model (``bond``, ``adhesion``) follow one law; what they release goes to
    the model's column of ``lost``. Returns ``(keep, f, m, broken)``."""
    tangential, rolling, twisting, _, cohesion, fragile_pair = ids
    kr, max_roll, ktw, max_twist = moment_springs(mats, models, ma, ra, mb, rb, ks, rolling,
                                                  twisting)
    moments = rolling != NONE or twisting != NONE
    always_moment = settings.always_moment
    bonded = (flags[k] & BONDED) != 0
    rupture = rupture_column(cohesion)
    # normal, and cohesion in tension
    if cohesion != NONE:
        fragile = (not bonded) or fragile_pair != 0
        keep, fn, broken = tension(hist, k, un, kn, ks, kr, ktw, bonded, fragile, moments,
                                   always_moment, settings.unp_max, lost, rupture)
        if not keep:
            return False, ZERO, ZERO, broken
    else:
        if un < 0.0:
            lost[k, E_ERASED] += stored_energy(hist, k, ks, kr, ktw, moments and always_moment)
            return False, ZERO, ZERO, 0
        fragile = True
        broken = 0
        fn = hooke_force(kn, un, 0.0)
    # tangential
    fs = trial_shear(hist, k, fresh, orth, twist, ks, shear_inc)
    if tangential == COULOMB:
        fs, slip = coulomb(fs, fn, tan_phi, ks)
        f_normal = fn
    else:
        fs, slip, f_normal, broke = adhesive_coulomb(hist, flags, k, fs, fn, kn, ks, kr, ktw,
                                                     tan_phi, bonded, fragile,
                                                     moments and not always_moment, lost,
                                                     rupture)
        if broke:
            bonded = False
            broken = 1
    _store_frame(hist, k, fs, n)
    # rolling and twisting
    m = ZERO
    if moments and (bonded or always_moment):
        bend, tw = ZERO, ZERO
        if rolling != NONE:
            bend, slip_bend = bending_moment(hist, k, n, dw, orth, twist, kr, max_roll, f_normal,
                                             settings.dt)
            slip += slip_bend
        if twisting != NONE:
            tw, slip_twist = twisting_moment(hist, k, n, dw, orth, twist, ktw, max_twist,
                                             f_normal, settings.dt)
            slip += slip_twist
        m = add(bend, tw)
    hist[k, H_DISSIPATED] += slip
    return True, _spring_force(f_normal, fs, n), m, broken


@njit(**INLINE)
def contact_law(mats, models, ma, ra, mb, rb, hist, flags, k, fresh, un, n, shear_inc, orth,
                twist, dw, v_contact, m_eff, settings, lost):
    """The slots of the pair (ma, mb) with reference radii (ra, rb) [m] on contact ``k``.
    ``v_contact`` (3,) [m/s] and ``m_eff`` [kg] (the contact's effective mass) feed the
    dashpots only (the callers pass zeros without them). Inlined into the passes: a call per
    contact passes the arrays' fields through the stack.

    Returns ``(keep, f, m, broken)``: survival, force on body a [N], moment ``m`` [N m]
    (a receives ``-m``, b ``+m``), bonds broken (0 or 1).
    """
    ids = pair_choice(models, ma, mb)
    tangential, rolling, twisting, damping, cohesion, _ = ids
    kn, ks = contact_stiffness(mats, ma, ra, mb, rb)
    tan_phi = models.param[ma, mb, P_TAN_PHI]
    if tangential == COULOMB and cohesion == NONE and rolling == NONE and twisting == NONE:
        if un < 0.0:
            lost[k, E_ERASED] += stored_shear_energy(hist, k, ks)
            return False, ZERO, ZERO, 0
        fn, fs = _frictional_shear(hist, k, fresh, kn, ks, tan_phi, un, n, shear_inc, orth,
                                   twist)
        keep = True
        f = _spring_force(fn, fs, n)
        m = ZERO
        broken = 0
    else:
        keep, f, m, broken = _composed(mats, models, ma, ra, mb, rb, ids, hist, flags, k, fresh,
                                       kn, ks, tan_phi, un, n, shear_inc, orth, twist, dw,
                                       settings, lost)
    # damping
    if keep and damping == DASHPOT:
        cn, cs = dashpot_coefficients(models.param[ma, mb, P_DAMPING_RATIO], m_eff, kn, ks)
        f, fn_visc, dissipated = add_dashpots(f, n, v_contact, cn, cs, hist[k, H_ADHESION_S],
                                              tan_phi, (flags[k] & BONDED) != 0, settings.dt)
        hist[k, H_VISCOUS_N] = fn_visc
        lost[k, E_VISCOUS] += dissipated
    return keep, f, m, broken


@njit(**INLINE)
def resolve(mats, models, ma, ra, mb, rb, hist, flags, out, out_k, lost, k, fresh, bond_fresh,
            adhere_fresh, un, n, v_rel, w_sum, dw, v_contact, m_eff, settings):
    """Contact ``k`` between materials (ma, mb) with reference radii (ra, rb) [m], whose
    frame (:mod:`.geometry`) is ``un, n, v_rel, w_sum, dw, v_contact``; its output row is
    ``out_k``. A fresh contact is opened, and bonded if ``bond_fresh`` and bondable or if
    ``adhere_fresh`` and the pair adheres (:mod:`.adhesion`); a contact the law ends is erased.

    Returns ``(keep, f, m, broken, created)``: as :func:`contact_law`, and 1 if a bond was set.
    """
    created = 0
    if fresh:
        open_contact(hist, flags, k)
        if bond_fresh:
            created = bond_contact(models, ma, ra, mb, rb, hist, flags, k)
        if adhere_fresh:
            created = adhere_contact(models, ma, mb, min(ra, rb), hist, flags, k)
    orth, twist = frame_motion(hist, k, fresh, n, w_sum, settings.dt)
    keep, f, m, broken = contact_law(mats, models, ma, ra, mb, rb, hist, flags, k, fresh, un, n,
                                     shear_increment(n, v_rel, settings.dt), orth, twist, dw,
                                     v_contact, m_eff, settings, lost)
    if not keep:
        end_contact(hist, flags, out, out_k, lost, k)
    return keep, f, m, broken, created


@njit(**JIT)
def end_handed_over(mats, models, ma, ra, mb, rb, hist, flags, out, lost, k, un,
                    always_moment):
    """End contact ``k`` (overlap ``un`` [m]) of a sphere with a triangle of the tool when
    another feature of the mesh owns it. Its shear and moment springs are erased
    (E_ERASED); a bond ends with the contact, and what its springs hold, the normal spring
    too when in tension (the next feature's contact starts only on overlap), goes to its
    model's rupture column. Returns 1 if a bond ended."""
    released = history_energy(mats, models, ma, ra, mb, rb, hist, flags, k, always_moment)
    ended = 0
    if flags[k] & BONDED:
        ended = 1
        if un < 0.0:
            kn, _ = contact_stiffness(mats, ma, ra, mb, rb)
            released += 0.5 * kn * un * un
        lost[k, rupture_column(models.choice[ma, mb, S_COHESION])] += released
    else:
        lost[k, E_ERASED] += released
    end_contact(hist, flags, out, k, lost, k)
    return ended


@njit(**JIT)
def history_energy(mats, models, ma, ra, mb, rb, hist, flags, k, always_moment):
    """Energy [J] of contact ``k``'s shear spring and, where the moments act, its bending and
    twisting springs, as its history holds them."""
    _, ks = contact_stiffness(mats, ma, ra, mb, rb)
    _, rolling, twisting, _, _, _ = pair_choice(models, ma, mb)
    kr, _, ktw, _ = moment_springs(mats, models, ma, ra, mb, rb, ks, rolling, twisting)
    moments = rolling != NONE or twisting != NONE
    return stored_energy(hist, k, ks, kr, ktw,
                         moments and ((flags[k] & BONDED) != 0 or always_moment))


@njit(**JIT)
def contact_elastic_energy(mats, models, ma, ra, mb, rb, hist, flags, k, f_a, always_moment):
    """Energy [J] stored in the springs of active contact ``k`` after the last force pass,
    ``f_a`` being the force on body a [N]: ``Fn^2/(2 kn)`` plus :func:`history_energy`."""
    kn, _ = contact_stiffness(mats, ma, ra, mb, rb)
    fn = spring_normal_force(hist, k, f_a)
    return spring_energy(fn * fn, kn) + history_energy(mats, models, ma, ra, mb, rb, hist, flags,
                                                       k, always_moment)


@njit(**JIT)
def spring_normal_force(hist, k, f_a):
    """The normal spring's force ``Fn = kn (un - unp)`` [N] (compressive positive) of active
    contact ``k`` in the last force pass, ``f_a`` being the force on body a [N]."""
    n = (hist[k, H_NORMAL], hist[k, H_NORMAL + 1], hist[k, H_NORMAL + 2])
    fs = (hist[k, H_SHEAR], hist[k, H_SHEAR + 1], hist[k, H_SHEAR + 2])
    # f_a = -(Fn + Fn_visc) n - Fs - Fs_visc, the shear dashpot being normal to n
    return -dot(add(f_a, fs), n) - hist[k, H_VISCOUS_N]
