"""The package's figures: position/heading histories (paper 000 Figs. 3-5, 7), normalised
rotor thrusts per run (Fig. 6) and across runs, attitude errors (paper 001 Figs. 14-15),
attitude and altitude against their references (paper 003 Figs. 5-11,
:func:`plot_attitude_altitude`) and step responses of many runs on one scenario
(:func:`plot_step_comparison`).
Inputs are plain arrays (or objects with the fields of
:class:`~quad_control.analysis.trajectory.Trajectory`) so that bags and in-process runs share
them.

Every figure says what was flown: a title (the scenario's name and description, see
:func:`scenario_title`), the runs' descriptions in the legend (``label: description``) and a
caption line naming the setpoint steps and the disturbances (:func:`scenario_caption`, or read
off the recorded setpoints by :func:`setpoint_caption`). Shaded: the disturbance windows
(hatched orange, every panel) and the intervals in which a rotor command was at a bound (the
mixer's saturation flag; grey in the per-run thrust figure, one bar per run in the
"rotor at a bound" strip of the overlaid figures). Rotors are named by their position in the
body frame FLU (:func:`rotor_names`: "rotor 0 (front left)", index = joint ``rotor_<i>``).

Formats: keyword ``fmt`` = ``png`` (150 dpi), ``pdf`` (TrueType fonts) or ``svg``; the file
written is ``<stem>.<fmt>`` of the path given. The attitude error is defined in
:data:`ATTITUDE_ERROR_NOTE`.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from quad_control.config import load_airframe
from quad_sim.validation import InputError

_STYLES = ["--", "-", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1))]
_COLORS = ["tab:red", "tab:green", "tab:blue", "tab:purple", "tab:orange", "tab:brown"]

#: Output formats of every figure function (keyword ``fmt``).
FORMATS = ("png", "pdf", "svg")
_DPI = 150
_DIST_STYLE = {"facecolor": "tab:orange", "alpha": 0.15, "hatch": "//", "edgecolor": "tab:orange",
               "lw": 0.0}
_SAT_COLOR = "0.6"

#: How the attitude error of the figures and of ``metrics.json`` is computed
#: (:func:`quad_control.analysis.metrics.attitude_errors`), and its sign.
ATTITUDE_ERROR_NOTE = (
    "attitude error: ZYX Euler angles (roll e_phi, pitch e_theta, yaw e_psi) of "
    "R_e = R_p^T R, i.e. q_e = q_p^-1 * q (w >= 0), with R the true attitude (body to world, "
    "/sim/odom) and R_p the attitude setpoint (/control/attitude_setpoint) of the same tick; "
    "positive = the vehicle is rotated in the positive sense about the setpoint's body axes "
    "(FLU) relative to R_p, i.e. about actual - setpoint for small errors")
_ATT_LABELS = (r"$e_\phi$: roll of $R_p^\top R$ [deg]", r"$e_\theta$: pitch of $R_p^\top R$ [deg]",
               r"$e_\psi$: yaw of $R_p^\top R$ [deg]")


@dataclass
class Series:
    """One run: time [s], position (n, 3) [m], yaw (n,) [rad], and their setpoints; optional
    rotor commands (n, n_rotors) [N] with their T_max, the per-tick saturation flag (any
    rotor command at a bound) and a description (what the run is, e.g. the variant's)."""

    label: str
    t: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    position_sp: np.ndarray
    yaw_sp: np.ndarray
    thrust_cmd: np.ndarray | None = None  # (n, n_rotors) [N]
    thrust_max: np.ndarray | None = None
    saturated: np.ndarray | None = None  # (n,) bool
    description: str = ""


# ---------------------------------------------------------------------------- helpers


def check_format(fmt: str) -> str:
    """``fmt`` if it is one of :data:`FORMATS`, else :class:`InputError` naming the choices."""
    if fmt not in FORMATS:
        raise InputError(f"figure format {fmt!r} unknown, allowed: {', '.join(FORMATS)}")
    return fmt


def _save(fig: Any, path: Path | str, fmt: str) -> Path:
    out = Path(path).with_suffix(f".{fmt}")
    meta = {"png": {"Software": None}, "pdf": {"CreationDate": None, "Producer": None},
            "svg": {"Date": None}}[fmt]
    with plt.rc_context({"pdf.fonttype": 42, "svg.hashsalt": "quad_control"}):
        fig.savefig(out, format=fmt, dpi=_DPI, metadata=meta)
    plt.close(fig)
    return out


def _num(v: float) -> str:
    s = f"{float(v):.4g}"
    return "0" if s == "-0" else s


def _vec(v: Sequence[float]) -> str:
    return "(" + ", ".join(_num(x) for x in v) + ")"


def rotor_names(airframe: Any) -> list[str]:
    """``"rotor <i> (front left)"`` per rotor, from the sign of x (front/back) and y
    (left/right) of its position in the body frame FLU; ``airframe``: an object with
    ``rotors`` (each with ``position``) or an (n, >= 2) array of positions [m]."""
    rotors = getattr(airframe, "rotors", None)
    pos = np.array([r.position for r in rotors] if rotors is not None else airframe, float)
    pos = np.atleast_2d(pos)
    tol = 1e-6 * max(float(np.max(np.abs(pos[:, :2]))), 1e-9)
    names = []
    for i, p in enumerate(pos):
        fb = "front" if p[0] > tol else "back" if p[0] < -tol else ""
        lr = "left" if p[1] > tol else "right" if p[1] < -tol else ""
        names.append(f"rotor {i} ({' '.join(w for w in (fb, lr) if w) or 'centre'})")
    return names


def flag_intervals(t: np.ndarray, flags: np.ndarray) -> list[tuple[float, float]]:
    """``[(t_start, t_end), ...]`` [s] of the runs of ``True`` in ``flags`` (one per tick of
    ``t``); a flagged tick covers ``[t_i, t_(i+1))`` (the last one: one median tick)."""
    t = np.asarray(t, float)
    f = np.asarray(flags, bool)
    if t.size == 0 or f.size != t.size or not f.any():
        return []
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    t_end = np.append(t[1:], t[-1] + dt)
    d = np.diff(np.concatenate([[0], f.astype(np.int8), [0]]))
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    return [(float(t[s]), float(t_end[e - 1])) for s, e in zip(starts, ends, strict=True)]


def _windows(disturbances: Any) -> list[tuple[float, float]]:
    """(t_start, t_end) of scenario disturbances (``t_start``/``t_end`` attributes) or of
    plain pairs."""
    out = []
    for d in disturbances or ():
        if hasattr(d, "t_start"):
            out.append((float(d.t_start), float(d.t_end)))
        else:
            a, b = d
            out.append((float(a), float(b)))
    return out


def _steps(times: Sequence[float], positions: Sequence[Sequence[float]],
           yaws_deg: Sequence[float]) -> list[str]:
    parts = []
    for k in range(1, len(times)):
        ch = [f"x{i + 1} {_num(positions[k - 1][i])} -> {_num(positions[k][i])} m"
              for i in range(3) if positions[k][i] != positions[k - 1][i]]
        if yaws_deg[k] != yaws_deg[k - 1]:
            ch.append(f"yaw {_num(yaws_deg[k - 1])} -> {_num(yaws_deg[k])} deg")
        if ch:
            parts.append(f"step at {_num(times[k])} s: " + ", ".join(ch))
    if len(parts) > 4:
        parts = [*parts[:3], f"... ({len(parts)} setpoint changes in all)"]
    return parts


def _disturbance_text(disturbances: Any) -> list[str]:
    out = []
    for d in disturbances or ():
        if not hasattr(d, "t_start"):
            out.append(f"disturbance {_num(d[0])}-{_num(d[1])} s")
            continue
        what = []
        if np.any(np.asarray(d.force) != 0):
            what.append(f"force {_vec(d.force)} N world")
        if np.any(np.asarray(getattr(d, "torque", np.zeros(3))) != 0):
            what.append(f"torque {_vec(d.torque)} N m body")
        span = (f"from {_num(d.t_start)} s" if math.isinf(d.t_end)
                else f"{_num(d.t_start)}-{_num(d.t_end)} s")
        out.append(f"disturbance {span}: " + (", ".join(what) or "zero"))
    return out


def scenario_title(scenario: Any) -> str:
    """``"<name>: <description>"`` of a scenario (the name alone without a description)."""
    desc = getattr(scenario, "description", "")
    return f"{scenario.name}: {desc}" if desc else str(scenario.name)


def scenario_caption(scenario: Any) -> str:
    """The setpoint steps and disturbances of a scenario, e.g. ``"step at 1 s: x2 0 -> 4 m,
    x3 0 -> 2 m, yaw 0 -> 30 deg"``."""
    sps = scenario.setpoints
    parts = _steps([s.t for s in sps], [list(s.position) for s in sps],
                   [math.degrees(s.yaw) for s in sps])
    parts += _disturbance_text(getattr(scenario, "disturbances", ()))
    return "; ".join(parts) or "constant setpoint"


def setpoint_caption(t: np.ndarray, position_sp: np.ndarray, yaw_sp: np.ndarray,
                     disturbances: Any = ()) -> str:
    """:func:`scenario_caption` read off recorded setpoints (a step = a change between ticks)."""
    t = np.asarray(t, float)
    p = np.asarray(position_sp, float)
    y = np.degrees(np.asarray(yaw_sp, float))
    if t.size == 0 or not np.isfinite(p).all():
        parts = ["no setpoint recorded"]
    else:
        y = np.round(y, 6)
        p = np.round(p, 6)
        ch = np.nonzero(np.any(np.diff(p, axis=0) != 0, axis=1) | (np.diff(y) != 0))[0] + 1
        idx = [0, *ch.tolist()]
        parts = _steps([t[i] for i in idx], [p[i] for i in idx], [y[i] for i in idx])
    parts += _disturbance_text(disturbances)
    return "; ".join(parts) or "constant setpoint"


def _wrap(s: str, width: int = 95) -> str:
    """``s`` wrapped at ``width``, each of its lines on its own."""
    return "\n".join(w for line in s.splitlines() for w in textwrap.wrap(line, width))


def _headline(fig: Any, title: str, subtitle: str, caption: str, note: str = "") -> None:
    head = "\n".join(x for x in (_wrap(title, 80), _wrap(subtitle)) if x)
    if head:
        fig.suptitle(head, fontsize=10)
    foot = "\n".join(x for x in (_wrap(caption, 110), _wrap(note, 110)) if x)
    if foot:
        fig.supxlabel(foot, fontsize=7.5, x=0.02, ha="left", ma="left")


def _shade(ax: Any, windows: list[tuple[float, float]], t_max: float) -> None:
    for a, b in windows:
        ax.axvspan(a, min(b, t_max), **_DIST_STYLE)


def _legend_label(label: str, description: str) -> str:
    return _wrap(f"{label}: {description}", 60) if description else label


def _sat_strip(ax: Any, runs: Sequence[Any]) -> None:
    """One bar per run over the ticks at which a rotor command is at a bound."""
    for j, r in enumerate(runs):
        iv = flag_intervals(r.t, r.saturated) if r.saturated is not None else []
        ax.broken_barh([(a, b - a) for a, b in iv], (j - 0.35, 0.7),
                       facecolors=_COLORS[j % len(_COLORS)], alpha=0.7)
    ax.set_yticks(range(len(runs)), [r.label for r in runs], fontsize=7)
    ax.set_ylim(len(runs) - 0.5, -0.5)
    ax.set_ylabel("rotor at\na bound", fontsize=8)
    ax.grid(alpha=0.3, axis="x")


def _t_max(runs: Sequence[Any]) -> float:
    return max((float(np.max(r.t)) for r in runs if len(r.t)), default=1.0)


def _legend(fig: Any, axes: Any, windows: list) -> None:
    h, lab = axes[0].get_legend_handles_labels()
    if windows:
        h.append(Patch(**{k: v for k, v in _DIST_STYLE.items() if k != "lw"}))
        lab.append("disturbance window")
    long = any("\n" in x or len(x) > 30 for x in lab)
    axes[0].legend(h, lab, loc="lower center", bbox_to_anchor=(0.5, 1.02),
                   ncol=min(len(h), 2 if long else 4), fontsize=7.5, frameon=False)


# ---------------------------------------------------------------------------- figures


def plot_position_yaw(runs: list[Series], path: Path, title: str = "", *, subtitle: str = "",
                      caption: str | None = None, disturbances: Any = (),
                      fmt: str = "png") -> Path:
    """x1, x2, x3 [m] and yaw [deg] against time, runs overlaid, setpoint dotted; the
    disturbance windows shaded and, below, a strip of the ticks at which each run had a rotor
    command at a bound. ``caption`` default: :func:`setpoint_caption` of the first run."""
    check_format(fmt)
    windows = _windows(disturbances)
    sat = any(r.saturated is not None for r in runs)
    n = 5 if sat else 4
    fig, axes = plt.subplots(n, 1, figsize=(7, 10 if sat else 9.3), sharex=True,
                             layout="constrained",
                             height_ratios=[3, 3, 3, 3, 0.4 + 0.35 * len(runs)][:n])
    labels = ["$x_1$ [m]", "$x_2$ [m]", "$x_3$ [m]", r"$\psi$ [deg]"]
    r0 = runs[0]
    tm = _t_max(runs)
    for i, ax in enumerate(axes[:4]):
        _shade(ax, windows, tm)
        sp = np.degrees(r0.yaw_sp) if i == 3 else r0.position_sp[:, i]
        ax.plot(r0.t, sp, color="k", lw=0.8, ls=":", label="setpoint")
        for j, r in enumerate(runs):
            y = np.degrees(r.yaw) if i == 3 else r.position[:, i]
            ax.plot(r.t, y, ls=_STYLES[j % len(_STYLES)], color=_COLORS[j % len(_COLORS)],
                    lw=1.4, label=_legend_label(r.label, r.description))
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    if sat:
        _sat_strip(axes[4], runs)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(min(float(np.min(r.t)) for r in runs if len(r.t)), tm)
    _legend(fig, axes, windows)
    if caption is None:
        caption = setpoint_caption(r0.t, r0.position_sp, r0.yaw_sp, disturbances)
    _headline(fig, title, subtitle, caption)
    return _save(fig, path, fmt)


def plot_thrusts(run: Series, path: Path, title: str = "", *, subtitle: str = "",
                 caption: str | None = None, rotor_names: Sequence[str] | None = None,
                 disturbances: Any = (), fmt: str = "png") -> Path:
    """Rotor thrust commands normalised by T_max of one run (paper 000 Fig. 6), one panel per
    rotor (named by ``rotor_names``, default ``rotor <i>``); the ticks at which a rotor
    command is at a bound shaded grey, the disturbance windows hatched."""
    check_format(fmt)
    if run.thrust_cmd is None or run.thrust_max is None:
        raise InputError(f"plot_thrusts: run {run.label!r} has no rotor commands")
    n = run.thrust_cmd.shape[1]
    names = list(rotor_names) if rotor_names is not None else [f"rotor {i}" for i in range(n)]
    windows = _windows(disturbances)
    tm = _t_max([run])
    sat = flag_intervals(run.t, run.saturated) if run.saturated is not None else []
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.6 * n + 1.6), sharex=True,
                             layout="constrained")
    axes = np.atleast_1d(axes)
    for i, ax in enumerate(axes):
        _shade(ax, windows, tm)
        for a, b in sat:
            ax.axvspan(a, b, color=_SAT_COLOR, alpha=0.3, lw=0)
        ax.plot(run.t, run.thrust_cmd[:, i] / run.thrust_max[i], lw=1.0, color="tab:blue")
        ax.axhline(1.0, color="k", lw=0.6, ls="--")
        ax.axhline(0.0, color="k", lw=0.6, ls="--")
        ax.set_ylim(-0.1, 1.1)
        ax.set_ylabel(f"{names[i]}\n$T/T_{{max}}$", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(float(np.min(run.t)), tm)
    h = [Patch(color=_SAT_COLOR, alpha=0.3)] if sat else []
    lab = ["a rotor command at a bound (mixer saturated)"] if sat else []
    if windows:
        h.append(Patch(**{k: v for k, v in _DIST_STYLE.items() if k != "lw"}))
        lab.append("disturbance window")
    if h:
        axes[0].legend(h, lab, loc="lower center", bbox_to_anchor=(0.5, 1.02), ncol=len(h),
                       fontsize=7.5, frameon=False)
    what = f"{run.label} ({run.description})" if run.description else run.label
    head = f"{title}\n" if title else ""
    if caption is None:
        caption = setpoint_caption(run.t, run.position_sp, run.yaw_sp, disturbances)
    _headline(fig, f"{head}rotor thrust commands / T_max, {what}", subtitle, caption)
    return _save(fig, path, fmt)


def plot_thrust_comparison(runs: list[Series], path: Path, title: str = "", *,
                           subtitle: str = "", caption: str | None = None,
                           rotor_names: Sequence[str] | None = None, disturbances: Any = (),
                           fmt: str = "png") -> Path:
    """Normalised rotor thrust commands of several runs overlaid, one panel per rotor (named
    by ``rotor_names``, e.g. from :func:`rotor_names`), disturbance windows hatched, and a
    strip of the ticks at which each run had a rotor command at a bound."""
    check_format(fmt)
    runs = [r for r in runs if r.thrust_cmd is not None and r.thrust_max is not None]
    if not runs:
        raise InputError("plot_thrust_comparison: no run has rotor commands")
    n = max(r.thrust_cmd.shape[1] for r in runs)
    names = list(rotor_names) if rotor_names is not None else [f"rotor {i}" for i in range(n)]
    windows = _windows(disturbances)
    tm = _t_max(runs)
    sat = any(r.saturated is not None for r in runs)
    fig, axes = plt.subplots(n + sat, 1, figsize=(7, 1.7 * n + 2.2), sharex=True,
                             layout="constrained",
                             height_ratios=[2.0] * n + ([0.4 + 0.35 * len(runs)] if sat else []))
    axes = np.atleast_1d(axes)
    for i in range(n):
        ax = axes[i]
        _shade(ax, windows, tm)
        for j, r in enumerate(runs):
            if i < r.thrust_cmd.shape[1]:
                ax.plot(r.t, r.thrust_cmd[:, i] / r.thrust_max[i], ls=_STYLES[j % len(_STYLES)],
                        color=_COLORS[j % len(_COLORS)], lw=1.1,
                        label=_legend_label(r.label, r.description))
        ax.axhline(1.0, color="k", lw=0.6, ls="--")
        ax.axhline(0.0, color="k", lw=0.6, ls="--")
        ax.set_ylim(-0.1, 1.1)
        ax.set_ylabel(f"{names[i]}\n$T/T_{{max}}$", fontsize=8)
        ax.grid(alpha=0.3)
    if sat:
        _sat_strip(axes[-1], runs)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(min(float(np.min(r.t)) for r in runs if len(r.t)), tm)
    _legend(fig, axes, windows)
    if caption is None:
        caption = setpoint_caption(runs[0].t, runs[0].position_sp, runs[0].yaw_sp,
                                   disturbances)
    head = f"{title}\n" if title else ""
    _headline(fig, f"{head}rotor thrust commands / T_max, runs compared", subtitle, caption)
    return _save(fig, path, fmt)


def plot_attitude_errors(runs: Sequence[Any], path: Path, title: str = "", *,
                         subtitle: str = "", caption: str | None = None,
                         descriptions: Mapping[str, str] | None = None,
                         disturbances: Any = (), fmt: str = "png") -> Path:
    """Roll, pitch and yaw attitude errors [deg] against time, runs overlaid (paper 001
    Figs. 14-15 style); the definition and sign (:data:`ATTITUDE_ERROR_NOTE`) in the axis
    labels and the footnote. ``runs``: objects with ``label``, ``att_t`` [s] and
    ``att_error`` (n, 3) [rad] (e.g. :class:`~quad_control.analysis.run.Run`).
    ``caption`` default: :func:`setpoint_caption` of the first run's ``trajectory`` if it has
    one."""
    check_format(fmt)
    descriptions = descriptions or {}
    windows = _windows(disturbances)
    tm = max((float(np.max(r.att_t)) for r in runs if len(r.att_t)), default=1.0)
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.8), sharex=True, layout="constrained")
    for i, ax in enumerate(axes):
        _shade(ax, windows, tm)
        for j, r in enumerate(runs):
            ax.plot(r.att_t, np.degrees(r.att_error[:, i]), ls=_STYLES[j % len(_STYLES)],
                    color=_COLORS[j % len(_COLORS)], lw=1.2,
                    label=_legend_label(r.label, descriptions.get(r.label, "")))
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(_ATT_LABELS[i], fontsize=8.5)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(min((float(np.min(r.att_t)) for r in runs if len(r.att_t)), default=0.0),
                      tm)
    _legend(fig, axes, windows)
    tr = getattr(runs[0], "trajectory", None) if runs else None
    if caption is None:
        caption = (setpoint_caption(tr.t, tr.position_sp, tr.yaw_sp, disturbances)
                   if tr is not None else "; ".join(_disturbance_text(disturbances)))
    head = f"{title}\n" if title else ""
    _headline(fig, f"{head}attitude error: true attitude R vs. attitude setpoint $R_p$",
              subtitle, caption, ATTITUDE_ERROR_NOTE)
    return _save(fig, path, fmt)


