"""The steady window of a tool pass and whether it is steady (SI: m, N).

The window is the stretch of travel between ``run_in`` and ``travel - end_margin``. Its mean
draught is the run's result, with a standard error from batch means: the window's samples cut
into :data:`BATCHES` contiguous batches whose means are far less correlated than the samples
(the force is correlated over about a particle diameter of travel).

Stationarity (:func:`stationarity`): the slope of draught against travel is the least-squares
line through the batch means against their mean travel, with a Student-t interval on
``BATCHES - 2`` degrees of freedom for one run (the batch means taken as independent with a
common scatter; a force correlated over a good part of a batch makes the interval too narrow,
and the false-flag rate then exceeds ``ALPHA``); a condition's replicate beds share one slope.
The plain measure beside it is the ratio of the mean of the last third of the window's samples
to the mean of the first third.

Rule: a window is **not stationary** when the slope's ``1 - ALPHA`` interval excludes zero
*and* the fitted change across the window, ``slope x window length / mean``, exceeds
:data:`DRIFT_LIMIT` of the mean in magnitude. The first part keeps noise from being read as a
trend (on a stationary series it fires at the rate ``ALPHA``), the second keeps a trend too
small to matter from flagging a quiet run: a mean over a window along which the draught
changes by a tenth moves by about +-5 % when the window is moved by half its length, which is
the scale of the differences the study draws conclusions from. For a straight ramp, a change
``c`` across the window gives a thirds ratio ``(1 + c/3) / (1 - c/3)`` (1.07 at c = 0.1).
"""
import numpy as np
from scipy import stats

BATCHES = 5  # batch means of the steady window (standard error and trend)
ALPHA = 0.05  # the slope's interval is at 1 - ALPHA
DRIFT_LIMIT = 0.10  # |change across the window| / mean above which a trend matters


def in_window(travel, run_in, end):
    """Whether travel ``travel`` [m] (scalar or array) lies in the steady window from
    ``run_in`` to ``end`` [m]."""
    travel = np.asarray(travel)
    return (travel >= run_in) & (travel <= end)


def batch_means(values, batches=BATCHES):
    """Means of ``batches`` contiguous, nearly equal batches of ``values`` (n,), (batches,)."""
    return np.array([b.mean() for b in np.array_split(np.asarray(values, float), batches)])


def batch_mean_se(values, batches=BATCHES):
    """Standard error of the mean of a correlated series (n,) by the method of batch means:
    the std of ``batches`` contiguous batch means over sqrt(batches); NaN if n < batches."""
    values = np.asarray(values, float)
    if values.size < batches:
        return np.nan
    return float(np.std(batch_means(values, batches), ddof=1) / np.sqrt(batches))


def is_drifting(low, high, change, limit=DRIFT_LIMIT):
    """The rule of the module docstring: the slope's interval ``[low, high]`` [N/m] excludes
    0 and the relative change across the window ``change`` exceeds ``limit`` in magnitude
    (arrays or scalars; False where any is NaN)."""
    with np.errstate(invalid="ignore"):
        return ((np.asarray(low) > 0) | (np.asarray(high) < 0)) & (np.abs(change) > limit)


def stationarity(windows, batches=BATCHES, alpha=ALPHA):
    """The stationarity test of one or more steady windows of a condition (replicate beds):
    ``windows`` is a sequence of ``(travel, draught)`` pairs, each (n_i,) [m, N] in order of
    travel. One slope is fitted through the batch means of every window with an intercept per
    window (a common trend, each bed at its own level); its interval uses the residual scatter
    on ``K (batches - 1) - 1`` degrees of freedom for K windows (batches - 2 for one): under
    the hypothesis that no window drifts the test is exact for independent batch means, so
    the flag fires at the rate ``alpha`` on stationary runs, however many beds there are.

    Returns a dict (NaN where a window has fewer samples than batches):
    ``draught_slope`` [N/m] with its interval ``draught_slope_low``, ``draught_slope_high``
    and its degrees of freedom ``draught_slope_dof``; ``draught_first_third``,
    ``draught_last_third`` [N] (means over the windows of the first and last third of their
    samples) and their ratio ``draught_thirds_ratio``; ``draught_window_change`` [1], the
    fitted change across the (mean) window length over the mean draught; ``non_stationary``
    (0 or 1, the rule of the module docstring).
    """
    windows = [(np.asarray(x, float), np.asarray(y, float)) for x, y in windows]
    dof = len(windows) * (batches - 1) - 1
    out = dict(draught_slope=np.nan, draught_slope_low=np.nan, draught_slope_high=np.nan,
               draught_slope_dof=dof, draught_first_third=np.nan, draught_last_third=np.nan,
               draught_thirds_ratio=np.nan, draught_window_change=np.nan, non_stationary=0)
    if not windows or min(y.size for _, y in windows) < max(batches, 3) or dof < 1:
        return out
    dx, dy = [], []
    for x, y in windows:  # batch means about each window's own mean: one intercept per bed
        xb, yb = batch_means(x, batches), batch_means(y, batches)
        dx.append(xb - xb.mean())
        dy.append(yb - yb.mean())
    dx, dy = np.concatenate(dx), np.concatenate(dy)
    sxx = float(dx @ dx)
    slope = float(dx @ dy) / sxx
    residual = dy - slope * dx
    half = stats.t.ppf(1.0 - alpha / 2.0, dof) * np.sqrt(float(residual @ residual) / dof / sxx)
    first = float(np.mean([np.array_split(y, 3)[0].mean() for _, y in windows]))
    last = float(np.mean([np.array_split(y, 3)[-1].mean() for _, y in windows]))
    mean = float(np.mean([y.mean() for _, y in windows]))
    length = float(np.mean([x[-1] - x[0] for x, _ in windows]))
    change = slope * length / mean
    out.update(draught_slope=slope, draught_slope_low=slope - half, draught_slope_high=slope + half,
               draught_first_third=first, draught_last_third=last,
               draught_thirds_ratio=last / first, draught_window_change=change,
               non_stationary=int(is_drifting(slope - half, slope + half, change)))
    return out
