"""Bags -> topic message lists -> the run of one bag, for either controller stack (no rclpy).

A bag recorded by ``bag_recorder`` (or by ``ros2 bag record`` from the same graph) holds the
topics of :mod:`quad_control.topics` as standard messages; :func:`load_bag` deserializes the
needed ones with the bag's type store (ROS 2 Jazzy), and the duck-typed
:func:`quad_control.analysis.topics.trajectory_from_topics` builds the per-tick trajectory.

Needed topics: ``/sim/odom`` (truth) and ``/motors/command`` (rotor commands [N]) for the
trajectory, and what the controller tracked: ``/control/attitude_setpoint`` (the cascade's
R_p) or ``/control/attitude_altitude_reference`` (an attitude/altitude controller's reference).
``/control/position_setpoint``, ``/mixer/saturation``, ``/control/wrench_demand`` and
``/estimate/odom`` are used when present. A missing needed topic raises an :class:`InputError`
naming it; without ``/control/position_setpoint`` the position-step metrics are omitted (and
said so). A message that does not decode or fails :func:`message_problem` (non-finite, not a
unit quaternion, a ``/motors/command`` effort of the wrong length) is refused and counted,
never used.

Attitude error (paper 001, Figs. 14-15): ``q_e = q_sp^-1 (x) q`` per attitude setpoint (truth
attitude ``q`` of ``/sim/odom`` against the ``/control/attitude_setpoint`` of the same stamp),
or per tick against the attitude of the reference in force, as roll, pitch and yaw (ZYX Euler
angles of ``q_e``) [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quad_control.analysis import metrics
from quad_control.analysis.run import Run
from quad_control.analysis.topics import rotor_efforts, stamp_ns, trajectory_from_topics
from quad_control.bag import open_bag
from quad_control.topics import (
    ATTALT_REFERENCE,
    ATTITUDE_SETPOINT,
    ESTIMATE_ODOM,
    LAND_DETECTED,
    MIXER_SATURATION,
    MOTORS_COMMAND,
    POSITION_SETPOINT,
    SIM_CONTACT,
    SIM_ODOM,
    WRENCH_DEMAND,
)
from quad_sim.rotation import euler_from_quat, quat_conjugate, quat_multiply
from quad_sim.validation import InputError

#: Topics a trajectory cannot be built without.
REQUIRED = (SIM_ODOM, MOTORS_COMMAND)
#: What a controller tracked: one of these is needed (the cascade's, an attitude/altitude
#: controller's).
TRACKED = (ATTITUDE_SETPOINT, ATTALT_REFERENCE)
#: Topics used when present (the first four: the cascade's records).
OPTIONAL = (POSITION_SETPOINT, MIXER_SATURATION, WRENCH_DEMAND,
            ESTIMATE_ODOM, *TRACKED, LAND_DETECTED, SIM_CONTACT)
#: The optional topics whose absence a run's warnings name (an attitude/altitude controller's
#: bag has no position setpoint: not named there).
_EXPECTED = (POSITION_SETPOINT, MIXER_SATURATION, WRENCH_DEMAND)


@dataclass
class LoadedBag:
    """What :func:`load_bag` read: messages that passed the checks, and what was not used.

    ``refused``: per topic ``{"count": n, "reasons": {reason: n}}`` of the messages that did
    not decode or failed a check (:func:`message_problem`); ``recovery``: the reader's
    :attr:`~quad_control.bag.reader.BagReader.recovery` (one entry per damaged or footerless
    MCAP file); ``warnings``: the reader's warnings followed by one line per refusing topic.
    """

    topics: dict[str, list]
    counts: dict[str, int]
    warnings: list[str]
    refused: dict[str, dict[str, Any]]
    recovery: list[dict[str, Any]]
    mode: str
    recovered_messages: int
    crc_coverage: tuple[int, int] = (0, 0)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _unit(q: Any) -> bool:
    return _finite(q.x, q.y, q.z, q.w) and abs(math.hypot(q.x, q.y, q.z, q.w) - 1.0) < 1e-3


def message_problem(topic: str, msg: Any, n_rotors: int | None = None) -> str | None:
    """Why a deserialized message of ``topic`` cannot be used (``None``: it can).

    Checks the fields the analysis reads: finite values, unit quaternions and, for
    ``/motors/command``, one effort entry per rotor of the airframe (``n_rotors``).
    """
    if topic == MOTORS_COMMAND:
        eff = rotor_efforts(msg)
        if n_rotors is not None and len(eff) != n_rotors:
            return f"effort has {len(eff)} entries, airframe has {n_rotors}"
        if not eff:
            return "effort is empty"
        if not _finite(*eff):
            return "effort has non-finite entries"
    elif topic == SIM_ODOM:
        p, tw = msg.pose.pose.position, msg.twist.twist
        if not _finite(p.x, p.y, p.z, tw.linear.x, tw.linear.y, tw.linear.z,
                       tw.angular.x, tw.angular.y, tw.angular.z):
            return "non-finite position or twist"
        if not _unit(msg.pose.pose.orientation):
            return "orientation is not a finite unit quaternion"
    elif topic in (ATTITUDE_SETPOINT, POSITION_SETPOINT,
                   ATTALT_REFERENCE):
        p = msg.pose.position
        if topic != ATTITUDE_SETPOINT and not _finite(p.x, p.y, p.z):
            return "non-finite position"
        if not _unit(msg.pose.orientation):
            return "orientation is not a finite unit quaternion"
    elif topic in (MIXER_SATURATION, WRENCH_DEMAND):
        f, t = msg.wrench.force, msg.wrench.torque
        if not _finite(f.x, f.y, f.z, t.x, t.y, t.z):
            return "non-finite force or torque"
    return None


def refusal_lines(refused: dict[str, dict[str, Any]]) -> list[str]:
    """``'/motors/command: 3 messages refused: effort has 3 entries, airframe has 4'``."""
    out = []
    for topic, r in refused.items():
        why = "; ".join(f"{k} ({n})" if len(r["reasons"]) > 1 else k
                        for k, n in r["reasons"].items())
        out.append(f"{topic}: {r['count']} message{'s' if r['count'] != 1 else ''} refused: "
                   f"{why}")
    return out


def load_bag(path: str | Path, required: tuple[str, ...] = REQUIRED,
             optional: tuple[str, ...] = OPTIONAL, n_rotors: int | None = None) -> LoadedBag:
    """Read the needed topics of a bag; refuse (count, never use) messages that do not
    decode or fail :func:`message_problem`.

    Raises:
        InputError: The bag is missing/unreadable/corrupt/empty (from the reader), a required
            topic is not in it or holds no usable message (the message names the topic and,
            for refused messages, the reason), or reading fails part-way (topic and position
            named).
    """
    with open_bag(path) as bag:
        counts = {t: i.count for t, i in bag.topics.items()}
        missing = [t for t in required if counts.get(t, 0) == 0]
        if missing:
            damage = "".join(f"; {w}" for w in getattr(bag, "warnings", []))  # (recovery)
            raise InputError(f"bag {bag.path}: needed topic(s) {', '.join(missing)} missing or "
                             f"empty; the bag has: {', '.join(sorted(counts)) or 'none'}"
                             f"{damage}")
        wanted = [t for t in (*required, *optional) if counts.get(t, 0) > 0]
        topics: dict[str, list] = {t: [] for t in wanted}
        refused: dict[str, dict[str, Any]] = {}
        for topic, msgtype, ns, raw in bag.messages(wanted):
            try:
                msg = bag.deserialize(raw, msgtype)
                why = message_problem(topic, msg, n_rotors)
            except InputError as exc:
                why = f"does not decode as {msgtype} ({str(exc).rsplit(': ', 1)[-1]})"
            except Exception as exc:  # a field of the wrong shape in a garbled message
                why = f"unusable {msgtype} ({type(exc).__name__})"
            if why is None:
                topics[topic].append(msg)
                continue
            r = refused.setdefault(topic, {"count": 0, "reasons": {}, "first_log_time_ns": ns})
            r["count"] += 1
            r["reasons"][why] = r["reasons"].get(why, 0) + 1
        empty = [t for t in required if not topics.get(t)]
        if empty:
            lines = refusal_lines({t: refused[t] for t in empty if t in refused})
            raise InputError(f"bag {bag.path}: no usable message on {', '.join(empty)}: "
                             + "; ".join(lines or ["none could be read"]))
        warnings = list(bag.warnings) + refusal_lines(refused)
        return LoadedBag(topics, counts, warnings, refused, list(bag.recovery), bag.mode,
                         bag.recovered_messages, bag.crc_coverage)


def load_topics(path: str | Path, required: tuple[str, ...] = REQUIRED,
                optional: tuple[str, ...] = OPTIONAL) -> tuple[dict[str, list], dict[str, int],
                                                               list[str]]:
    """Deserialized messages per topic, the bag's per-topic counts and its warnings (the
    usable messages of :func:`load_bag`; refusals are in the warnings).

    Raises:
        InputError: See :func:`load_bag`.
    """
    b = load_bag(path, required, optional)
    return b.topics, b.counts, b.warnings


def _q(q: Any) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], float)


def attitude_errors(topics: dict[str, list]) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], (n, 3) roll/pitch/yaw error [rad]) at the stamps of the attitude setpoints
    that have a truth sample (``/sim/odom``) of the same stamp."""
    odom = {stamp_ns(m): m for m in topics[SIM_ODOM]}
    ts, errs = [], []
    for sp in sorted(topics[ATTITUDE_SETPOINT], key=stamp_ns):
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
    sps = sorted(topics.get(POSITION_SETPOINT, []), key=stamp_ns)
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


