"""Airframes as data: rigid-body and rotor geometry, and the effectiveness computed from it.

An airframe file (``config/airframes/*.yaml``) lists the mass, the inertia and, per rotor,
its position and thrust axis in the body frame (FLU), its spin direction, its tilt servo if
any, torque-to-thrust ratio sigma, thrust bound T_max and motor time constants. Nothing derived
(the effectiveness matrix, the hover thrust) is ever typed in: it is computed here.

Rotor torque model: rotor i with thrust T_i >= 0 along the unit axis a_i, placed at p_i,
spinning with angular velocity of sign ``spin_i`` along a_i (+1: counter-clockwise seen from
the tip of a_i), applies to the body

    force   f_i   = T_i a_i
    torque  tau_i = p_i x (T_i a_i) - spin_i sigma_i T_i a_i   (drag reaction opposes the spin)

The full wrench matrix ``B`` (6 x n, rows f_x, f_y, f_z, tau_x, tau_y, tau_z in body axes) maps
rotor thrusts to the body wrench. The control effectiveness ``X`` of paper 000 (3) keeps the rows
(f_z, tau_x, tau_y, tau_z): for a flat X quad with rotors at beta_i = pi/4 + (i-1) pi/2 and
spins (-1, +1, -1, +1) it is exactly the printed matrix.

Actuators. The control vector ``u`` has one entry per actuator: first every rotor's thrust
command [N] in [0, T_max], then every tilt servo's angle command [rad] in its limits. A rotor
may sit on a servo (:class:`TiltServo`) that turns its thrust axis about the servo axis ``e``
by the angle alpha: a_i(alpha) = Rot(e, alpha) a_i (Rodrigues). Then the wrench depends on the
actuator state x_a = (T, alpha) and is no longer linear in u; :meth:`Airframe.wrench_matrix_at`
gives B(alpha) (6 x n_rotors, wrench = B(alpha) T) and :meth:`Airframe.effectiveness_at` its
Jacobian with respect to u at x_a (6 x n_controls: the columns of the servos are
T_i d b_i / d alpha), which is what an allocator linearises about. For an airframe without
servos the Jacobian is the constant B. The axes the vehicle controls are
:attr:`Airframe.controlled_axes` (paper 000: f_z, tau_x, tau_y, tau_z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from quad_sim.validation import (
    InputError,
    check_keys,
    check_positive,
    check_range,
    check_vector,
)

_ROTOR_KEYS = (
    "position_m",
    "axis",
    "spin",
    "sigma_m",
    "thrust_max_n",
    "tau_up_s",
    "tau_down_s",
    "tilt",
    "motor_lag",
    "thrust_factor_n_s2",
)
_TILT_KEYS = ("axis", "angle_min_deg", "angle_max_deg", "time_constant_s", "rate_max_deg_s")
_TILT_OPTIONAL = ("mode_hz", "mode_damping")
_PLANT_KEYS = ("seed", "axis_misalignment_deg", "position_error_m", "sigma_error_rel",
               "cg_offset_m")
_AIRFRAME_KEYS = ("name", "description", "mass_kg", "inertia_kg_m2", "gravity_m_s2", "rotors",
                  "controlled_axes", "plant_errors", "landing_gear_m")
#: rotor motor models: ``thrust`` (first-order lag on the thrust) or ``speed`` (first-order lag
#: on the rotor speed w, thrust k_f w^2)
MOTOR_LAGS = ("thrust", "speed")
#: Wrench axes by name, in the order of the rows of :attr:`Airframe.wrench_matrix`.
AXES = ("fx", "fy", "fz", "tx", "ty", "tz")


def rotate_about(axis: np.ndarray, angle: float, v: np.ndarray) -> np.ndarray:
    """v turned by ``angle`` [rad] about the unit ``axis`` (Rodrigues' formula)."""
    c, s_ = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s_ + axis * float(axis @ v) * (1.0 - c)


@dataclass(frozen=True)
class TiltServo:
    """A servo that tilts its rotor's thrust axis about ``axis`` (unit, body FLU).

    Dynamics: first-order lag with ``time_constant`` [s] towards the commanded angle, its rate
    limited to ``rate_max`` [rad/s]; angles limited to [``angle_min``, ``angle_max``] [rad].
    Optional structural mode (``mode_hz`` not None): the rotor's thrust axis does not follow
    the servo output alpha rigidly but through a lightly damped second-order mode,
    beta'' = w_n^2 (alpha - beta) - 2 zeta w_n beta' (w_n = 2 pi ``mode_hz``, zeta =
    ``mode_damping``): the torsional compliance of the gear train, horn and bracket carrying the
    rotor group. The wrench is evaluated at beta (:mod:`quad_sim.dynamics`).
    """

    axis: np.ndarray
    angle_min: float
    angle_max: float
    time_constant: float
    rate_max: float
    mode_hz: float | None = None
    mode_damping: float = 0.0


@dataclass(frozen=True)
class Rotor:
    """One rotor. Positions in metres (body FLU), thrusts in newtons, times in seconds."""

    position: np.ndarray
    axis: np.ndarray
    spin: int
    thrust_max: float
    sigma: float
    tau_up: float
    tau_down: float
    tilt: TiltServo | None = None
    #: ``thrust``: the thrust follows its command through a first-order lag (tau_up / tau_down);
    #: ``speed``: the rotor speed w does (tau_up / tau_down are then speed time constants) and
    #: the thrust is k_f w^2, so that sqrt(T) is what lags
    motor_lag: str = "thrust"
    #: k_f [N/(rad/s)^2] (T = k_f w^2), optional; only to convert thrusts to rotor speeds
    thrust_factor: float | None = None

    def speed_of(self, thrust) -> np.ndarray:
        """Rotor speed [rad/s] of a thrust [N] (needs ``thrust_factor_n_s2``)."""
        if self.thrust_factor is None:
            raise InputError("rotor: speed_of needs thrust_factor_n_s2 in the airframe file")
        return np.sqrt(np.maximum(np.asarray(thrust, float), 0.0) / self.thrust_factor)

    def axis_at(self, angle: float) -> np.ndarray:
        """Thrust axis (unit, body) at the servo angle [rad] (the fixed axis without servo)."""
        return self.axis if self.tilt is None else rotate_about(self.tilt.axis, angle, self.axis)

    def wrench_column(self, angle: float = 0.0) -> np.ndarray:
        """Body wrench (6,) per newton of thrust at the servo angle [rad]."""
        a = self.axis_at(angle)
        return np.concatenate([a, np.cross(self.position, a) - self.spin * self.sigma * a])


@dataclass(frozen=True)
class PlantErrors:
    """Inexact input decoupling: how the *simulated* vehicle differs from its nominal airframe
    (what the controllers and the mixer assume). Drawn once from ``numpy PCG64(seed)``: for each
    rotor, in rotor order, 7 standard normals n (3 axis, 3 position, 1 sigma), whatever the
    sizes, so a seed gives the same vehicle on every machine.

    axis_misalignment_deg : std [deg] of each component of a small rotation (rotation vector)
        applied to the rotor's thrust axis (and to its tilt axis: the whole group is mounted
        crooked).
    position_error_m : std [m] of each component of the rotor position error.
    sigma_error_rel : relative std of the torque-to-thrust ratio sigma (propeller scatter).
    cg_offset_m : offset of the true centre of gravity from the nominal [m] (body FLU): every
        rotor position, relative to the true CG, moves by -cg_offset_m.
    """

    seed: int = 0
    axis_misalignment_deg: float = 0.0
    position_error_m: float = 0.0
    sigma_error_rel: float = 0.0
    cg_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def apply(self, rotors: tuple[Rotor, ...]) -> tuple[Rotor, ...]:
        """The perturbed rotors."""
        from dataclasses import replace

        rng = np.random.Generator(np.random.PCG64(self.seed))
        cg = np.asarray(self.cg_offset_m, float)
        out = []
        for r in rotors:
            n = rng.standard_normal(7)
            rv = math.radians(self.axis_misalignment_deg) * n[0:3]
            ang = float(np.linalg.norm(rv))

            def turn(v, rv=rv, ang=ang):
                if ang == 0.0:
                    return v
                w = rotate_about(rv / ang, ang, v)
                return w / np.linalg.norm(w)

            tilt = r.tilt if r.tilt is None else replace(r.tilt, axis=turn(r.tilt.axis))
            out.append(replace(r, axis=turn(r.axis), tilt=tilt,
                               position=r.position + self.position_error_m * n[3:6] - cg,
                               sigma=max(0.0, r.sigma * (1.0 + self.sigma_error_rel * n[6]))))
        return tuple(out)


@dataclass(frozen=True)
class Airframe:
    """Rigid body plus rotors. Build with :func:`load_airframe` or :meth:`from_dict`."""

    name: str
    mass: float
    inertia: np.ndarray
    rotors: tuple[Rotor, ...]
    gravity: float = 9.81
    controlled_axes: tuple[int, ...] = (2, 3, 4, 5)
    #: how the simulated vehicle differs from this nominal one (None: not at all); the dynamics
    #: fly :meth:`plant_model`, everything else uses the nominal airframe
    plant_errors: PlantErrors | None = None
    #: landing-gear points (n, 3) [m], body FLU from the CG (``landing_gear_m``; None: derived
    #: from the rotor geometry, :attr:`feet`)
    landing_gear: np.ndarray | None = None
    wrench_matrix: np.ndarray = field(init=False, repr=False)
    effectiveness: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        B = np.zeros((6, len(self.rotors)))
        for i, r in enumerate(self.rotors):
            B[0:3, i] = r.axis
            B[3:6, i] = np.cross(r.position, r.axis) - r.spin * r.sigma * r.axis
        object.__setattr__(self, "wrench_matrix", B)
        object.__setattr__(self, "effectiveness", B[list(self.controlled_axes), :].copy())
        object.__setattr__(self, "_trim_cache", None)
        self._check()

    # ----------------------------------------------------------------- actuators
    @property
    def servos(self) -> tuple[int, ...]:
        """Indices of the rotors that sit on a tilt servo (the order of the servo controls)."""
        return tuple(i for i, r in enumerate(self.rotors) if r.tilt is not None)

    @property
    def n_controls(self) -> int:
        """Size of the control vector u: rotor thrusts, then servo angles."""
        return self.n_rotors + len(self.servos)

    @property
    def control_lower(self) -> np.ndarray:
        """Lower bounds of u: 0 N per rotor, angle_min [rad] per servo."""
        return np.array([0.0] * self.n_rotors
                        + [self.rotors[i].tilt.angle_min for i in self.servos])

    @property
    def control_upper(self) -> np.ndarray:
        """Upper bounds of u: T_max [N] per rotor, angle_max [rad] per servo."""
        return np.array([r.thrust_max for r in self.rotors]
                        + [self.rotors[i].tilt.angle_max for i in self.servos])

    @property
    def hover_controls(self) -> np.ndarray:
        """u at hover: the hover thrusts, then the servo angles (:meth:`trim`; zero for a
        symmetric airframe)."""
        if not self.servos:
            return np.concatenate([self.hover_thrusts, np.zeros(0)])
        return self.trim().copy()

    def trim(self) -> np.ndarray:
        """Hover controls of an airframe with servos: u with wrench(u) = (m g on f_z, 0 on every
        other controlled axis), by Newton's method with minimum-norm steps from the split of
        :attr:`hover_thrusts` without servos (an equal fraction of T_max) and servos at zero;
        that start is returned as is when it already balances every axis (a symmetric airframe).
        In the null space of the controlled axes the steps also reduce the residual on the
        uncontrolled axes (f_x, f_y) along the directions the actuators act on strongly (above
        1 % of the strongest); what is left there (for example f_y of crooked rotors) makes the
        vehicle hover slightly tilted."""
        if self._trim_cache is not None:
            return self._trim_cache.copy()
        ax = list(self.controlled_axes)
        if 2 not in ax:
            raise InputError(f"airframe {self.name}: controlled_axes must include fz (hover)")
        y = np.zeros(len(ax))
        y[ax.index(2)] = self.mass * self.gravity
        x = np.concatenate([self._split_hover(start=True), np.zeros(len(self.servos))])
        tol = 1e-12 * y[ax.index(2)]
        free = [k for k in range(6) if k not in ax]
        for _ in range(50):
            w = self.wrench(x)
            r = y - w[ax]
            J = self.effectiveness_at(x)
            Jc = J[ax]
            dx = np.linalg.pinv(Jc) @ r
            # in the null space of the controlled axes, reduce the uncontrolled residual along
            # the directions the actuators act on strongly (1 % of the strongest), so that a
            # tilted rotor's f_x is cancelled by the other one, not left to the attitude
            N = np.linalg.svd(Jc)[2][len(ax):].T
            JfN = J[free] @ N
            if JfN.size and np.any(JfN):
                dx = dx + N @ (np.linalg.pinv(JfN, rcond=1e-2) @ (-w[free] - J[free] @ dx))
            if np.max(np.abs(r)) <= tol and np.max(np.abs(dx)) <= 1e-12 * (1.0 + np.max(x)):
                object.__setattr__(self, "_trim_cache", x)
                return x.copy()
            x = x + dx
        raise InputError(f"airframe {self.name}: no hover trim found (residual "
                         f"{np.max(np.abs(r)):.3g} on the controlled axes)")

    def tilts(self, actuator_state: np.ndarray | None) -> np.ndarray:
        """Servo angles [rad] of an actuator state (or control vector); zeros for None."""
        if actuator_state is None:
            return np.zeros(len(self.servos))
        return np.asarray(actuator_state, float)[self.n_rotors:]

    def wrench_matrix_at(self, tilts) -> np.ndarray:
        """B(alpha) (6 x n_rotors): body wrench per rotor thrust at the servo angles [rad]."""
        if not self.servos:
            return self.wrench_matrix
        B = self.wrench_matrix.copy()
        for j, i in enumerate(self.servos):
            B[:, i] = self.rotors[i].wrench_column(float(tilts[j]))
        return B

    def wrench(self, actuator_state) -> np.ndarray:
        """Body wrench (6,) [N, N m] of an actuator state x_a = (T, alpha)."""
        x = np.asarray(actuator_state, float)
        return self.wrench_matrix_at(self.tilts(x)) @ x[:self.n_rotors]

    def effectiveness_at(self, actuator_state=None) -> np.ndarray:
        """d wrench / d u (6 x n_controls) at the actuator state (default hover, servos at 0)."""
        if not self.servos:
            return self.wrench_matrix
        x = self.hover_controls if actuator_state is None else np.asarray(actuator_state, float)
        tilts = self.tilts(x)
        J = np.zeros((6, self.n_controls))
        J[:, :self.n_rotors] = self.wrench_matrix_at(tilts)
        for j, i in enumerate(self.servos):
            r = self.rotors[i]
            a, e, alpha = r.axis, r.tilt.axis, float(tilts[j])
            da = -a * math.sin(alpha) + np.cross(e, a) * math.cos(alpha) \
                + e * float(e @ a) * math.sin(alpha)  # d a(alpha) / d alpha
            J[:, self.n_rotors + j] = x[i] * np.concatenate(
                [da, np.cross(r.position, da) - r.spin * r.sigma * da])
        return J

    # ----------------------------------------------------------------- derived quantities
    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def thrust_max(self) -> np.ndarray:
        """Per-rotor upper thrust bounds [N]."""
        return np.array([r.thrust_max for r in self.rotors])

    @property
    def hover_thrusts(self) -> np.ndarray:
        """Rotor thrusts [N] that hold the vehicle level and still: X u = m g on the f_z axis
        and 0 on every other controlled axis (servos at zero); with servos, the thrusts of
        :meth:`trim`."""
        if self.servos:
            return self.trim()[:self.n_rotors].copy()
        return self._split_hover()

    def _split_hover(self, start: bool = False) -> np.ndarray:
        """The equal split (equal fraction of T_max); unless ``start`` (the Newton start of
        :meth:`trim`), solved on the thrusts alone when that split does not balance."""
        if 2 not in self.controlled_axes:
            raise InputError(f"airframe {self.name}: controlled_axes must include fz (hover)")
        iz = self.controlled_axes.index(2)
        y = np.zeros(len(self.controlled_axes))
        y[iz] = self.mass * self.gravity
        X = self.effectiveness
        # Symmetric frames hover on an equal split; prefer it when it is a solution, since it is
        # exact in floating point (a solver's answer is off by an ulp and drifts over minutes).
        # Rotors of different sizes: an equal fraction of T_max on every rotor.
        tm = self.thrust_max
        if np.all(tm == tm[0]):
            equal = np.full(self.n_rotors, y[iz] / X[iz].sum())
        else:
            equal = tm * (y[iz] / float(X[iz] @ tm))
        if start:
            return equal
        if np.allclose(X @ equal, y, rtol=0.0, atol=1e-12 * y[iz]):
            return equal
        if X.shape[0] == X.shape[1]:
            return np.linalg.solve(X, y)
        return np.linalg.lstsq(X, y, rcond=None)[0]

    @property
    def effectiveness_inverse(self) -> np.ndarray:
        """X^-1 (or the pseudo-inverse for more than four rotors)."""
        return np.linalg.pinv(self.effectiveness)

    @property
    def feet(self) -> np.ndarray:
        """Landing-gear points (n, 3) [m], body FLU: the file's ``landing_gear_m``, else one
        foot under each rotor (:func:`quad_sim.ground.default_feet`)."""
        if self.landing_gear is not None:
            return np.asarray(self.landing_gear, float)
        from quad_sim.ground import default_feet

        return default_feet([r.position for r in self.rotors])

    def plant_model(self) -> Airframe:
        """The simulated vehicle: this airframe with :attr:`plant_errors` applied (itself when
        there are none). :class:`~quad_sim.dynamics.QuadrotorDynamics` flies it."""
        if self.plant_errors is None:
            return self
        return Airframe(name=self.name, mass=self.mass, inertia=self.inertia,
                        rotors=self.plant_errors.apply(self.rotors), gravity=self.gravity,
                        controlled_axes=self.controlled_axes,
                        landing_gear=self.feet - np.asarray(self.plant_errors.cg_offset_m))

    # ----------------------------------------------------------------- validation
    def _check(self) -> None:
        J = self.inertia
        if J.shape != (3, 3) or not np.allclose(J, J.T, atol=1e-12):
            raise InputError(f"airframe {self.name}: inertia_kg_m2 must be a symmetric 3x3 matrix")
        eig = np.linalg.eigvalsh(J)
        if eig.min() <= 0.0:
            raise InputError(
                f"airframe {self.name}: inertia_kg_m2 has eigenvalue {eig.min():.3g}, "
                "allowed: > 0 (positive definite)"
            )
        if self.n_rotors < 4:
            raise InputError(f"airframe {self.name}: rotors: {self.n_rotors} given, need >= 4")
        X = self.effectiveness_at()[list(self.controlled_axes)]  # servos included, at hover
        s = np.linalg.svd(X, compute_uv=False)
        if len(s) < X.shape[0] or s[-1] < 1e-9 * max(s[0], 1.0):
            raise InputError(
                f"airframe {self.name}: the effectiveness on the controlled axes is singular "
                f"(smallest singular value {s[-1]:.3g}); the actuators cannot produce "
                f"independent {', '.join(AXES[a] for a in self.controlled_axes)}"
            )
        u = self.hover_thrusts
        for i, (ui, r) in enumerate(zip(u, self.rotors, strict=True)):
            if ui < 0.0 or ui > r.thrust_max:
                raise InputError(
                    f"airframe {self.name}: rotors[{i}] needs {ui:.4g} N to hover, outside "
                    f"[0, thrust_max_n={r.thrust_max}]"
                )

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: dict, source: str = "airframe") -> Airframe:
        """Validate a mapping as read from an airframe YAML file and build the airframe."""
        if not isinstance(data, dict):
            raise InputError(f"{source}: expected a mapping at the top level")
        check_keys(source, data.keys(), _AIRFRAME_KEYS)
        for key in ("mass_kg", "inertia_kg_m2", "rotors"):
            if key not in data:
                raise InputError(f"{source}: missing key '{key}'")
        name = str(data.get("name", Path(source).stem))
        mass = check_range(f"{source}: mass_kg", data["mass_kg"], 0.0, 1000.0, lo_open=True)
        gravity = check_range(f"{source}: gravity_m_s2", data.get("gravity_m_s2", 9.81), 0.0, 100.0)
        J_raw = data["inertia_kg_m2"]
        if isinstance(J_raw, (list, tuple)) and len(J_raw) == 3 and not isinstance(
            J_raw[0], (list, tuple)
        ):
            J = np.diag(check_vector(f"{source}: inertia_kg_m2", J_raw, 3, 0.0, 1e3))
        else:
            J = check_vector(f"{source}: inertia_kg_m2", np.asarray(J_raw, float).ravel(), 9,
                             -1e3, 1e3).reshape(3, 3)
        rotors = []
        if not isinstance(data["rotors"], list):
            raise InputError(f"{source}: rotors must be a list")
        for i, rd in enumerate(data["rotors"]):
            f = f"{source}: rotors[{i}]"
            if not isinstance(rd, dict):
                raise InputError(f"{f}: expected a mapping")
            check_keys(f, rd.keys(), _ROTOR_KEYS)
            for key in ("position_m", "spin", "sigma_m", "thrust_max_n", "tau_up_s", "tau_down_s"):
                if key not in rd:
                    raise InputError(f"{f}: missing key '{key}'")
            axis = check_vector(f"{f}.axis", rd.get("axis", [0.0, 0.0, 1.0]), 3, -1.0, 1.0)
            n = float(np.linalg.norm(axis))
            if abs(n - 1.0) > 1e-6:
                raise InputError(f"{f}.axis: norm {n:.6g}, allowed: 1 (a unit vector)")
            spin = rd["spin"]
            if spin not in (-1, 1):
                raise InputError(f"{f}.spin: {spin!r}, allowed: -1 or +1")
            lag = rd.get("motor_lag", "thrust")
            if lag not in MOTOR_LAGS:
                raise InputError(f"{f}.motor_lag: {lag!r}, allowed: one of {MOTOR_LAGS}")
            kf = rd.get("thrust_factor_n_s2")
            rotors.append(
                Rotor(
                    position=check_vector(f"{f}.position_m", rd["position_m"], 3, -100.0, 100.0),
                    axis=axis / n,
                    spin=int(spin),
                    thrust_max=check_range(f"{f}.thrust_max_n", rd["thrust_max_n"], 0.0, 1e5,
                                           lo_open=True),
                    sigma=check_range(f"{f}.sigma_m", rd["sigma_m"], 0.0, 10.0),
                    tau_up=check_positive(f"{f}.tau_up_s", rd["tau_up_s"]),
                    tau_down=check_positive(f"{f}.tau_down_s", rd["tau_down_s"]),
                    tilt=_tilt_from_dict(f"{f}.tilt", rd["tilt"]) if "tilt" in rd else None,
                    motor_lag=lag,
                    thrust_factor=None if kf is None else check_range(
                        f"{f}.thrust_factor_n_s2", kf, 0.0, 1.0, lo_open=True),
                )
            )
        axes = data.get("controlled_axes", ["fz", "tx", "ty", "tz"])
        if not isinstance(axes, list) or not axes or any(a not in AXES for a in axes):
            raise InputError(f"{source}: controlled_axes: {axes!r}, allowed a list of {AXES}")
        plant = (_plant_from_dict(f"{source}: plant_errors", data["plant_errors"])
                 if data.get("plant_errors") is not None else None)
        gear = None
        if data.get("landing_gear_m") is not None:
            raw = data["landing_gear_m"]
            if not isinstance(raw, list) or len(raw) < 3:
                raise InputError(f"{source}: landing_gear_m: expected a list of >= 3 foot "
                                 "positions [x, y, z] [m] (body FLU)")
            gear = np.array([check_vector(f"{source}: landing_gear_m[{i}]", f, 3, -100.0, 100.0)
                             for i, f in enumerate(raw)])
            if float(gear[:, 2].max()) >= 0.0:
                raise InputError(f"{source}: landing_gear_m: z = {gear[:, 2].max():g} m, "
                                 "allowed < 0 (the feet are below the CG)")
        return cls(name=name, mass=mass, inertia=J, rotors=tuple(rotors), gravity=gravity,
                   controlled_axes=tuple(AXES.index(a) for a in axes), plant_errors=plant,
                   landing_gear=gear)

    def with_changes(self, *, mass_scale: float = 1.0, inertia_scale: float = 1.0,
                     thrust_max_scale: float = 1.0) -> Airframe:
        """A perturbed copy (for robustness studies): scaled mass, inertia and T_max."""
        from dataclasses import replace

        rotors = tuple(replace(r, thrust_max=r.thrust_max * thrust_max_scale) for r in self.rotors)
        return Airframe(name=self.name, mass=self.mass * mass_scale,
                        inertia=self.inertia * inertia_scale, rotors=rotors, gravity=self.gravity,
                        controlled_axes=self.controlled_axes, plant_errors=self.plant_errors,
                        landing_gear=self.landing_gear)


