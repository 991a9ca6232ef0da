"""Step metrics of paper 003's Table 2 and hover-holding ranges (pure numpy).

* :func:`settling_time`: 2 % settling time of a step (paper 003 Table 2): the time after the
  step from which the response stays within +-2 % of the step size around the final value.
* :func:`hover_range`: the largest absolute deviation from the reference in a window
  (paper 003 Figs. 9-10: "stabilises the angles in a range of less than +-1 deg").
"""

from __future__ import annotations

import math

import numpy as np

from quad_sim.validation import InputError


def settling_time(t: np.ndarray, y: np.ndarray, t_step: float, y0: float, y1: float,
                  band: float = 0.02) -> float:
    """Settling time [s] after ``t_step`` of the step ``y0 -> y1`` in ``y`` sampled at ``t``:
    the first instant after which |y - y1| <= band |y1 - y0| holds to the end of the record
    (``math.inf`` when the last sample is outside the band, i.e. not settled within the record;
    0 when it never leaves it)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1 or t.size < 2:
        raise InputError(f"settling_time: t {t.shape} and y {y.shape} must be equal 1-D arrays "
                         "of at least 2 samples")
    size = abs(float(y1) - float(y0))
    if not size > 0:
        raise InputError(f"settling_time: step size |y1 - y0| = {size}, allowed > 0")
    if not 0 < band < 1:
        raise InputError(f"settling_time: band {band}, allowed in (0, 1)")
    m = t >= t_step - 1e-12
    if not m.any():
        raise InputError(f"settling_time: no sample after the step at {t_step} s")
    tt, yy = t[m], y[m]
    out = np.abs(yy - y1) > band * size
    if not out.any():
        return 0.0
    i = int(np.nonzero(out)[0][-1])
    if i == tt.size - 1:
        return math.inf
    return float(tt[i + 1] - t_step)


def hover_range(t: np.ndarray, y: np.ndarray, ref: np.ndarray | float,
                t_from: float = 0.0) -> float:
    """max |y - ref| over the samples with t >= ``t_from`` (the +-range of a hover hold)."""
    t = np.asarray(t, float)
    e = np.asarray(y, float) - np.asarray(ref, float)
    m = t >= t_from
    if not m.any():
        raise InputError(f"hover_range: no sample after t_from = {t_from} s")
    return float(np.max(np.abs(e[m])))


__all__ = ["hover_range", "settling_time"]
