"""Diagnose what the simulation gets wrong (``soilbin diagnose``, DESIGN sec. 6.1).

Residuals ``r = ln(S / M)`` per condition (S the simulated, M the measured mean draught [N])
with the variance ``var_r = c_M / n_M + (se_S / S)^2`` (delta method): c_M the relative variance
(s_M / M)^2 of the n_M replicates, se_S the standard error of the simulated mean (0 if unknown).
The c_M are empirical-Bayes moderated (Smyth 2004, the limma method): with 2 to 4 degrees of
freedom a sample variance is too noisy to weight by (weights 1 / s^2 then let a few conditions
decide), so each is shrunk towards a common value as far as the spread of the c_M allows. So
are the simulated variances that have finite degrees of freedom (se_S from k replicate beds
or k batch means: the relative variance k (se_S / S)^2 with k - 1 degrees of freedom), among
themselves: three beds that happen to agree must not make one condition decide.

Candidates (:func:`.effects.shapes`: the fixed shapes, the additive ``offset`` and one
``tool=<name>`` per tool; regressors ``x`` of :func:`.effects.regressor`): ``none`` (r = 0),
``scale`` (r = a), each shape s (r = a + b x_s) and each set of two or three shapes (r = a + b1
x_s + b2 x_t ...); a model with the offset (not centred) also without its intercept, and with
the offset's bend fitted exactly in the observed statistics. The tool levels share one prior
weight (:meth:`_Fits.penalty`). Shapes that add the same column to the intercept on the given
conditions (a linear and a quadratic speed trend with two speeds) are one group, tested once
under the first name and reported with every member's cause (``verdict["ambiguous"]``). All are
fitted by weighted least squares, weights 1 / var_r, with ``var(r_i) = phi var_r_i``: phi, a
common factor on the stated variances (model misfit, under-stated uncertainties), is estimated
by maximum likelihood (RSS_w / N), so the likelihood ratios do not depend on the overall level
of the stated uncertainties.

Criterion: BIC = -2 ln L + k ln N (k coefficients plus phi, N conditions), weights
exp(-dBIC / 2) normalised. The question is which effect is present, not which model predicts
best: BIC is consistent (it finds a true candidate with probability -> 1 as conditions are
added), AICc is not, and at N = 18 it lets the larger models in more often.

Verdict: forward selection. From ``none``, each step tries every term that may be added
(``scale``, the intercept; or a shape, at most MAX_SHAPES), takes the one that gains most in
BIC (all additions have one parameter: the largest drop of RSS_w) and keeps it only if that
drop is significant at ``alpha`` against the null that the current model is true. The
statistic is an F-to-enter, the drop over the variance factor of a large reference model
(floored at 1: misfit can widen the stated variances, not narrow them), so that an effect not
yet in the model cannot mask another one. The p-value is a parametric bootstrap of the step's
maximum, so it allows for picking the best of the step's candidates: null residuals
r* ~ N(0, var_r), replicate variances redrawn as c_M chi2(n_M - 1) / (n_M - 1) and moderated
again, every candidate refitted. These statistics do not depend on the null model's
coefficients (nested linear models), so the same zero-mean samples serve every step. The
first step is the test against noise: pure noise gives ``none`` with probability 1 - alpha.
The greedy path is then checked
against every set of at most as many shapes at the selection's own price of a shape
(:func:`_best_set`), and an intercept kept before an offset is tested again. The verdict
names the terms kept: a list of shapes, with ``scale`` beside shapes only when the mean
bias, the intercept of the shape model, is kept by its own step (a shape model keeps its
intercept either way). ``alpha`` = 0.01 by default: a verdict sends the project to calibrate
model extensions in DEM campaigns, so a false alarm is expensive.

Estimates: coefficients of the verdict model, ln(S/M) per unit range of the factor (see
:mod:`.effects`: data made with ``apply_effect(S, conditions, e, a)`` give about -a). 95 %
intervals: Student's t with N - p degrees of freedom on the covariance scaled by max(1, phi),
phi = RSS_w / (N - p) (misfit widens the stated uncertainties, never narrows them).
"""
from dataclasses import dataclass
from itertools import combinations

import numpy as np
import pandas as pd
from scipy import optimize, stats
from scipy.special import digamma, polygamma

from .causes import cause_of
from .effects import TOOL_LEVEL, regressor, shapes as effect_shapes

ALPHA = 0.01
N_BOOT = 999
OUTLIER_ALPHA = 0.05  # family-wise: Bonferroni over the conditions
UNCENTRED = "offset"  # the one shape not centred: its models need no intercept
MAX_SHAPES = 3  # a speed trend in one soil alone is three: speed, moisture, speed x moisture
CONDITION_COLUMNS = ("tool", "model", "width_m", "speed_m_s", "moisture_pct")
COLUMNS = CONDITION_COLUMNS + ("simulated_N", "simulated_se_N", "measured_N", "measured_std_N",
                               "measured_n")
N_KINDS = ("replicates", "samples")  # what measured_n counts (optional column measured_n_kind)
_DESCRIPTION = dict(
    scale="a uniform bias", speed_linear="a linear speed trend",
    speed_quadratic="a trend with the square of the speed", width="a tool-width trend",
    moisture="a soil-condition (moisture) offset",
    width_x_moisture="a width trend that differs between the soils",
    speed_x_moisture="a speed trend that differs between the soils",
    offset="an additive force, the same at every condition")


def _description(effect):
    """A few words on what ``effect`` means."""
    if effect.startswith(TOOL_LEVEL):
        return f"an error of the {effect[len(TOOL_LEVEL):]} tool alone"
    return _DESCRIPTION[effect]


@dataclass
class Diagnosis:
    """Result of :func:`diagnose`.

    ``verdict``: ``effect`` (the list of effect names kept, empty for none), ``estimate``
    [ln(S/M) per unit range] and ``interval`` (95 %), one item per effect, ``offset_N`` (the
    additive force [N] and its interval when ``offset`` is kept, else None), ``weights``
    (the BIC weight of every candidate model), ``not_steady`` (the conditions whose simulated
    draught was flagged not steady in its window), ``cause``,
    ``mechanisms`` (the catalogue's, of every shape of an effect's
    ``ambiguous`` group), ``ambiguous`` (the groups of shapes these conditions cannot tell
    apart, each tested as one under its first name), ``support`` (summed BIC weight
    of the candidates with the shape), ``model`` and its BIC ``weight``, ``p_value`` (against
    noise), ``runner_up`` (best other model of the same size, delta BIC) and the selection
    ``steps``. ``effects``: one dict per candidate (estimates, intervals, log-likelihood, BIC,
    weight, bootstrap p-value of its own likelihood ratio against none, not corrected for
    selection). ``residuals``: per condition r, sd_r (used), sd_r_stated, fitted (verdict).
    """

    verdict: dict
    effects: list
    residuals: pd.DataFrame
    method: str

    def to_json(self) -> dict:
        """A JSON-serialisable dict with ``verdict``, ``effects``, ``residuals``, ``method``."""
        return dict(verdict=self.verdict, effects=self.effects,
                    residuals=[{k: _plain(v) for k, v in row.items()}
                               for row in self.residuals.to_dict("records")],
                    method=self.method)


