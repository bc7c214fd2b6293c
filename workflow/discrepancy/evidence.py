"""The cause of a discrepancy from evidence: the posterior probability of each mechanism of the
catalogue, of pairs of them, of no discrepancy and of "none of these", given the residuals of
the diagnosis and the signatures measured by DEM runs (:mod:`.signatures`).

Data: ``r_i = ln(S_i / M_i)`` over the N conditions with the covariance ``diag(phi V_i) + C 1
1^T`` (:func:`.diagnose.stated_variances`): C the variance that the simulated means share
through their common replicate beds (``simulated_common_var``, :func:`..analysis.conditions.
common_bed_variance`: a bed that happens to be dense raises every condition alike, which reads
as a scale, not as N independent pieces of evidence for one), V_i the rest of the moderated
measurement variance plus the simulated one, phi the variance factor of the diagnosis's
largest model on those, at least 1 when the stated variances hold their level. Below, ``phi
V_i`` stands for this covariance.

Mechanism m set to u on its search axis changes ln S_i by ``D_mi(u)``: the quadratic through
the bed-mean ln S at its three signature points, less its value at the campaign's point, and
linear beyond the points (the end slope); its variance is the scatter of the same curve drawn
through each bed over the number of beds. If m is the cause, the measurement is the model with
m moved: ``r_i + D_mi(u) ~ N(0, phi V_i + var D_mi(u))``, with u uniform over the mechanism's
trust range (the points' span widened by one step each way, inside its bounds). The marginal
likelihood is the integral over u (trapezoidal quadrature on :data:`GRID` points). A pair (a,
b) adds ``D_a + D_b`` on a 2-D grid; only pairs whose signatures the design tells apart
(weighted correlation of their slopes below :data:`PAIR_CORRELATION` in magnitude) are
hypotheses (a mechanism whose signature is alike the best's is reported as not told apart from
it, whatever the odds: only the reach of each inside its trust range can separate them). No
discrepancy: ``r_i ~ N(0, phi V_i)``. None of these: an equal mixture of the
diagnosis's generic shapes (:mod:`.effects`; the intercept alone, each shape with it, each
pair of shapes with it: ``r = X beta`` with ``beta ~ N(0, TAU^2 I)`` on the unit-range
regressors, marginal ``N(0, Sigma + TAU^2 X X^T)``) and a lack of fit of every condition on
its own (``r_i ~ N(0, phi V_i + TAU^2)``).

The vertical force where it was measured and the measured lab strengths add independent
blocks (:mod:`.blocks`, :mod:`.lab_evidence`): their rows move with the curves of the
mechanisms that move them (by none for the others), on the same grid of u as the draughts;
under "none of these" each block is an equal mixture of no error and a lack of fit of every
row.

Prior: the four classes (no discrepancy, one mechanism, two mechanisms, none of these) have
1/4 each, shared equally inside a class: a uniform prior over how many things are wrong, so
that a pair wins over a single mechanism only on the evidence. Two hypotheses are not told
apart when their posterior odds are below :data:`DISTINCT_ODDS`; the measurement that would
separate them best is the condition where their predictions of ln M differ most against its
variance, ``(mu_a - mu_b)^2 / (2 phi V_i)`` (the expected log Bayes factor of one more
measurement of that precision), or the lab test that sees one mechanism and not the other.
"""
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
import pandas as pd
from scipy.special import logsumexp

from .causes import MECHANISMS
from .diagnose import stated_variances
from .effects import regressor, shapes as effect_shapes
from .blocks import evidence_blocks
from .curves import curves

GRID = 401  # quadrature points of a single mechanism's search axis
PAIR_GRID = 81  # per axis of a pair
PAIR_CORRELATION = 0.95
TAU = 0.3  # prior sd of a generic shape's coefficient [ln per unit range]
DISTINCT_ODDS = 3.0
NONE = "none of these"
NO_ERROR = "no discrepancy"
CLASSES = ("no discrepancy", "one mechanism", "two mechanisms", NONE)


def _gauss(r, var, common=0.0):
    """Gaussian log density of the residuals ``r`` (..., N) with covariance ``diag(var) +
    common 1 1^T`` (``var`` (..., N), ``common`` >= 0 one variance shared by every condition),
    by the rank-one (Sherman-Morrison) update of the diagonal."""
    out = np.sum(r**2 / var + np.log(2 * np.pi * var), axis=-1)
    if common > 0:
        s1, sr = np.sum(1.0 / var, axis=-1), np.sum(r / var, axis=-1)
        out = out - common * sr**2 / (1.0 + common * s1) + np.log1p(common * s1)
    return -0.5 * out


