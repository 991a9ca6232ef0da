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

"Not settled" is ``None`` everywhere (a settling time, 2 % band, whose last sample is outside
the band): ``null`` in ``metrics.json``, ``> T`` in the tables.

For an attitude/altitude controller's run (``reference``, :func:`reference_metrics`): per
step of the reference series the 2 % settling time and overshoot of the stepped axis (paper 003
Table 2), or without a step the hover ranges max |y - y_ref| after ``hover_from`` and the error
std per axis (Figs. 9-10). The attitude error (:func:`attitude_errors`, paper 001 Figs. 14-15)
is ``q_e = q_sp^-1 (x) q`` of every tick that computed its attitude setpoint, as ZYX angles.

For any scenario (``segments``, :func:`segment_metrics`): the run is cut at its own setpoint
changes (found in the logged setpoints, so bags work the same); in each segment an axis whose
setpoint changed is *stepped* (step, rise, 2 % settling, overshoot, steady-state error) and
the others are *held* (peak deviation from their setpoint: the cross-axis motion, and the
steady-state error). Segment values are in metres, yaw in degrees (``unit`` per axis).
"""

from __future__ import annotations

import math

import numpy as np

from quad_sim.rotation import euler_from_quat, quat_conjugate, quat_multiply
from quad_sim.validation import InputError

AXES = ("x1", "x2", "x3", "yaw")
#: the axes of an attitude/altitude reference (paper 003), in the order of ``reference``
REF_AXES = ("roll", "pitch", "yaw", "altitude")
ATT_AXES = ("roll", "pitch", "yaw")
#: the keys of the position metrics that need a position setpoint
STEP_METRICS = ("axes", "x1_peak_abs_m", "x2_peak_abs_m", "x2_overshoot_pct",
                "x3_overshoot_pct", "yaw_overshoot_pct", "settling_time_s", "cross_axis_peak_m",
                "segments")


def _settling(t: np.ndarray, err: np.ndarray, band: float, t0: float) -> float | None:
    """Time after ``t0`` from which ``|err| <= band`` to the end; None: not settled (the last
    sample is outside), 0 when it never leaves the band."""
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
    # any scenario: the run cut at its own setpoint changes, per axis (yaw in degrees)
    out["segments"] = segment_metrics(t, position, yaw, position_sp, yaw_sp, saturated)
    return out


#: a run whose roll or pitch exceeds this [deg] has lost the vehicle (it cannot hover there)
LOST_TILT_DEG = 90.0


def tilt_metrics(euler) -> dict:
    """``max_tilt_deg`` (the largest |roll| or |pitch| of the run, from (n, 3) Euler angles
    [rad]) and ``lost`` (above :data:`LOST_TILT_DEG`, or not finite)."""
    e = np.asarray(euler, float)
    if not e.size:
        return {"max_tilt_deg": 0.0, "lost": False}
    if not np.all(np.isfinite(e[:, :2])):
        return {"max_tilt_deg": None, "lost": True}
    tilt = float(np.degrees(np.max(np.abs(e[:, :2]))))
    return {"max_tilt_deg": tilt, "lost": bool(tilt > LOST_TILT_DEG)}


def trajectory_metrics(tr) -> dict:
    """:func:`experiment_metrics` of a :class:`~quad_control.analysis.trajectory.Trajectory`."""
    return experiment_metrics(tr.t, tr.position, tr.yaw, tr.position_sp, tr.yaw_sp, tr.saturated,
                              tr.step_time)


def ground_metrics(tr) -> dict | None:
    """A run with a ground (docs/ground.md; None without): from the plant's contact events
    and the land detector's stages per tick (``tr.contact_events``, ``tr.land_stage``):

    - ``touchdowns``; ``touchdown_speed_m_s`` and ``touchdown_t_s`` of the last touchdown (the
      landing), ``max_touchdown_speed_m_s``;
    - ``crash`` (bool), with ``crash_t_s``, ``crash_speed_m_s``, ``crash_tilt_deg``,
      ``crash_reason`` of the first crash;
    - with a land detector: ``landed_t_s`` (first tick landed after the last touchdown),
      ``time_to_landed_s`` (from that touchdown), ``disarmed_t_s`` (first tick disarmed after
      it) and ``final_stage`` (``<stage>/<flight phase>`` of the last tick).
    """
    ev = tr.contact_events
    stages = tr.land_stage
    if ev is None and stages is None:
        return None
    ev = tuple(ev or ())
    td = [e for e in ev if e.kind == "touchdown"]
    crash = [e for e in ev if e.kind == "crash"]
    out: dict = {"touchdowns": len(td),
                 "touchdown_speed_m_s": td[-1].speed if td else None,
                 "touchdown_t_s": td[-1].t if td else None,
                 "max_touchdown_speed_m_s": max(e.speed for e in td) if td else None,
                 "crash": bool(crash)}
    if crash:
        c = crash[0]
        out.update(crash_t_s=c.t, crash_speed_m_s=c.speed, crash_tilt_deg=c.tilt_deg,
                   crash_reason=c.reason)
    if stages is not None and len(stages):
        t = np.asarray(tr.t, float)
        after = t >= (td[-1].t if td else -np.inf)
        landed = [i for i in np.flatnonzero(after) if str(stages[i]).startswith("landed/")]
        disarmed = [i for i in np.flatnonzero(after) if str(stages[i]).endswith("/disarmed")]
        out["landed_t_s"] = float(t[landed[0]]) if landed and td else None
        out["time_to_landed_s"] = (float(t[landed[0]]) - td[-1].t) if landed and td else None
        out["disarmed_t_s"] = float(t[disarmed[0]]) if disarmed and td else None
        out["final_stage"] = str(stages[-1])
    return out


# --------------------------------------------------------------------------- any scenario
#: Units of the per-segment values: positions in metres, yaw in degrees.
UNITS = {"x1": "m", "x2": "m", "x3": "m", "yaw": "deg"}
#: A setpoint change smaller than this is no change ([m] for positions, [rad] for yaw).
CHANGE_TOL = 1e-6


def _wrap_pi(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, float) + math.pi) % (2.0 * math.pi) - math.pi


def find_changes(t, position_sp, yaw_sp, tol: float = CHANGE_TOL) -> list[float]:
    """Times [s] at which the setpoint (any of x1, x2, x3, yaw) changes, in order: the rows
    whose setpoint differs from the previous row's by more than ``tol``. NaN setpoints (a bag
    without ``/control/position_setpoint``) give no change."""
    t = np.asarray(t, float)
    sp = np.column_stack([np.asarray(position_sp, float), np.asarray(yaw_sp, float)])
    if sp.shape[0] < 2 or not np.all(np.isfinite(sp)):
        return []
    d = np.abs(np.diff(sp, axis=0))
    d[:, 3] = np.abs(_wrap_pi(np.diff(sp[:, 3])))
    return [float(t[i + 1]) for i in np.nonzero(np.any(d > tol, axis=1))[0]]


def axis_segment_metrics(t, y, y_sp, t0: float, t1: float, y_from: float,
                         angle: bool = False, tol: float = CHANGE_TOL) -> dict:
    """Metrics of one axis over the segment ``t0 <= t < t1`` in which its setpoint is
    constant (the value of ``y_sp`` at ``t0``); ``y_from``: the setpoint (or, for the first
    segment, the value of ``y``) before ``t0``. ``angle``: ``y`` is an angle [rad], errors are
    wrapped to (-pi, pi] and the results are in degrees.

    A *stepped* axis (``|to - from| > tol``) gets ``step`` (to - from), ``rise_time_s``
    (10 % -> 90 % of the step, first crossings), ``settling_time_s`` (from ``t0`` until
    ``|y - to|`` stays within 2 % of ``|step|`` up to the segment's end; ``None`` if the
    last sample is outside), ``overshoot_pct`` (100 * max((y - to) sign(step)) / |step|,
    floored at 0), ``steady_state_error`` (mean ``|y - to|`` over the last 10 % of the
    segment's samples) and ``peak_deviation`` (max ``|y - to|``, = ``|step|`` at ``t0``). A
    *held* axis gets ``peak_deviation`` (max ``|y - setpoint|`` in the segment: the
    cross-axis motion), ``peak_time_s`` and ``steady_state_error``; its step keys are absent.
    Values in the axis unit (:data:`UNITS`: m, or deg for an angle), times in s.
    """
    t = np.asarray(t, float)
    sel = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
    ts, ys = t[sel], np.asarray(y, float)[sel]
    to = float(np.asarray(y_sp, float)[sel][0]) if ts.size else float("nan")
    err = _wrap_pi(ys - to) if angle else ys - to
    amp = float(_wrap_pi(to - y_from)) if angle else to - y_from
    scale = math.degrees(1.0) if angle else 1.0
    n_tail = max(1, ts.size // 10)
    out: dict = {"unit": "deg" if angle else "m", "setpoint": to * scale,
                 "stepped": bool(abs(amp) > tol and ts.size > 0)}
    if ts.size == 0:
        return out
    i_peak = int(np.argmax(np.abs(err)))
    out["peak_deviation"] = float(abs(err[i_peak])) * scale
    out["steady_state_error"] = float(np.mean(np.abs(err[-n_tail:]))) * scale
    if not out["stepped"]:
        out["peak_time_s"] = float(ts[i_peak])
        return out
    frac = 1.0 + err / amp  # 0 at the old setpoint, 1 at the new one
    i10, i90 = np.nonzero(frac >= 0.1)[0], np.nonzero(frac >= 0.9)[0]
    out.update({
        "from": (to - amp) * scale,
        "step": amp * scale,
        "rise_time_s": float(ts[i90[0]] - ts[i10[0]]) if i10.size and i90.size else None,
        "settling_time_s": _settling(ts, err, 0.02 * abs(amp), t0),
        "overshoot_pct": max(0.0, float(np.max(err * math.copysign(1.0, amp))) / abs(amp)
                             * 100.0),
    })
    return out


def segment_metrics(t, position, yaw, position_sp, yaw_sp, saturated,
                    tol: float = CHANGE_TOL) -> list[dict]:
    """The run cut at every setpoint change (:func:`find_changes`): one entry per segment
    (from the first sample to the first change, then from each change to the next or to the
    end of the record) with ``t_start_s``, ``t_end_s`` (the last sample), ``stepped`` and
    ``held`` (axis names), ``saturation_fraction`` (share of the segment's ticks with a rotor
    command at a bound) and ``axes`` (:func:`axis_segment_metrics` per axis of
    :data:`AXES`). The first segment compares with the first sample (a run that starts away
    from its first setpoint steps at t = 0). Empty without a usable setpoint."""
    t = np.asarray(t, float)
    position = np.asarray(position, float)
    position_sp = np.asarray(position_sp, float)
    yaw, yaw_sp = np.asarray(yaw, float), np.asarray(yaw_sp, float)
    sat = np.asarray(saturated, bool)
    if t.size == 0 or not (np.all(np.isfinite(position_sp)) and np.all(np.isfinite(yaw_sp))):
        return []
    starts = [float(t[0]), *find_changes(t, position_sp, yaw_sp, tol)]  # t_end_s: next start
    ends = [*starts[1:], float("inf")]
    sig = {"x1": (position[:, 0], position_sp[:, 0]), "x2": (position[:, 1], position_sp[:, 1]),
           "x3": (position[:, 2], position_sp[:, 2]), "yaw": (yaw, yaw_sp)}
    segs = []
    for k, (t0, t1) in enumerate(zip(starts, ends, strict=True)):
        sel = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
        i0 = int(np.nonzero(sel)[0][0])
        axes = {}
        for a, (y, ysp) in sig.items():
            y_from = float(y[0]) if k == 0 else float(ysp[i0 - 1])
            axes[a] = axis_segment_metrics(t, y, ysp, t0, t1, y_from, angle=a == "yaw", tol=tol)
        segs.append({
            "t_start_s": t0,
            "t_end_s": t1 if math.isfinite(t1) else float(t[-1]),
            "stepped": [a for a in AXES if axes[a]["stepped"]],
            "held": [a for a in AXES if not axes[a]["stepped"]],
            "saturation_fraction": float(np.mean(sat[sel])) if sat.size == t.size else None,
            "axes": axes,
        })
    return segs


# --------------------------------------------------------------------------- settling, hover
def settling_time(t: np.ndarray, y: np.ndarray, t_step: float, y0: float, y1: float,
                  band: float = 0.02) -> float | None:
    """2 % settling time [s] after ``t_step`` of the step ``y0 -> y1`` in ``y`` sampled at
    ``t`` (paper 003 Table 2): the first instant after which |y - y1| <= band |y1 - y0| holds
    to the end of the record; None when the last sample is outside the band (not settled
    within the record), 0 when it never leaves it."""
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
    return _settling(t[m], y[m] - y1, band * size, t_step)


def hover_range(t: np.ndarray, y: np.ndarray, ref: np.ndarray | float,
                t_from: float = 0.0) -> float:
    """max |y - ref| over the samples with t >= ``t_from`` (the +-range of a hover hold)."""
    t = np.asarray(t, float)
    e = np.asarray(y, float) - np.asarray(ref, float)
    m = t >= t_from
    if not m.any():
        raise InputError(f"hover_range: no sample after t_from = {t_from} s")
    return float(np.max(np.abs(e[m])))


# --------------------------------------------------------------------------- references
Step = tuple[str, int, float, float, float, float]  # axis, index, t_step, y0, y1, t_end [s]


def reference_steps(t: np.ndarray, reference: np.ndarray, tol: float = 1e-9) -> list[Step]:
    """The steps of a reference series (n, 4) (roll, pitch, yaw [rad], altitude [m]): every
    tick where an axis's reference changes by more than ``tol`` from the tick before; the
    window ends at the next tick where any axis changes (``inf``: the end of the run)."""
    ref = np.asarray(reference, float)
    ticks = np.flatnonzero(np.any(np.abs(np.diff(ref, axis=0)) > tol, axis=1)) + 1
    out = []
    for k, j in enumerate(ticks):
        end = float(t[ticks[k + 1]]) if k + 1 < ticks.size else math.inf
        for i in range(4):
            if abs(ref[j, i] - ref[j - 1, i]) > tol:
                out.append((REF_AXES[i], i, float(t[j]), float(ref[j - 1, i]),
                            float(ref[j, i]), end))
    return out


def reference_metrics(tr, hover_from: float = 1.0) -> dict:
    """Paper 003's metrics of a run that tracked an attitude/altitude reference: per step of
    its reference series (:func:`reference_steps`) the 2 % settling time [s] (None: not
    settled) within the step's window and the overshoot [%] of the true signal; without a
    step, per axis the hover ranges max |y - y_ref| [deg | m] after ``hover_from`` [s] of the
    true attitude and altitude and of the controller's estimate (``range_measured``: left out
    when the run holds no estimate, as a bag of paper 003's graph does), and the standard
    deviation of the true error. ``saturated_fraction``: the share of saturated ticks."""
    r: dict = {"saturated_fraction": float(tr.saturated.mean())}
    tr = tr.select(np.isfinite(tr.reference[:, 0]))  # the ticks that had a reference
    true = np.column_stack([tr.euler, tr.position[:, 2]])
    steps = reference_steps(tr.t, tr.reference)
    if steps:
        r["metrics"] = "step"
        for name, i, ts, y0, y1, end in steps:
            m = tr.t < (end if math.isfinite(end) else tr.t[-1] + 1e-9)
            y = true[m, i]
            s = settling_time(tr.t[m], y, ts, y0, y1)
            over = 100.0 * max(0.0, float(np.max((y[tr.t[m] >= ts] - y1) * np.sign(y1 - y0))))
            r[name] = {"settling_time_s": s, "overshoot_pct": over / abs(y1 - y0),
                       "step": [y0, y1]}
        return r
    r["metrics"] = "hover"
    est = np.column_stack([tr.euler_estimate, tr.estimate_position[:, 2]])
    for i, name in enumerate(REF_AXES):
        ref = tr.reference[:, i]
        scale = 180.0 / math.pi if i < 3 else 1.0
        r[name] = {"range_true": scale * hover_range(tr.t, true[:, i], ref, hover_from),
                   "std_true": scale * float(np.std((true[:, i] - ref)[tr.t >= hover_from]))}
        if not np.all(np.isnan(est[:, i])):
            r[name]["range_measured"] = scale * hover_range(tr.t, est[:, i], ref, hover_from)
    return r


# --------------------------------------------------------------------------- attitude error
def attitude_errors(tr, stamps: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(t [s], error (n, 3) [rad])``: ``q_e = q_sp^-1 (x) q`` (canonical, w >= 0) as ZYX
    angles, for every tick that computed its attitude setpoint (``attitude_sp_new``), against
    the true attitude of the tick at the setpoint's stamp (``stamps``: the IMU stamp each tick
    computed from; default the tick times)."""
    t = np.asarray(tr.t, float)
    st = t if stamps is None else np.asarray(stamps, float)
    ts, errs = [], []
    for k in np.flatnonzero(np.asarray(tr.attitude_sp_new, bool)):
        q_sp = tr.attitude_sp[k]
        if not np.all(np.isfinite(q_sp)):
            continue
        stamp = float(st[k])
        j = int(np.searchsorted(t, stamp))
        cand = [i for i in (j - 1, j) if 0 <= i < t.size]
        i = min(cand, key=lambda c: (abs(t[c] - stamp), c))
        if abs(t[i] - stamp) > 1e-9:
            continue
        qe = quat_multiply(quat_conjugate(q_sp), tr.quaternion[i])
        if qe[3] < 0:
            qe = -qe
        ts.append(stamp)
        errs.append(euler_from_quat(qe))
    return np.array(ts), np.array(errs, float).reshape(-1, 3)


def attitude_metrics(att_error: np.ndarray) -> dict[str, dict[str, float]]:
    """RMS, standard deviation and peak |error| [deg] per axis (roll, pitch, yaw)."""
    deg = np.degrees(np.asarray(att_error, float))
    return {a: {"rms_deg": float(np.sqrt(np.mean(deg[:, i] ** 2))),
                "std_deg": float(np.std(deg[:, i])),
                "peak_abs_deg": float(np.max(np.abs(deg[:, i])))}
            for i, a in enumerate(ATT_AXES)}
