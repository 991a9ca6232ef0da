"""``quad synth-pid``: Tyreus-Luyben (TLC) retune of paper 003's PID for an airframe, by a gain
sweep in simulation.

For each axis (roll, pitch, yaw, altitude) the loop under test runs proportional control
with a fixed rate damping, u = Kp e - Kd y_dot (Ki = 0), the other axes keep their shipped
PID. Each axis is a double integrator: under P control alone it oscillates at any gain (and,
through the motor lag and the sampling delay, the oscillation grows at every gain), so TLC's
"ultimate gain" only exists with the damping in the loop. The in-process closed loop
(quaternion rigid body, motor lag, 250 Hz sampling, the estimator, ideal sensors) is flown
from hover with a small reference step (1 deg, or 5 cm); Kp is bisected on a log scale for
the onset of a sustained oscillation (the envelope of the error stops decaying): that Kp is
the ultimate gain Ku, the period measured there Pu. The TLC rules then give
Kp = Ku / 2.2, Ti = 2.2 Pu, Td = Pu / 6.3 (Ki = Kp / Ti, Kd = Kp Td),
:func:`quad_control.attitude_altitude.tlc_pid.tlc_gains`.
The sweep's damping starts at the shipped Kd and is replaced by the TLC Kd until the two
agree within 5 % (at most ``ROUNDS`` rounds): the gains are then self-consistent (the damping
under which Ku and Pu were found is the one the tuned PID uses).

Each trial is a scenario of attitude/altitude references flown in process by the ``tlc_pid``
variant with the trial's gains (a gains file written for the trial), the same loop as every
experiment.

    quad synth-pid --airframe xpro [--axis roll ...] [--rounds N]   # prints Ku, Pu, gains
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import yaml

from quad_control.attitude_altitude.base import AXES, load_gains
from quad_control.attitude_altitude.tlc_pid import tlc_gains
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.scenario import scenario_from_dict
from quad_sim.validation import InputError

STEP_S = 0.2
DURATION_S = 8.0
ROUNDS = 4


def _trial(airframe: str, gains: dict, axis: int, kp: float, kd: float):
    g = {k: (list(v) if isinstance(v, list) else v) for k, v in gains["tlc_pid"].items()}
    g["kp"][axis], g["ki"][axis], g["kd"][axis] = kp, 0.0, kd
    att = [0.0, 0.0, 0.0]
    z = 1.0
    if axis < 3:
        att[axis] = 1.0
    else:
        z = 1.05
    sc = scenario_from_dict({"duration_s": DURATION_S, "airframe": airframe, "sensors": "ideal",
                             "initial": {"position_m": [0.0, 0.0, 1.0]},
                             "references": [{"t_s": 0.0, "altitude_m": 1.0},
                                            {"t_s": STEP_S, "attitude_deg": att,
                                             "altitude_m": z}],
                             "variants": ["tlc_pid"]}, "synth-pid")
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "gains.yaml"
        f.write_text(yaml.safe_dump({"tlc_pid": g}))
        tr = run_inprocess(sc, "tlc_pid",
                           {"attitude_altitude_controller": {"gains": str(f)}})
    y = tr.euler[:, axis] if axis < 3 else tr.position[:, 2]
    return tr.t, y - tr.reference[:, axis]


def _growth(t: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """(envelope growth per oscillation period, the period [s] from the zero crossings):
    peaks of |e| in two windows of 3 s (from 1 s, from 4 s), ratio^(Pu / 3 s)."""
    m = t > 1.0
    s = np.signbit(e[m])
    cross = t[m][1:][s[1:] != s[:-1]]
    period = 2.0 * float(np.mean(np.diff(cross))) if cross.size > 2 else math.nan
    a = np.max(np.abs(e[(t > 1.0) & (t <= 4.0)]))
    b = np.max(np.abs(e[(t > 4.0) & (t <= 7.0)]))
    if not (np.isfinite(a) and np.isfinite(b)) or b > 0.5:
        return math.inf, period
    if not math.isfinite(period):  # no oscillation at all: overdamped, stable
        return 0.0, period
    return float((b / max(a, 1e-12)) ** (period / 3.0)), period


def ultimate(airframe: str, axis: int, kd: float, *, lo: float = 0.5, hi: float = 1000.0,
             iterations: int = 10) -> tuple[float, float]:
    """(Ku, Pu [s]) of ``axis`` (0..3) under the rate damping ``kd``, by bisection of Kp."""
    gains = load_gains(airframe)
    if "tlc_pid" not in gains:
        raise InputError(f"tlc_tune: the gains of {airframe} have no tlc_pid section")
    pu = math.nan
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        ratio, period = _growth(*_trial(airframe, gains, axis, mid, kd))
        if ratio >= 1.0:  # no longer decaying: at or beyond the ultimate gain
            hi, pu = mid, period
        else:
            lo = mid
    return hi, pu


def retune(airframe: str, axes: tuple[int, ...] = (0, 1, 2, 3),
           rounds: int = ROUNDS) -> dict[str, dict[str, float]]:
    """Ku, Pu, the sweep's damping and the TLC gains of every axis (at most ``rounds``
    rounds of the damping fixed point; ``converged`` says whether it was reached)."""
    out = {}
    shipped = load_gains(airframe).get("tlc_pid", {}).get("kd", [1.0] * 4)
    for i in axes:
        kd = float(shipped[i])
        done = False
        for n in range(1, rounds + 1):  # noqa: B007 (n is reported)
            ku, pu = ultimate(airframe, i, kd)
            kp, ki, kd_new = tlc_gains(ku, pu)
            done = abs(kd_new - kd) <= 0.05 * kd
            kd_sweep, kd = kd, kd_new
            if done:
                break
        out[AXES[i]] = {"Ku": ku, "Pu": pu, "kd_sweep": kd_sweep, "rounds": n,
                        "converged": done, "kp": kp, "ki": ki, "kd": kd_new}
    return out


def print_table(res: dict) -> None:
    print(f"{'axis':9s} {'Ku':>9s} {'Pu [s]':>8s} {'Kd sweep':>9s} {'Kp':>8s} {'Ki':>8s} "
          f"{'Kd':>8s}  rounds")
    for name, r in res.items():
        print(f"{name:9s} {r['Ku']:9.3f} {r['Pu']:8.3f} {r['kd_sweep']:9.3f} {r['kp']:8.3f} "
              f"{r['ki']:8.3f} {r['kd']:8.3f}  {r['rounds']}"
              f"{'' if r['converged'] else ' (Kd not converged)'}")
    print("tlc_pid section:")
    for k in ("kp", "ki", "kd"):
        print(f"  {k}: [{', '.join(f'{r[k]:.3f}' for r in res.values())}]")


def run(args) -> int:
    axes = tuple(AXES.index(a) for a in args.axis) if args.axis else (0, 1, 2, 3)
    if not 1 <= args.rounds <= 20:
        raise InputError(f"--rounds: {args.rounds}, allowed 1 .. 20")
    print_table(retune(args.airframe, axes, args.rounds))
    return 0


def add_subcommands(sub) -> None:
    p = sub.add_parser("synth-pid", help="TLC retune of paper 003's PID (tlc_pid) for an "
                       "airframe", description=__doc__.split("\n")[0])
    p.add_argument("--airframe", default="xpro",
                   help="airframe with a gains file config/attitude_altitude/<airframe>.yaml "
                        "(default xpro)")
    p.add_argument("--axis", action="append", choices=AXES,
                   help="tune only this axis (repeatable; default: all four)")
    p.add_argument("--rounds", type=int, default=ROUNDS,
                   help=f"rounds of the damping fixed point (default {ROUNDS})")
    p.set_defaults(func=run)