def _tilt_from_dict(f: str, td) -> TiltServo:
    if not isinstance(td, dict):
        raise InputError(f"{f}: expected a mapping with keys {list(_TILT_KEYS)}")
    check_keys(f, td.keys(), _TILT_KEYS + _TILT_OPTIONAL)
    for key in _TILT_KEYS:
        if key not in td:
            raise InputError(f"{f}: missing key '{key}'")
    axis = check_vector(f"{f}.axis", td["axis"], 3, -1.0, 1.0)
    n = float(np.linalg.norm(axis))
    if abs(n - 1.0) > 1e-6:
        raise InputError(f"{f}.axis: norm {n:.6g}, allowed: 1 (a unit vector)")
    lo = check_range(f"{f}.angle_min_deg", td["angle_min_deg"], -180.0, 0.0)
    hi = check_range(f"{f}.angle_max_deg", td["angle_max_deg"], 0.0, 180.0)
    mode = td.get("mode_hz")
    if mode is not None:
        mode = check_range(f"{f}.mode_hz", mode, 0.0, 200.0, lo_open=True)
    return TiltServo(axis=axis / n, angle_min=math.radians(lo), angle_max=math.radians(hi),
                     time_constant=check_positive(f"{f}.time_constant_s", td["time_constant_s"]),
                     rate_max=math.radians(check_positive(f"{f}.rate_max_deg_s",
                                                          td["rate_max_deg_s"])),
                     mode_hz=mode,
                     mode_damping=check_range(f"{f}.mode_damping", td.get("mode_damping", 0.0),
                                              0.0, 10.0))


