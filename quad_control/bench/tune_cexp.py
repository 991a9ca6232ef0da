"""Tune C_exp, the PI rate controller of the tiltquad, to paper 001's margins (Section 7.2).

``python -m quad_control.bench.tune_cexp [--write config/rate/tiltquad_cexp.yaml]``

The true linearised loop, numerically: the simulator's own tick map (``QuadrotorDynamics``,
RK4 at the physics rate, ``n_tick`` steps per control tick with the command held: the ZOH) is
differentiated by central differences about the *plant's* trim (the simulated vehicle with its
seeded errors) in the states that act on the body rates: omega (3), rotor thrusts after the
speed lag (4), servo angles (2), structural-mode states (beta, beta') (4). The input is the
torque demand through the mixer (method ``inverse``, effectiveness ``paper001_29``: constant,
so exactly linear), the output the gyro sample, delayed by the IMU latency rounded up to
whole ticks (``z^-d``). That gives P(z), 3 x 3, at the control rate; the servo rate limit and
the asymmetric motor lag are the only nonlinearities dropped (neither acts at small signals
here).

Per axis the SISO loop ``L_i(z) = C_i(z) P_ii(z)``, ``C_i(z) = kp_i + ki_i ts / (z - 1)`` (the
registered ``pid`` rate controller with kd = 0, :class:`quad_control.blocks.PIDBlock`), is
broken at that axis with the other two open. Roll and pitch: kp, ki solve L(e^{j w_c ts}) =
-e^{j PM} exactly at the paper's crossover and phase margin (two real equations, two gains);
the gain margin is what follows. Pitch: the large rotors' 79 ms speed lag leaves no PI with
34 deg at 2.65 Hz (the plant alone is at -152 deg there); kp, ki give PM 34 deg with the PI
zero at a tenth of the crossover, which falls lower. Yaw (the paper prints only f_c = 0.28 Hz
and GM 2, which a PI at 0.28 Hz cannot reach: GM ~ 40): crossover 0.28 Hz, PM 60 deg.
``control.stability_margins`` then computes the margins of the resulting loops, printed next
to the paper's.
"""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path

import control
import numpy as np
from scipy.optimize import brentq, fsolve

from quad_control.config import load_airframe
from quad_control.mixer import MixerSpec, make_mixer
from quad_sim.dynamics import QuadrotorDynamics, State

#: paper 001, Section 7.2 / Table 1: crossover [Hz], phase margin [deg], gain margin [-]
PAPER = {"roll": (2.0, 37.0, 3.9), "pitch": (2.65, 34.0, 2.6), "yaw": (0.28, None, 2.0)}
AXES = ("roll", "pitch", "yaw")
#: the tiltquad's mixer in paper 001: the fixed table (29) about hover, clipped
PAPER001_MIXER = MixerSpec("inverse", "paper001_29")
#: the paper prints no yaw phase margin; the one chosen here [deg]
YAW_PM_DEG = 60.0


def _state(dyn: QuadrotorDynamics) -> np.ndarray:
    return np.array(dyn._s[10:13] + dyn._T + dyn._alpha + dyn._mode_x)


def _set(dyn: QuadrotorDynamics, z: np.ndarray, n_rot: int, n_srv: int) -> None:
    s = State.hover().as_vector()
    s[10:13] = z[:3]
    dyn._s = [float(x) for x in s]
    dyn._T = [float(x) for x in z[3:3 + n_rot]]
    dyn._alpha = [float(x) for x in z[3 + n_rot:3 + n_rot + n_srv]]
    dyn._mode_x = [float(x) for x in z[3 + n_rot + n_srv:]]