def _log_mean(loglik, axes):
    """Log of the mean of exp(loglik) over the (uniform) grid ``axes`` by the trapezoid rule."""
    weights = 1.0
    for axis, n in enumerate(loglik.shape[:len(axes)]):
        w = np.ones(n)
        w[[0, -1]] = 0.5
        weights = np.multiply.outer(weights, w / w.sum()) if axis else w / w.sum()
    return float(logsumexp(loglik, b=weights))


def _generic_log_evidence(conditions, r, var, common):
    """Log marginal likelihood of "none of these": the equal mixture of the generic shapes
    and the lack of fit (module docstring)."""
    columns = {s: regressor(s, conditions) for s in effect_shapes(conditions)}
    ones = np.ones(len(r))
    sets = [(ones,)] + [(ones, x) for x in columns.values()] + [
        (ones, a, b) for a, b in combinations(columns.values(), 2)]
    out = []
    for cols in sets:
        x = np.column_stack(cols)
        if np.linalg.matrix_rank(x) < x.shape[1]:
            continue
        cov = np.diag(var) + TAU**2 * x @ x.T + common
        sign, logdet = np.linalg.slogdet(cov)
        out.append(-0.5 * (r @ np.linalg.solve(cov, r) + logdet + len(r) * np.log(2 * np.pi)))
    generic = float(logsumexp(out) - np.log(len(out)))
    lack = float(_gauss(r, var + TAU**2, common))
    return float(np.logaddexp(generic, lack) - np.log(2))


@dataclass
class Hypothesis:
    """One explanation: its ``mechanisms`` (empty for no discrepancy and none of these), its
    class, log marginal likelihood, log prior, posterior, the predicted change of ln S (N,)
    (posterior mean) and, per mechanism, the posterior of its value."""

    name: str
    mechanisms: tuple
    kind: str
    log_evidence: float
    log_prior: float = 0.0
    posterior: float = 0.0
    prediction: np.ndarray = None
    estimates: dict = field(default_factory=dict)

    @property
    def parameters(self):
        return [k for m in self.mechanisms for k in MECHANISMS[m].keys]


def _estimate(mech, grid, weights):
    """Posterior mean, 95 % interval and whether the posterior piles up at an end of the
    trust range (its mode within one grid cell of an end: the value is a bound, not an
    estimate) of a mechanism on the search axis ``grid`` with ``weights`` (normalised)."""
    cdf = np.cumsum(weights)
    mean = float(np.sum(weights * grid))
    lo, hi = (float(np.interp(q, cdf, grid)) for q in (0.025, 0.975))
    mode = int(np.argmax(weights))
    return dict(value=mech.from_unit(mean), low=mech.from_unit(lo), high=mech.from_unit(hi),
                u=mean, sd_u=float(np.sqrt(np.sum(weights * (grid - mean) ** 2))),
                at_bound=mode in (0, len(grid) - 1),
                trust_range=[mech.from_unit(grid[0]), mech.from_unit(grid[-1])])


def _blocks_loglik(blocks, names, grids):
    """The blocks' log likelihood (shape of the outer grid of ``grids``) with the mechanisms
    ``names`` at the search-axis points ``grids`` [(G_a,) each]; 0 without blocks."""
    out = 0.0
    for block in blocks:
        r, var = block.r, block.var
        for axis, (name, grid) in enumerate(zip(names, grids)):
            mean, v = block.change(name, grid)
            shape = [1] * len(grids) + [len(block.r)]
            shape[axis] = len(grid)
            r, var = r + mean.reshape(shape), var + v.reshape(shape)
        out = out + _gauss(r, var)
    return out


def _blocks_generic(blocks):
    """The blocks under "none of these": each an equal mixture of no error and a lack of fit
    of every row (``r_j ~ N(0, var_j + (TAU unit)^2)``, ``unit`` the block's size of a unit
    error)."""
    out = 0.0
    for block in blocks:
        out += float(np.logaddexp(_gauss(block.r, block.var),
                                  _gauss(block.r, block.var + (TAU * block.unit)**2))
                     - np.log(2))
    return out


def _single(curve, r, var, common, blocks=()):
    grid = curve.grid(GRID)
    mean, dvar = curve.change(grid)
    loglik = (_gauss(r + mean, var + dvar, common)
              + _blocks_loglik(blocks, [curve.name], [grid]))
    w = np.exp(loglik - loglik.max())
    w /= w.sum()
    h = Hypothesis(curve.name, (curve.name,), CLASSES[1], _log_mean(loglik, [grid]),
                   prediction=w @ mean)
    h.estimates[curve.name] = _estimate(MECHANISMS[curve.name], grid, w)
    return h


