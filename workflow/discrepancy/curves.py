"""A mechanism's curves: how it changes a quantity (ln draught, or the vertical force [N])
over the conditions of the data, from the signature runs at its three points.

The change ``D_mi(u)`` of mechanism m at u on condition i is the quadratic through the bed
means at its three signature points, less its value at the campaign's point, and linear
beyond the points (the end slope); its variance is the scatter of the same curve drawn
through each bed over the number of beds. It is trusted on the points' span widened by one
step each way, inside the mechanism's bounds (:func:`trust_range`).
"""
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .causes import MECHANISMS
from .signatures import quadratic_slopes


@dataclass
class Curve:
    """A mechanism's change of a quantity (ln S, a vertical force [N], ln tau of lab rows) over
    the data's rows: signature points ``u`` (3,) on the search axis (``centre`` the
    campaign's), per-bed changes ``beds`` (K, 3, N) from the centre point, and the trust range
    ``(low, high)``."""

    name: str
    u: np.ndarray
    centre: int
    beds: np.ndarray
    low: float
    high: float

    def _through(self, y, at):
        """The quadratic through ``(u, y)`` (y: (..., 3, N)) at ``at`` (G,), linear beyond the
        points with the end slope: (..., G, N)."""
        u = self.u
        clipped = np.clip(at, u[0], u[-1])
        basis = np.ones((3, len(at)))  # Lagrange basis at the clipped points
        slope = np.zeros((3, 2))  # d basis / du at the two ends
        for j in range(3):
            a, b = (u[k] for k in range(3) if k != j)
            denom = (u[j] - a) * (u[j] - b)
            basis[j] = (clipped - a) * (clipped - b) / denom
            slope[j] = [((e - a) + (e - b)) / denom for e in (u[0], u[-1])]
        out = np.einsum("...jn,jg->...gn", y, basis)
        beyond = np.where(at < u[0], at - u[0], np.where(at > u[-1], at - u[-1], 0.0))
        end = np.where(at < u[0], 0, 1)
        return out + np.einsum("...jn,jg->...gn", y, slope[:, end]) * beyond[:, None]

    def change(self, at):
        """``(mean, var)`` of the change of the quantity (G, N) at the search-axis points ``at``
        (G,):
        the curve through the bed means, and the beds' scatter of it over their number (0
        with one bed)."""
        per_bed = self._through(self.beds, np.asarray(at, float))
        k = len(self.beds)
        var = per_bed.var(axis=0, ddof=1) / k if k > 1 else np.zeros(per_bed.shape[1:])
        return per_bed.mean(axis=0), var

    def slope(self):
        """d quantity / du at the campaign's point (N,): the slope of the quadratic through the
        bed means."""
        slope, _ = quadratic_slopes(self.u, np.moveaxis(self.beds.mean(axis=0), 0, -1),
                                    self.u[self.centre])
        return slope

    def grid(self, n):
        return np.linspace(self.low, self.high, n)


def signature_conditions(signatures) -> pd.DataFrame:
    """The conditions of a signature dataset: columns tool, speed_m_s, model."""
    return pd.DataFrame(dict(tool=signatures.tool.to_numpy().astype(str),
                             speed_m_s=signatures.speed_m_s.to_numpy().astype(float),
                             model=signatures.model.to_numpy().astype(str)))


def trust_range(mech, u):
    """``(low, high)`` on the search axis where a mechanism's curve through its signature
    points ``u`` (3,) is trusted: the points' span widened by one step each way, inside the
    mechanism's bounds."""
    return (max(mech.to_unit(mech.lower), u[0] - mech.step),
            min(mech.to_unit(mech.upper), u[-1] + mech.step))


def curves(signatures, conditions: pd.DataFrame, variable="ln_draught"):
    """``({mechanism: Curve}, {mechanism: reason})`` of the signature dataset's ``variable``
    (``ln_draught``, or ``vertical`` [N]) on the data's ``conditions`` (rows matched by tool,
    speed and model); a mechanism without a run done on every bed at every point of a
    condition is left out, with the reason. Raises ValueError when a condition of the data
    has no signature."""
    sig_keys = list(signature_conditions(signatures).itertuples(index=False, name=None))
    missing = [k for k in zip(conditions.tool, conditions.speed_m_s, conditions.model)
               if k not in sig_keys]
    if missing:
        raise ValueError(f"signatures: no signature of the conditions {missing} (they were "
                         f"made on another campaign: run `soilbin signatures` on this one)")
    at = [sig_keys.index(k) for k in zip(conditions.tool, conditions.speed_m_s,
                                         conditions.model)]
    out, skipped = {}, {}
    for m, name in enumerate(signatures.mechanism.to_numpy().astype(str)):
        if name not in MECHANISMS:
            skipped[name] = "not in the cause catalogue"
            continue
        mech = MECHANISMS[name]
        ln_s = signatures[variable].to_numpy()[m][:, at, :]  # (point, N, bed)
        centre = int(signatures.centre[m])
        beds = np.moveaxis(ln_s - ln_s[centre], -1, 0)  # (bed, point, N)
        whole = np.all(np.isfinite(beds), axis=(1, 2))
        if not whole.any():
            bad = [f"{conditions.tool.iloc[i]}/{conditions.speed_m_s.iloc[i]:g}/"
                   f"{conditions.model.iloc[i]}"
                   for i in np.flatnonzero(~np.all(np.isfinite(beds), axis=(0, 1)))]
            skipped[name] = f"runs not done or failed at {', '.join(bad)}"
            continue
        u = signatures.u.to_numpy()[m]
        out[name] = Curve(name, u, centre, beds[whole], *trust_range(mech, u))
    return out, skipped
