"""Blocks of evidence beside the draughts: measurements that a mechanism must move as its
curves say, with noise independent of the draughts' (:func:`.evidence.evidence` adds each
block's log likelihood to every hypothesis, :func:`.protocol.fit` to every calibration).

* the vertical force on the tool where it was measured (:func:`vertical_block`): per
  condition ``r_i = V_sim,i - V_meas,i`` [N] (the force can change sign, so it is compared in
  newtons, not in logs), variance ``std_i^2 / n_i + se_sim,i^2`` (``std_i^2`` alone when n
  counts the samples of one series); a mechanism at u moves it by the curve through the
  signature runs' vertical forces (:class:`.curves.Curve` on the signature dataset's
  ``vertical``). The simulated vertical force comes from the same runs as the draught; their
  correlation within a run is neglected, and the stated variances are taken as they are
  (no variance factor or moderation, unlike the draughts').
* the measured lab strengths (:mod:`.lab_evidence`).

A block's curves must cover every mechanism that moves its rows: a mechanism without a curve
is taken not to move them.
"""
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .curves import curves


@dataclass
class EvidenceBlock:
    """``kind`` (``vertical`` or ``lab``), its ``rows`` (DataFrame), residuals ``r`` (J,) and
    variances ``var`` (J,), the curves of the mechanisms that move it ({name: Curve over the J
    rows}), the mechanisms left out with the reason, and the size of a unit error of its rows
    (``unit``: 1 for rows in ln, the rows' rms measured force for rows in N), which scales
    the lack of fit of "none of these"."""

    kind: str
    rows: pd.DataFrame
    r: np.ndarray
    var: np.ndarray
    curves: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)
    unit: float = 1.0

    def change(self, name, grid):
        """``(mean, var)`` (G, J) of the change of the rows at the search-axis points ``grid``
        (G,) of mechanism ``name``: zero for one without a curve (it does not move them)."""
        if name in self.curves:
            return self.curves[name].change(grid)
        zeros = np.zeros((len(grid), len(self.r)))
        return zeros, zeros

    def to_json(self):
        return dict(rows=len(self.r), residuals=self.r.tolist(), variances=self.var.tolist(),
                    mechanisms=sorted(self.curves), skipped=self.skipped)


def vertical_block(data: pd.DataFrame, signatures) -> EvidenceBlock | None:
    """The vertical-force block of the diagnosis table ``data`` (its rows with a measured
    vertical force, ``measured_vertical_N`` finite) with the curves of the signature dataset's
    ``vertical``; None without such a row, or without vertical forces in the signatures."""
    if "measured_vertical_N" not in data.columns or "vertical" not in signatures:
        return None
    # n counts the points of one force series (n_kind samples): its std is not divided by it
    per = np.where(data.get("measured_n_kind", "replicates") == "samples", 1.0,
                   data.measured_n.to_numpy(float))
    var = (data.measured_vertical_std_N.to_numpy(float) ** 2 / per
           + data.simulated_vertical_se_N.fillna(0.0).to_numpy(float) ** 2)
    keep = (np.isfinite(data.measured_vertical_N.to_numpy(float))
            & np.isfinite(data.simulated_vertical_N.to_numpy(float))
            & np.isfinite(var) & (var > 0))
    if not keep.any():
        return None
    rows = data[keep].reset_index(drop=True)
    r = (rows.simulated_vertical_N - rows.measured_vertical_N).to_numpy(float)
    found, skipped = curves(signatures, rows, "vertical")
    unit = float(np.sqrt(np.mean(rows.measured_vertical_N**2)))
    return EvidenceBlock("vertical", rows, r, var[keep], found, skipped, unit)


def evidence_blocks(rows: pd.DataFrame, signatures, lab=None) -> list:
    """The blocks of evidence of the conditions ``rows``: their vertical force where measured
    (:func:`vertical_block`), and the lab block ``lab`` (no condition of any fold)."""
    return [b for b in (vertical_block(rows, signatures), lab) if b is not None]