def _plain(value):
    """A numpy scalar as the Python scalar JSON accepts."""
    return value.item() if isinstance(value, np.generic) else value


def _residuals(data: pd.DataFrame) -> pd.DataFrame:
    """Condition columns plus r = ln(S/M), the replicates' relative variance c = (s_M / M)^2,
    the divisor ``n`` of c in the variance of the mean, the degrees of freedom ``dof`` of c,
    the simulated variance (se_S / S)^2 and S, validated.

    ``measured_n_kind`` (optional, default ``replicates``) says what ``measured_n`` counts.
    Replicates: independent passes, so the mean's variance is c / n with n - 1 degrees of
    freedom. Samples: points of one force series, correlated in time, so n says nothing about
    the mean's precision: the mean's variance is taken as c (divisor 1), known only up to a
    common factor (``res.attrs["stated_level"]`` is False: the diagnosis then estimates the
    level from the residuals and cannot test a lack of fit against it)."""
    missing = [c for c in COLUMNS if c not in data.columns]
    if missing:
        raise ValueError(f"diagnose: missing columns {missing}; required: {list(COLUMNS)}")
    if len(data) < 5:
        raise ValueError(f"diagnose needs at least 5 conditions, got {len(data)}")
    num = {c: pd.to_numeric(data[c], errors="coerce").to_numpy(float) for c in COLUMNS[2:]}
    se = np.nan_to_num(num["simulated_se_N"], nan=0.0)
    checks = [(c, np.isfinite(num[c]), "a finite number") for c in COLUMNS[2:5]]
    checks += [("simulated_N", num["simulated_N"] > 0, "> 0 N"),
               ("simulated_se_N", se >= 0, ">= 0 N, 0 or empty when unknown"),
               ("measured_N", num["measured_N"] > 0, "> 0 N"),
               ("measured_std_N", num["measured_std_N"] > 0, "> 0 N"),
               ("measured_n", (num["measured_n"] >= 2) & (num["measured_n"] % 1 == 0),
                "an integer >= 2")]
    for column, ok, allowed in checks:
        if not np.all(ok):
            rows = np.flatnonzero(~ok).tolist()
            raise ValueError(f"diagnose: {column} must be {allowed}; bad rows {rows}")
    kinds = (data["measured_n_kind"].fillna("replicates").astype(str).to_numpy()
             if "measured_n_kind" in data.columns else np.full(len(data), "replicates"))
    bad = sorted(set(kinds) - set(N_KINDS))
    if bad:
        raise ValueError(f"diagnose: measured_n_kind must be one of {list(N_KINDS)}; got {bad}")
    if len(set(kinds)) > 1:
        raise ValueError(f"diagnose: measured_n_kind must be the same for every condition "
                         f"(one measured file), got {sorted(set(kinds))}")
    out = data[list(CONDITION_COLUMNS)].reset_index(drop=True).copy()
    out["r"] = np.log(num["simulated_N"] / num["measured_N"])
    out["relative_var"] = (num["measured_std_N"] / num["measured_N"]) ** 2
    samples = kinds[0] == "samples"
    out["n"] = 1.0 if samples else num["measured_n"]
    out["dof"] = num["measured_n"] - 1
    out.attrs["stated_level"] = not samples
    out["var_simulated"] = (se / num["simulated_N"]) ** 2
    dof = (pd.to_numeric(data["simulated_se_dof"], errors="coerce").to_numpy(float)
           if "simulated_se_dof" in data.columns else np.full(len(data), np.inf))
    out["dof_simulated"] = np.where(np.isfinite(dof) & (dof >= 1), dof, np.inf)
    out["simulated_N"] = num["simulated_N"]
    return out


def _moderate_simulated(var, dof):
    """The simulated variances of the mean ``var`` (S, N), moderated (:func:`_moderate`) over
    the conditions whose ``dof`` (N,) are finite: the relative variance of one bed or batch,
    ``(dof + 1) var`` with ``dof`` degrees of freedom, shrunk, and divided back. Conditions
    with infinite dof or a variance of 0 (unknown) keep theirs; fewer than three conditions
    to pool are left as they are."""
    out = np.array(var, float, ndmin=2)
    use = np.isfinite(dof) & np.all(out > 0, axis=0)
    if use.sum() >= 3:
        k = dof[use] + 1.0
        out[:, use] = _moderate(out[:, use] * k, dof[use]) / k
    return out


def _trigamma_inverse(y):
    """x with trigamma(x) = y (y > 0), by Newton's method from 0.5 + 1 / y (Smyth 2004)."""
    x = 0.5 + 1.0 / y
    for _ in range(50):
        tri = polygamma(1, x)
        step = tri * (1.0 - tri / y) / polygamma(2, x)
        x = x + step
        if np.all(-step / x < 1e-10):
            break
    return x


def _moderate(s2, dof):
    """Empirical-Bayes moderated variances (Smyth 2004, the limma method): each row of sample
    variances ``s2`` (S, N) with ``dof`` (N,) degrees of freedom shrunk towards a common
    s0^2 with d0 degrees of freedom, both estimated from the spread of ln s2 per row; d0 is
    infinite (full pooling) when that spread is no more than chi-square sampling gives."""
    e = np.log(s2) - digamma(dof / 2) + np.log(dof / 2)
    excess = e.var(axis=1, ddof=1) - np.mean(polygamma(1, dof / 2))
    d0 = np.full(len(s2), np.inf)
    d0[excess > 0] = 2.0 * _trigamma_inverse(excess[excess > 0])
    half = np.where(np.isfinite(d0), d0 / 2, 1.0)
    s0 = np.exp(e.mean(axis=1) + np.where(np.isfinite(d0), digamma(half) - np.log(half), 0.0))
    share = dof / (d0[:, None] + dof)
    return s0[:, None] + share * (s2 - s0[:, None])


