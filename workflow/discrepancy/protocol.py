"""An honest gain: extend the model by the mechanisms the evidence names, calibrate them
jointly, and measure the gain on conditions that nothing before has seen.

Protocol, fixed before anything is fitted and the same for every candidate (:func:`folds`):
the conditions are split into calibration, selection and test folds by a Latin square over
tool and speed (fold = (tool rank + speed rank + model rank) mod 3, tools ranked by width), so
that every fold holds every tool, every speed and every soil model where the design has three
levels of them. Then:

1. the cause (:func:`.evidence.evidence`) is weighed on the calibration and selection
   conditions only; its best mechanism hypotheses (singles and pairs) are the candidates,
   beside any the user names (up to :data:`MAX_JOINT` mechanisms jointly);
2. each candidate's parameters are calibrated jointly on the calibration conditions: the
   weighted likelihood of the residuals (the diagnosis's variances) with the signature curves
   as surrogate of the DEM (:func:`fit`: scipy's L-BFGS-B from several starts inside the
   trust range; Laplace standard errors from the Hessian of the negative log likelihood);
   measured lab strengths and vertical forces of these conditions weigh in the likelihood
   beside the draughts (:mod:`.blocks`); the whole matrix is then re-run by the DEM at the
   calibrated values, and where the DEM differs from the surrogate on the calibration
   conditions by more than their noise (mean squared departure over the variances above 1)
   that difference is added to the surrogate and the fit repeated (at most :data:`ROUNDS`
   DEM verifications; the round of the best calibration likelihood, the DEM's draughts with
   the blocks, is kept);
3. the placebo, one multiplicative factor fitted on the calibration conditions, is the
   baseline a real mechanism must beat;
4. the mechanism is chosen by its relative error on the selection conditions (the simplest
   candidate within one paired standard error of the lowest; it must beat the placebo's
   there, otherwise none is chosen);
5. the chosen candidate and the placebo are fitted again, as in 2 and 3, on the calibration
   and selection conditions together (the choice is made; twice the data halves the
   variance of the calibrated values), and the gain is reported on the test conditions,
   paired (the same conditions before and after), with a paired bootstrap 95 % interval,
   also against the placebo of the same conditions. Every candidate's entry keeps its
   calibration-fold fit and test errors, so that the candidates compare alike.
A candidate with a failed run on any condition is reported as failed and never compared on
fewer conditions.

``simulate`` (a function of ``{mechanism: value}`` returning the simulated draught and its
standard error per condition, NaN where a run failed) is the DEM in :mod:`.improve` and an
analytic soil in the tests.
"""
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import minimize
from scipy.stats import qmc

from .causes import MECHANISMS
from .blocks import evidence_blocks
from .curves import curves
from .evidence import CLASSES, evidence

FOLDS = ("calibration", "selection", "test")
MAX_JOINT = 4
ROUNDS = 2  # DEM verifications of a candidate
STARTS = 8  # starts of the optimiser
N_CANDIDATES = 3
N_BOOT = 2000


def folds(conditions: pd.DataFrame) -> np.ndarray:
    """The fold (:data:`FOLDS`) of each condition (N,): (tool rank by width + speed rank +
    model rank) mod 3. ValueError when a fold would be empty (the design is too small)."""
    def rank(values):
        levels = sorted(set(values))
        return np.array([levels.index(v) for v in values])

    widths = dict(zip(conditions.tool, conditions.width_m))
    tool = rank([widths[t] for t in conditions.tool])
    model = np.array([list(dict.fromkeys(conditions.model)).index(m) for m in conditions.model])
    k = (tool + rank(conditions.speed_m_s.round(6)) + model) % 3
    sizes = np.bincount(k, minlength=3)
    if np.any(sizes == 0):
        raise ValueError(f"improve: the conditions ({len(conditions)}: tools, speeds and soil "
                         f"models) are too few for three folds (calibration, selection, test: "
                         f"{sizes.tolist()}); allowed: a design whose tool, speed and model "
                         f"ranks sum to every residue mod 3")
    return np.array(FOLDS)[k]