def _plant_from_dict(f: str, pd) -> PlantErrors:
    if not isinstance(pd, dict):
        raise InputError(f"{f}: expected a mapping with keys {list(_PLANT_KEYS)}")
    check_keys(f, pd.keys(), _PLANT_KEYS)
    seed = pd.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{f}.seed: {seed!r}, allowed: an integer >= 0")
    cg = check_vector(f"{f}.cg_offset_m", pd.get("cg_offset_m", [0.0, 0.0, 0.0]), 3, -0.1, 0.1)
    return PlantErrors(
        seed=seed,
        axis_misalignment_deg=check_range(f"{f}.axis_misalignment_deg",
                                          pd.get("axis_misalignment_deg", 0.0), 0.0, 10.0),
        position_error_m=check_range(f"{f}.position_error_m", pd.get("position_error_m", 0.0),
                                     0.0, 0.05),
        sigma_error_rel=check_range(f"{f}.sigma_error_rel", pd.get("sigma_error_rel", 0.0),
                                    0.0, 0.5),
        cg_offset_m=tuple(float(v) for v in cg))


def load_airframe(path: str | Path) -> Airframe:
    """Load an airframe file (YAML, keys in ``config/README.md``). Shipped airframes by name:
    :func:`quad_control.config.load_airframe`."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"airframe: no such file {p}")
    with p.open() as fh:
        data = yaml.safe_load(fh)
    return Airframe.from_dict(data, source=str(p))


def x_quad_rotor_positions(arm_length: float) -> list[list[float]]:
    """Rotor positions of paper 000's cross configuration, beta_i = pi/4 + (i-1) pi/2."""
    out = []
    for i in range(4):
        beta = math.pi / 4 + i * math.pi / 2
        out.append([arm_length * math.cos(beta), arm_length * math.sin(beta), 0.0])
    return out