class _Fits:
    """WLS fits of term sets on the observed residuals (row 0) and null samples (rows 1..),
    over the ``shapes`` of :func:`.effects.shapes` (in that order)."""

    def __init__(self, conditions, r, w):
        # the stated variances hold their level (else only their ratios: phi is estimated)
        self.floor = 1.0 if conditions.attrs.get("stated_level", True) else 0.0
        self.shapes = effect_shapes(conditions)
        self.s = conditions["simulated_N"].to_numpy(float)  # S [N], for the offset
        self.x = {t: regressor(t, conditions) for t in ("scale",) + self.shapes}
        self.r, self.w = r, w
        self.n = r.shape[1]
        self._cache = {}

    def penalty(self, term):
        """``-2 ln`` of a term's prior weight against a shape's, on the scale of F: the
        ``tool=<name>`` levels are one hypothesis (one tool is off) split among the k tools,
        so each has prior 1/k (2 ln k; the log posterior odds of BIC add 2 ln prior)."""
        if not term.startswith(TOOL_LEVEL):
            return 0.0
        return 2.0 * np.log(sum(s.startswith(TOOL_LEVEL) for s in self.shapes))

    def model(self, names, intercept=True):
        """Terms of the model with the shapes among ``names``, in the order of the shapes."""
        return ("scale",) * intercept + tuple(s for s in self.shapes if s in names)

    def design(self, terms):
        """Design matrix (N, p) of ``terms`` ("scale" is the column of ones)."""
        return np.column_stack([self.x[t] for t in terms]) if terms else np.zeros((self.n, 0))

    def full_rank(self, terms):
        """Whether the terms can be fitted together (e.g. no constant shape)."""
        return np.linalg.matrix_rank(self.design(terms)) == len(terms)

    def __call__(self, terms):
        """(coefficients (S, p), RSS_w (S,), inverse of X'WX (S, p, p)) over the S samples."""
        if terms not in self._cache:
            self._cache[terms] = self._fit(terms, self.w, self.r)
        return self._cache[terms]

    def observed(self, terms):
        """:meth:`__call__` on the observed row alone (S = 1): a candidate that no selection
        step tests needs no null samples."""
        if terms in self._cache:
            return tuple(a[:1] for a in self._cache[terms])
        key = ("observed",) + terms
        if key not in self._cache:
            self._cache[key] = self._fit(terms, self.w[:1], self.r[:1])
        return self._cache[key]

    def _fit(self, terms, w, r):
        x = self.design(terms)
        a = np.einsum("sn,ni,nj->sij", w, x, x)
        inv = np.linalg.inv(a) if terms else a
        beta = np.einsum("sij,sj->si", inv, np.einsum("sn,ni->si", w * r, x))
        rss = np.sum(w * (r - beta @ x.T) ** 2, axis=1)
        if UNCENTRED in terms:  # the observed row with the offset's bend fitted too
            rss[0] = self.exact_offset(terms)[1]
        return beta, rss, inv

    def exact_offset(self, terms):
        """The model ``terms`` with the offset fitted exactly, ``r = -ln(1 - F/S) + the other
        terms``, on the observed residuals: ``(F [N], RSS_w, rss, fitted)`` with ``rss(F)``
        the profile of RSS_w over F (the other coefficients by WLS at each F; domain
        :func:`_offset_domain`) and ``fitted(F)`` (N,) its fitted r. The null samples have no
        offset: their linear fit stands."""
        w, r = self.w[0], self.r[0]
        x = self.design(tuple(t for t in terms if t != UNCENTRED))
        # the WLS fit of the other terms as one matrix: fitted = hat @ (r - bend)
        hat = (x @ np.linalg.pinv(x * np.sqrt(w)[:, None]) * np.sqrt(w)[None, :]
               if x.shape[1] else np.zeros((self.n, self.n)))

        def fitted(force):
            bend = -np.log1p(-force / self.s)
            return bend + hat @ (r - bend)

        def rss(force):
            return float(np.sum(w * (r - fitted(force)) ** 2))

        best = optimize.minimize_scalar(rss, bounds=_offset_domain(self.s), method="bounded",
                                        options=dict(xatol=1e-6 * self.s.min())).x
        return best, rss(best), rss, fitted

    def loglik(self, terms):
        """Maximised Gaussian log-likelihood with phi = RSS_w / N, of the observed row."""
        rss = self.observed(terms)[1][0]
        return -0.5 * self.n * (np.log(2 * np.pi * rss / self.n) + 1) \
            + 0.5 * np.sum(np.log(self.w[0]))

    def lr(self, child, parent):
        """Likelihood ratio statistic 2 (ln L_child - ln L_parent), per sample."""
        return self.n * np.log(self(parent)[1] / self(child)[1])

    def intervals(self, terms):
        """Observed coefficients and 95 % intervals [(lo, hi)] of the model ``terms``."""
        beta, rss, inv = (a[0] for a in self.observed(terms))
        dof = self.n - len(terms)
        phi = max(self.floor, rss / dof)
        half = stats.t.ppf(0.975, dof) * np.sqrt(phi * np.diag(inv))
        return beta, [(b - h, b + h) for b, h in zip(beta, half)]


def _samples(res, n_boot, seed):
    """Residuals and weights 1 / var_r (1 + n_boot, N): the observed row, then zero-mean null
    samples with the observed (moderated) variances as the truth and redrawn replicate
    variances, moderated again; a simulated variance with finite degrees of freedom (the
    replicate beds, or the batch means of one run) is moderated, redrawn (chi-square) and
    moderated again too."""
    rng = np.random.default_rng(seed)
    dof = res.dof.to_numpy()
    n, sim = res.n.to_numpy(), res.var_simulated.to_numpy()
    truth = _moderate(res.relative_var.to_numpy()[None], dof)[0]
    s2 = truth * rng.chisquare(dof, (n_boot, len(res))) / dof
    sim_dof = res.dof_simulated.to_numpy()
    finite = np.isfinite(sim_dof)
    sim = _moderate_simulated(sim[None], sim_dof)[0]
    redrawn = np.broadcast_to(sim, (n_boot, len(res))).copy()
    redrawn[:, finite] *= rng.chisquare(sim_dof[finite], (n_boot, finite.sum())) / sim_dof[finite]
    var = np.vstack([truth / n + sim,
                     _moderate(s2, dof) / n + _moderate_simulated(redrawn, sim_dof)])
    r = rng.standard_normal((n_boot, len(res))) * np.sqrt(var[0])
    return np.vstack([res.r.to_numpy(), r]), 1.0 / var


def stated_variances(data: pd.DataFrame, common=0.0):
    """``(res, var, phi)`` of the diagnosis of ``data``: the residual table (``r`` = ln(S/M)
    and the condition columns, :data:`COLUMNS` validated), the variance of each r (N,) (the
    moderated measurement variance plus the simulated one) and the variance factor of the
    largest model the data allow (RSS_w / (N - p), floored at 1 when the stated variances
    hold their level): ``phi var`` is the variance every model of the residuals works with.

    ``common`` > 0 is a part of the variances that every r shares (capped at 0.9 of the
    smallest; the value taken is ``res.attrs["common_var"]``): ``var`` is then the independent
    rest, and phi the factor of that rest (the largest model's intercept takes the shared
    error, so its RSS_w weighs the independent scatter alone)."""
    res = _residuals(data)
    r, w = _samples(res, 1, 0)
    res.attrs["common_var"] = float(min(common, 0.9 / w[0].max()))
    fits = _Fits(res, r, 1.0 / (1.0 / w - res.attrs["common_var"]))
    shapes = tuple(_alike(fits, tuple(s for s in fits.shapes if fits.full_rank(("scale", s)))))
    return res, 1.0 / fits.w[0], float(_phi_ref(fits, _reference(fits, shapes))[0])


def _alike(fits, shapes):
    """``{first: (first, *twins)}``: the ``shapes`` grouped by the span they add to the
    intercept on these conditions (with two speeds, a linear and a quadratic speed trend are
    one column); the first of each group, in the order of the shapes, stands for it."""
    groups = {}
    for s in shapes:
        first = next((g for g in groups if not fits.full_rank(("scale", g, s))), None)
        groups[first or s] = groups.get(first, ()) + (s,) if first else (s,)
    return groups


def _candidates(fits, shapes):
    """Terms of every candidate model: none, scale, each shape and each set of two up to
    MAX_SHAPES shapes (with the intercept; a model with the offset also without it)."""
    terms = [(), ("scale",)] + [("scale", s) for s in shapes] + [
        ("scale",) + c for k in range(2, MAX_SHAPES + 1) for c in combinations(shapes, k)]
    terms += [t[1:] for t in terms if UNCENTRED in t]
    return [t for t in terms if fits.full_rank(t)]


