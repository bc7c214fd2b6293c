"""Cohesion slot: ``adhesion``, fragile bonds between particles and an adhesive wall or tool.

An extension (Yade has no such model; it is Yade's CohFrictPhys bond set on new contacts,
setCohesionOnNewContacts, on sphere-wall and sphere-tool contacts only): wet soil sticks to
steel with an adhesion c_a [Pa] on the tool's face, and its shear strength there is
``c_a + sigma_n tan(delta)`` (McKyes; the ``c_a d N_ca`` term of Reece's equation).

A material with ``adhesion_normal`` c_n or ``adhesion_shear`` c_s > 0 [Pa] (a wall or the tool;
the pair takes the larger values of its two materials, :mod:`.registry`) bonds the contacts
of spheres with it as they form (:func:`adhere_contact`): normal adhesion ``c_n R^2`` and
shear adhesion ``c_s R^2`` [N], ``R`` the radius of the sphere (of a clump: the member sphere).
That is the reference area ``min(Ra, Rb)^2`` of the soil's own bonds, on a surface of
reference radius 2R; no pi, as in Yade. A face covered by spheres of radius R side by side
has about one contact per (2R)^2, so the face's macroscopic adhesion is about c / 4.

The bond then follows the cohesive law (:mod:`.cohesion`, :func:`.tangential.adhesive_coulomb`):
it holds ``c_n R^2`` in tension and ``c_s R^2 + Fn tan(delta)`` in shear (Yade's cap of a
bonded contact), delta the smaller friction angle of the two materials (the soil-metal
friction). It is fragile (unless the surface's material has ``fragile=False``): beyond
either strength it breaks, and the contact goes on frictional (in tension: ends) without
bonding again while it lasts; a new contact bonds again (after the sphere left the surface,
or when it slides onto a neighbouring triangle of the tool, since a handover ends the
contact: :func:`.kernel.end_handed_over`). A non-fragile bond is Yade's ``fragile=False``:
it slides at its cap, which then acts like a Mohr-Coulomb interface ``c_s R^2 + Fn tan(delta)``
for as long as the contact lasts, and in tension it yields, and breaks as the simulation's
``unp_max`` says (Yade's default 0: at the first yield). The pair has no moments (the rolling
and twisting slots need two cohesive materials). In tension the shear cap shrinks and
vanishes at ``Fn = -c_s R^2 / tan(delta)``: a bond pulled harder breaks under any shear force
(Yade's rule), so the normal strength holds in full only if ``c_n tan(delta) <= c_s``.

The soil's own bonds keep their semantics: set once (setCohesionNow) or, with
``bond_new_contacts``, on new sphere-sphere contacts; a sphere-sphere pair never adheres.

Energy [J]: what a bond's springs release when it breaks or ends goes to the column
E_ADHESION of ``lost`` (:func:`rupture_column`), apart from the soil bonds' E_RUPTURE.
"""
from numba import njit

from ..jit import JIT
from ..state import BONDED, E_ADHESION, E_RUPTURE, H_ADHESION_N, H_ADHESION_S
from .registry import ADHESION, P_ADHESION_NORMAL, P_ADHESION_SHEAR, S_COHESION


@njit(**JIT)
def is_adhesion(models, ma, mb):
    """Whether contacts between materials ``ma`` and ``mb`` adhere."""
    return models.choice[ma, mb, S_COHESION] == ADHESION


@njit(**JIT)
def adhere_contact(models, ma, mb, r, hist, flags, k):
    """Bond contact ``k`` of a sphere of radius ``r`` [m] if materials ``ma`` and ``mb``
    adhere: adhesions ``c r^2`` [N]. Returns 1 if a bond was set."""
    if not is_adhesion(models, ma, mb):
        return 0
    flags[k] |= BONDED
    hist[k, H_ADHESION_N] = models.param[ma, mb, P_ADHESION_NORMAL] * r * r
    hist[k, H_ADHESION_S] = models.param[ma, mb, P_ADHESION_SHEAR] * r * r
    return 1


@njit(**JIT)
def rupture_column(cohesion):
    """The column of ``lost`` for what the bonds of cohesion model ``cohesion`` release:
    E_ADHESION for adhesion, E_RUPTURE for the soil's bonds."""
    return E_ADHESION if cohesion == ADHESION else E_RUPTURE
