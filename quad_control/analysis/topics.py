"""Trajectories from recorded topic messages (rclpy messages or rosbags-deserialised ones: the
field names are the same, so this module needs neither).

Inputs: lists of messages per topic. ``/sim/odom`` (truth, REP-105: twist in body axes) is
sampled at the control ticks, i.e. at the stamps of ``/motors/command``. A bag of either
controller stack works: the cascade's records (``/control/position_setpoint``,
``/control/attitude_setpoint``, ``/estimate/odom``) or the reference an attitude/altitude
controller tracked (``/control/attitude_altitude_reference``) fill what the run tracked.
"""

from __future__ import annotations

import numpy as np

from quad_control.analysis.trajectory import Trajectory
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
from quad_sim.rotation import euler_from_quat, quat_to_rot, yaw_from_quat
from quad_sim.validation import InputError


def rotor_efforts(msg) -> list[float]:
    """The rotor thrusts [N] of a ``/motors/command`` JointState: the efforts of the joints
    named ``rotor_i`` (tilt-servo joints ``tilt_j`` carry their angle in ``position`` and NaN
    effort), or every effort of a message without joint names."""
    names = list(msg.name)
    eff = list(msg.effort)
    if not names or len(names) != len(eff):
        return eff
    return [e for n, e in zip(names, eff, strict=True) if n.startswith("rotor_")]


def stamp_ns(msg) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _v3(v) -> list[float]:
    return [v.x, v.y, v.z]


def _q(q) -> list[float]:
    return [q.x, q.y, q.z, q.w]