def _name(terms):
    """A model's name: its shapes joined by "+" (the intercept of a model of centred shapes
    is its mean bias, not named; beside the offset it is named "scale")."""
    named = [t for t in terms if t != "scale" or UNCENTRED in terms]
    return "+".join(named) or (terms[0] if terms else "none")


def _score(fits, candidates):
    """One dict per candidate: coefficients, intervals, ln L, BIC, weight, p against none."""
    n = fits.n
    bic = np.array([-2 * fits.loglik(t) + (len(t) + 1) * np.log(n) for t in candidates])
    weight = np.exp(-0.5 * (bic - bic.min()))
    weight /= weight.sum()
    out = []
    for terms, b, wt in zip(candidates, bic, weight):
        beta, ci = fits.intervals(terms) if terms else ([], [])
        p = None  # the bootstrap p-value against none, of the candidates of up to two shapes
        if terms and len([t for t in terms if t != "scale"]) <= 2:
            lr = fits.lr(terms, ())
            p = float((1 + np.sum(lr[1:] >= lr[0])) / len(lr))
        out.append(dict(name=_name(terms), effects=[t for t in terms if t != "scale"] or
                        list(terms), parameters=list(terms), estimates=[float(x) for x in beta],
                        intervals=[[float(lo), float(hi)] for lo, hi in ci],
                        variance_factor=float(fits.observed(terms)[1][0] / (n - len(terms))),
                        log_likelihood=float(fits.loglik(terms)), bic=float(b),
                        delta_bic=float(b - bic.min()), weight=float(wt), p_value=p))
    return out


def _additions(fits, shapes, kept, scale):
    """{term: (child, parent)} of the terms that may be added to the current model."""
    out = {t: (fits.model(kept + (t,)), fits.model(kept)) for t in shapes
           if t not in kept and len(kept) < MAX_SHAPES}
    if not scale:
        out["scale"] = (fits.model(kept), fits.model(kept, intercept=False))
    return {t: cp for t, cp in out.items() if fits.full_rank(cp[0])}


def _phi_ref(fits, reference):
    """The variance factor RSS_w / (N - p) of the ``reference`` model per sample (S,), floored
    at 1 when the stated variances are a level (as in the intervals: misfit widens the stated
    uncertainties, never narrows them), in the observed row and every null sample alike."""
    return np.maximum(fits.floor, fits(reference)[1] / (fits.n - len(reference)))


def _reference(fits, shapes):
    """Terms of the largest model the data allow: the intercept and each independent shape in
    turn, while at least half the conditions are left as degrees of freedom of its variance
    factor (on a small design the tool levels and the offset would leave it two or three)."""
    terms = ("scale",)
    for s in shapes:
        if fits.full_rank(terms + (s,)) and fits.n - len(terms) - 1 >= fits.n / 2:
            terms += (s,)
    return terms


def _best_set(fits, order, candidates, reference, critical):
    """The forward selection's model replaced by the best set of at most as many shapes, when
    that is another one: greedy steps can take one shape that stands in for two (an offset and
    an intercept for a width trend plus a moisture offset of the same sign) and then further
    shapes that patch what it misses. A set's score is RSS_w / phi_ref plus ``critical`` (the
    bootstrap's 1 - alpha quantile of the first step's maximum F) per shape, plus the prior
    penalties: the selection's own price of a shape, so that a set wins only by fitting as
    well with fewer shapes or better with as many. The named intercept beside the offset
    counts as a shape here. Returns ``(order, replaced)``, ``replaced`` = ``{"forward": [...],
    "best": [...]}`` or None; "scale" stays in ``order`` for :func:`_intercept_check` to keep
    or drop."""
    kept = [t for t in order if t != "scale"]

    def slots(terms):
        named = [t for t in terms if t != "scale"]
        return len(named) + ("scale" in terms and UNCENTRED in named)

    forward = fits.model(kept, intercept="scale" in order or UNCENTRED not in kept)
    if slots(forward) < 2:
        return order, None
    phi = float(_phi_ref(fits, reference)[0])

    def score(terms):
        return (fits.observed(terms)[1][0] / phi + critical * slots(terms)
                + sum(fits.penalty(t) for t in terms))

    options = [t for t in candidates if 1 <= slots(t) <= slots(forward)]
    best = min(options + [forward], key=score)
    named = [t for t in best if t != "scale"]
    if set(best) == set(forward) or score(best) >= score(forward) - 1e-9:
        return order, None
    return ["scale"] * ("scale" in best) + named, dict(
        forward=kept + ["scale"] * (slots(forward) > len(kept)), best=named)


def _intercept_check(fits, order, reference, alpha):
    """Whether the intercept that a step kept is still needed beside the shapes of the verdict
    (a step may have taken it before the shapes that carry the mean: the offset, not centred,
    has a mean of its own): its F-to-remove against the bootstrap at ``alpha``, with the
    offset fitted exactly (:meth:`_Fits.exact_offset`) in the observed statistic. A dict
    ``{"term": "scale", "f", "p_value", "dropped"}``, or None when the verdict has not both."""
    kept = tuple(t for t in order if t != "scale")
    if "scale" not in order or not kept:
        return None
    phi = _phi_ref(fits, reference)
    without, full = fits.model(kept, intercept=False), fits.model(kept)
    f = (fits(without)[1] - fits(full)[1]) / phi
    p = float((1 + np.sum(f[1:] >= f[0])) / len(f))
    return dict(term="scale", f=float(f[0]), p_value=p, dropped=p >= alpha)


def _select(fits, shapes, reference, alpha):
    """Forward selection: the kept terms in order, and one record per step.

    A step's statistic is F = (RSS_parent - RSS_child) / phi_ref per addition (an F-to-enter),
    phi_ref = RSS_w / (N - p) of the ``reference`` model, so that an effect not yet in the
    model does not mask another one by inflating the variance. The step takes the addition of
    the largest F minus its prior penalty (:meth:`_Fits.penalty`), and the bootstrap's maximum
    is of the same score. Additions that fit exactly as
    well as the best one (the same span beside the current terms: with three tools and one
    tool's level kept, the width trend or another tool's level) are the step's ``alike``.

    phi_ref is floored (:func:`_phi_ref`): with N - p = 9 degrees of freedom an unfloored
    phi_ref makes the F-to-enter heavy-tailed and the bootstrap's maximum of a dozen of them a
    high bar."""
    phi = _phi_ref(fits, reference)
    kept, scale, order, steps = (), False, [], []
    while True:
        additions = _additions(fits, shapes, kept, scale)
        if not additions:
            return order, steps
        step = _step(fits, additions, phi, alpha)
        steps.append(step)
        if not step["added"]:
            return order, steps
        order.append(step["best"])
        if step["best"] == "scale":
            scale = True
        else:
            kept += (step["best"],)


def _step(fits, additions, phi, alpha):
    """One selection step over ``additions`` {term: (child, parent)}: the addition of the
    largest F minus its prior penalty, its bootstrap p-value, and its ties."""
    names = list(additions)
    f = np.array([fits(parent)[1] - fits(child)[1] for child, parent in
                  additions.values()]) / phi
    score = f - np.array([fits.penalty(t) for t in names])[:, None]
    best = int(np.argmax(score[:, 0]))
    p = float((1 + np.sum(score[:, 1:].max(axis=0) >= score[best, 0])) / f.shape[1])
    alike = [t for t, x in zip(names, f[:, 0]) if t != names[best]
             and np.isclose(x, f[best, 0], rtol=1e-9, atol=0.0)]
    return dict(best=names[best], candidates=names, f=float(f[best, 0]), p_value=p,
                added=p < alpha, alike=alike, null_max=score[:, 1:].max(axis=0))


