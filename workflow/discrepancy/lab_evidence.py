"""Measured lab strengths as evidence beside the draughts: the lab block of the likelihood.

A measured shear strength ``tau_j`` at normal stress ``sigma_j`` (a row of the lab file,
:mod:`..analysis.lab_measured`, for soil model ``m_j`` and kind peak or residual) is compared
with the virtual triaxial tests of that soil model (:mod:`..campaign.labtest`): per replicate
bed ``k`` the Mohr-Coulomb line through its specimens (one per confining stress) predicts
``tau_k(sigma_j) = c_k + sigma_j tan(phi_k)``. The residual is ``r_j = ln(mean_k tau_k(sigma_j)
/ tau_j)``, its variance the measured one, ``std_j^2 / (n_j tau_j^2)``, plus that of the
simulated mean over the K beds (their scatter over K; 0 with one bed, as for the draughts'
signatures).

Lab signatures: a mechanism that the shear test sees (``lab = "shear"`` in the catalogue)
is tested at the three signature points of :mod:`.signatures`, on the same bed seeds; its
curve (:class:`.curves.Curve`, over the lab rows instead of the campaign's conditions)
goes through the beds' ln tau_k(sigma_j) at the points. A mechanism the shear test does not
see (the tool's friction or adhesion, the pass's dashpots) changes no lab row. The block's
log likelihood adds to the draughts' in every hypothesis (:func:`.evidence.evidence`), since
the lab specimens and the soil-bin passes share no noise.
"""
import numpy as np

from ..analysis.labtest import triaxial_fit
from ..campaign.labtest import (SHEAR, execute_specimens, is_done, lab_dataset,
                                lab_specimens, specimen_id)
from .blocks import EvidenceBlock
from .causes import MECHANISMS
from .curves import Curve, trust_range
from .signatures import point_overrides


def bed_strengths(ds, rows, kind):
    """ln tau_k(sigma_j) (K, J) of a gathered triaxial dataset ``ds``: the Mohr-Coulomb line of
    each replicate bed's specimens at the normal stresses of ``rows``; NaN where a bed has
    fewer than 3 specimens or predicts a strength <= 0."""
    sigma = rows.normal_stress_Pa.to_numpy(float)
    out = []
    for k in np.unique(ds.replicate.values):
        bed = ds.isel(specimen=np.flatnonzero(ds.replicate.values == k))
        if bed.sizes["specimen"] < 3:
            out.append(np.full(len(sigma), np.nan))
            continue
        fit = triaxial_fit(bed, kind)
        tau = fit.c + sigma * np.tan(np.radians(fit.phi_deg))
        out.append(np.where(tau > 0, np.log(np.where(tau > 0, tau, 1.0)), np.nan))
    return np.array(out)


def lab_points(exp, preset, names=None, where="experiments.yaml"):
    """``{mechanism: (values (3,), centre, overrides of each point)}`` of the catalogue's
    mechanisms that the shear test sees (``names`` limits them)."""
    _, points = point_overrides(exp, preset, names, where)
    return {name: p for name, p in points.items() if MECHANISMS[name].lab == SHEAR}


def point_specimens(exp, preset, models, overrides, where="experiments.yaml"):
    """{model: shear specimens} of the soil ``models`` with ``overrides``."""
    return {m: lab_specimens(exp, preset, SHEAR, [m], where, overrides) for m in models}


def lab_signature_specimens(exp, preset, names=None, where="experiments.yaml") -> list:
    """The shear specimens of the lab signatures of ``names`` (default: every mechanism the
    test sees), each once: the campaign models' specimens at every signature point."""
    models = list(exp.campaign.models)
    specs = {}
    for _, _, points in lab_points(exp, preset, names, where).values():
        for overrides in points:
            for ss in point_specimens(exp, preset, models, overrides, where).values():
                specs.update({specimen_id(s): s for s in ss})
    return list(specs.values())


def run_lab_signatures(exp, preset, results, names=None, jobs=1, threads=None,
                       where="experiments.yaml"):
    """Run the shear specimens that the lab signatures of ``names`` lack; returns how many
    ran."""
    return execute_specimens(lab_signature_specimens(exp, preset, names, where), results, jobs,
                             threads)


def lab_block(exp, preset, results, lab, where="experiments.yaml",
              names=None) -> EvidenceBlock | None:
    """The lab block of the measured lab strengths ``lab`` (:class:`..analysis.lab_measured.
    LabData`) from the cached specimens, with the lab curves of the mechanisms ``names``
    (default: all) that the test sees: None when the lab has no row of a campaign model or
    the campaign's own specimens of such a model are not all done (``soilbin labtest
    shear``); a mechanism whose point specimens are not all done is left out with the reason
    (``soilbin signatures --lab``)."""
    rows = lab.data[lab.data.model.isin(list(exp.campaign.models))].reset_index(drop=True)
    if rows.empty:
        return None
    models = list(dict.fromkeys(rows.model))

    def ln_tau(overrides):
        """(K, J) for the point of ``overrides``, or None when a specimen is not done."""
        found = point_specimens(exp, preset, models, overrides, where)
        if not all(is_done(s, results) for ss in found.values() for s in ss):
            return None
        out = np.full((len(np.unique([s.replicate for s in found[models[0]]])), len(rows)),
                      np.nan)
        for m, ss in found.items():
            ds = lab_dataset(ss, results)
            for kind in ("peak", "residual"):
                at = np.flatnonzero((rows.model == m) & (rows.strength == kind))
                if len(at):
                    out[:, at] = bed_strengths(ds, rows.iloc[at], kind)
        return out

    centre = ln_tau({})
    if centre is None or not np.all(np.isfinite(centre)):
        return None
    k = len(centre)
    tau = rows.shear_strength_Pa.to_numpy(float)
    sim = np.exp(centre)
    sim_var = (sim.var(axis=0, ddof=1) / k / sim.mean(axis=0) ** 2 if k > 1  # one bed: unknown
               else np.zeros(len(rows)))
    r = np.log(sim.mean(axis=0) / tau)
    var = (rows.shear_strength_std_Pa.to_numpy(float) ** 2 / rows.n.to_numpy(float) / tau**2
           + sim_var)
    block = EvidenceBlock("lab", rows, r, var)
    for name, (values, c, points) in lab_points(exp, preset, names, where).items():
        beds = [centre if i == c else ln_tau(o) for i, o in enumerate(points)]
        if any(b is None or not np.all(np.isfinite(b)) for b in beds):
            block.skipped[name] = "lab specimens at its signature points not all done"
            continue
        y = np.stack(beds, axis=1)  # (K, 3, J)
        mech = MECHANISMS[name]
        u = np.array([mech.to_unit(v) for v in values])
        block.curves[name] = Curve(name, u, c, y - y[:, c:c + 1], *trust_range(mech, u))
    return block
