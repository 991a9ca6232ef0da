"""Identification signals from a bag (any rosbag2 bag with the documented topics).

Topics (types from common_interfaces; table in quad_control/ident/README.md):
``/ident/excitation`` (TwistStamped, twist.angular = the excitation [rad/s] body),
``/imu/data`` (Imu, angular_velocity = y), ``/control/wrench_demand`` (WrenchStamped,
wrench.torque = u = tau_c^d [N m]), ``/control/rate_setpoint`` (TwistStamped, omega^d).

Ticks are the stamps of ``/ident/excitation``; y and u are the messages with the same stamp
(nanoseconds), omega^d the newest with a stamp not after it, and r = omega^d + excitation:
the rate reference the controller used (exact in lockstep). Messages are decoded straight from
their little-endian CDR (the layout of these standard types), other encodings through the
bag's type store.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from quad_control.bag import open_bag
from quad_control.ident.frf import Signals
from quad_control.topics import IDENT_EXCITATION, IMU_DATA, RATE_SETPOINT, WRENCH_DEMAND
from quad_sim.validation import InputError

EXCITATION = IDENT_EXCITATION
IMU = IMU_DATA
DEMAND = WRENCH_DEMAND
RATE_SP = RATE_SETPOINT
TOPICS = (EXCITATION, IMU, DEMAND, RATE_SP)

#: bytes after the header to the vector used: Imu angular_velocity (after orientation and its
#: covariance), Twist angular (after linear), Wrench torque (after force)
_OFFSET = {"sensor_msgs/msg/Imu": 104, "geometry_msgs/msg/TwistStamped": 24,
           "geometry_msgs/msg/WrenchStamped": 24}
_FIELD = {"sensor_msgs/msg/Imu": lambda m: m.angular_velocity,
          "geometry_msgs/msg/TwistStamped": lambda m: m.twist.angular,
          "geometry_msgs/msg/WrenchStamped": lambda m: m.wrench.torque}
_TYPE = {EXCITATION: "geometry_msgs/msg/TwistStamped", IMU: "sensor_msgs/msg/Imu",
         DEMAND: "geometry_msgs/msg/WrenchStamped", RATE_SP: "geometry_msgs/msg/TwistStamped"}


def _decode(bag, raw: bytes, msgtype: str) -> tuple[int, tuple[float, float, float]]:
    """(stamp [ns], the vector) of one message."""
    if len(raw) >= 16 and raw[1] == 1:  # CDR little endian
        sec, nsec, n = struct.unpack_from("<iII", raw, 4)
        off = 16 + n
        off = 4 + ((off - 4 + 7) // 8) * 8 + _OFFSET[msgtype]
        return sec * 1_000_000_000 + nsec, struct.unpack_from("<3d", raw, off)
    m = bag.deserialize(raw, msgtype)
    v = _FIELD[msgtype](m)
    st = m.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec, (v.x, v.y, v.z)


def read_signals(path: str | Path) -> Signals:
    """The identification signals of one bag; InputError naming the bag, the topic and what
    is wrong (missing topic, wrong type, undecodable message, ticks without y or u)."""
    path = Path(path)
    data: dict[str, tuple[list[int], list]] = {t: ([], []) for t in TOPICS}
    with open_bag(path) as bag:
        for t in TOPICS:
            info = bag.topics.get(t)
            if info is None or info.count == 0:
                hint = (" (not an identification run: set rate_controller excitation.enabled, "
                        "e.g. config/experiments/paper001_ident.yaml)" if t == EXCITATION else "")
                raise InputError(f"{path}: no messages on {t}{hint}")
            if info.msgtype != _TYPE[t]:
                raise InputError(f"{path}: {t} has type {info.msgtype}, expected {_TYPE[t]}")
        for topic, msgtype, _ns, raw in bag.messages(list(TOPICS)):
            try:
                st, v = _decode(bag, raw, msgtype)
            except (struct.error, KeyError, InputError) as exc:
                raise InputError(f"{path}: undecodable message on {topic}: {exc}") from None
            data[topic][0].append(st)
            data[topic][1].append(v)
    arr = {t: (np.array(s, np.int64), np.array(v, float).reshape(-1, 3))
           for t, (s, v) in data.items()}
    te, e = arr[EXCITATION]
    order = np.argsort(te, kind="stable")
    te, e = te[order], e[order]

    def same_stamp(topic: str) -> np.ndarray:
        ts, v = arr[topic]
        o = np.argsort(ts, kind="stable")
        ts, v = ts[o], v[o]
        i = np.searchsorted(ts, te, side="right") - 1
        ok = (i >= 0) & (ts[np.maximum(i, 0)] == te)
        if not ok.all():
            k = int(np.argmin(ok))
            raise InputError(f"{path}: {int((~ok).sum())} ticks of {EXCITATION} have no {topic} "
                             f"message with the same stamp (first at t = {te[k] / 1e9:.6f} s)")
        return v[i]

    y, u = same_stamp(IMU), same_stamp(DEMAND)
    ts, w = arr[RATE_SP]
    o = np.argsort(ts, kind="stable")
    ts, w = ts[o], w[o]
    i = np.searchsorted(ts, te, side="right") - 1
    if np.any(i < 0):
        raise InputError(f"{path}: {RATE_SP} starts after the first excitation tick "
                         f"(t = {te[0] / 1e9:.6f} s)")
    r = w[i] + e
    return Signals(te / 1e9, y, u, r, e, source=path.name or str(path))
