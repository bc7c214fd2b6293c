"""The registry of contact sub-models: which model fills each slot of a material pair.

Every slot (``SLOTS``) holds one model per pair of materials, named in ``MODELS`` with its
integer id (0 is ``"none"``: the slot does nothing) and the rule that picks it, Yade's Ip2
combination rules. :func:`pair_models` turns a material table into a :class:`PairModels`:
the integer choices ``(n, n, N_CHOICES)`` (a model id per slot, then the 0/1 pair flags) and
the float parameters ``(n, n, N_PARAMS)`` that do not depend on radii (computed once, so the
kernels do no trigonometry). The kernel (:mod:`.kernel`) dispatches on the ids.

Yade's two laws are two rows of choices:
    * two ``frict`` materials (or one): FrictPhys + Law2_ScGeom_FrictPhys_CundallStrack is
      ``normal=hooke, tangential=coulomb``, the other slots ``none``;
    * two ``cohfrict`` materials: CohFrictPhys + Law2_ScGeom6D_CohFrictPhys_CohesionMoment is
      ``normal=hooke, tangential=adhesive_coulomb, cohesion=bond`` and, when both materials
      carry moments, ``rolling=elastic_plastic, twisting=elastic_plastic``.
The dashpots (``damping=dashpot``, :mod:`.damping`) join either law when a damping ratio is set.
A pair that the cohesive law does not bond and where one material has an adhesion (a wall or
tool surface, :mod:`.adhesion`) is ``normal=hooke, tangential=adhesive_coulomb,
cohesion=adhesion``, without moments.
"""
import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from ..materials import (
    ADHESION_NORMAL,
    ADHESION_SHEAR,
    ALPHA_KR,
    ALPHA_KTW,
    COHESION_REFERENCE_RADIUS,
    COHESION_SIZE_EXPONENT,
    FRAGILE,
    FRICTION_ANGLE,
    IS_COHESIVE,
    KIND,
    MATERIAL_KINDS,
    MOMENT_LAW,
    NORMAL_COHESION,
    SHEAR_COHESION,
    VISCOUS_DAMPING,
)
from .normal import harmonic_springs

SLOTS = ("normal", "tangential", "rolling", "twisting", "damping", "cohesion")
S_NORMAL, S_TANGENTIAL, S_ROLLING, S_TWISTING, S_DAMPING, S_COHESION = range(len(SLOTS))
# pair flags after the slots' model ids (0 or 1)
C_BONDABLE = len(SLOTS)  # contacts of the pair can be bonded (both materials cohesive)
C_FRAGILE = len(SLOTS) + 1  # a bond breaks at its strength (else it yields)
N_CHOICES = len(SLOTS) + 2

NONE = 0
# model ids, one numbering per slot
HOOKE = 1
COULOMB, ADHESIVE_COULOMB = 1, 2
ELASTIC_PLASTIC = 1
DASHPOT = 1
BOND, ADHESION = 1, 2

# float parameters of a pair
(P_TAN_PHI, P_NORMAL_COHESION, P_SHEAR_COHESION, P_ALPHA_KR, P_ALPHA_KTW,
 P_DAMPING_RATIO, P_COHESION_SIZE_EXPONENT, P_COHESION_REFERENCE_RADIUS, P_ADHESION_NORMAL,
 P_ADHESION_SHEAR) = range(10)
N_PARAMS = 10


class PairModels(NamedTuple):
    """The contact model of every pair of materials ``(a, b)``."""

    choice: np.ndarray  # (n, n, N_CHOICES) int64: model id per slot, then the pair flags
    param: np.ndarray  # (n, n, N_PARAMS) float64


def _cohfrict(a, b):
    return a[KIND] == MATERIAL_KINDS.index("cohfrict") and b[KIND] == a[KIND]


def _moments(a, b):
    return _cohfrict(a, b) and a[MOMENT_LAW] > 0 and b[MOMENT_LAW] > 0


def _adheres(m):
    return max(m[ADHESION_NORMAL], m[ADHESION_SHEAR]) > 0


def _adhesive(a, b):
    """A pair of a particle and an adhesive surface that the cohesive law does not bond."""
    return (_adheres(a) or _adheres(b)) and not _cohfrict(a, b)


def _fragile(a, b, cohesion):
    """Yade's rule, fragile if either material is; a bond of adhesion is fragile if the
    adhesive surface is (the particle's material has no say)."""
    if cohesion == ADHESION:
        return any(m[FRAGILE] > 0 for m in (a, b) if _adheres(m))
    return a[FRAGILE] > 0 or b[FRAGILE] > 0


@dataclass(frozen=True)
class Model:
    """One row of the registry: model ``name`` of ``slot``, id ``ident``, the Yade class it
    follows and ``applies(row_a, row_b)``, its combination rule on two material-table rows."""

    slot: str
    name: str
    ident: int
    yade: str
    applies: Callable