#: the axes of :func:`plot_attitude_altitude`: roll, pitch, yaw [deg], altitude [m]
ATTALT_AXES = ("roll", "pitch", "yaw", "altitude")


def plot_attitude_altitude(runs: Sequence[tuple[str, Any]], path: Path, title: str = "", *,
                           axes: Sequence[int] | None = None,
                           only: Mapping[str, set[int]] | None = None,
                           descriptions: Mapping[str, str] | None = None,
                           labels: Mapping[str, str] | None = None,
                           disturbances: Any = (), caption: str = "",
                           fmt: str = "png") -> Path:
    """Attitude (roll, pitch, yaw [deg]) and altitude [m] of labelled trajectories against
    time, the reference of the first run drawn on each axis dashed (paper 003 Figs. 5-11).
    ``axes``: which of 0-3 (default: those whose reference steps in some run, else roll,
    pitch, yaw); ``only``: per label the axes it is drawn on (default: all); ``labels``: the
    legend text per label (default the label and its description)."""
    check_format(fmt)
    descriptions = descriptions or {}
    labels = labels or {}
    if axes is None:
        stepped = set()
        for _, tr in runs:
            ref = tr.reference[np.isfinite(tr.reference[:, 0])]
            if ref.shape[0] > 1:
                stepped |= {i for i in range(4) if np.ptp(ref[:, i]) > 1e-9}
        axes = sorted(stepped) or [0, 1, 2]
    windows = _windows(disturbances)
    tm = _t_max([tr for _, tr in runs])
    fig, ax = plt.subplots(len(axes), 1, figsize=(7, 2.6 * len(axes) + 0.8), squeeze=False,
                           sharex=True, layout="constrained")
    for k, i in enumerate(axes):
        a = ax[k, 0]
        _shade(a, windows, tm)
        scale = 180 / math.pi if i < 3 else 1.0
        drawn = [(c, tr) for c, tr in runs if only is None or i in only.get(c, ())]
        for j, (c, tr) in enumerate(drawn):
            y = tr.euler[:, i] if i < 3 else tr.position[:, 2]
            a.plot(tr.t, scale * y, lw=1.2, ls=_STYLES[j % len(_STYLES)],
                   color=_COLORS[j % len(_COLORS)],
                   label=labels.get(c) or _legend_label(c, descriptions.get(c, "")))
        if drawn:
            tr = drawn[0][1]
            a.plot(tr.t, scale * tr.reference[:, i], "k--", lw=0.8, label="reference")
            a.legend(fontsize=7.5)
        a.set_ylabel(f"{ATTALT_AXES[i]} [{'deg' if i < 3 else 'm'}]")
        a.grid(alpha=0.3)
    ax[-1, 0].set_xlabel("t [s]")
    _headline(fig, title, "", caption)
    return _save(fig, path, fmt)