@dataclass
class Fit:
    """A joint calibration: ``u`` (M,) on the search axes of ``mechanisms``, its standard
    errors ``se_u`` (NaN where the Hessian is not positive definite), the negative log
    likelihood, and which values sit at an end of their trust range."""

    mechanisms: tuple
    u: np.ndarray
    se_u: np.ndarray
    nll: float
    at_bound: list

    def values(self):
        """{key path: calibrated value} (tied keys take the parameter's value)."""
        out = {}
        for m, u in zip(self.mechanisms, self.u):
            mech = MECHANISMS[m]
            out.update(dict.fromkeys(mech.keys, mech.from_unit(u)))
        return out

    def by_mechanism(self):
        return {m: MECHANISMS[m].from_unit(u) for m, u in zip(self.mechanisms, self.u)}

    def uncertainty(self):
        """{key path: standard error of the value} (delta method on a log axis)."""
        out = {}
        for m, u, s in zip(self.mechanisms, self.u, self.se_u):
            mech = MECHANISMS[m]
            se = mech.from_unit(u) * np.log(10.0) * s if mech.log else s
            out.update(dict.fromkeys(mech.keys, float(se)))
        return out


def _nll(found, r, var, blocks=(), draught=True):
    """The negative log likelihood of ``r + sum_m D_m(u_m) ~ N(0, var + sum var D_m)`` (left
    out with ``draught=False``), plus those of the evidence ``blocks`` (:mod:`.blocks`)
    moved alike."""
    parts = ([(r, var, lambda c, x: c.change(x))] if draught else []) + [
        (b.r, b.var, lambda c, x, b=b: b.change(c.name, x)) for b in blocks]

    def f(u):
        out = 0.0
        for res, v0, change in parts:
            shift, extra = np.zeros_like(res), np.zeros_like(res)
            for c, x in zip(found, u):
                mean, v = change(c, np.array([x]))
                shift, extra = shift + mean[0], extra + v[0]
            total = v0 + extra
            out += 0.5 * float(np.sum((res + shift) ** 2 / total + np.log(total)))
        return out
    return f


def _hessian(f, x, h):
    """Central-difference Hessian of ``f`` at ``x`` with steps ``h`` (M,)."""
    m = len(x)
    out = np.zeros((m, m))
    for i in range(m):
        for j in range(i, m):
            ei, ej = np.eye(m)[i] * h[i], np.eye(m)[j] * h[j]
            out[i, j] = out[j, i] = (f(x + ei + ej) - f(x + ei - ej) - f(x - ei + ej)
                                     + f(x - ei - ej)) / (4 * h[i] * h[j])
    return out


def fit(found, r, var, starts=STARTS, seed=0, blocks=()) -> Fit:
    """Calibrate the mechanisms of the curves ``found`` (list of :class:`.curves.Curve`)
    jointly to the residuals ``r`` (N,) of variances ``var`` (N,) and the evidence ``blocks``:
    minimise the negative log likelihood by L-BFGS-B inside the trust ranges from the
    campaign's point and ``starts`` scrambled Sobol points; the Laplace standard errors from
    its Hessian."""
    bounds = [(c.low, c.high) for c in found]
    low, high = np.array(bounds).T
    f = _nll(found, r, var, blocks)
    sobol = qmc.Sobol(len(found), scramble=True, seed=seed).random(starts)
    x0 = [np.array([c.u[c.centre] for c in found])] + list(low + sobol * (high - low))
    best = min((minimize(f, x, method="L-BFGS-B", bounds=bounds) for x in x0),
               key=lambda res: res.fun)
    span = high - low
    h = 1e-3 * span
    x = np.clip(best.x, low + h, high - h)  # the difference stencil stays inside the range
    hess = _hessian(f, x, h)
    try:
        cov = np.linalg.inv(hess)
        se = np.sqrt(np.diag(cov)) if np.all(np.linalg.eigvalsh(hess) > 0) else None
    except np.linalg.LinAlgError:
        se = None
    se = np.full(len(found), np.nan) if se is None else se
    edge = 0.5 / 400 * span  # within half a cell of a 401-point grid of the range
    at_bound = [bool(abs(v - lo) < e or abs(hi - v) < e)
                for v, lo, hi, e in zip(best.x, low, high, edge)]
    return Fit(tuple(c.name for c in found), best.x, se, float(best.fun), at_bound)


def placebo_factor(r, var):
    """The one multiplicative factor b (ln) of the placebo, fitted by weighted least squares:
    S exp(-b) removes the weighted mean residual."""
    w = 1.0 / var
    return float(np.sum(w * r) / np.sum(w))