def trajectory_from_topics(topics: dict[str, list], thrust_max, variant: str = "run",
                           step_time: float | None = None) -> Trajectory:
    """Build a :class:`Trajectory` (one row per control tick) from topic message lists.

    Needs ``/sim/odom`` and ``/motors/command``; uses ``/control/position_setpoint``,
    ``/mixer/saturation``, ``/control/wrench_demand``, ``/control/attitude_setpoint``,
    ``/estimate/odom`` and ``/control/attitude_altitude_reference`` when present (without any
    position setpoint, ``position_sp`` and ``yaw_sp`` are NaN). The reference of a tick is the
    latest one stamped at or before it (its attitude is the tick's ``attitude_sp``, computed
    every tick); the cascade's attitude setpoint is that of the same stamp (new there, held in
    between).
    """
    for t in (SIM_ODOM, MOTORS_COMMAND):
        if not topics.get(t):
            raise InputError(f"analysis: topic {t} is missing or empty")
    odom = {stamp_ns(m): m for m in topics[SIM_ODOM]}
    motors = sorted(topics[MOTORS_COMMAND], key=stamp_ns)
    ticks = [stamp_ns(m) for m in motors if stamp_ns(m) in odom]
    if not ticks:
        raise InputError("analysis: no /motors/command stamp matches a /sim/odom stamp")
    by_stamp = {stamp_ns(m): m for m in motors}
    sat = {stamp_ns(m): m for m in topics.get(MIXER_SATURATION, [])}
    dem = {stamp_ns(m): m for m in topics.get(WRENCH_DEMAND, [])}
    sps = sorted(((stamp_ns(m), m) for m in topics.get(POSITION_SETPOINT, [])),
                 key=lambda x: x[0])
    att = {stamp_ns(m): m for m in topics.get(ATTITUDE_SETPOINT, [])}
    est = {stamp_ns(m): m for m in topics.get(ESTIMATE_ODOM, [])}
    refs = sorted(((stamp_ns(m), m) for m in topics.get(ATTALT_REFERENCE, [])),
                  key=lambda x: x[0])
    ref_rows: list = []
    att_rows: list = []
    new_rows: list = []
    est_rows: list = []
    tmax = np.asarray(thrust_max, float)
    rows = {k: [] for k in ("t", "p", "v", "q", "w", "psp", "ysp", "yc", "cmd", "qx", "sat")}
    j = -1
    k_ref = -1
    held = [np.nan] * 4
    for ns in ticks:
        o = odom[ns]
        q = np.array(_q(o.pose.pose.orientation))
        rows["t"].append(ns / 1e9)
        rows["p"].append(_v3(o.pose.pose.position))
        rows["v"].append(quat_to_rot(q) @ np.array(_v3(o.twist.twist.linear)))
        rows["q"].append(q)
        rows["w"].append(_v3(o.twist.twist.angular))
        while j + 1 < len(sps) and sps[j + 1][0] <= ns:
            j += 1
        if j >= 0:
            sp = sps[j][1].pose
            rows["psp"].append(_v3(sp.position))
            rows["ysp"].append(yaw_from_quat(np.array(_q(sp.orientation))))
        elif sps:  # before the first setpoint: hold the start position
            rows["psp"].append(rows["p"][0])
            rows["ysp"].append(0.0)
        else:  # no setpoint at all: unknown, not made up
            rows["psp"].append([np.nan] * 3)
            rows["ysp"].append(np.nan)
        u = np.array(rotor_efforts(by_stamp[ns]), float)
        rows["cmd"].append(u)
        rows["sat"].append(bool(np.any(u <= 0.0) or np.any(u >= tmax)))
        w = sat.get(ns)
        rows["qx"].append([w.wrench.force.z, *_v3(w.wrench.torque)] if w else [np.nan] * 4)
        d = dem.get(ns)
        rows["yc"].append([d.wrench.force.z, *_v3(d.wrench.torque)] if d else [np.nan] * 4)
        while k_ref + 1 < len(refs) and refs[k_ref + 1][0] <= ns:
            k_ref += 1
        if k_ref >= 0:
            r = refs[k_ref][1].pose
            rq = _q(r.orientation)
            ref_rows.append([*euler_from_quat(np.array(rq)), r.position.z])
            att_rows.append(rq)
            new_rows.append(True)
        else:
            ref_rows.append([np.nan] * 4)
            a = att.get(ns)
            if a is not None:
                held = _q(a.pose.orientation)
            att_rows.append(held)
            new_rows.append(a is not None)
        e = est.get(ns)
        est_rows.append([*_v3(e.pose.pose.position), *_q(e.pose.pose.orientation)]
                        if e is not None else [np.nan] * 7)
    if step_time is None:
        step_time = sps[1][0] / 1e9 if len(sps) > 1 else 0.0
    q = np.array(rows["q"])
    cmd = np.array(rows["cmd"])
    return Trajectory(
        variant=variant,
        t=np.array(rows["t"]),
        position=np.array(rows["p"]),
        velocity=np.array(rows["v"]),
        quaternion=q,
        angular_velocity=np.array(rows["w"]),
        yaw=np.unwrap(np.array([yaw_from_quat(x) for x in q])),
        position_sp=np.array(rows["psp"]),
        yaw_sp=np.array(rows["ysp"]),
        demand=np.array(rows["yc"]),
        thrust_cmd=cmd,
        thrust_actual=np.full_like(cmd, np.nan),
        q_x=np.array(rows["qx"]),
        saturated=np.array(rows["sat"], dtype=bool),
        thrust_max=tmax,
        step_time=step_time,
        stack="attitude_altitude" if refs else "cascade_rate",
        attitude_sp=np.array(att_rows, float).reshape(-1, 4),
        attitude_sp_new=np.array(new_rows, bool),
        reference=np.array(ref_rows, float).reshape(-1, 4) if refs else None,
        estimate_position=np.array(est_rows, float).reshape(-1, 7)[:, :3],
        estimate_quaternion=np.array(est_rows, float).reshape(-1, 7)[:, 3:],
        land_stage=land_stages(topics.get(LAND_DETECTED, []), rows["t"]),
        contact_events=contact_events(topics[SIM_CONTACT]) if SIM_CONTACT in topics else None,
    )


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def land_stages(msgs: list, t: list[float]) -> np.ndarray | None:
    """Per tick (times ``t`` [s]) ``"<stage>/<flight phase>"`` of the latest
    ``/quad/land_detected`` record stamped at or before it (the first one before the first
    record); None without records."""
    recs = sorted(((stamp_ns(m), m) for m in msgs if m.status), key=lambda x: x[0])
    if not recs:
        return None
    out, k = [], 0
    for tt in t:
        ns = round(tt * 1e9)
        while k + 1 < len(recs) and recs[k + 1][0] <= ns:
            k += 1
        st = recs[k][1].status[0]
        out.append(f"{st.message}/{_values(st).get('flight_phase', '')}")
    return np.array(out)


def contact_events(msgs: list) -> tuple:
    """The :class:`quad_sim.ground.ContactEvent` of the ``/sim/contact`` records, in time
    order (a record whose numbers do not parse is skipped)."""
    from quad_sim.ground import ContactEvent

    out = []
    for m in sorted(msgs, key=stamp_ns):
        if not m.status:
            continue
        st = m.status[0]
        v = _values(st)
        try:
            out.append(ContactEvent(stamp_ns(m) / 1e9, st.message, float(v["speed_m_s"]),
                                    float(v["tilt_deg"]), v.get("reason", "")))
        except (KeyError, ValueError):
            continue
    return tuple(out)
