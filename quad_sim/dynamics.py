"""6-DOF rigid-body dynamics on unit quaternions with first-order motor lag.

Model (paper 000 (1)-(2), world ENU with e3 up, body FLU):

    p' = v
    m v' = -m g e3 + R(q) f_B + f_e            f_B = sum_i T_i a_i            (body force)
    q' = 1/2 q (x) (omega, 0)                  (quaternion (x, y, z, w), body -> world)
    J omega' = -omega x J omega + tau_B + tau_e tau_B = sum_i p_i x T_i a_i - spin_i sigma_i T_i a_i

``f_e`` is expressed in the world frame, ``tau_e`` in the body frame (both SI).

Motors: each rotor thrust follows its command (clipped to [0, T_max]) through a first-order lag
with time constant ``tau_up`` when rising and ``tau_down`` when falling. Under a zero-order-hold
command the lag has the closed form T(t) = c + (T0 - c) exp(-t / tau), used exactly inside the RK4
stages, so thrusts never leave [0, T_max] whatever is commanded.

Tilt servos (airframes whose rotors sit on servos, :class:`~quad_sim.airframe.TiltServo`):
each angle follows its command through a first-order lag (``time_constant``) whose change over
an interval h is limited to ``rate_max h``, solved in the same closed form as the motors; the
rotor's thrust axis, hence the wrench matrix B(alpha), is evaluated at the angle of each RK4
stage. Without servos B is constant and nothing else changes.

Plant realism (each off unless the airframe file asks for it; the x500 uses none):

* rotor-speed lag (``motor_lag: speed``): the rotor *speed* follows the speed of the commanded
  thrust, w_c = sqrt(T_c / k_f), through the first-order lag, and T = k_f w^2; in closed form
  sqrt(T(t)) = sqrt(c) + (sqrt(T0) - sqrt(c)) exp(-t / tau) (k_f cancels). About a hover
  thrust the small-signal thrust lag has the same time constant; large steps are not
  exponential in T;
* structural mode of a tilt servo (``tilt.mode_hz``, ``tilt.mode_damping``): the rotor's thrust
  axis sits at beta, beta'' = w_n^2 (alpha - beta) - 2 zeta w_n beta', alpha the servo output;
  (beta, beta') are integrated by the same RK4 (alpha at the stage times in closed form) and
  B is evaluated at each stage's beta; :attr:`QuadrotorDynamics.rotor_tilts` gives beta;
* inexact input decoupling (``plant_errors``): the dynamics fly
  :meth:`Airframe.plant_model`, the nominal airframe with seeded rotor misalignments, position
  and sigma errors and a CG offset, while the controllers and the mixer use the nominal one.

Ground (optional, :mod:`quad_sim.ground`): with ``ground`` given, the contact wrench of the
landing-gear feet (force world, torque body) enters every RK4 stage of the steps in which a
foot can touch, and the accelerometer's specific force includes it (a vehicle at rest on the
ground measures +g up). Without a ground nothing of this runs.

Integration: classic RK4 at a fixed step (1 ms by default) with the quaternion renormalised
after each step. The hot path uses plain floats (3-vectors in numpy cost more than they save).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_sim.airframe import Airframe
from quad_sim.ground import GroundContact, GroundParams
from quad_sim.validation import InputError, check_range, check_vector


@dataclass
class State:
    """Rigid-body state. Units: m, m/s, quaternion (x, y, z, w), rad/s (body)."""

    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray

    def as_vector(self) -> np.ndarray:
        return np.concatenate([self.position, self.velocity, self.quaternion,
                               self.angular_velocity])

    @classmethod
    def from_vector(cls, s: np.ndarray) -> State:
        s = np.asarray(s, dtype=float)
        return cls(s[0:3].copy(), s[3:6].copy(), s[6:10].copy(), s[10:13].copy())

    @classmethod
    def hover(cls, position=(0.0, 0.0, 0.0), yaw: float = 0.0) -> State:
        return cls(np.asarray(position, float), np.zeros(3),
                   np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]), np.zeros(3))


class QuadrotorDynamics:
    """Rigid body plus motors of one airframe, advanced by :meth:`step`.

    Parameters
    ----------
    airframe : Airframe
        Mass, inertia and rotor geometry.
    dt : float
        Integration step [s] (default 1 ms = 1 kHz).
    state : State, optional
        Initial state; default hover at the origin.
    motor_thrusts : array, optional
        Initial rotor thrusts [N]; default the hover thrusts.
    ground : GroundParams, optional
        A ground plane (:mod:`quad_sim.ground`) touched at ``airframe.feet``; default none.
    """

    def __init__(self, airframe: Airframe, dt: float = 1e-3, state: State | None = None,
                 motor_thrusts: np.ndarray | None = None,
                 ground: GroundParams | None = None) -> None:
        self.airframe = airframe
        self.dt = check_range("dynamics.dt", dt, 0.0, 0.05, lo_open=True)
        self.time = 0.0
        self.steps = 0
        st = state if state is not None else State.hover()
        self._s = [float(x) for x in st.as_vector()]
        T0 = airframe.hover_thrusts if motor_thrusts is None else np.asarray(motor_thrusts, float)
        self._T = [float(x) for x in np.clip(T0, 0.0, airframe.thrust_max)]
        self._Tmax = [float(x) for x in airframe.thrust_max]
        self._tau_up = [r.tau_up for r in airframe.rotors]
        self._tau_dn = [r.tau_down for r in airframe.rotors]
        #: the simulated vehicle (the nominal airframe unless it has plant_errors)
        self.plant = airframe.plant_model()
        self._B = [[float(x) for x in row] for row in self.plant.wrench_matrix]
        J = airframe.inertia
        self._J = [[float(x) for x in row] for row in J]
        self._Jinv = [[float(x) for x in row] for row in np.linalg.inv(J)]
        self._m = airframe.mass
        self._g = airframe.gravity
        self._cmd = list(self._T)
        self._fe = [0.0, 0.0, 0.0]
        self._te = [0.0, 0.0, 0.0]
        self._servos = [airframe.rotors[i].tilt for i in airframe.servos]
        self._alpha = [0.0] * len(self._servos)  # servo angles [rad]
        self._alpha_cmd = [0.0] * len(self._servos)
        self._speed_lag = [r.motor_lag == "speed" for r in airframe.rotors]
        self._any_speed_lag = any(self._speed_lag)
        # structural modes: (servo index, w_n, zeta); state beta, beta' per mode
        self._modes = [(j, 2.0 * math.pi * sv.mode_hz, sv.mode_damping)
                       for j, sv in enumerate(self._servos) if sv.mode_hz is not None]
        self._mode_x = [0.0] * (2 * len(self._modes))
        #: per rotor, the six wrench-matrix entries of its column (the fixed-geometry hot path)
        self._Bcols = [tuple(row[i] for row in self._B) for i in range(airframe.n_rotors)]
        self._lag_exp: dict[float, list[tuple[float, float]]] = {}  # h -> [(e_up, e_down)]
        self._wrench_memo: tuple = (None, ())  # (thrust list, its body wrench), one step back
        #: the ground contact (None: no ground); :attr:`GroundContact.events` its events
        self.ground = None if ground is None else GroundContact(
            ground, self.plant.feet, airframe.mass, airframe.gravity, airframe.inertia, self.dt)
        self._contact: GroundContact | None = None  # set during a step in which a foot may touch
        if self.ground is not None:  # a vehicle that starts on its feet has not touched down
            self.ground.after_step(0.0, self._s, self._s)
            self.ground.events.clear()

    # ----------------------------------------------------------------- inputs
    def set_motor_commands(self, thrusts) -> None:
        """Set the rotor thrust commands [N] (held until the next call); clipped to [0, T_max]."""
        cmd = check_vector("motor_commands", thrusts, self.airframe.n_rotors)
        self._cmd = [min(max(c, 0.0), tm) for c, tm in zip(cmd.tolist(), self._Tmax, strict=True)]

    def set_actuator_commands(self, u) -> None:
        """Set the whole control vector u (rotor thrusts [N], then servo angles [rad]); each
        entry clipped to its bounds (:attr:`Airframe.control_lower` / ``control_upper``)."""
        af = self.airframe
        cmd = check_vector("actuator_commands", u, af.n_controls)
        # every entry is finite now: the rotor part needs no second check_vector
        self._cmd = [min(max(c, 0.0), tm)
                     for c, tm in zip(cmd[:af.n_rotors].tolist(), self._Tmax, strict=True)]
        self._alpha_cmd = [min(max(c, sv.angle_min), sv.angle_max)
                           for c, sv in zip(cmd[af.n_rotors:].tolist(), self._servos, strict=True)]

    @property
    def actuator_state(self) -> np.ndarray:
        """x_a: rotor thrusts after the lag [N], then servo angles [rad] (the servo outputs)."""
        return np.array(self._T + self._alpha)

    @property
    def rotor_tilts(self) -> np.ndarray:
        """Angles [rad] of the servo rotors' thrust axes: the servo angles, plus the deflection
        of a structural mode where the servo has one."""
        return np.array(self._tilts(self._alpha, self._mode_x))

    def applied_wrench(self) -> np.ndarray:
        """The body wrench (6,) [N, N m] the rotors apply now (the plant's geometry)."""
        x = np.array(self._T + self._tilts(self._alpha, self._mode_x))
        return self.plant.wrench(x)

    def _tilts(self, alpha: list[float], mx: list[float]) -> list[float]:
        if not self._modes:
            return alpha
        out = list(alpha)
        for k, (j, _w, _z) in enumerate(self._modes):
            out[j] = mx[2 * k]
        return out

    def set_disturbance(self, force_world=(0.0, 0.0, 0.0), torque_body=(0.0, 0.0, 0.0)) -> None:
        """External wrench: force [N] in world ENU, torque [N m] in body FLU."""
        self._fe = check_vector("disturbance.force", force_world, 3, -1e4, 1e4).tolist()
        self._te = check_vector("disturbance.torque", torque_body, 3, -1e4, 1e4).tolist()

    # ----------------------------------------------------------------- outputs
    @property
    def state(self) -> State:
        s = self._s
        return State(np.array(s[0:3]), np.array(s[3:6]), np.array(s[6:10]), np.array(s[10:13]))

    @property
    def motor_thrusts(self) -> np.ndarray:
        """Actual rotor thrusts [N] (after the motor lag)."""
        return np.array(self._T)

    @property
    def motor_commands(self) -> np.ndarray:
        """Clipped rotor thrust commands [N] currently held."""
        return np.array(self._cmd)

    def linear_acceleration_body(self) -> np.ndarray:
        """Specific force [m/s^2] in body axes (what an accelerometer measures, no noise)."""
        T = self._T
        if self._wrench_memo[0] is T:  # the force of the last step's end thrusts: the same sums
            f = self._wrench_memo[1][:3]
        else:
            B = self._B if not self._servos else self._B_at(self._tilts(self._alpha,
                                                                         self._mode_x))
            f = [sum([b * t for b, t in zip(B[r], T, strict=True)]) for r in range(3)]
        m = self._m
        # external force rotated into body axes
        R = _rot(self._s[6:10])
        fe = self._fe
        g = self.ground
        if g is not None and g.near(self._s[2]):  # and the contact force
            c = g.wrench(self._s)
            fe = [fe[0] + c[0], fe[1] + c[1], fe[2] + c[2]]
        feb = [R[0][k] * fe[0] + R[1][k] * fe[1] + R[2][k] * fe[2] for k in range(3)]
        return np.array([(f[k] + feb[k]) / m for k in range(3)])

    # ----------------------------------------------------------------- integration
    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps of ``dt`` with the held commands and disturbance."""
        fixed = not (self._servos or self._modes or self._any_speed_lag)
        g = self.ground
        for _ in range(n):
            if g is not None:
                before = self._s
                self._contact = g if g.near(before[2]) else None
                if self._contact is not None:
                    self._rk4()
                elif fixed:
                    self._rk4_fixed()
                else:
                    self._rk4()
                self._contact = None
                g.after_step(self.time, self._s, before)
            elif fixed:
                self._rk4_fixed()
            else:
                self._rk4()

    def _lag_factors(self, h: float) -> list[tuple[float, float]]:
        """Per rotor (exp(-h / tau_up), exp(-h / tau_down)) for an interval h [s], cached (the
        same values the lag formula computes each time)."""
        f = self._lag_exp.get(h)
        if f is None:
            f = self._lag_exp[h] = [(math.exp(-h / tu), math.exp(-h / td))
                                    for tu, td in zip(self._tau_up, self._tau_dn, strict=True)]
        return f

    def _thrusts_at(self, h: float) -> list[float]:
        if self._any_speed_lag:
            return self._thrusts_speed_at(h)
        return [c + (T0 - c) * (eu if c > T0 else ed) for T0, c, (eu, ed)
                in zip(self._T, self._cmd, self._lag_factors(h), strict=True)]

    def _thrusts_speed_at(self, h: float) -> list[float]:
        out = []
        for T0, c, tu, td, sp in zip(self._T, self._cmd, self._tau_up, self._tau_dn,
                                     self._speed_lag, strict=True):
            tau = tu if c > T0 else td
            e = math.exp(-h / tau)
            if sp and c == T0:  # at rest (sqrt(c)^2 may differ from c by an ulp)
                out.append(T0)
            elif sp:  # the speed lags: sqrt(T) is exponential
                r = math.sqrt(c) + (math.sqrt(T0) - math.sqrt(c)) * e
                out.append(r * r)
            else:
                out.append(c + (T0 - c) * e)
        return out

    def _servo_at(self, h: float) -> list[float]:
        out = []
        for a0, c, sv in zip(self._alpha, self._alpha_cmd, self._servos, strict=True):
            d = (c - a0) * (1.0 - math.exp(-h / sv.time_constant))
            lim = sv.rate_max * h
            out.append(a0 + min(max(d, -lim), lim))
        return out

    def _B_at(self, alpha: list[float]) -> list[list[float]]:
        return [[float(x) for x in row] for row in self.plant.wrench_matrix_at(alpha)]

    def _rk4(self) -> None:
        dt = self.dt
        s = self._s
        T0 = self._T
        Th = self._thrusts_at(0.5 * dt)
        T1 = self._thrusts_at(dt)
        if self._modes:
            self._rk4_modes(T0, Th, T1)
            return
        if self._servos:
            a1 = self._servo_at(dt)
            B0, Bh, B1 = (self._B_at(self._alpha), self._B_at(self._servo_at(0.5 * dt)),
                          self._B_at(a1))
            self._alpha = a1
        else:
            B0 = Bh = B1 = self._B
        k1 = self._deriv(s, T0, B0)
        s2 = [a + 0.5 * dt * b for a, b in zip(s, k1, strict=True)]
        k2 = self._deriv(s2, Th, Bh)
        s3 = [a + 0.5 * dt * b for a, b in zip(s, k2, strict=True)]
        k3 = self._deriv(s3, Th, Bh)
        s4 = [a + dt * b for a, b in zip(s, k3, strict=True)]
        k4 = self._deriv(s4, T1, B1)
        c = dt / 6.0
        new = [a + c * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
               for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)]
        self._finish(new, T1)

    def _rk4_fixed(self) -> None:
        """:meth:`_rk4` for fixed rotors with the thrust lag (no servos, modes, speed lag): the
        same operations in the same order, with the wrench matrix taken by columns. The body
        wrench of a thrust vector is computed once per vector: the half-step thrusts serve
        stages 2 and 3, and the end thrusts of a step are the start thrusts of the next."""
        dt = self.dt
        h = 0.5 * dt
        s = self._s
        d = self._deriv_fixed
        T0 = self._T
        Th = self._thrusts_at(h)
        T1 = self._thrusts_at(dt)
        w0 = self._wrench_memo[1] if self._wrench_memo[0] is T0 else self._wrench_fixed(T0)
        wh = self._wrench_fixed(Th)
        w1 = self._wrench_fixed(T1)
        px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz = s
        # stage 1 (k1 at s), then s2 = s + h k1 and so on: a + h * b entry by entry; the first
        # three entries of each k are the stage's velocity (the position derivative)
        k1 = d(vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, w0)
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12 = k1
        k2 = d(vx + h * a3, vy + h * a4, vz + h * a5, qx + h * a6, qy + h * a7, qz + h * a8,
               qw + h * a9, wx + h * a10, wy + h * a11, wz + h * a12, wh)
        b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12 = k2
        k3 = d(vx + h * b3, vy + h * b4, vz + h * b5, qx + h * b6, qy + h * b7, qz + h * b8,
               qw + h * b9, wx + h * b10, wy + h * b11, wz + h * b12, wh)
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12 = k3
        e0, e1, e2, e3, e4, e5, e6, e7, e8, e9, e10, e11, e12 = d(
            vx + dt * c3, vy + dt * c4, vz + dt * c5, qx + dt * c6, qy + dt * c7,
            qz + dt * c8, qw + dt * c9, wx + dt * c10, wy + dt * c11, wz + dt * c12, w1)
        c = dt / 6.0
        self._finish([
            px + c * (a0 + 2.0 * b0 + 2.0 * c0 + e0), py + c * (a1 + 2.0 * b1 + 2.0 * c1 + e1),
            pz + c * (a2 + 2.0 * b2 + 2.0 * c2 + e2), vx + c * (a3 + 2.0 * b3 + 2.0 * c3 + e3),
            vy + c * (a4 + 2.0 * b4 + 2.0 * c4 + e4), vz + c * (a5 + 2.0 * b5 + 2.0 * c5 + e5),
            qx + c * (a6 + 2.0 * b6 + 2.0 * c6 + e6), qy + c * (a7 + 2.0 * b7 + 2.0 * c7 + e7),
            qz + c * (a8 + 2.0 * b8 + 2.0 * c8 + e8), qw + c * (a9 + 2.0 * b9 + 2.0 * c9 + e9),
            wx + c * (a10 + 2.0 * b10 + 2.0 * c10 + e10),
            wy + c * (a11 + 2.0 * b11 + 2.0 * c11 + e11),
            wz + c * (a12 + 2.0 * b12 + 2.0 * c12 + e12)], T1)
        self._wrench_memo = (T1, w1)

    def _wrench_fixed(self, T: list[float]) -> tuple[float, ...]:
        """Body wrench (f, tau) [N, N m] of the rotor thrusts T [N]: B T summed rotor by rotor
        (the order of :meth:`_deriv`)."""
        fbx = fby = fbz = tbx = tby = tbz = 0.0
        for Ti, (b0, b1, b2, b3, b4, b5) in zip(T, self._Bcols, strict=True):
            fbx += b0 * Ti
            fby += b1 * Ti
            fbz += b2 * Ti
            tbx += b3 * Ti
            tby += b4 * Ti
            tbz += b5 * Ti
        return fbx, fby, fbz, tbx, tby, tbz

    def _deriv_fixed(self, vx: float, vy: float, vz: float, qx: float, qy: float, qz: float,
                     qw: float, wx: float, wy: float, wz: float,
                     wrench: tuple[float, ...]) -> tuple[float, ...]:
        """:meth:`_deriv` at the state (v, q, omega) (the position does not enter) given the
        body wrench of the thrusts (:meth:`_wrench_fixed`)."""
        fbx, fby, fbz, tbx, tby, tbz = wrench
        # R(q) f_B
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz = qx * qy, qx * qz, qy * qz
        wxq, wyq, wzq = qw * qx, qw * qy, qw * qz
        fwx = (1 - 2 * (yy + zz)) * fbx + 2 * (xy - wzq) * fby + 2 * (xz + wyq) * fbz
        fwy = 2 * (xy + wzq) * fbx + (1 - 2 * (xx + zz)) * fby + 2 * (yz - wxq) * fbz
        fwz = 2 * (xz - wyq) * fbx + 2 * (yz + wxq) * fby + (1 - 2 * (xx + yy)) * fbz
        m = self._m
        fe = self._fe
        # Euler's equation
        (J00, J01, J02), (J10, J11, J12), (J20, J21, J22) = self._J
        Jwx = J00 * wx + J01 * wy + J02 * wz
        Jwy = J10 * wx + J11 * wy + J12 * wz
        Jwz = J20 * wx + J21 * wy + J22 * wz
        te = self._te
        rx = tbx + te[0] - (wy * Jwz - wz * Jwy)
        ry = tby + te[1] - (wz * Jwx - wx * Jwz)
        rz = tbz + te[2] - (wx * Jwy - wy * Jwx)
        (I00, I01, I02), (I10, I11, I12), (I20, I21, I22) = self._Jinv
        return (
            vx, vy, vz,
            (fwx + fe[0]) / m, (fwy + fe[1]) / m, (fwz + fe[2]) / m - self._g,
            # quaternion kinematics q' = 1/2 q (x) (w, 0)
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy + qz * wx - qx * wz),
            0.5 * (qw * wz + qx * wy - qy * wx),
            -0.5 * (qx * wx + qy * wy + qz * wz),
            I00 * rx + I01 * ry + I02 * rz,
            I10 * rx + I11 * ry + I12 * rz,
            I20 * rx + I21 * ry + I22 * rz,
        )

    def _mode_deriv(self, mx: list[float], alpha: list[float]) -> list[float]:
        out = []
        for k, (j, w, z) in enumerate(self._modes):
            b, bd = mx[2 * k], mx[2 * k + 1]
            out += [bd, w * w * (alpha[j] - b) - 2.0 * z * w * bd]
        return out

    def _rk4_modes(self, T0: list[float], Th: list[float], T1: list[float]) -> None:
        """RK4 with the structural-mode states (beta, beta') appended to the rigid body's."""
        dt = self.dt
        s, m0 = self._s, self._mode_x
        a0, ah, a1 = self._alpha, self._servo_at(0.5 * dt), self._servo_at(dt)
        k1 = self._deriv(s, T0, self._B_at(self._tilts(a0, m0)))
        l1 = self._mode_deriv(m0, a0)
        s2 = [a + 0.5 * dt * b for a, b in zip(s, k1, strict=True)]
        m2 = [a + 0.5 * dt * b for a, b in zip(m0, l1, strict=True)]
        k2 = self._deriv(s2, Th, self._B_at(self._tilts(ah, m2)))
        l2 = self._mode_deriv(m2, ah)
        s3 = [a + 0.5 * dt * b for a, b in zip(s, k2, strict=True)]
        m3 = [a + 0.5 * dt * b for a, b in zip(m0, l2, strict=True)]
        k3 = self._deriv(s3, Th, self._B_at(self._tilts(ah, m3)))
        l3 = self._mode_deriv(m3, ah)
        s4 = [a + dt * b for a, b in zip(s, k3, strict=True)]
        m4 = [a + dt * b for a, b in zip(m0, l3, strict=True)]
        k4 = self._deriv(s4, T1, self._B_at(self._tilts(a1, m4)))
        l4 = self._mode_deriv(m4, a1)
        c = dt / 6.0
        self._mode_x = [a + c * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                        for a, b1, b2, b3, b4 in zip(m0, l1, l2, l3, l4, strict=True)]
        self._alpha = a1
        self._finish([a + c * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)], T1)

    def _finish(self, new: list[float], T1: list[float]) -> None:
        """Renormalise the quaternion, store the step and advance the clock."""
        dt = self.dt
        qx, qy, qz, qw = new[6:10]
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if not math.isfinite(n) or n == 0.0:
            raise FloatingPointError("dynamics: state became non-finite")
        if qw < 0.0:  # keep the hemisphere w >= 0 (same rotation, continuous output)
            n = -n
        new[6] = qx / n
        new[7] = qy / n
        new[8] = qz / n
        new[9] = qw / n
        self._s = new
        self._T = T1
        self.steps += 1
        self.time = self.steps * dt

    def _deriv(self, s: list[float], T: list[float], B: list[list[float]]) -> list[float]:
        n = len(T)
        fbx = fby = fbz = tbx = tby = tbz = 0.0
        for i in range(n):
            Ti = T[i]
            fbx += B[0][i] * Ti
            fby += B[1][i] * Ti
            fbz += B[2][i] * Ti
            tbx += B[3][i] * Ti
            tby += B[4][i] * Ti
            tbz += B[5][i] * Ti
        qx, qy, qz, qw = s[6], s[7], s[8], s[9]
        wx, wy, wz = s[10], s[11], s[12]
        # R(q) f_B
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz = qx * qy, qx * qz, qy * qz
        wxq, wyq, wzq = qw * qx, qw * qy, qw * qz
        fwx = (1 - 2 * (yy + zz)) * fbx + 2 * (xy - wzq) * fby + 2 * (xz + wyq) * fbz
        fwy = 2 * (xy + wzq) * fbx + (1 - 2 * (xx + zz)) * fby + 2 * (yz - wxq) * fbz
        fwz = 2 * (xz - wyq) * fbx + 2 * (yz + wxq) * fby + (1 - 2 * (xx + yy)) * fbz
        m = self._m
        fe = self._fe
        ax = (fwx + fe[0]) / m
        ay = (fwy + fe[1]) / m
        az = (fwz + fe[2]) / m - self._g
        # quaternion kinematics q' = 1/2 q (x) (w, 0)
        dqx = 0.5 * (qw * wx + qy * wz - qz * wy)
        dqy = 0.5 * (qw * wy + qz * wx - qx * wz)
        dqz = 0.5 * (qw * wz + qx * wy - qy * wx)
        dqw = -0.5 * (qx * wx + qy * wy + qz * wz)
        # Euler's equation
        J = self._J
        Jwx = J[0][0] * wx + J[0][1] * wy + J[0][2] * wz
        Jwy = J[1][0] * wx + J[1][1] * wy + J[1][2] * wz
        Jwz = J[2][0] * wx + J[2][1] * wy + J[2][2] * wz
        te = self._te
        rx = tbx + te[0] - (wy * Jwz - wz * Jwy)
        ry = tby + te[1] - (wz * Jwx - wx * Jwz)
        rz = tbz + te[2] - (wx * Jwy - wy * Jwx)
        if self._contact is not None:  # the feet on the ground: force world, torque body
            cfx, cfy, cfz, ctx, cty, ctz = self._contact.wrench(s)
            ax += cfx / m
            ay += cfy / m
            az += cfz / m
            rx += ctx
            ry += cty
            rz += ctz
        Ji = self._Jinv
        return [
            s[3], s[4], s[5],
            ax, ay, az,
            dqx, dqy, dqz, dqw,
            Ji[0][0] * rx + Ji[0][1] * ry + Ji[0][2] * rz,
            Ji[1][0] * rx + Ji[1][1] * ry + Ji[1][2] * rz,
            Ji[2][0] * rx + Ji[2][1] * ry + Ji[2][2] * rz,
        ]


def _rot(q: list[float]) -> list[list[float]]:
    x, y, z, w = q
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


__all__ = ["InputError", "QuadrotorDynamics", "State"]