def tick_gaps(t: np.ndarray) -> list[list[float]]:
    """``[t_before, t_after]`` [s] of the holes in a tick series (a step > 1.5 x the median)."""
    t = np.asarray(t, float)
    if t.size < 3:
        return []
    dt = np.diff(t)
    big = np.nonzero(dt > 1.5 * float(np.median(dt)))[0]
    return [[float(t[i]), float(t[i + 1])] for i in big]


def analyse_bag(path: str | Path, thrust_max: np.ndarray, label: str | None = None,
                step_time: float | None = None) -> Run:
    """The run of one bag (``label`` default: the bag folder name): trajectory and attitude
    errors.

    Messages that do not decode or fail :func:`message_problem` (``/motors/command`` must
    have one effort per rotor of ``thrust_max``) are refused and counted; damaged parts of
    the file are skipped by the reader. Both are listed in :attr:`Run.warnings` and
    :attr:`Run.recovery`. Without ``/control/position_setpoint`` the position-step metrics
    are omitted (see :func:`quad_control.analysis.run.run_metrics`), never computed against a
    made-up setpoint.
    """
    p = Path(path)
    tmax = np.atleast_1d(np.asarray(thrust_max, float))
    b = load_bag(p, n_rotors=tmax.size)
    topics, counts, warnings = b.topics, b.counts, list(b.warnings)
    if not any(topics.get(t) for t in TRACKED):
        raise InputError(f"bag {p}: needed topic /control/attitude_setpoint (the cascade) or "
                         f"{ATTALT_REFERENCE} (an attitude/altitude controller) missing or "
                         "empty (what the controller tracked); the bag has: "
                         + ", ".join(sorted(counts)))
    name = label or (p.parent.name if p.is_file() else p.name)
    cascade = bool(topics.get(ATTITUDE_SETPOINT))
    expected = _EXPECTED if cascade else _EXPECTED[1:]  # (no position setpoint: a reference)
    missing = [t for t in expected if not topics.get(t)]
    st = step_time if step_time is not None else step_time_of(topics)
    tr = trajectory_from_topics(topics, tmax, name, st)
    att_t, att = (attitude_errors(topics) if cascade
                  else metrics.attitude_errors(tr.select(np.isfinite(tr.reference[:, 0]))))
    gaps = tick_gaps(tr.t)
    if gaps:
        warnings.append(f"{len(gaps)} gap(s) in the control ticks (no usable "
                        "/motors/command + /sim/odom pair): "
                        + ", ".join(f"{a:.3f}-{b_:.3f} s" for a, b_ in gaps[:10])
                        + ("" if len(gaps) <= 10 else ", ..."))
    if POSITION_SETPOINT in missing and cascade:
        warnings.append("no usable /control/position_setpoint: step metrics omitted ("
                        + ", ".join(metrics.STEP_METRICS) + ")")
    for t in missing:
        if t != POSITION_SETPOINT:
            warnings.append(f"no usable {t}: its columns in the figures are empty")
    if not cascade:
        k = int(np.argmax(np.isfinite(tr.reference[:, 0])))
        if k:
            warnings.append(f"{ATTALT_REFERENCE}: no reference before t = {tr.t[k]:.3f} s; "
                            f"the {k} control ticks before it are left out of the reference "
                            "metrics")
    recovery = {
        "mode": b.mode,
        "complete": not (b.recovery or b.refused or gaps),
        "recovered_messages": b.recovered_messages,
        "files": b.recovery,
        "refused": b.refused,
        "missing_topics": missing,
        "tick_gaps_s": gaps,
        "control_ticks": int(tr.t.size),
        "chunks_with_crc": list(b.crc_coverage),  # [with CRC, all]: flips detectable there
    }
    return Run(name, p, tr, att_t, att, counts, warnings, missing, recovery)


__all__ = ["OPTIONAL", "REQUIRED", "TRACKED", "LoadedBag", "analyse_bag", "attitude_errors",
           "load_bag", "load_topics", "message_problem", "refusal_lines", "step_time_of",
           "tick_gaps"]