def _pair(a, b, r, var, common, blocks=()):
    ga, gb = a.grid(PAIR_GRID), b.grid(PAIR_GRID)
    ma, va = a.change(ga)
    mb, vb = b.change(gb)
    loglik = (_gauss(r + ma[:, None] + mb[None], var + va[:, None] + vb[None], common)
              + _blocks_loglik(blocks, [a.name, b.name], [ga, gb]))
    w = np.exp(loglik - loglik.max())
    w /= w.sum()
    wa, wb = w.sum(axis=1), w.sum(axis=0)
    h = Hypothesis(f"{a.name}+{b.name}", (a.name, b.name), CLASSES[2],
                   _log_mean(loglik, [ga, gb]), prediction=wa @ ma + wb @ mb)
    for c, g, wc in ((a, ga, wa), (b, gb, wb)):
        h.estimates[c.name] = _estimate(MECHANISMS[c.name], g, wc)
    return h


def _correlation(x, y, w):
    """Weighted uncentred correlation of two signatures (mechanisms have no intercept)."""
    return float(np.sum(w * x * y) / np.sqrt(np.sum(w * x * x) * np.sum(w * y * y)))


@dataclass
class Evidence:
    """Result of :func:`evidence`: the ``hypotheses`` sorted by posterior, the pairs that the
    design cannot fit as pairs (``alike``: their signatures' correlation), the mechanisms
    ``skipped`` with the reason, the ``indistinct`` rivals of the best (with the measurement
    that would separate each), the conditions, the variance factor and the variance of each
    residual the hypotheses worked with (``var``, phi V: (N,))."""

    hypotheses: list
    alike: list
    skipped: dict
    indistinct: list
    conditions: pd.DataFrame
    phi: float
    var: np.ndarray
    blocks: list = field(default_factory=list)

    @property
    def best(self):
        return self.hypotheses[0]

    def causes(self):
        """The ``causes`` list of ``soilbin diagnose --json``: ``{"mechanism", "parameters",
        "posterior"}`` sorted by posterior, with "none of these" and "no discrepancy"."""
        return [dict(mechanism=h.name, parameters=h.parameters, posterior=h.posterior)
                for h in self.hypotheses]

    def to_json(self):
        return dict(
            causes=self.causes(),
            details=[dict(mechanism=h.name, kind=h.kind, log_evidence=h.log_evidence,
                          log_prior=h.log_prior, posterior=h.posterior,
                          estimates=h.estimates) for h in self.hypotheses],
            alike=self.alike, skipped=self.skipped, indistinct=self.indistinct, phi=self.phi,
            **{kind: next((b.to_json() for b in self.blocks if b.kind == kind), None)
               for kind in ("vertical", "lab")})


def _separation(a, b, conditions, var):
    """The condition where one more measurement separates hypotheses ``a`` and ``b`` best,
    with its expected log Bayes factor, and the lab test that sees one and not the other."""
    gain = (a.prediction - b.prediction) ** 2 / (2 * var)
    i = int(np.argmax(gain))
    labs = [{MECHANISMS[m].lab for m in h.mechanisms if MECHANISMS[m].lab} for h in (a, b)]
    return dict(rival=b.name, odds=a.posterior / b.posterior if b.posterior > 0 else np.inf,
                condition=dict(tool=conditions.tool.iloc[i],
                               speed_m_s=float(conditions.speed_m_s.iloc[i]),
                               model=conditions.model.iloc[i]),
                expected_log_bayes_factor=float(gain[i]),
                lab_tests=sorted(labs[0] ^ labs[1]))


def _common_variance(data):
    """The variance that every residual shares: the data's ``simulated_common_var`` (0
    without it)."""
    if "simulated_common_var" not in data.columns:
        return 0.0
    given = pd.to_numeric(data.simulated_common_var, errors="coerce").to_numpy(float)
    if not np.all(np.isfinite(given) & (given >= 0)) or np.ptp(given) > 0:
        raise ValueError(f"evidence: simulated_common_var must be one finite value >= 0 for "
                         f"every condition (the campaign's beds); got {sorted(set(given))}")
    return float(given[0])