LOF_FACTORS = (("tool", "tool"), ("speed", "speed_m_s"), ("moisture", "moisture_pct"))
LOF_STEPS = 3  # at most this many terms are named where the misfit lies
INTERACTION_GATE = 0.05  # an interaction is named, not its main effects, when its cells add this


def _rss(fits, x):
    """RSS_w (S,) of the design ``x`` (N, p) on every sample (minimum-norm fit)."""
    if x.shape[1] == 0:
        return np.sum(fits.w * fits.r ** 2, axis=1)
    a = np.einsum("sn,ni,nj->sij", fits.w, x, x)
    beta = np.einsum("sij,sj->si", np.linalg.pinv(a), np.einsum("sn,ni->si", fits.w * fits.r, x))
    return np.sum(fits.w * (fits.r - beta @ x.T) ** 2, axis=1)


def _dummies(values):
    """Indicator columns (N, k) of the k levels of ``values``, and the level labels."""
    levels = sorted(set(values), key=lambda v: (isinstance(v, str), v))
    return np.column_stack([np.asarray(values) == v for v in levels]).astype(float), levels


def _where_terms(res):
    """``{name: (main-effect columns, own columns)}`` where a misfit may lie, the columns
    (N, k) each: each level of a factor alone (``tool=medium``: that tool's conditions off by a
    common factor), each factor's levels together (``tool``: the tools off in a pattern of
    their own) and each two-way interaction of the factors (``speed x moisture``: the speed
    trend differs between the soils), whose own columns are its cells beside the two factors'
    main effects."""
    levels = {}
    for name, column in LOF_FACTORS:
        d, lv = _dummies(res[column].tolist())
        if len(lv) > 1:
            levels[name] = (d, lv)
    none = np.zeros((len(res), 0))
    terms = {}
    for name, (d, lv) in levels.items():
        for j, v in enumerate(lv):
            terms[f"{name}={v:g}" if not isinstance(v, str) else f"{name}={v}"] = (none, d[:, [j]])
        if len(lv) > 2:
            terms[name] = (none, d)
    names = list(levels)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            cells = np.column_stack([levels[a][0][:, [j]] * levels[b][0]
                                     for j in range(levels[a][0].shape[1])])
            terms[f"{a} x {b}"] = (np.hstack([levels[a][0], levels[b][0]]), cells)
    return terms


def _lack_of_fit(fits, terms, res, alpha):
    """Whether the verdict model's residual scatter exceeds the stated variances, and where.

    The statistic is the model's RSS_w (the stated variances give it a chi-square-like null);
    its p-value is the parametric bootstrap of the selection (the null samples refitted with
    the same terms). When it is significant at ``alpha``, terms of :func:`_where_terms` are
    added forward, each the one that lowers RSS_w most, kept while its drop (per degree of
    freedom) beats the bootstrap maximum of the step at ``alpha``, up to LOF_STEPS; each comes
    with its share of the model's RSS_w, and the terms that fit exactly as well (the same
    pattern on these conditions) in ``alike``. Returns the ``lack_of_fit`` dict of the
    verdict; ``testable`` is False (and ``p_value`` None) when the stated variances hold no
    level (``n`` counts samples): there is nothing to exceed."""
    if not fits.floor:
        return dict(detected=False, p_value=None, where=[], shares=[], alike={},
                    testable=False)
    x = fits.design(terms)
    rss0 = _rss(fits, x)
    p_value = float((1 + np.sum(rss0[1:] >= rss0[0])) / len(rss0))
    out = dict(detected=p_value < alpha, p_value=p_value, where=[], shares=[], alike={},
               testable=True)
    if not out["detected"]:
        return out
    candidates = _where_terms(res)
    current, rss = x, rss0
    for _ in range(LOF_STEPS):
        scores = {}
        for name, (mains, own) in candidates.items():
            base = np.hstack([current, mains])
            trial = np.hstack([base, own])
            rank = np.linalg.matrix_rank(trial)
            df = rank - np.linalg.matrix_rank(current)
            if df < 1 or rank >= fits.n:
                continue
            after = _rss(fits, trial)
            if mains.shape[1]:  # an interaction is named only when its cells add to its mains
                extra = rank - np.linalg.matrix_rank(base)
                if extra < 1 or (stats.chi2.sf(_rss(fits, base)[0] - after[0], extra)
                                 >= INTERACTION_GATE):
                    continue
            # against the stated variances the drop is chi-square with df degrees of freedom:
            # its tail probability compares terms of different sizes
            scores[name] = (stats.chi2.logsf(rss - after, df), after, trial)
        if not scores:
            break
        best = min(scores, key=lambda k: scores[k][0][0])
        null_min = np.min([s[0][1:] for s in scores.values()], axis=0)
        if (1 + np.sum(null_min <= scores[best][0][0])) / (1 + len(null_min)) >= alpha:
            break
        out["where"].append(best)
        out["shares"].append(float((rss[0] - scores[best][1][0]) / rss0[0]))
        # terms that fit exactly as well are the same pattern on these conditions
        alike = [k for k in scores if k != best
                 and np.isclose(scores[k][1][0], scores[best][1][0], rtol=1e-9, atol=0.0)]
        if alike:
            out["alike"][best] = alike
        current, rss = scores[best][2], scores[best][1]
        del candidates[best]
    return out


POWER = 0.8


def _power(fits, shapes, reference, null_max, alpha):
    """``{effect: {"magnitude": b, "percent": p}}``: the smallest effect (ln(S/M) across the
    factor's range; ``percent`` the same as a change of draught) that the first selection step
    detects with probability POWER on these conditions and these stated variances.

    The step's statistic for a term is its drop of RSS_w over the variance factor of the
    reference model (N - p degrees of freedom); with an effect b it is noncentral F with
    (1, N - p) degrees of freedom and noncentrality b^2 S_xx / phi, phi >= 1 the stated
    variances' factor (S_xx: the weighted sum of squares of the term's regressor about its
    weighted mean, or the sum of the weights for ``scale``), and it must beat the bootstrap's
    1 - alpha quantile of the step's maximum score (which holds the correction for choosing
    among the candidates) plus the term's prior penalty. An approximation: it ignores the
    scatter of the stated variances themselves, and the verdict may name a correlated shape
    instead (a quadratic for a linear speed trend)."""
    phi = float(_phi_ref(fits, reference)[0])
    w = fits.w[0]
    critical = float(np.quantile(null_max, 1 - alpha))
    dof = fits.n - len(reference)
    out = {}
    for term in ("scale",) + shapes:
        target = optimize.brentq(lambda lam: stats.ncf.sf(critical + fits.penalty(term), 1, dof,
                                                          lam) - POWER, 1e-9, 1e4)
        x = fits.x[term]
        sxx = np.sum(w) if term == "scale" else np.sum(w * (x - np.sum(w * x) / np.sum(w)) ** 2)
        if sxx > 0:
            b = float(np.sqrt(target * phi / sxx))
            out[term] = dict(magnitude=b, percent=float(100 * np.expm1(b)))
    return out


