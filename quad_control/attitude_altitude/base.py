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
it. The entries of that table with a default are the controller's *options* (``anti_windup``):
not gains, so not in the gains files, but parameters ``<controller>.<option>`` of the
``attitude_altitude_controller`` node (:func:`node_parameters`, in its schema and
``config/attitude_altitude_controller.yaml``), applied to every gains section of that
controller (``aibc.anti_windup`` to ``aibc`` and ``aibc_fixed``).

A controller with its ``anti_windup`` option on reads the mixer's saturation excess q_X
(:class:`SaturationConditioning`: ``anti_windup`` and ``saturation(q)``); the others ignore it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from quad_control.config import CONFIG_DIR
from quad_control.params import Param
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
#: ``<controller>_<suffix>`` of one); each is registered with the table of its gains (no
#: default: they must be in the section) and options (a default: node parameters).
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
    file, and options, which take their default when missing), sample time ``ts`` [s] and the
    nominal ``airframe`` (mass, inertia, gravity) and check it against
    :class:`AttitudeAltitudeController`. Refusals are InputError naming
    ``attitude_altitude.<section>.<key>``."""
    reg = base_name(name)
    check_range("attitude_altitude.ts", ts, 0.0, 1.0, lo_open=True)
    return CONTROLLERS.make(reg, params=params, ts=ts, airframe=airframe,
                            section=section or name)


def option_names(name: str) -> tuple[str, ...]:
    """The options (table entries with a default) of the controller of section ``name``."""
    return tuple(p.name for p in CONTROLLERS.entry(base_name(name)).params
                 if p.default is not None)


def node_parameters() -> tuple[Param, ...]:
    """Every controller's options as parameters ``<controller>.<option>`` of the
    ``attitude_altitude_controller`` node, in registration order."""
    return tuple(p for p in CONTROLLERS.parameters() if p.default is not None)


def node_groups() -> dict[str, str]:
    """``{controller: comment}`` above each controller's options in the node's file."""
    return {e.name: f"{e.name} (gains sections {e.name} and {e.name}_<suffix>): options"
            for e in (CONTROLLERS.entry(n) for n in CONTROLLERS.names())
            if any(p.default is not None for p in e.params)}


def node_options(name: str, params: dict) -> dict:
    """The options of section ``name``'s controller from the node's flat parameters
    (``<controller>.<option>``; a missing one takes its default when the controller is
    built)."""
    reg = base_name(name)
    return {k: params[f"{reg}.{k}"] for k in option_names(name) if f"{reg}.{k}" in params}


def controller_from_gains(name: str, airframe, ts: float, gains: dict | None = None,
                          options: dict | None = None) -> AttitudeAltitudeController:
    """``name``'s section of the airframe's gains file (or of ``gains``) and ``options`` (the
    controller's options, :func:`node_options`; missing: their defaults) -> a controller. An
    option in the gains section is refused (it is the node's parameter)."""
    g = load_gains(airframe.name) if gains is None else gains
    if name not in g:
        raise InputError(f"attitude_altitude.controller: {name!r} has no section in the gains "
                         f"of {airframe.name}, sections: {sorted(g)}")
    section = g[name]
    if isinstance(section, dict):
        for k in option_names(name):
            if k in section:
                raise InputError(
                    f"attitude_altitude.{name}.{k}: an option, not a gain: set the node "
                    f"parameter attitude_altitude_controller.{base_name(name)}.{k} instead")
        section = {**section, **(options or {})}
    return make_attitude_altitude_controller(name, section, ts, airframe=airframe,
                                             section=name)


# ----------------------------------------------------------------------------- saturation
#: |q_X| [N | N m] up to which an axis counts as delivered: the mixers' rounding of an
#: unsaturated demand is ~1e-14, a saturated axis misses by far more
SATURATION_TOL = 1e-9


def anti_windup_param(memories: str = "the integrators") -> Param:
    """The ``anti_windup`` option of a controller's table (off by default: the paper's law; a
    node parameter ``<controller>.anti_windup``); ``memories`` names what it holds."""
    return Param("anti_windup", "bool", False, "",
                 f"true: the mixer's q_X (/mixer/saturation) stops {memories} from growing in "
                 "the direction an axis is saturated in (conditional integration, beyond paper "
                 "003); false: paper 003's law")


class SaturationConditioning:
    """Conditional integration on the mixer's saturation excess, for the controllers here.

    A controller built with ``anti_windup`` on gets q_X of every tick through
    :meth:`saturation` (the stage calls it after the mixer allocated the demand, before the
    next tick) and asks :meth:`held` which axes must not take an integrator step: an axis is
    held when its excess is beyond :data:`SATURATION_TOL` and the step would move the axis'
    input U_i the same way as the excess (q_i = U_i demanded - U_i delivered > 0: more was
    asked than delivered, so a step that raises U_i only winds up). A step that moves U_i
    back towards what is delivered is always taken. Without ``anti_windup`` the controller
    asks nothing (the stage does not even hand q_X over) and computes the paper's law."""

    anti_windup = False

    def _init_saturation(self, on: bool) -> None:
        self.anti_windup = bool(on)
        #: q_X of the last tick in :data:`AXES` order: U2, U3, U4 [N m], U1 [N]
        self.excess = np.zeros(4)

    def saturation(self, q_u) -> None:
        """q_X of the tick just allocated, in U order (U1 [N], U2, U3, U4 [N m])."""
        q = np.asarray(q_u, float)
        self.excess = np.array([q[1], q[2], q[3], q[0]])

    def held(self, effect: np.ndarray) -> np.ndarray:
        """Per axis (:data:`AXES` order): True where a step whose effect on U_i has the sign
        of ``effect`` would push further into the saturation q_X reports."""
        q = self.excess
        return (np.abs(q) > SATURATION_TOL) & (np.asarray(effect) * q > 0.0)


def tilt_factor(euler: np.ndarray, minimum: float = 0.5) -> float:
    """cos(phi) cos(theta), floored at ``minimum`` so that U1 stays bounded at large tilt."""
    return max(minimum, math.cos(float(euler[0])) * math.cos(float(euler[1])))


def wrap_angle(a: float) -> float:
    """Angle [rad] wrapped to [-pi, pi) (yaw errors)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