#: the land detector's stages, bottom to top of the ground figure's stage panel
LAND_STAGES = ("landed", "maybe_landed", "ground_contact", "flying")


def plot_ground(runs: Sequence[tuple[str, Any]], path: Path, title: str = "", *,
                caption: str = "", fmt: str = "png") -> Path:
    """A flight with a ground (docs/ground.md): altitude [m] with its setpoint, collective
    thrust demand [N] and the land detector's stage against time; the plant's touchdowns
    (dots) and crashes (crosses) on the altitude, the disarmed ticks shaded in the stage
    panel."""
    check_format(fmt)
    fig, ax = plt.subplots(3, 1, figsize=(7, 7.2), sharex=True, layout="constrained",
                           gridspec_kw={"height_ratios": [2.2, 1.6, 1.2]})
    for j, (label, tr) in enumerate(runs):
        c, ls = _COLORS[j % len(_COLORS)], _STYLES[j % len(_STYLES)]
        ax[0].plot(tr.t, tr.position[:, 2], color=c, ls=ls, lw=1.2, label=label)
        if j == 0 and np.all(np.isfinite(tr.position_sp[:, 2])):
            ax[0].plot(tr.t, tr.position_sp[:, 2], "k--", lw=0.8, label="setpoint z")
        for e in tr.contact_events or ():
            if e.kind in ("touchdown", "crash"):
                z = float(np.interp(e.t, tr.t, tr.position[:, 2]))
                ax[0].plot(e.t, z, "o" if e.kind == "touchdown" else "x", color=c, ms=6,
                           label=f"{e.kind} {e.speed:.2f} m/s")
        ax[1].plot(tr.t, tr.demand[:, 0], color=c, ls=ls, lw=1.0)
        if tr.land_stage is not None:
            st = [s.split("/")[0] for s in tr.land_stage]
            ax[2].step(tr.t, [LAND_STAGES.index(s) if s in LAND_STAGES else np.nan
                              for s in st], where="post", color=c, ls=ls, lw=1.2)
            off = np.array([s.endswith("/disarmed") for s in tr.land_stage])
            for a, b in flag_intervals(tr.t, off):
                ax[2].axvspan(a, b, color=_SAT_COLOR, alpha=0.25, lw=0)
    ax[0].set_ylabel("altitude z [m]")
    ax[0].legend(fontsize=7.5)
    ax[1].set_ylabel("thrust demand [N]")
    ax[2].set_yticks(range(len(LAND_STAGES)), LAND_STAGES, fontsize=8)
    ax[2].set_ylim(-0.5, len(LAND_STAGES) - 0.5)
    ax[2].set_ylabel("land detector")
    ax[2].set_xlabel("t [s]  (grey: disarmed)")
    for a in ax:
        a.grid(alpha=0.3)
    _headline(fig, title, "altitude, thrust and land detector", caption)
    return _save(fig, path, fmt)