MODELS = (
    Model("normal", "hooke", HOOKE, "FrictPhys: kn = 2 Ea Ra Eb Rb / (Ea Ra + Eb Rb)",
          lambda a, b: True),
    Model("tangential", "coulomb", COULOMB, "Law2_ScGeom_FrictPhys_CundallStrack",
          lambda a, b: not (_cohfrict(a, b) or _adhesive(a, b))),
    Model("tangential", "adhesive_coulomb", ADHESIVE_COULOMB,
          "Law2_ScGeom6D_CohFrictPhys_CohesionMoment",
          lambda a, b: _cohfrict(a, b) or _adhesive(a, b)),
    Model("rolling", "elastic_plastic", ELASTIC_PLASTIC, "CohFrictPhys kr, Law2 bending",
          _moments),
    Model("twisting", "elastic_plastic", ELASTIC_PLASTIC, "CohFrictPhys ktw, Law2 twisting",
          _moments),
    Model("damping", "dashpot", DASHPOT, "(extension; ViscElPhys-like)",
          lambda a, b: max(a[VISCOUS_DAMPING], b[VISCOUS_DAMPING]) > 0),
    Model("cohesion", "bond", BOND, "CohFrictPhys bonds (setCohesionNow)", _cohfrict),
    Model("cohesion", "adhesion", ADHESION,
          "(extension; CohFrictPhys bonds set on new sphere-wall and sphere-tool contacts)",
          _adhesive),
)


def model_names(slot):
    """``{name: id}`` of the models of ``slot``, ``"none"`` included."""
    if slot not in SLOTS:
        raise ValueError(f"unknown contact slot {slot!r}; slots: {', '.join(SLOTS)}")
    return {"none": NONE, **{m.name: m.ident for m in MODELS if m.slot == slot}}


def _bond_size_law(i, a, j, b):
    """``(k, R_ref)`` of the bonds between the bondable materials ``i`` and ``j`` (rows ``a``,
    ``b``); both must have the same (there is no mixing rule for size laws)."""
    laws = [(float(row[COHESION_SIZE_EXPONENT]), float(row[COHESION_REFERENCE_RADIUS]))
            if row[COHESION_SIZE_EXPONENT] != 0 else (0.0, 0.0) for row in (a, b)]
    if laws[0] != laws[1]:
        raise ValueError(f"materials {i} and {j} bond with different size laws (exponent, "
                         f"reference radius) {laws[0]} and {laws[1]}: give both the same")
    return laws[0]


def pair_models(table):
    """:class:`PairModels` of a material table ``(n, N_MAT_COLUMNS)``: per slot, the first
    registered model whose rule holds (else ``none``); the pair flags (bondable when both are
    cohesive; fragile if either is, an adhesion pair if its surface is); the parameters: tan of
    the smaller friction angle, the smaller cohesions, harmonic means of the stiffness factors,
    the larger damping ratio (a dashpot is the soil's response: a steel tool with none still
    meets it), the size law of the bonds (:func:`_bond_size_law`; (0, 0) where the pair cannot
    bond), the larger adhesions (the surface's: a particle material has none)."""
    n = table.shape[0]
    choice = np.zeros((n, n, N_CHOICES), np.int64)
    param = np.zeros((n, n, N_PARAMS))
    for i in range(n):
        for j in range(n):
            a, b = table[i], table[j]
            for model in reversed(MODELS):  # the first registered model wins
                if model.applies(a, b):
                    choice[i, j, SLOTS.index(model.slot)] = model.ident
            choice[i, j, C_BONDABLE] = _cohfrict(a, b) and a[IS_COHESIVE] > 0 and b[IS_COHESIVE] > 0
            choice[i, j, C_FRAGILE] = _fragile(a, b, choice[i, j, S_COHESION])
            param[i, j, P_TAN_PHI] = math.tan(min(a[FRICTION_ANGLE], b[FRICTION_ANGLE]))
            param[i, j, P_NORMAL_COHESION] = min(a[NORMAL_COHESION], b[NORMAL_COHESION])
            param[i, j, P_SHEAR_COHESION] = min(a[SHEAR_COHESION], b[SHEAR_COHESION])
            param[i, j, P_ALPHA_KR] = harmonic_springs(a[ALPHA_KR], b[ALPHA_KR])
            param[i, j, P_ALPHA_KTW] = harmonic_springs(a[ALPHA_KTW], b[ALPHA_KTW])
            param[i, j, P_DAMPING_RATIO] = max(a[VISCOUS_DAMPING], b[VISCOUS_DAMPING])
            if choice[i, j, C_BONDABLE]:
                (param[i, j, P_COHESION_SIZE_EXPONENT],
                 param[i, j, P_COHESION_REFERENCE_RADIUS]) = _bond_size_law(i, a, j, b)
            param[i, j, P_ADHESION_NORMAL] = max(a[ADHESION_NORMAL], b[ADHESION_NORMAL])
            param[i, j, P_ADHESION_SHEAR] = max(a[ADHESION_SHEAR], b[ADHESION_SHEAR])
    return PairModels(choice, param)
