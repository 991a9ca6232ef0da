"""Step-response metrics from time series (pure functions; inputs in SI units).

Definitions (the same for the in-process loop and for bags):

- step amplitude A = final setpoint - setpoint before the step, per axis;
- overshoot [%] = 100 * max over t >= t_step of (y - y_final_sp) * sign(A) / |A|, floored at 0;
- settling time (2 %) = time after the step from which |y - y_final_sp| stays <= 2 % of |A|
  (for an axis with no step, 2 % of the largest position step: the band within which a
  cross-axis excursion counts as settled); ``None`` if it never settles within the record;
- rise time = 10 % -> 90 % of A;
- cross-axis peak = max |y - y_sp| after the step on an axis whose setpoint does not change;
- steady-state error = mean |y - y_final_sp| over the last 10 % of the record;
- saturation fraction = share of control ticks at which any rotor command is at a bound.
"""

from __future__ import annotations

import math

import numpy as np

AXES = ("x1", "x2", "x3", "yaw")


def _settling(t: np.ndarray, err: np.ndarray, band: float, t0: float) -> float | None:
    outside = np.nonzero(np.abs(err) > band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1] - t0)


def _rise(t: np.ndarray, y: np.ndarray, y0: float, amp: float, t0: float) -> float | None:
    if amp == 0.0:
        return None
    frac = (y - y0) / amp
    i10 = np.nonzero(frac >= 0.1)[0]
    i90 = np.nonzero(frac >= 0.9)[0]
    if i10.size == 0 or i90.size == 0:
        return None
    return float(t[i90[0]] - t[i10[0]])


def step_metrics(t: np.ndarray, y: np.ndarray, y_sp: np.ndarray, t_step: float,
                 band_ref: float | None = None) -> dict:
    """Metrics of one axis. ``y``, ``y_sp`` same length as ``t``."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    y_sp = np.asarray(y_sp, float)
    after = t >= t_step - 1e-12
    before = ~after
    y0_sp = float(y_sp[before][-1]) if before.any() else float(y_sp[0])
    yf = float(y_sp[-1])
    amp = yf - y0_sp
    ta, ya = t[after], y[after]
    err = ya - yf
    if amp != 0.0:
        over = max(0.0, float(np.max(err * math.copysign(1.0, amp))) / abs(amp) * 100.0)
        band = 0.02 * abs(amp)
    else:
        over = None
        band = 0.02 * (band_ref if band_ref else 1.0)
    n_tail = max(1, len(ta) // 10)
    return {
        "step_amplitude": amp,
        "overshoot_pct": over,
        "settling_time_s": _settling(ta, err, band, t_step),
        "rise_time_s": _rise(ta, ya, y0_sp, amp, t_step) if amp != 0 else None,
        "peak_abs_error": float(np.max(np.abs(err))) if ta.size else 0.0,
        "steady_state_error": float(np.mean(np.abs(err[-n_tail:]))) if ta.size else 0.0,
    }


def experiment_metrics(t, position, yaw, position_sp, yaw_sp, saturated, t_step: float) -> dict:
    """The metrics of paper 000's step for one run; keys documented in the README."""
    position = np.asarray(position, float)
    position_sp = np.asarray(position_sp, float)
    sig = {"x1": (position[:, 0], position_sp[:, 0]), "x2": (position[:, 1], position_sp[:, 1]),
           "x3": (position[:, 2], position_sp[:, 2]), "yaw": (np.asarray(yaw), np.asarray(yaw_sp))}
    amps = [abs(float(position_sp[-1, i] - position_sp[0, i])) for i in range(3)]
    band_ref = max(amps) if max(amps) > 0 else 1.0
    # 2 % band of an axis without a step: 2 % of the largest position step [m] for x1..x3,
    # 2 % of 1 rad for yaw (units must not mix)
    axes = {a: step_metrics(t, y, ysp, t_step, 1.0 if a == "yaw" else band_ref)
            for a, (y, ysp) in sig.items()}
    out = {
        "axes": axes,
        "x1_peak_abs_m": axes["x1"]["peak_abs_error"],
        "x2_peak_abs_m": axes["x2"]["peak_abs_error"],
        "x2_overshoot_pct": axes["x2"]["overshoot_pct"],
        "x3_overshoot_pct": axes["x3"]["overshoot_pct"],
        "yaw_overshoot_pct": axes["yaw"]["overshoot_pct"],
        "settling_time_s": {a: axes[a]["settling_time_s"] for a in AXES},
        "saturation_fraction": float(np.mean(np.asarray(saturated, bool))),
    }
    # cross-axis peak: the largest excursion on axes whose setpoint does not step
    cross = [axes[a]["peak_abs_error"] for a in ("x1", "x2", "x3")
             if axes[a]["step_amplitude"] == 0]
    out["cross_axis_peak_m"] = max(cross) if cross else 0.0
    return out


def trajectory_metrics(tr) -> dict:
    """:func:`experiment_metrics` of a :class:`~quad_control.analysis.trajectory.Trajectory`."""
    return experiment_metrics(tr.t, tr.position, tr.yaw, tr.position_sp, tr.yaw_sp, tr.saturated,
                              tr.step_time)