def plot_step_comparison(signals: Mapping[str, tuple[np.ndarray, Mapping[str, tuple]]],
                         path: Path, title: str = "", *, lost: Sequence[str] = (),
                         units: Mapping[str, str] | None = None, fmt: str = "png") -> Path:
    """Many runs of one step on shared axes: ``signals`` maps a label to ``(t, {axis: (y,
    y_sp)})``; one panel per axis, the setpoint (of the first run) dotted; the runs in
    ``lost`` are not drawn (named in the title). ``units``: per axis (default m)."""
    check_format(fmt)
    units = units or {}
    names = list(next(iter(signals.values()))[1]) if signals else []
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.5 * len(names)), sharex=True,
                             layout="constrained", squeeze=False)
    for k, name in enumerate(names):
        ax = axes[k, 0]
        for j, (label, (t, s)) in enumerate(signals.items()):
            if label in lost:
                continue
            ax.plot(t, s[name][0], label=label, lw=1.2, ls="-" if j < 3 else "--")
        t0, s0 = next(iter(signals.values()))
        ax.plot(t0, s0[name][1], "k:", lw=1, label="setpoint")
        ax.set_ylabel(f"{name} [{units.get(name, 'm')}]")
        ax.grid(alpha=0.3)
    if names:
        axes[0, 0].legend(fontsize=7, ncol=2)
        axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title + (f"\nlost (not drawn): {', '.join(lost)}" if lost else ""), fontsize=9)
    return _save(fig, path, fmt)