def linearise(airframe="tiltquad", mixer: MixerSpec = PAPER001_MIXER, rate_hz: float = 250.0,
              physics_rate_hz: float = 1000.0, imu_latency_s: float = 0.008,
              h: float = 1e-6) -> control.StateSpace:
    """P(z): torque demand [N m] -> gyro [rad/s], 3 x 3, discrete at the control tick
    (module docstring). The IMU delay is the latency rounded up to whole ticks."""
    af = load_airframe(airframe) if isinstance(airframe, str) else airframe
    mix = make_mixer(mixer, af)
    n_tick = round(physics_rate_hz / rate_hz)
    ts = 1.0 / rate_hz
    nr, ns = af.n_rotors, len(af.servos)
    u_trim = af.plant_model().hover_controls
    z0 = np.r_[np.zeros(3), u_trim[:nr], u_trim[nr:],
               np.ravel([[a, 0.0] for a in u_trim[nr:]])]
    dyn = QuadrotorDynamics(af, 1.0 / physics_rate_hz, State.hover())

    def tick(z, u):
        _set(dyn, z, nr, ns)
        dyn.set_actuator_commands(u)
        dyn.step(n_tick)
        return _state(dyn)

    n = z0.size
    A = np.zeros((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        A[:, k] = (tick(z0 + e, u_trim) - tick(z0 - e, u_trim)) / (2 * h)
    # the mixer is affine in the demand: its torque columns, by differences too
    d0 = np.r_[0.0, 0.0, af.mass * af.gravity, 0.0, 0.0, 0.0]
    Bu = np.zeros((n, 3))
    for k in range(3):
        e = np.zeros(6)
        e[3 + k] = 1e-3
        up = mix.allocate(d0 + e).controls - mix.allocate(d0).controls
        du = up / 1e-3  # d controls / d tau_k
        Bu[:, k] = (tick(z0, u_trim + h * du) - tick(z0, u_trim - h * du)) / (2 * h)
    C = np.zeros((3, n))
    C[:, :3] = np.eye(3)
    P = control.ss(A, Bu, C, np.zeros((3, 3)), ts)
    d = math.ceil(imu_latency_s / ts - 1e-9)
    return _delay(d, ts, 3) * P if d else P


def _delay(d: int, ts: float, m: int) -> control.StateSpace:
    """z^-d on m channels."""
    n = d * m
    A = np.zeros((n, n))
    B = np.zeros((n, m))
    C = np.zeros((m, n))
    for i in range(m):
        idx = [i * d + j for j in range(d)]
        B[idx[0], i] = 1.0
        for a, b in itertools.pairwise(idx):
            A[b, a] = 1.0
        C[i, idx[-1]] = 1.0
    return control.ss(A, B, C, np.zeros((m, m)), ts)


def pi(kp: float, ki: float, ts: float) -> control.StateSpace:
    """kp + ki ts / (z - 1), as a state space (a product with the 16-state plant in transfer
    function form is numerically useless)."""
    return control.ss([[1.0]], [[ki * ts]], [[1.0]], [[kp]], ts)


def _siso(P, i: int) -> control.StateSpace:
    return control.ss(P.A, P.B[:, [i]], P.C[[i], :], P.D[[i], [i]], P.dt)


def _freq(sys, w: float) -> complex:
    return complex(np.squeeze(sys(np.exp(1j * w * sys.dt))))


def margins(L, f_min_hz: float = 0.02) -> dict:
    """Crossover, phase margin, gain margin of a discrete SISO loop: ``control.stability_margins``
    on its frequency response on a dense grid from ``f_min_hz`` to Nyquist (below it the
    PI-times-integrator phase tends to -180 deg and a numerical crossing there would be taken
    for the gain margin; python-control's own default grid misses crossings of this loop)."""
    w = 2 * math.pi * np.logspace(math.log10(f_min_hz), math.log10(0.499 / L.dt), 6000)
    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(control.frd(L, w))
    return {"fc_hz": wgc / (2 * math.pi), "pm_deg": pm, "gm": gm, "fpc_hz": wpc / (2 * math.pi)}


def solve_crossover_pm(Pii, fc_hz: float, pm_deg: float) -> tuple[float, float]:
    w = 2 * math.pi * fc_hz
    ts = Pii.dt
    need = np.exp(1j * math.radians(pm_deg - 180.0)) / _freq(Pii, w)
    g = ts / (np.exp(1j * w * ts) - 1.0)
    ki = need.imag / g.imag
    kp = need.real - ki * g.real
    return float(kp), float(ki)


def solve_pm_zero(Pii, pm_deg: float, zero_ratio: float = 0.1, f_max_hz: float = 4.0):
    """kp, ki with the phase margin pm_deg and the PI zero ki / kp at zero_ratio times the
    crossover (brentq on the crossover frequency): for an axis whose plant lag leaves no PI with
    the paper's PM at the paper's crossover."""
    ts = Pii.dt

    def shape(f):
        w = 2 * math.pi * f
        return _freq(pi(1.0, zero_ratio * w, ts) * Pii, w)

    def res(f):
        return math.degrees(np.angle(shape(f))) - (pm_deg - 180.0)

    f = brentq(res, 0.05, f_max_hz, xtol=1e-12)
    kp = 1.0 / abs(shape(f))
    return float(kp), float(kp * zero_ratio * 2 * math.pi * f)


def solve_crossover_gm(Pii, fc_hz: float, gm: float, ki_over_kp: float = 2.0):
    """kp, ki with the crossover at fc_hz and the gain margin gm (fsolve on log gains)."""
    ts = Pii.dt

    def res(x):
        kp, ki = np.exp(x)
        m = margins(pi(kp, ki, ts) * Pii)
        return [math.log(m["fc_hz"] / fc_hz), math.log(m["gm"] / gm)]

    # start: |L| = 1 at fc with the given ratio
    w = 2 * math.pi * fc_hz
    k = 1.0 / abs(_freq(pi(1.0, ki_over_kp, ts) * Pii, w))
    x = fsolve(res, [math.log(k), math.log(k * ki_over_kp)], xtol=1e-10)
    kp, ki = np.exp(x)
    return float(kp), float(ki)


def tune(airframe="tiltquad", imu_latency_s: float = 0.008, rate_hz: float = 250.0) -> dict:
    """{'kp': (3,), 'ki': (3,), 'margins': {axis: dict}, 'plant': P}."""
    P = linearise(airframe, imu_latency_s=imu_latency_s, rate_hz=rate_hz)
    kp, ki, out = [], [], {}
    for i, ax in enumerate(AXES):
        Pii = _siso(P, i)
        fc, pm, _gm = PAPER[ax]
        if ax == "roll":
            p, q = solve_crossover_pm(Pii, fc, pm)
        elif ax == "pitch":  # the large rotors' 79 ms lag: no PI has 34 deg at 2.65 Hz
            p, q = solve_pm_zero(Pii, pm)
        else:  # GM 2 at 0.28 Hz is out of reach (GM ~ 40 there): crossover and PM 60 deg
            p, q = solve_crossover_pm(Pii, fc, YAW_PM_DEG)
        kp.append(p)
        ki.append(q)
        out[ax] = margins(pi(p, q, P.dt) * Pii)
    return {"kp": np.array(kp), "ki": np.array(ki), "margins": out, "plant": P}


def table(res: dict) -> str:
    rows = ["| axis | f_c [Hz] (paper) | PM [deg] (paper) | GM [-] (paper) | kp [N m s/rad] "
            "| ki [N m/rad] |", "| --- | --- | --- | --- | --- | --- |"]
    for i, ax in enumerate(AXES):
        m, (fc, pm, gm) = res["margins"][ax], PAPER[ax]
        pm_s = "-" if pm is None else f"{pm:g}"
        rows.append(f"| {ax} | {m['fc_hz']:.3f} ({fc:g}) | {m['pm_deg']:.1f} ({pm_s}) | "
                    f"{m['gm']:.2f} ({gm:g}) | {res['kp'][i]:.4f} | {res['ki'][i]:.4f} |")
    return "\n".join(rows)


def write(path: Path, res: dict, imu_latency_s: float) -> None:
    kp = ", ".join(f"{x:.5g}" for x in res["kp"])
    ki = ", ".join(f"{x:.5g}" for x in res["ki"])
    lines = ["# C_exp of the tiltquad: PI rate gains (pid, kd = 0) tuned to paper 001's margins",
             "# (Section 7.2) on the true linearised loop. GENERATED by",
             "# `python -m quad_control.bench.tune_cexp --write config/rate/tiltquad_cexp.yaml`;",
             f"# mixer {PAPER001_MIXER}, imu.latency {imu_latency_s} s, 250 Hz. Margins reached:"]
    lines += ["#   " + r for r in table(res).splitlines()]
    lines += ["rate_controller:", "  type: pid", f"  pid.kp: [{kp}]", f"  pid.ki: [{ki}]",
              "  pid.kd: [0.0, 0.0, 0.0]", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--latency", type=float, default=0.008, help="IMU latency [s]")
    ap.add_argument("--write", type=Path, default=None, help="write the gains (YAML)")
    a = ap.parse_args(argv)
    res = tune(imu_latency_s=a.latency)
    print(table(res))
    if a.write:
        write(a.write, res, a.latency)
        print(f"wrote {a.write}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