def _outliers(fits, terms, fitted, res):
    """Conditions whose externally studentised residual under the verdict model exceeds the
    Bonferroni threshold of Student's t (family-wise OUTLIER_ALPHA over the N conditions).

    ``t_i = e_i / sqrt(max(1, s_(i)^2) (1 - h_i))`` with ``e_i`` the weighted residual, ``h_i``
    its leverage and ``s_(i)^2`` the variance factor without condition i: against the stated
    variances, or the scatter of the others when that is larger; ``fitted`` (N,) is the
    verdict model's r. Returns ``(rows, threshold)`` with one dict per flagged condition (its
    factors and ``z`` = t_i)."""
    n, p = fits.n, len(terms)
    dof = n - p - 1
    if dof < 1:
        return [], None
    x = fits.design(terms)
    w = fits.w[0]
    e = np.sqrt(w) * (fits.r[0] - fitted)
    h = w * np.einsum("ni,ij,nj->n", x, fits(terms)[2][0], x) if terms else np.zeros(n)
    s2 = (np.sum(e ** 2) - e ** 2 / (1 - h)) / dof
    z = e / np.sqrt(np.maximum(fits.floor, s2) * (1 - h))
    threshold = float(stats.t.ppf(1 - OUTLIER_ALPHA / (2 * n), dof))
    rows = [dict(tool=res.tool[i], model=res.model[i], width_m=float(res.width_m[i]),
                 speed_m_s=float(res.speed_m_s[i]), moisture_pct=float(res.moisture_pct[i]),
                 z=float(z[i]), index=int(i)) for i in np.flatnonzero(np.abs(z) > threshold)]
    return rows, threshold


def diagnose(data: pd.DataFrame, alpha: float = ALPHA, n_boot: int = N_BOOT,
             seed: int = 0, check_outliers: bool = True) -> Diagnosis:
    """Diagnose the residuals ln(S/M) of ``data`` (one row per condition, :data:`COLUMNS`;
    forces in N, width in m, speed in m/s, moisture in %): see the module docstring.
    ``alpha``: significance of each selection step; ``n_boot``: null samples; ``seed``: of
    the null samples (the result is reproducible). With ``check_outliers``, conditions the
    verdict model does not explain (:func:`_outliers`) are listed in ``verdict["outliers"]``
    and the diagnosis without them is ``verdict["without_outliers"]``."""
    if not 0 < alpha < 1 or n_boot < 1:
        raise ValueError(f"alpha must be in (0, 1) and n_boot >= 1, got {alpha}, {n_boot}")
    res = _residuals(data)
    fits = _Fits(res, *_samples(res, n_boot, seed))
    groups = _alike(fits, tuple(s for s in fits.shapes if fits.full_rank(("scale", s))))
    shapes = tuple(groups)
    reference = _reference(fits, shapes)
    if fits.n < len(reference) + 2:
        raise ValueError(f"diagnose needs at least {len(reference) + 2} conditions for the "
                         f"effects {list(reference[1:])} of these factors, got {fits.n}")
    candidates = _candidates(fits, shapes)
    scored = _score(fits, candidates)
    order, steps = _select(fits, shapes, reference, alpha)
    for step in steps:  # a tie at a step is a group of its own beside the terms before it
        if step["added"] and step["alike"]:
            group = groups.get(step["best"], (step["best"],))
            groups[step["best"]] = group + tuple(t for t in step["alike"] if t not in group)
    backward = _intercept_check(fits, order, reference, alpha)
    if backward and backward["dropped"]:
        order.remove("scale")
    order, replaced = _best_set(fits, order, candidates, reference,
                                float(np.quantile(steps[0]["null_max"], 1 - alpha)))
    if replaced:  # the intercept again, beside the shapes of the better set
        backward = _intercept_check(fits, order, reference, alpha) or backward
        if backward and backward["dropped"] and "scale" in order:
            order.remove("scale")
    terms = fits.model(order, intercept="scale" in order or UNCENTRED not in order) \
        if order else ()
    beta, ci = fits.intervals(terms) if terms else ([], [])
    table = res[list(CONDITION_COLUMNS) + ["r"]].copy()
    table["sd_r"] = 1.0 / np.sqrt(fits.w[0])
    table["sd_r_stated"] = np.sqrt(res.relative_var / res.n + res.var_simulated)
    if UNCENTRED in terms:
        force = fits.exact_offset(terms)
        fitted = force[3](force[0])
    else:
        fitted = fits.design(terms) @ np.asarray(beta, float) if terms else np.zeros(fits.n)
    table["fitted"] = fitted
    verdict = _verdict(fits, order, steps, terms, beta, ci, scored, groups)
    verdict["intercept_check"], verdict["replaced"] = backward, replaced
    verdict["lack_of_fit"] = _lack_of_fit(fits, terms, res, alpha)
    verdict["power"] = _power(fits, shapes, reference, steps[0]["null_max"], alpha)
    for step in steps:
        del step["null_max"]  # (the bootstrap's maxima: not part of the result)
    verdict["not_steady"] = _not_steady(data)
    verdict["outliers"], verdict["outlier_threshold"] = ([], None)
    verdict["without_outliers"] = None
    if check_outliers:
        flagged, verdict["outlier_threshold"] = _outliers(fits, terms, fitted, res)
        verdict["outliers"] = [{k: v for k, v in o.items() if k != "index"} for o in flagged]
        if flagged:
            rest = data.reset_index(drop=True).drop(index=[o["index"] for o in flagged])
            try:
                without = diagnose(rest, alpha, n_boot, seed, check_outliers=False).verdict
                verdict["without_outliers"] = {k: without[k] for k in (
                    "effect", "estimate", "interval", "cause", "mechanisms", "p_value")}
            except ValueError as e:  # too few conditions left for these factors
                verdict["without_outliers"] = dict(effect=None, note=str(e))
    return Diagnosis(verdict=verdict, effects=scored,
                     residuals=table,
                     method=_method(len(res), len(candidates), alpha, n_boot, seed))


def _not_steady(data):
    """The conditions whose simulated draught climbed or fell through its steady window (the
    optional column ``simulated_non_stationary`` = 1, the campaign's flag): a list of
    ``{"tool", "model", "speed_m_s", "moisture_pct"}``."""
    if "simulated_non_stationary" not in data.columns:
        return []
    flag = pd.to_numeric(data["simulated_non_stationary"], errors="coerce").to_numpy(float)
    return [dict(tool=r.tool, model=r.model, speed_m_s=float(r.speed_m_s),
                 moisture_pct=float(r.moisture_pct))
            for r, f in zip(data.itertuples(), flag) if f == 1]


def _offset_domain(s):
    """The forces F [N] searched for an offset on the simulated draughts ``s``: M = S - F must
    stay positive (F < min S), and a negative F down to ten times the largest draught."""
    return -10.0 * s.max(), 0.999 * s.min()


