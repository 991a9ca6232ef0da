"""The attitude/altitude interface of paper 003 and the registry that builds its controllers.

A controller maps the attitude reference (phi_d, theta_d, psi_d) [rad], the altitude
reference z_d [m] (world ENU, up) and the state estimate (ZYX Euler angles [rad], body rates
[rad/s] FLU, altitude z [m] and vertical speed z_dot [m/s]) to paper 003's inputs (9):
U = (U1 [N] collective thrust along body z, U2, U3, U4 [N m] body torques about x, y, z).

It replaces the position/attitude cascade and the rate loop of paper 000: U goes to the mixer
as the wrench demand (force.z = U1, torque = U2..U4).

A new controller is one module in this folder with a class registered by :func:`register`;
:func:`make_attitude_altitude_controller` builds it and checks it against
:class:`AttitudeAltitudeController`. Gains live in ``config/attitude_altitude/<airframe>.yaml``
(:func:`load_gains`), one section per controller; every value is checked against the bounds of
the controller's ``PARAMS`` table (:func:`quad_control.params.check_table`), registered with
it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from quad_control.config import CONFIG_DIR
from quad_control.registry import Registry
from quad_control.yaml_load import load_yaml_file
from quad_sim.validation import InputError, check_range

GAINS_DIR = CONFIG_DIR / "attitude_altitude"
#: axes in the order of U2..U4 and then U1: roll, pitch, yaw, altitude
AXES = ("roll", "pitch", "yaw", "altitude")


@dataclass(frozen=True)
class AttAltReference:
    """Reference of one sample: Euler angles (phi_d, theta_d, psi_d) [rad] (ZYX) and the
    altitude z_d [m] (world ENU, up). Steps are taken with zero reference derivatives."""

    euler: np.ndarray
    z: float


@dataclass(frozen=True)
class AttAltEstimate:
    """State estimate of one sample: ZYX Euler angles [rad], body rates (p, q, r) [rad/s] FLU,
    altitude z [m] and vertical speed z_dot [m/s] (world ENU, up)."""

    euler: np.ndarray
    rates: np.ndarray
    z: float
    z_dot: float

    @property
    def euler_rates(self) -> np.ndarray:
        """(phi_dot, theta_dot, psi_dot) [rad/s] from the body rates, paper 003 (3)."""
        return euler_rates(self.euler, self.rates)


def euler_rates(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """Paper 003 (3): Euler-angle rates [rad/s] of ZYX angles ``euler`` [rad] and body rates
    (p, q, r) [rad/s]. Singular at theta = +-90 deg (tan / sec); callers stay far from it."""
    phi, theta = float(euler[0]), float(euler[1])
    p, q, r = (float(x) for x in rates)
    sp, cp = math.sin(phi), math.cos(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return np.array([p + sp * tt * q + cp * tt * r, cp * q - sp * r, (sp * q + cp * r) / ct])


@runtime_checkable
class AttitudeAltitudeController(Protocol):
    """Attitude and altitude controller of paper 003: reference + estimate -> U (4,).

    ``ts`` is the sample time it was designed for; :meth:`update` gets the time that really
    passed since the previous sample (``ts`` in lockstep) and must integrate over it.
    ``U`` = (U1 [N], U2, U3, U4 [N m]); ``state`` is the controller's memory (integrators,
    adaptive estimates; layout documented by each controller)."""

    name: str
    ts: float

    def update(self, ref: AttAltReference, est: AttAltEstimate, dt: float) -> np.ndarray:
        """One sample: U (4,) = (U1 [N], U2, U3, U4 [N m]); ``dt`` [s] since the last one."""
        ...

    def reset(self) -> None:
        """Return to the initial state."""
        ...

    @property
    def state(self) -> np.ndarray:
        """Controller state vector."""
        ...


def gains_path(airframe: str) -> Path:
    """``config/attitude_altitude/<airframe>.yaml`` for a shipped airframe name; a path as is."""
    p = Path(airframe)
    if p.suffix in (".yaml", ".yml"):
        return p
    return GAINS_DIR / f"{airframe}.yaml"


def load_gains(airframe_or_path: str) -> dict:
    """The gains file of an airframe: ``{controller name: {key: value}}`` (raw, checked when a
    controller is built). A missing file is an InputError naming it."""
    path = gains_path(airframe_or_path)
    if not path.is_file():
        raise InputError(f"attitude_altitude gains: {path} does not exist (shipped: "
                         f"{sorted(q.stem for q in GAINS_DIR.glob('*.yaml'))})")
    data = load_yaml_file(path)
    if not isinstance(data, dict):
        raise InputError(f"attitude_altitude gains {path}: expected a mapping at the top level")
    data = {k: v for k, v in data.items() if k not in ("airframe", "description")}
    return data


# ----------------------------------------------------------------------------- registry
#: The registered attitude/altitude controllers (a gains-file section names one, or a variant
#: ``<controller>_<suffix>`` of one); each is registered with the table of its gains.
CONTROLLERS: Registry[AttitudeAltitudeController] = Registry(
    "attitude/altitude controller", AttitudeAltitudeController,
    "attitude_altitude_controller.controller")
#: Decorator: ``@register("name", params=PARAMS)`` adds a controller.
register = CONTROLLERS.register


def available() -> list[str]:
    """Names of the registered attitude/altitude controllers."""
    return CONTROLLERS.names()


def base_name(name: str) -> str:
    """The registered controller of a gains section: ``aibc_fixed`` -> ``aibc`` (a section may
    name a variant ``<controller>_<suffix>`` of a registered controller)."""
    if name in CONTROLLERS:
        return name
    for reg in sorted(CONTROLLERS.names(), key=len, reverse=True):
        if name.startswith(reg + "_"):
            return reg
    raise InputError(f"attitude_altitude.controller: {name!r} unknown, allowed: {available()} "
                     "(or <name>_<suffix> for a gains section of one of them)")


def make_attitude_altitude_controller(name: str, params: dict, ts: float, *, airframe,
                                      section: str | None = None) -> AttitudeAltitudeController:
    """Build the registered controller ``name`` with ``params`` (its section of the gains
    file), sample time ``ts`` [s] and the nominal ``airframe`` (mass, inertia, gravity) and
    check it against :class:`AttitudeAltitudeController`. Refusals are InputError naming
    ``attitude_altitude.<section>.<key>``."""
    reg = base_name(name)
    check_range("attitude_altitude.ts", ts, 0.0, 1.0, lo_open=True)
    return CONTROLLERS.make(reg, params=params, ts=ts, airframe=airframe,
                            section=section or name)


def controller_from_gains(name: str, airframe, ts: float,
                          gains: dict | None = None) -> AttitudeAltitudeController:
    """``name``'s section of the airframe's gains file (or of ``gains``) -> a controller."""
    g = load_gains(airframe.name) if gains is None else gains
    if name not in g:
        raise InputError(f"attitude_altitude.controller: {name!r} has no section in the gains "
                         f"of {airframe.name}, sections: {sorted(g)}")
    return make_attitude_altitude_controller(name, g[name], ts, airframe=airframe, section=name)


def tilt_factor(euler: np.ndarray, minimum: float = 0.5) -> float:
    """cos(phi) cos(theta), floored at ``minimum`` so that U1 stays bounded at large tilt."""
    return max(minimum, math.cos(float(euler[0])) * math.cos(float(euler[1])))


def wrap_angle(a: float) -> float:
    """Angle [rad] wrapped to [-pi, pi) (yaw errors)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