def condition_errors(simulated, measured):
    """100 |S - M| / M per condition (N,) [%]."""
    simulated, measured = np.asarray(simulated, float), np.asarray(measured, float)
    return 100.0 * np.abs(simulated - measured) / measured


def paired_interval(before, after, n_boot=N_BOOT, seed=0):
    """Paired bootstrap 95 % interval of mean(before - after) over the conditions (resampled
    with replacement, the same draw for both)."""
    d = np.asarray(before, float) - np.asarray(after, float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(d), size=(n_boot, len(d)))
    means = d[idx].mean(axis=1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]


def condition_keys(table):
    """(tool, speed rounded to 1e-6 m/s, model) of each row of a condition table."""
    return list(zip(table.tool, table.speed_m_s.round(6), table.model))


def candidate_names(ranked, chosen=None, n=N_CANDIDATES):
    """The candidates (tuples of mechanism names): ``chosen`` (the user's, each a tuple of up
    to :data:`MAX_JOINT` names), else the ``n`` best mechanism hypotheses of the evidence."""
    if chosen:
        for c in chosen:
            if not 1 <= len(c) <= MAX_JOINT or set(c) - set(MECHANISMS):
                raise ValueError(f"improve: extension {'+'.join(c)!r}: 1 to {MAX_JOINT} "
                                 f"mechanisms of {sorted(MECHANISMS)} joined by '+'")
        return [tuple(c) for c in chosen]
    return [h.mechanisms for h in ranked.hypotheses if h.kind in CLASSES[1:3]][:n]


def assess(table, signatures, simulate, chosen=None, n_candidates=N_CANDIDATES, rounds=ROUNDS,
           seed=0, n_boot=N_BOOT, lab=None):
    """Run the protocol (module docstring) on the diagnosis-input ``table`` (the campaign's
    simulation against the measurement, one row per condition) with the signature dataset
    ``signatures``, the model ``simulate`` and the measured lab strengths' block ``lab``
    (:mod:`.lab_evidence`, or None: it weighs in the causes and in every calibration, and is
    no condition of any fold; the vertical force, where measured, follows its condition's
    fold); returns the JSON-able result with ``chosen``, ``candidates``,
    the ``protocol`` (fold of every condition), the ``causes`` weighed on the non-test
    conditions and the ``placebo``."""
    table = table.reset_index(drop=True)
    fold = folds(table)
    seen = fold != "test"
    ranked = evidence(table[seen], signatures, lab)
    var = np.full(len(table), np.nan)
    var[seen] = ranked.var
    r_all = np.log(table.simulated_N / table.measured_N).to_numpy()
    cal = fold == "calibration"
    measured = table.measured_N.to_numpy()
    before = condition_errors(table.simulated_N, measured)

    def placebo_errors(on):
        b = placebo_factor(r_all[on], var[on])
        return b, condition_errors(table.simulated_N * np.exp(-b), measured)

    b, placebo = placebo_errors(cal)
    b_final, placebo_final = placebo_errors(seen)
    test, sel = fold == "test", fold == "selection"
    out_placebo = dict(factor=float(np.exp(-b)), selection_re=float(placebo[sel].mean()),
                       test_re=float(placebo[test].mean()),
                       final_factor=float(np.exp(-b_final)),
                       final_test_re=float(placebo_final[test].mean()))
    found, _ = curves(signatures, table[cal])
    candidates = []
    for names in candidate_names(ranked, chosen, n_candidates):
        missing = [m for m in names if m not in found]
        row = dict(mechanism="+".join(names),
                   parameters=[k for m in names for k in MECHANISMS[m].keys])
        if missing:
            candidates.append(dict(row, status="no signature", missing=missing))
            continue
        candidates.append(dict(row, **_candidate(
            [found[m] for m in names], cal, r_all, var, table, fold, simulate, rounds, seed,
            n_boot, before, placebo, evidence_blocks(table[cal], signatures, lab))))
    winner = _choose([c for c in candidates if c["status"] == "ok"])
    chosen_row = None
    if winner is not None and winner["selection_re"] < out_placebo["selection_re"]:
        chosen_row = _refit(winner, signatures, table, fold, r_all, var, simulate, rounds, seed,
                            n_boot, before, placebo_final, lab)
    return dict(chosen=chosen_row, candidates=candidates,
                protocol=dict(conditions=[dict(tool=t, speed_m_s=float(v), model=m, fold=f,
                                               simulated_N=float(sim), measured_N=float(meas))
                                          for (t, v, m), f, sim, meas in zip(
                                              condition_keys(table), fold, table.simulated_N,
                                              measured)],
                              test_re_before=float(before[test].mean()),
                              selection_re_before=float(before[sel].mean())),
                causes=ranked.causes(), evidence=ranked.to_json(), placebo=out_placebo)


