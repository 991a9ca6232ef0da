"""Bags -> topic message lists -> trajectories, attitude errors and metrics (no rclpy).

A bag recorded by ``bag_recorder`` (or by ``ros2 bag record`` from the same pipeline) holds
the pipeline topics as standard messages; :func:`load_topics` deserializes the needed ones
with the bag's type store (ROS 2 Jazzy), and the duck-typed
:func:`quad_control.analysis.topics.trajectory_from_topics` builds the per-tick trajectory.

Needed topics: ``/sim/odom`` (truth) and ``/motors/command`` (rotor commands [N]) for the
trajectory; ``/control/attitude_setpoint`` (R_p) for the attitude errors;
``/control/position_setpoint``, ``/mixer/saturation`` and ``/control/wrench_demand`` are used
when present. A missing needed topic raises an :class:`InputError` naming it.

Attitude error (paper 001, Figs. 14-15): ``q_e = q_sp^-1 ⊗ q`` per control tick (truth
attitude ``q`` of ``/sim/odom`` against the ``/control/attitude_setpoint`` of the same stamp),
as roll, pitch and yaw (ZYX Euler angles of ``q_e``) [rad].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quad_control.analysis.figures import _COLORS, _STYLES
from quad_control.analysis.metrics import trajectory_metrics
from quad_control.analysis.topics import stamp_ns, trajectory_from_topics
from quad_control.analysis.trajectory import Trajectory
from quad_control.bag import open_bag
from quad_sim.rotation import euler_from_quat, quat_conjugate, quat_multiply
from quad_sim.validation import InputError

#: Topics a trajectory cannot be built without.
REQUIRED = ("/sim/odom", "/motors/command", "/control/attitude_setpoint")
#: Topics used when present.
OPTIONAL = ("/control/position_setpoint", "/mixer/saturation", "/control/wrench_demand")
ATT_AXES = ("roll", "pitch", "yaw")


@dataclass
class BagRun:
    """One analysed bag: its label, trajectory, attitude error and bag facts."""

    label: str
    path: Path
    trajectory: Trajectory
    att_t: np.ndarray  # [s] stamps of the attitude errors
    att_error: np.ndarray  # (n, 3) roll, pitch, yaw error [rad]
    counts: dict[str, int]
    warnings: list[str]


def load_topics(path: str | Path, required: tuple[str, ...] = REQUIRED,
                optional: tuple[str, ...] = OPTIONAL) -> tuple[dict[str, list], dict[str, int],
                                                               list[str]]:
    """Deserialized messages per topic, the bag's per-topic counts and its warnings.

    Raises:
        InputError: The bag is missing/unreadable/corrupt/empty (from the reader), or a
            required topic is not in it or holds no message (the message names the topic).
    """
    with open_bag(path) as bag:
        counts = {t: i.count for t, i in bag.topics.items()}
        missing = [t for t in required if counts.get(t, 0) == 0]
        if missing:
            raise InputError(f"bag {bag.path}: needed topic(s) {', '.join(missing)} missing or "
                             f"empty; the bag has: {', '.join(sorted(counts)) or 'none'}")
        wanted = [t for t in (*required, *optional) if counts.get(t, 0) > 0]
        topics: dict[str, list] = {t: [] for t in wanted}
        for topic, msgtype, _ns, raw in bag.messages(wanted):
            topics[topic].append(bag.deserialize(raw, msgtype))
        return topics, counts, list(bag.warnings)


def _q(q: Any) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], float)


def attitude_errors(topics: dict[str, list]) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], (n, 3) roll/pitch/yaw error [rad]) at the stamps of the attitude setpoints
    that have a truth sample (``/sim/odom``) of the same stamp."""
    odom = {stamp_ns(m): m for m in topics["/sim/odom"]}
    ts, errs = [], []
    for sp in sorted(topics["/control/attitude_setpoint"], key=stamp_ns):
        ns = stamp_ns(sp)
        o = odom.get(ns)
        if o is None:
            continue
        qe = quat_multiply(quat_conjugate(_q(sp.pose.orientation)),
                           _q(o.pose.pose.orientation))
        if qe[3] < 0:
            qe = -qe
        ts.append(ns / 1e9)
        errs.append(euler_from_quat(qe))
    if not ts:
        raise InputError("analysis: no /control/attitude_setpoint stamp matches a /sim/odom "
                         "stamp")
    return np.array(ts), np.array(errs, float)


def step_time_of(topics: dict[str, list], default: float = 0.0) -> float:
    """Time [s] of the first position/yaw setpoint change in ``/control/position_setpoint``."""
    sps = sorted(topics.get("/control/position_setpoint", []), key=stamp_ns)
    if not sps:
        return default

    def key(m: Any) -> tuple:
        p, q = m.pose.position, m.pose.orientation
        return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)

    first = key(sps[0])
    for m in sps[1:]:
        if key(m) != first:
            return stamp_ns(m) / 1e9
    return default


def analyse_bag(path: str | Path, thrust_max: np.ndarray, label: str | None = None,
                step_time: float | None = None) -> BagRun:
    """Trajectory and attitude errors of one bag (``label`` default: the bag folder name)."""
    p = Path(path)
    topics, counts, warnings = load_topics(p)
    name = label or (p.parent.name if p.is_file() else p.name)
    st = step_time if step_time is not None else step_time_of(topics)
    tr = trajectory_from_topics(topics, thrust_max, name, st)
    att_t, att = attitude_errors(topics)
    return BagRun(name, p, tr, att_t, att, counts, warnings)


def attitude_metrics(att_error: np.ndarray) -> dict[str, dict[str, float]]:
    """RMS, standard deviation and peak |error| [deg] per axis (roll, pitch, yaw)."""
    deg = np.degrees(np.asarray(att_error, float))
    return {a: {"rms_deg": float(np.sqrt(np.mean(deg[:, i] ** 2))),
                "std_deg": float(np.std(deg[:, i])),
                "peak_abs_deg": float(np.max(np.abs(deg[:, i])))}
            for i, a in enumerate(ATT_AXES)}


def bag_metrics(run: BagRun) -> dict:
    """The keys of :func:`~quad_control.analysis.metrics.experiment_metrics` plus
    ``attitude_error`` (see :func:`attitude_metrics`) and ``messages`` (count per topic)."""
    m = trajectory_metrics(run.trajectory)
    m["attitude_error"] = attitude_metrics(run.att_error)
    m["messages"] = dict(run.counts)
    return m


def plot_attitude_errors(runs: list[BagRun], path: Path, title: str = "") -> Path:
    """Roll, pitch and yaw attitude errors [deg] against time, runs overlaid (paper 001
    Figs. 14-15 style)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    labels = [r"$e_\phi$ [deg]", r"$e_\theta$ [deg]", r"$e_\psi$ [deg]"]
    for i, ax in enumerate(axes):
        for j, r in enumerate(runs):
            ax.plot(r.att_t, np.degrees(r.att_error[:, i]), ls=_STYLES[j % len(_STYLES)],
                    color=_COLORS[j % len(_COLORS)], lw=1.2, label=r.label)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title or "attitude error (truth vs. attitude setpoint $R_p$)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["OPTIONAL", "REQUIRED", "BagRun", "analyse_bag", "attitude_errors",
           "attitude_metrics", "bag_metrics", "load_topics", "plot_attitude_errors",
           "step_time_of"]