def evidence(data: pd.DataFrame, signatures, lab=None) -> Evidence:
    """The posterior of every explanation of the residuals of ``data`` (the diagnosis's input
    table) by the mechanisms whose signatures the dataset ``signatures`` holds, with the
    vertical force where ``data`` has it measured and the measured lab strengths' block
    ``lab`` (:func:`.lab_evidence.lab_block`, or None) as independent blocks of the
    likelihood (:mod:`.blocks`): see the module docstring."""
    res, var_stated, phi = stated_variances(data, _common_variance(data))
    common = res.attrs["common_var"]
    independent = phi * var_stated
    var = independent + common
    r = res.r.to_numpy()
    found, skipped = curves(signatures, res)
    blocks = evidence_blocks(data, signatures, lab)
    singles = [_single(c, r, independent, common, blocks) for c in found.values()]
    w = 1.0 / var
    slopes = {n: c.slope() for n, c in found.items()}
    alike, pairs = [], []
    for a, b in combinations(found, 2):
        rho = _correlation(slopes[a], slopes[b], w)
        if not np.isfinite(rho) or abs(rho) >= PAIR_CORRELATION:
            alike.append(dict(mechanisms=[a, b], correlation=rho))
        else:
            pairs.append(_pair(found[a], found[b], r, independent, common, blocks))
    hyps = [Hypothesis(NO_ERROR, (), CLASSES[0],
                       float(_gauss(r, independent, common) + _blocks_loglik(blocks, [], [])),
                       prediction=np.zeros_like(r)),
            Hypothesis(NONE, (), CLASSES[3], _generic_log_evidence(res, r, independent, common)
                       + _blocks_generic(blocks), prediction=-r)] + singles + pairs
    sizes = {k: sum(h.kind == k for h in hyps) for k in CLASSES}
    for h in hyps:
        h.log_prior = -np.log(sum(n > 0 for n in sizes.values())) - np.log(sizes[h.kind])
    logpost = np.array([h.log_evidence + h.log_prior for h in hyps])
    post = np.exp(logpost - logsumexp(logpost))
    for h, p in zip(hyps, post):
        h.posterior = float(p)
    hyps.sort(key=lambda h: -h.posterior)
    best = hyps[0]
    twins = _alike_singles(best, alike)
    indistinct = [dict(_separation(best, h, res, var), alike_correlation=twins.get(h.name))
                  for h in hyps[1:] if h.posterior > 0 and (
                      h.name in twins or best.posterior / h.posterior < DISTINCT_ODDS)]
    return Evidence(hyps, alike, skipped, indistinct, res, phi, var, blocks)


def _alike_singles(best, alike):
    """``{mechanism: correlation}`` of the single mechanisms whose signature is alike that of
    ``best`` (a single mechanism; none otherwise): the design cannot tell them from it by
    their shape, only by how far each can move the draughts inside its trust range."""
    if best.kind != CLASSES[1]:
        return {}
    name = best.mechanisms[0]
    return {m: a["correlation"] for a in alike if name in a["mechanisms"]
            for m in a["mechanisms"] if m != name}


def blocks_sentence(evidence_json) -> str:
    """What weighed beside the draughts (the ``vertical`` and ``lab`` entries of
    :meth:`Evidence.to_json`), in one sentence; '' when nothing did."""
    parts = []
    for kind, what in (("vertical", "measured vertical forces"), ("lab", "measured lab "
                                                                  "strengths")):
        block = evidence_json.get(kind)
        if block:
            moved = ", ".join(block["mechanisms"]) or "none"
            parts.append(f"{block['rows']} {what} (mechanisms with a curve: {moved})")
    return f"Weighed beside the draughts: {'; '.join(parts)}." if parts else ""


def explain_evidence(ev: Evidence, top: int = 5) -> str:
    """The ranked causes in words, with the numbers."""
    lines = ["Causes by posterior probability (signatures of the catalogue's mechanisms, "
             f"variance factor {ev.phi:.2g}):"]
    if blocks_sentence(ev.to_json()):
        lines.append(blocks_sentence(ev.to_json()))
    for h in ev.hypotheses[:top]:
        est = "; ".join(
            f"{MECHANISMS[m].parameter} = {e['value']:.4g} [{e['low']:.4g}, {e['high']:.4g}]"
            + (" (at the end of its trust range: a bound, not an estimate)"
               if e["at_bound"] else "")
            for m, e in h.estimates.items())
        lines.append(f"- {h.name}: {h.posterior:.3f}" + (f" ({est})" if est else ""))
    for d in ev.indistinct:
        c = d["condition"]
        lab = (f", or the lab test {' / '.join(d['lab_tests'])}" if d["lab_tests"] else "")
        why = (f"alike signatures on these conditions, correlation "
               f"{d['alike_correlation']:.3f}; odds {d['odds']:.2g}"
               if d.get("alike_correlation") is not None else f"odds {d['odds']:.2g}")
        lines.append(f"{ev.best.name} and {d['rival']} are not told apart by this design "
                     f"({why}); the measurement that would separate them best: "
                     f"more replicates of {c['tool']} at {c['speed_m_s']:g} m/s in "
                     f"{c['model']} (expected ln Bayes factor "
                     f"{d['expected_log_bayes_factor']:.2g} per measurement){lab}")
    told = {d["rival"] for d in ev.indistinct if d.get("alike_correlation") is not None}
    for a in ev.alike:
        if ev.best.name in a["mechanisms"] and told & set(a["mechanisms"]):
            continue  # said above
        lines.append(f"{' and '.join(a['mechanisms'])} have alike signatures on these "
                     f"conditions (correlation {a['correlation']:.3f}): not fitted as a pair")
    for name, why in ev.skipped.items():
        lines.append(f"{name}: left out ({why})")
    return "\n".join(lines)