def _choose(ok):
    """The candidate of the lowest selection error, or the simplest (fewest mechanisms, then
    the first by evidence) of those within one paired standard error of it: the one-standard-
    error rule, since a pair nests its singles and wins by noise on a few conditions."""
    if not ok:
        return None
    best = min(ok, key=lambda c: c["selection_re"])
    e_best = np.array(best["selection_errors"])

    def close(c):
        d = np.array(c["selection_errors"]) - e_best
        return d.mean() <= d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else c is best

    return min((c for c in ok if close(c)), key=lambda c: len(c["mechanism"].split("+")))


def _refit(winner, signatures, table, fold, r_all, var, simulate, rounds, seed, n_boot,
           before, placebo, lab):
    """The chosen entry: ``winner`` fitted again on the calibration and selection conditions
    (step 5 of the protocol); where that cannot be done (a signature run missing at a
    selection condition, or the refit's runs failed) the calibration-fold fit stands, with
    the reason in ``refit_note``."""
    seen = fold != "test"
    names = winner["mechanism"].split("+")
    found, _ = curves(signatures, table[seen])
    keep = dict(parameters=winner["parameters"], selection_re=winner["selection_re"],
                selection_errors=winner["selection_errors"])
    missing = [m for m in names if m not in found]
    if missing:
        return dict(winner, fitted_on="calibration",
                    refit_note=f"no signature of {missing} on every selection condition")
    final = _candidate([found[m] for m in names], seen, r_all, var, table, fold, simulate,
                       rounds, seed, n_boot, before, placebo,
                       evidence_blocks(table[seen], signatures, lab))
    if final["status"] != "ok":
        return dict(winner, fitted_on="calibration", refit_note=(
            f"the refit's runs failed at {len(final['failed_conditions'])} conditions"))
    return dict(final, mechanism=winner["mechanism"], fitted_on="calibration+selection", **keep,
                calibration_fit={k: winner[k] for k in (
                    "values", "uncertainty", "test_re_after", "gain_ci")})


def _candidate(found, on, r_all, var, table, fold, simulate, rounds, seed, n_boot, before,
               placebo, blocks=()):
    """Calibrate one candidate (curves ``found`` over the conditions ``on`` (N,) bool) on the
    residuals ``r_all`` (N,) of variances ``var`` (N,) of the conditions ``on``, and verify it
    by the model (``rounds`` at most); its entry."""
    cal_rows = np.flatnonzero(on)
    r_cal, var_cal = r_all[on], var[on]
    correction = np.zeros_like(r_cal)
    history, best = [], None
    for k in range(rounds):
        result = fit(found, r_cal + correction, var_cal, seed=seed, blocks=blocks)
        sim = simulate(result.by_mechanism())
        s = np.asarray(sim["simulated_N"], float)
        if not np.all(np.isfinite(s) & (s > 0)):
            bad = [dict(tool=t, speed_m_s=float(v), model=m) for (t, v, m), ok
                   in zip(condition_keys(table), np.isfinite(s) & (s > 0)) if not ok]
            return dict(status="failed", failed_conditions=bad, values=result.values(),
                        rounds=history)
        r_model = np.log(s / table.measured_N.to_numpy())
        nll = (0.5 * float(np.sum(r_model[cal_rows] ** 2 / var_cal))  # the DEM's draughts
               + _nll(found, None, None, blocks, draught=False)(result.u))
        history.append(dict(values=result.by_mechanism(), calibration_nll=nll))
        if best is None or nll < best[0]:
            best = (nll, result, s)
        # the model's departure from the surrogate's prediction at the calibrated values
        shift = sum(c.change(np.array([u]))[0][0] for c, u in zip(found, result.u))
        departure = r_model[cal_rows] - (r_cal + correction + shift)
        history[-1]["departure_chi2"] = float(np.mean(departure**2 / var_cal))
        if history[-1]["departure_chi2"] <= 1.0:  # the surrogate held within the noise
            break
        correction = correction + departure
    _, result, s = best
    after = condition_errors(s, table.measured_N)
    test, sel = fold == "test", fold == "selection"
    return dict(status="ok", values=result.values(), uncertainty=result.uncertainty(),
                at_bound=dict(zip(result.mechanisms, result.at_bound)),
                calibration_re=float(after[on].mean()),
                selection_re=float(after[sel].mean()),
                selection_errors=after[sel].tolist(),
                test_re_before=float(before[test].mean()), test_re_after=float(after[test].mean()),
                placebo_re=float(placebo[test].mean()),
                gain_ci=paired_interval(before[test], after[test], n_boot, seed),
                gain_over_placebo_ci=paired_interval(placebo[test], after[test], n_boot, seed),
                simulated_after_N=s.tolist(), rounds=history)