def _offset_force(fits, terms):
    """``[F, [lo, hi]]``: the additive force F [N] (M = S - F) of the verdict model ``terms``
    by :meth:`_Fits.exact_offset`; the 95 % interval is the profile's ``{F: RSS_w(F) - RSS_min <=
    t^2 phi}``, phi = max(1, RSS_min / (N - p)) (an end is None when the profile stays below
    it over the whole domain)."""
    best, _, rss, _ = fits.exact_offset(terms)
    bottom, top = _offset_domain(fits.s)
    dof = fits.n - len(terms)
    limit = rss(best) + stats.t.ppf(0.975, dof) ** 2 * max(fits.floor, rss(best) / dof)

    def end(edge):
        return (optimize.brentq(lambda f: rss(f) - limit, best, edge)
                if rss(edge) > limit else None)

    lo, hi = end(bottom), end(top)
    return [float(best), [None if lo is None else float(lo), None if hi is None else float(hi)]]


def _cause(effect, group):
    """The catalogue's cause of ``effect``, or of every shape of its ``group`` when the design
    cannot tell them apart."""
    if len(group) < 2:
        return cause_of(effect)["cause"]
    return (f"one of {' or '.join(group)}, which these conditions cannot tell apart: "
            + "; or ".join(cause_of(e)["cause"] for e in group))


def _verdict(fits, order, steps, terms, beta, ci, scored, groups):
    """The verdict dict (module docstring): ``effect``, ``estimate``, ``interval`` and
    ``support`` are lists, one item per effect kept (empty for none)."""
    model = next(c for c in scored if c["parameters"] == list(terms))
    rivals = [c for c in scored if len(c["parameters"]) == len(terms) and c is not model]
    runner = min(rivals, key=lambda c: c["bic"], default=None)
    at = [terms.index(t) for t in order]
    return dict(
        effect=list(order),
        estimate=[float(beta[i]) for i in at],
        interval=[[float(x) for x in ci[i]] for i in at],
        support=[None if e == "scale" else sum(c["weight"] for c in scored if e in c["effects"])
                 for e in order],
        offset_N=_offset_force(fits, terms) if UNCENTRED in order else None,
        cause="; and ".join(_cause(e, groups.get(e, (e,))) for e in order or ["none"]),
        mechanisms=list(dict.fromkeys(x for e in order for g in groups.get(e, (e,))
                                      for x in cause_of(g)["mechanisms"])),
        ambiguous=[list(g) for g in groups.values() if len(g) > 1],
        model=model["name"], weight=model["weight"], p_value=steps[0]["p_value"],
        weights={c["name"]: c["weight"] for c in scored},
        runner_up=runner and dict(name=runner["name"],
                                  delta_bic=runner["bic"] - model["bic"]),
        steps=steps)


def _method(n, m, alpha, n_boot, seed):
    return (
        f"Residuals r = ln(S/M) for {n} conditions, variance c_M/n_M + (se_S/S)^2 with the "
        "replicates' relative variances c_M, and the simulated ones of the replicate beds, "
        "moderated by empirical Bayes (Smyth 2004). "
        f"{m} candidate models (none, scale, each shape with an intercept, each set of two or "
        "three shapes; regressors of soilbin.workflow.discrepancy.effects, unit range) fitted by "
        "weighted least squares with a common variance factor estimated by maximum "
        "likelihood; scored by BIC, with BIC weights. Verdict by forward selection: each step "
        "adds the term with the largest BIC gain if its F-to-enter (drop of RSS_w over the "
        "variance factor of a large reference model, at least 1) is significant at "
        f"alpha = {alpha:g} against a parametric bootstrap of the step's maximum ({n_boot} null "
        f"samples, seed {seed}; residuals and replicate variances redrawn), which corrects "
        "for choosing the best of the step's candidates; the first step is the test against "
        "noise; the greedy path is then checked against every set of as many shapes or fewer "
        "at the selection's own price of a shape. 'scale' is named beside a shape only when "
        "the shape model's intercept is kept by its own step. Estimates in ln(S/M) per unit "
        "range of the factor; 95 % intervals from Student's t with the variance factor "
        "max(1, RSS_w/(N-p)).")


def _p(p):
    return "p <= 0.001" if p <= 0.001 else f"p = {p:.2g}"


def _levels(res, column):
    return f"{res[column].min():g}", f"{res[column].max():g}"


def _change(effect, b, ci, res, alike=False, force=None):
    """One clause [ln(S/M)]: what the simulation gets wrong, the size and its 95 % interval
    (``alike``: the design cannot tell this shape from another one; ``force``: the verdict's
    ``offset_N``)."""
    if effect == "scale":
        return (f"the simulation {'over' if b > 0 else 'under'}-estimates draught by "
                f"{abs(np.expm1(b)) * 100:.0f} % at every condition (ln(S/M) = {b:+.2f}, "
                f"95 % CI {ci[0]:+.2f} to {ci[1]:+.2f})")
    if effect == "offset":
        (f, (lo, hi)) = force
        ends = " to ".join("unbounded" if x is None else f"{x:+.0f}" for x in (lo, hi))
        return (f"the simulated draught is {'above' if f > 0 else 'below'} the measured one by "
                f"about the same force at every condition: {abs(f):.0f} N (M = S - F, "
                f"F = {f:+.0f} N, 95 % CI {ends} N), a larger share of the smaller draughts")
    if effect.startswith(TOOL_LEVEL):
        tool = effect[len(TOOL_LEVEL):]
        return (f"the simulated draught of the {tool} tool alone is too "
                f"{'high' if b > 0 else 'low'}: ln(S/M) is {abs(b):.2f} "
                f"{'higher' if b > 0 else 'lower'} there than at the other tools (95 % CI "
                f"{ci[0]:+.2f} to {ci[1]:+.2f}), or {abs(np.expm1(b)) * 100:.0f} % of draught")
    v0, v1 = _levels(res, "speed_m_s")
    w0, w1 = _levels(res, "width_m")
    m0, m1 = _levels(res, "moisture_pct")
    fast = "fast" if b > 0 else "slowly"
    lead, span = dict(
        speed_linear=(f"the simulated draught grows too {fast} with speed",
                      f"from {v0} to {v1} m/s, linearly in speed"),
        speed_quadratic=(f"the simulated draught grows too {fast} with speed",
                         f"from {v0} to {v1} m/s, with the square of the speed"),
        width=(f"the simulated draught grows too {fast} with tool width",
               f"from the {w0} m to the {w1} m tool"),
        moisture=((f"the simulated draught is too {'high' if b > 0 else 'low'} in the {m1} % "
                   f"moisture soil relative to the {m0} % one"), f"from {m0} % to {m1} %"),
        width_x_moisture=((f"the simulated draught grows too {fast} with tool width in the "
                           f"{m1} % moisture soil relative to the {m0} % one"),
                          "across the range of the width x moisture interaction"),
        speed_x_moisture=((f"the simulated draught grows too {fast} with speed in the "
                           f"{m1} % moisture soil relative to the {m0} % one"),
                          "across the range of the speed x moisture interaction"))[effect]
    if alike:
        span = span.split(",")[0]  # not "linearly" or "with the square": the data cannot say
    lo, hi = (ci[0], ci[1]) if b > 0 else (-ci[1], -ci[0])
    return (f"{lead}: ln(S/M) {'rises' if b > 0 else 'falls'} by {abs(b):.2f} (95 % CI "
            f"{lo:.2f} to {hi:.2f}) {span}")