def _airframe_of(airframe: Any, scenario: Any) -> Any:
    if airframe is None and scenario is not None:
        airframe = getattr(scenario, "airframe", None)
    if isinstance(airframe, str | Path):

        airframe = load_airframe(airframe)
    return airframe


def plot_runs(out: Path, runs: list[tuple[str, object]], title: str = "", *,
              subtitle: str = "", scenario: Any = None,
              descriptions: Mapping[str, str] | None = None, airframe: Any = None,
              disturbances: Any = None, caption: str | None = None,
              fmt: str = "png") -> list[Path]:
    """The report figures of several labelled trajectories (objects with the fields of
    :class:`quad_control.analysis.trajectory.Trajectory`): ``position_yaw.<fmt>`` (overlaid, the
    runs that flew position setpoints), ``attitude_altitude.<fmt>`` (the runs that tracked an
    attitude/altitude reference), ``thrusts_<label>.<fmt>`` each ('#' in a label becomes '_')
    and ``rotor_thrusts.<fmt>`` (all runs, per rotor), and ``ground.<fmt>``
    (:func:`plot_ground`) of the runs with a ground. Returns the paths.

    ``scenario`` (a :class:`~quad_control.loop.scenario.Scenario`) gives the defaults of the
    title (:func:`scenario_title`), the caption (:func:`scenario_caption`), the disturbance
    windows and the airframe; ``descriptions``: label -> what the run is (the variant's
    description); ``airframe``: an airframe object, name or file (rotor names).
    """
    check_format(fmt)
    descriptions = descriptions or {}
    if scenario is not None:
        title = title or scenario_title(scenario)
        if disturbances is None:
            disturbances = scenario.disturbances
        if caption is None:
            caption = scenario_caption(scenario)
    disturbances = disturbances or ()
    af = _airframe_of(airframe, scenario)
    names = rotor_names(af) if af is not None else None
    series = [Series(label, tr.t, tr.position, tr.yaw, tr.position_sp, tr.yaw_sp,
                     tr.thrust_cmd, tr.thrust_max, getattr(tr, "saturated", None),
                     descriptions.get(label, "")) for label, tr in runs]
    if names is not None and any(len(names) != s.thrust_cmd.shape[1] for s in series):
        names = None  # the commands do not match the airframe given: plain indices
    kw = {"subtitle": subtitle, "caption": caption, "disturbances": disturbances, "fmt": fmt}
    with_sp = [s for s, (_, tr) in zip(series, runs, strict=True)
               if np.all(np.isfinite(tr.position_sp))]
    refs = [(label, tr) for label, tr in runs if getattr(tr, "has_reference", False)]
    paths = [plot_position_yaw(with_sp, out / "position_yaw.png", title, **kw)] if with_sp else []
    if refs:
        paths.append(plot_attitude_altitude(refs, out / "attitude_altitude.png", title,
                                            descriptions=descriptions,
                                            disturbances=disturbances, caption=caption or "",
                                            fmt=fmt))
    grounded = [(label, tr) for label, tr in runs
                if getattr(tr, "land_stage", None) is not None
                or getattr(tr, "contact_events", None) is not None]
    if grounded:
        paths.append(plot_ground(grounded, out / "ground.png", title, caption=caption or "",
                                 fmt=fmt))
    paths += [plot_thrusts(s, out / f"thrusts_{s.label.replace('#', '_')}.png", title,
                           rotor_names=names, **kw) for s in series]
    paths.append(plot_thrust_comparison(series, out / "rotor_thrusts.png", title,
                                        rotor_names=names, **kw))
    return paths