def values_text(c):
    """The calibrated values of a candidate with their standard errors, in one line."""
    se = c.get("uncertainty", {})
    return ", ".join(f"{k} = {v:.4g}" + (f" +- {se[k]:.2g}" if np.isfinite(se.get(k, np.nan))
                                         else "") for k, v in c["values"].items())


def improvement_header(result) -> list:
    """The protocol's folds and its placebo, in words (two lines)."""
    p, pl = result["protocol"], result["placebo"]
    n = {f: sum(c["fold"] == f for c in p["conditions"]) for f in FOLDS}
    top = result["causes"][0]
    return [f"folds (fixed before any fit): {n['calibration']} calibration, {n['selection']} "
            f"selection, {n['test']} test conditions; causes weighed on the first two: "
            f"{top['mechanism']} ({top['posterior']:.2f}) first",
            f"placebo (one factor {pl['factor']:.4g} fitted on the calibration conditions): "
            f"selection RE {pl['selection_re']:.1f} %, test RE {pl['test_re']:.1f} % "
            f"(before: {p['selection_re_before']:.1f} %, {p['test_re_before']:.1f} %); "
            + (f"fitted on the calibration and selection conditions "
               f"({pl['final_factor']:.4g}): test RE {pl['final_test_re']:.1f} %"
               if "final_factor" in pl else "")]  # an improve.json of before the refit


def chosen_text(result) -> str:
    """The protocol's choice in words."""
    c = result["chosen"]
    if not c:
        return "chosen: none (no candidate beats the placebo on the selection conditions)"
    fitted = ("fitted again on the calibration and selection conditions"
              if c.get("fitted_on") == "calibration+selection" else
              f"fitted on the calibration conditions ({c.get('refit_note', 'no refit')})")
    return (f"chosen: {c['mechanism']}, {fitted}: {values_text(c)}; test RE "
            f"{c['test_re_before']:.1f} % -> "
            f"{c['test_re_after']:.1f} % (gain 95 % CI [{c['gain_ci'][0]:.1f}, "
            f"{c['gain_ci'][1]:.1f}]; placebo of the same conditions {c['placebo_re']:.1f} %, "
            f"gain over it [{c['gain_over_placebo_ci'][0]:.1f}, "
            f"{c['gain_over_placebo_ci'][1]:.1f}])")


def explain_improvement(result) -> str:
    """The protocol's result in words, with the numbers: the folds, the candidates (values
    with standard errors, selection and test errors, the placebo) and the choice."""
    lines = improvement_header(result)
    for c in result["candidates"]:
        if c["status"] != "ok":
            lines.append(f"- {c['mechanism']}: {c['status']} ({why_not_compared(c)}); "
                         f"not compared")
            continue
        bound = [m for m, b in c["at_bound"].items() if b]
        lines.append(
            f"- {c['mechanism']}: {values_text(c)}"
            + (f" (at the end of the trust range: {', '.join(bound)})" if bound else "")
            + f"; selection RE {c['selection_re']:.1f} %; test RE {c['test_re_before']:.1f} % "
              f"-> {c['test_re_after']:.1f} % (gain 95 % CI [{c['gain_ci'][0]:.1f}, "
              f"{c['gain_ci'][1]:.1f}]; placebo {c['placebo_re']:.1f} %, gain over it "
              f"[{c['gain_over_placebo_ci'][0]:.1f}, {c['gain_over_placebo_ci'][1]:.1f}])")
    lines.append(chosen_text(result))
    return "\n".join(lines)


def why_not_compared(c) -> str:
    """Why a candidate that is not ``ok`` was left out of the comparison."""
    if c["status"] == "failed":
        return f"runs failed at {len(c['failed_conditions'])} conditions"
    return f"no signature of {c['missing']}"