def explain(diagnosis: Diagnosis) -> str:
    """Two or three sentences on the verdict for the screen."""
    return (_explain_verdict(diagnosis) + _lack_of_fit_text(diagnosis)
            + _outliers_text(diagnosis) + _not_steady_text(diagnosis))


def _not_steady_text(diagnosis):
    """A sentence on the conditions whose simulated draught was not steady in its window."""
    rows = diagnosis.verdict.get("not_steady") or []
    if not rows:
        return ""
    listed = "; ".join(f"{o['tool']}, {o['model']}, {o['speed_m_s']:g} m/s" for o in rows)
    return (f" The simulated draught of {len(rows)} of {len(diagnosis.residuals)} conditions "
            f"still climbed or fell through its steady window ({listed}): their means depend "
            f"on where the window sits, so part of their error may be the run's, not the "
            f"model's.")


_PLURAL = dict(tool="tools", speed="speeds", moisture="soils")


def where_words(term):
    """A soil scientist's words for a term of :func:`_where_terms`."""
    if " x " in term:
        a, b = term.split(" x ")
        trend = dict(tool="tool-size pattern", speed="speed trend")[a]
        return f"the {trend} differs between the {_PLURAL[b]}"
    if "=" not in term:
        return f"the {_PLURAL[term]} are off in a pattern of their own"
    factor, level = term.split("=")
    return dict(tool=f"the {level} tool is off as a whole",
                speed=f"the {level} m/s conditions are off together",
                moisture=f"the {level} % moisture soil is off as a whole")[factor]


def _lack_of_fit_text(diagnosis):
    """Sentences on a misfit the catalogue does not explain, and where it lies."""
    lof = diagnosis.verdict.get("lack_of_fit")
    if not lof or not lof["detected"]:
        return ""
    where = "; ".join(
        f"{term} ({where_words(term)}; {100 * share:.0f} % of what is left"
        + (f"; or equally {', '.join(lof['alike'][term])}: the same pattern on these "
           f"conditions" if term in lof.get("alike", {}) else "") + ")"
        for term, share in zip(lof["where"], lof["shares"]))
    return (f" But the residuals scatter more than the measured and simulated uncertainties "
            f"allow ({_p(lof['p_value'])}): part of the error is not explained by the "
            f"catalogue" + (f". It lies in {where}." if where else
                            ", and no single factor level or interaction carries it."))


def _outliers_text(diagnosis):
    """Sentences on the conditions the verdict does not explain, and the verdict without them."""
    v, res = diagnosis.verdict, diagnosis.residuals
    if not v.get("outliers"):
        return ""
    r = {(t, m, s): x for t, m, s, x in zip(res.tool, res.model, res.speed_m_s, res.r)}
    listed = "; ".join(
        f"{o['tool']}, {o['model']}, {o['speed_m_s']:g} m/s (the simulation is "
        f"{abs(np.expm1(r[o['tool'], o['model'], o['speed_m_s']])) * 100:.0f} % "
        f"{'above' if o['z'] > 0 else 'below'} the measurement, z = {o['z']:+.1f})"
        for o in v["outliers"])
    count = len(v["outliers"])
    lead = (f" {count} condition{'s do' if count > 1 else ' does'} not fit the verdict, beyond "
            f"what the scatter allows at {len(res)} conditions (|z| > "
            f"{v['outlier_threshold']:.1f}): {listed}. Check {'them' if count > 1 else 'it'} "
            f"(a measurement or a run gone wrong, or an effect of that condition alone).")
    w = v["without_outliers"]
    if w is None or w.get("effect") is None:
        return lead + (f" Without {'them' if count > 1 else 'it'} too few conditions are left "
                       f"to diagnose." if w else "")
    effect = " + ".join(w["effect"]) or "none"
    return lead + f" Without {'them' if count > 1 else 'it'} the verdict is {effect}."


def _explain_verdict(diagnosis):
    v, res = diagnosis.verdict, diagnosis.residuals
    first = v["steps"][0]
    among = f"corrected for choosing among {len(first['candidates'])}"
    if not v["effect"] and v.get("lack_of_fit", {}).get("detected"):
        return (f"No effect of the catalogue explains the error (verdict: none; the best "
                f"candidate, {first['best']}, is not significant, {_p(first['p_value'])}, "
                f"{among}).")
    if not v["effect"]:
        return (f"No systematic error found (verdict: none): ln(S/M) (mean "
                f"{res.r.mean():+.2f} over {len(res)} conditions) is consistent with the "
                f"measured and simulated scatter"
                f"{', apart from what is said below' if v.get('outliers') else ''}. "
                f"The best candidate, {first['best']}, is not "
                f"significant against noise ({_p(first['p_value'])}, {among}), so no change "
                "of the model is indicated.")
    names, est, ci, support = (v[k] for k in ("effect", "estimate", "interval", "support"))
    alike = [g for g in v.get("ambiguous", []) if g[0] in names]
    changes = "; and ".join(_change(*x, res, any(x[0] == g[0] for g in alike), v["offset_N"])
                            for x in zip(names, est, ci))
    what = " plus ".join(f"{_description(e)} ({e})" for e in names)
    weights = "".join(f"{s:.2f} for the models with {e}, " for e, s in zip(names, support)
                      if s is not None)
    later = "".join(f"; {_p(s['p_value'])} for adding {s['best']}" for s in v["steps"][1:]
                    if s["added"])
    swap = v.get("replaced")
    later += (f"; the best set of as many shapes, {' + '.join(swap['best'])}, fits better than "
              f"the steps' {' + '.join(swap['forward'])} and replaces it" if swap else "")
    last = v["steps"][-1]
    rest = "" if last["added"] else (f"; no further term is significant (best {last['best']}, "
                                     f"{_p(last['p_value'])})")
    heaviest = max(v["weights"], key=v["weights"].get) if v.get("weights") else v["model"]
    disagree = (f"; the model of the largest BIC weight is {heaviest} "
                f"({v['weights'][heaviest]:.2f}): BIC alone would choose it, the tests keep "
                f"{v['model']}") if heaviest != v["model"] else ""
    close = v["runner_up"] and v["runner_up"]["delta_bic"] < 2
    rival = (f"; {v['runner_up']['name']} fits about as well (delta BIC "
             f"{v['runner_up']['delta_bic']:.1f}), so the two are not told apart") if close else ""
    plural = "s" if len(v["mechanisms"]) > 1 else ""
    apart = "".join(f" These conditions cannot tell {' and '.join(g)} apart (their patterns "
                    f"coincide here: measure a third level of the factor to separate them), so "
                    f"the causes of all of them are given." for g in alike)
    return (f"{changes[0].upper()}{changes[1:]}. {what[0].upper()}{what[1:]} is preferred "
            f"({_p(v['p_value'])} against noise, {among}{later}{rest}; BIC weight {weights}"
            f"{v['weight']:.2f} for the {v['model']} model{rival}{disagree}).{apart} What the "
            f"literature reads in this shape: {v['cause']}; " + (
                f"candidate mechanism{plural}: {', '.join(v['mechanisms'])} (a reading of the "
                f"shape, not the cause found: the causes ranked by their signatures' evidence, "
                f"where `soilbin signatures` ran, say which one it is)."
                if v["mechanisms"] else "no mechanism of the catalogue produces it."))
