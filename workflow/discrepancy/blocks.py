"""Blocks of evidence beside the draughts: measurements that a mechanism must move as its
curves say, with noise independent of the draughts' (:func:`.evidence.evidence` adds each
block's log likelihood to every hypothesis, :func:`.protocol.fit` to every calibration).

* the vertical force on the tool where it was measured (:func:`vertical_block`): per
  condition ``r_i = V_sim,i - V_meas,i`` [N] (the force can change sign, so it is compared in
  newtons, not in logs), variance ``std_i^2 / n_i + se_sim,i^2``; a mechanism at u moves it by
  the curve through the signature runs' vertical forces (:class:`.evidence.Curve` on the
  signature dataset's ``vertical``). The simulated vertical force comes from the same runs as
  the draught; their correlation within a run is neglected.
* the measured lab strengths (:mod:`.lab_evidence`).
"""
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .curves import curves


@dataclass
class EvidenceBlock:
    """``kind`` (``vertical`` or ``lab``), its ``rows`` (DataFrame), residuals ``r`` (J,) and
    variances ``var`` (J,), the curves of the mechanisms that move it ({name: Curve over the J
    rows}) and the mechanisms left out with the reason."""

    kind: str
    rows: pd.DataFrame
    r: np.ndarray
    var: np.ndarray
    curves: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)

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
    rows = data[np.isfinite(data.measured_vertical_N.to_numpy(float))
                & np.isfinite(data.simulated_vertical_N.to_numpy(float))].reset_index(drop=True)
    if rows.empty:
        return None
    r = (rows.simulated_vertical_N - rows.measured_vertical_N).to_numpy(float)
    var = (rows.measured_vertical_std_N**2 / rows.measured_n
           + rows.simulated_vertical_se_N.fillna(0.0)**2).to_numpy(float)
    found, skipped = curves(signatures, rows, "vertical")
    return EvidenceBlock("vertical", rows, r, var, found, skipped)
