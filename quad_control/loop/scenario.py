"""Experiment scenarios (``config/experiments/*.yaml``): setpoint and disturbance schedules.

One format for every controller stack. A scenario carries *either* position setpoints
(``setpoints``, flown by every stack) *or* attitude/altitude references (``references``, flown
by the ``attitude_altitude`` stack: paper 003's controllers). File format (all keys
validated; unknown keys are refused)::

    name: paper000_step
    description: free text
    duration_s: 8.0                 # (0, 3600]
    physics_rate_hz: 1000.0         # integration rate
    airframe: x500                  # shipped name or path
    seed: 0                         # sensor-noise seed (when sensors are modelled)
    initial: {position_m: [0, 0, 0], yaw_deg: 0}
    setpoints:                      # piecewise constant, sorted by t_s, first at t_s = 0
      - {t_s: 0.0, position_m: [0, 0, 0], yaw_deg: 0}
      - {t_s: 1.0, position_m: [0, 4, 2], yaw_deg: 30}
    references:                     # instead of setpoints: attitude [deg] (roll, pitch, yaw,
      - {t_s: 0.0, attitude_deg: [0, 0, 0], altitude_m: 1.0}   # ZYX) and altitude [m],
      - {t_s: 0.5, attitude_deg: [10, 0, 0], altitude_m: 1.0}  # sorted, first at t_s = 0
    sensors: shipped                # shipped (config/sensor_emulator.yaml) or ideal (no noise,
                                    # no dropouts, no bias walk; latencies kept); params of
                                    # sensor_emulator override either
    hover_from_s: 1.0               # analysis: hover ranges from this time (no step in the
                                    # references); default min(1, duration / 2)
    disturbances:                   # optional wrench windows, world force / body torque
      - {t_start_s: 3.0, t_end_s: 4.0, force_n: [1, 0, 0], torque_nm: [0, 0, 0]}
    gusts: {t_end_s: 30, correlation_s: 0.5, torque_std_nm: [0.03, 0.03, 0.01], seed: 1}
                                    # optional seeded turbulence wrench (loop/gusts.py), added
                                    # to the disturbance windows
    variants: [baseline]            # default variants to run: built-in names, or a mapping
                                    # that also defines new ones (name -> null for a built-in):
                                    #   {baseline: null, my_aw: {description: .., params:
                                    #    {cascade_controller: {aw_design: my.yaml}, ...}}}
    params: {}                      # optional per-node parameter overrides, e.g.
                                    #   {rate_controller: {pid.kp: [..]}}
    ground:                         # optional ground plane (docs/ground.md); default none
      height_m: 0.0                 # world z of the ground
      start: landed                 # landed (at rest at initial x, y, disarmed) or air
      stop_at_crash: false          # end the run at a crash
      static_deflection_m: 0.002    # contact: compression at rest, damping ratio, friction,
      damping_ratio: 1.0            #   crash thresholds (quad_sim/ground.py)
      friction: 0.8
      crash_speed_m_s: 2.0
      crash_tilt_deg: 60.0
    events:                         # scripted arming and landing (with a ground)
      - {t_s: 0.5, action: arm}     # arm, disarm, land
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quad_control.config import CONFIG_DIR
from quad_control.loop import variants as _variants
from quad_control.loop.gusts import gust_windows
from quad_control.yaml_load import load_yaml_file
from quad_sim.validation import InputError, check_keys, check_range, check_vector

_KEYS = ("name", "description", "duration_s", "physics_rate_hz", "airframe", "seed", "initial",
         "setpoints", "references", "sensors", "hover_from_s", "disturbances", "gusts",
         "variants", "params", "ground", "events")
_SP_KEYS = ("t_s", "position_m", "yaw_deg")
_REF_KEYS = ("t_s", "attitude_deg", "altitude_m")
#: ``sensors``: the shipped sensor models, or ideal ones (no noise, dropouts or bias walk)
SENSORS = ("shipped", "ideal")
_TILT_REF_LIMIT = 60.0  # [deg] roll and pitch references beyond this are refused
_DIST_KEYS = ("t_start_s", "t_end_s", "force_n", "torque_nm")
_POS_LIMIT = 1000.0  # [m] setpoints beyond this are refused
#: the ``ground`` key: defaults (quad_sim.ground.GroundParams) and the start choices
_GROUND_DEFAULTS = {"height_m": 0.0, "static_deflection_m": 0.002, "damping_ratio": 1.0,
                    "friction": 0.8, "crash_speed_m_s": 2.0, "crash_tilt_deg": 60.0}
GROUND_STARTS = ("landed", "air")
#: the ``events`` actions and their codes (quad_control.land.ACTIONS)
EVENT_ACTIONS = {"disarm": 0, "arm": 1, "land": 2}


@dataclass(frozen=True)
class Ground:
    """The scenario's ground: the contact parameters (``quad_sim.ground.GroundParams``
    fields), whether the run starts landed and whether it stops at a crash."""

    params: dict
    start_landed: bool = True
    stop_at_crash: bool = False


@dataclass(frozen=True)
class Setpoint:
    t: float  # [s]
    position: np.ndarray  # [m] world ENU
    yaw: float  # [rad]


@dataclass(frozen=True)
class Reference:
    t: float  # [s]
    attitude_deg: np.ndarray  # roll, pitch, yaw [deg] (ZYX)
    altitude: float  # [m] world z


@dataclass(frozen=True)
class Disturbance:
    t_start: float  # [s]
    t_end: float  # [s]
    force: np.ndarray  # [N] world
    torque: np.ndarray  # [N m] body


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    physics_rate_hz: float
    airframe: str
    setpoints: tuple[Setpoint, ...]
    initial_position: np.ndarray
    initial_yaw: float
    disturbances: tuple[Disturbance, ...] = ()
    #: the windows generated from the ``gusts`` key (one per hold step), kept apart from the
    #: explicit ``disturbances`` so that figures shade only those
    gusts: tuple[Disturbance, ...] = ()
    variants: tuple[str, ...] = ("baseline",)
    seed: int = 0
    params: dict = field(default_factory=dict)
    description: str = ""
    source: str = ""
    #: variants this scenario defines: name -> (description, overrides)
    variant_defs: dict = field(default_factory=dict)
    #: attitude/altitude references (instead of ``setpoints``, which is then empty)
    references: tuple[Reference, ...] = ()
    #: "shipped" or "ideal" sensor models
    sensors: str = "shipped"
    #: [s] analysis: start of the hover window (a run without a reference step)
    hover_from: float = 1.0
    #: the ground plane (None: none, the vehicle falls without limit)
    ground: Ground | None = None
    #: scripted arming and landing: ((t [s], action), ...), actions of EVENT_ACTIONS
    events: tuple[tuple[float, str], ...] = ()

    @property
    def command(self) -> str:
        """What the scenario flies: ``"setpoints"`` or ``"references"``."""
        return "references" if self.references else "setpoints"

    def setpoint_at(self, t: float) -> Setpoint:
        """The setpoint in force at time t [s] (piecewise constant)."""
        current = self.setpoints[0]
        for sp in self.setpoints:
            if sp.t <= t + 1e-12:
                current = sp
            else:
                break
        return current

    @property
    def all_disturbances(self) -> tuple[Disturbance, ...]:
        """The explicit disturbance windows, then the gust windows."""
        return self.disturbances + self.gusts

    def disturbance_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Sum of the active disturbance wrenches at t (explicit windows and gusts):
        (force world [N], torque body [N m])."""
        f = np.zeros(3)
        tau = np.zeros(3)
        for d in self.all_disturbances:
            if d.t_start <= t + 1e-12 < d.t_end:
                f = f + d.force
                tau = tau + d.torque
        return f, tau

    @property
    def step_time(self) -> float:
        """Time [s] of the first setpoint (or reference) change (0 if none)."""
        seq = self.setpoints or self.references
        return seq[1].t if len(seq) > 1 else 0.0


def scenario_from_dict(data: dict, source: str = "scenario") -> Scenario:
    """Validate a scenario mapping; every refusal names the field and the bound."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a mapping at the top level")
    check_keys(source, data.keys(), _KEYS)
    if "duration_s" not in data:
        raise InputError(f"{source}: missing key 'duration_s'")
    if ("setpoints" in data) == ("references" in data):
        raise InputError(f"{source}: give either 'setpoints' (position and yaw, any controller "
                         "stack) or 'references' (attitude and altitude, the attitude_altitude "
                         "stack), not " + ("both" if "setpoints" in data else "neither"))
    duration = check_range(f"{source}: duration_s", data["duration_s"], 0.0, 3600.0, lo_open=True)
    rate = check_range(f"{source}: physics_rate_hz", data.get("physics_rate_hz", 1000.0),
                       10.0, 100000.0)
    init = data.get("initial") or {}
    if not isinstance(init, dict):
        raise InputError(f"{source}: initial must be a mapping")
    check_keys(f"{source}: initial", init.keys(), ("position_m", "yaw_deg"))
    p0 = check_vector(f"{source}: initial.position_m", init.get("position_m", [0, 0, 0]), 3,
                      -_POS_LIMIT, _POS_LIMIT)
    y0 = math.radians(check_range(f"{source}: initial.yaw_deg", init.get("yaw_deg", 0.0),
                                  -360.0, 360.0))
    sps = _setpoints(data["setpoints"], duration, source) if "setpoints" in data else []
    refs = (_references(data["references"], duration, float(p0[2]), source)
            if "references" in data else [])
    dists = []
    for i, d in enumerate(data.get("disturbances") or []):
        f = f"{source}: disturbances[{i}]"
        if not isinstance(d, dict):
            raise InputError(f"{f}: expected a mapping")
        check_keys(f, d.keys(), _DIST_KEYS)
        t0 = check_range(f"{f}.t_start_s", d.get("t_start_s", 0.0), 0.0, duration)
        t1 = check_range(f"{f}.t_end_s", d.get("t_end_s", duration), t0, math.inf)
        dists.append(Disturbance(t0, t1,
                                 check_vector(f"{f}.force_n", d.get("force_n", [0, 0, 0]), 3,
                                              -1e4, 1e4),
                                 check_vector(f"{f}.torque_nm", d.get("torque_nm", [0, 0, 0]), 3,
                                              -1e3, 1e3)))
    gusts = tuple(Disturbance(*w) for w in gust_windows(data.get("gusts"), duration,
                                                         f"{source}: gusts"))
    variants, variant_defs = _parse_variants(data.get("variants"), f"{source}: variants")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{source}: seed {seed!r}, allowed: an integer >= 0")
    params = data.get("params") or {}
    if not isinstance(params, dict):
        raise InputError(f"{source}: params must be a mapping node -> {{name: value}}")
    sensors = data.get("sensors", "shipped")
    if sensors not in SENSORS:
        raise InputError(f"{source}: sensors: {sensors!r}, allowed {', '.join(SENSORS)} (set "
                         "single sensor parameters under params: sensor_emulator:)")
    hover_from = check_range(f"{source}: hover_from_s",
                             data.get("hover_from_s", min(1.0, duration / 2)), 0.0, duration)
    ground = _ground(data.get("ground"), f"{source}: ground")
    events = _events(data.get("events"), duration, ground, f"{source}: events")
    return Scenario(
        ground=ground,
        events=events,
        name=str(data.get("name", Path(source).stem)),
        description=str(data.get("description", "")),
        duration=duration,
        physics_rate_hz=rate,
        airframe=str(data.get("airframe", "x500")),
        setpoints=tuple(sps),
        references=tuple(refs),
        sensors=str(sensors),
        hover_from=hover_from,
        initial_position=p0,
        initial_yaw=y0,
        disturbances=tuple(dists),
        gusts=gusts,
        variants=variants,
        variant_defs=variant_defs,
        seed=seed,
        params=params,
        source=source,
    )


def _ground(raw, f: str) -> Ground | None:
    """The ``ground`` key (None or absent: no ground); bounds as GroundParams checks them."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise InputError(f"{f}: expected a mapping (height_m, start, stop_at_crash, ...)")
    check_keys(f, raw.keys(), (*_GROUND_DEFAULTS, "start", "stop_at_crash"))
    params = {}
    for k, d in _GROUND_DEFAULTS.items():
        v = raw.get(k, d)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{f}.{k}: {v!r}, allowed: a number")
        params[k] = float(v)
    from quad_sim.ground import GroundParams

    try:
        GroundParams(**params)
    except InputError as exc:
        raise InputError(f"{f}: {exc}") from None
    start = raw.get("start", "landed")
    if start not in GROUND_STARTS:
        raise InputError(f"{f}.start: {start!r}, allowed {', '.join(GROUND_STARTS)}")
    stop = raw.get("stop_at_crash", False)
    if not isinstance(stop, bool):
        raise InputError(f"{f}.stop_at_crash: {stop!r}, allowed true or false")
    return Ground(params, start == "landed", stop)


def _events(raw, duration: float, ground: Ground | None, f: str
            ) -> tuple[tuple[float, str], ...]:
    """The ``events`` list: {t_s, action} with the actions of EVENT_ACTIONS, sorted; only
    with a ground (there is nothing to arm or land on otherwise)."""
    if raw is None or raw == []:
        return ()
    if ground is None:
        raise InputError(f"{f}: events need a ground (add the ground key)")
    if not isinstance(raw, list):
        raise InputError(f"{f}: expected a list of {{t_s, action}}")
    out: list[tuple[float, str]] = []
    for i, e in enumerate(raw):
        g = f"{f}[{i}]"
        if not isinstance(e, dict):
            raise InputError(f"{g}: expected a mapping {{t_s, action}}")
        check_keys(g, e.keys(), ("t_s", "action"))
        t = check_range(f"{g}.t_s", e.get("t_s", 0.0), 0.0, duration)
        a = e.get("action")
        if a not in EVENT_ACTIONS:
            raise InputError(f"{g}.action: {a!r}, allowed {', '.join(EVENT_ACTIONS)}")
        if out and t < out[-1][0]:
            raise InputError(f"{g}.t_s: {t}, allowed >= {out[-1][0]} (sorted)")
        out.append((t, str(a)))
    return tuple(out)


def _setpoints(raw, duration: float, source: str) -> list[Setpoint]:
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{source}: setpoints must be a non-empty list")
    sps = []
    for i, s in enumerate(raw):
        f = f"{source}: setpoints[{i}]"
        if not isinstance(s, dict):
            raise InputError(f"{f}: expected a mapping")
        check_keys(f, s.keys(), _SP_KEYS)
        t = check_range(f"{f}.t_s", s.get("t_s", 0.0), 0.0, duration)
        pos = check_vector(f"{f}.position_m", s.get("position_m", [0, 0, 0]), 3,
                           -_POS_LIMIT, _POS_LIMIT)
        yaw = check_range(f"{f}.yaw_deg", s.get("yaw_deg", 0.0), -360.0, 360.0)
        sps.append(Setpoint(t, pos, math.radians(yaw)))
    if sps[0].t != 0.0:
        raise InputError(f"{source}: setpoints[0].t_s is {sps[0].t}, must be 0")
    for i in range(1, len(sps)):
        if sps[i].t <= sps[i - 1].t:
            raise InputError(f"{source}: setpoints[{i}].t_s must increase")
    return sps


def _references(raw, duration: float, z0: float, source: str) -> list[Reference]:
    """The ``references`` list: roll and pitch within +-60 deg, yaw within +-180 deg, the
    altitude within +-1000 m (default: the initial altitude); sorted, the first at 0."""
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{source}: references must be a non-empty list")
    out: list[Reference] = []
    for i, r in enumerate(raw):
        f = f"{source}: references[{i}]"
        if not isinstance(r, dict):
            raise InputError(f"{f}: expected a mapping")
        check_keys(f, r.keys(), _REF_KEYS)
        t = check_range(f"{f}.t_s", r.get("t_s", 0.0), 0.0, duration)
        if i == 0 and t != 0.0:
            raise InputError(f"{f}.t_s: {t}, the first reference must be at 0")
        if out and t <= out[-1].t:
            raise InputError(f"{f}.t_s: {t}, allowed > {out[-1].t} (sorted, distinct)")
        att = check_vector(f"{f}.attitude_deg", r.get("attitude_deg", [0, 0, 0]), 3,
                           -180.0, 180.0)
        check_vector(f"{f}.attitude_deg (roll, pitch)", att[:2], 2, -_TILT_REF_LIMIT,
                     _TILT_REF_LIMIT)
        z = check_range(f"{f}.altitude_m", r.get("altitude_m", z0), -_POS_LIMIT, _POS_LIMIT)
        out.append(Reference(t, att, z))
    return out


def _parse_variants(raw, f: str) -> tuple[tuple[str, ...], dict]:
    """The ``variants`` key: a name or a list of names (built-in variants), or a mapping
    ``name -> null`` (a built-in variant) ``| {description, params}`` (a variant this scenario
    defines; a built-in name may not be redefined). Returns (names in order, definitions)."""
    if raw is None or raw == [] or raw == {}:
        raw = ["baseline"]
    if isinstance(raw, str):
        raw = [raw]
    if isinstance(raw, dict):
        defs = {n: _variants.parse_variant(n, v, f) for n, v in raw.items() if v is not None}
        for n in defs:
            if n in _variants.VARIANTS:
                raise InputError(f"{f}.{n}: a built-in variant ({_variants.VARIANTS_FILE.name}) "
                                 f"may not be redefined; give yours another name, or write "
                                 f"'{n}: null' to run the built-in one")
        names = tuple(str(n) for n in raw)
    elif isinstance(raw, list):
        defs, names = {}, tuple(str(n) for n in raw)
    else:
        raise InputError(f"{f}: expected a list of variant names or a mapping name -> "
                         "{description, params}")
    for n in names:
        if n not in defs and n not in _variants.VARIANTS:
            raise InputError(f"{f}: {n!r} unknown, allowed: "
                             f"{sorted({**_variants.VARIANTS, **defs})}")
    return names, defs


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (a path, or the name of a shipped one in
    ``config/experiments``). A missing or binary file, a YAML syntax error or a key given
    twice in one mapping is refused (InputError naming the file, and the line)."""
    p = Path(path)
    if not p.suffix and not p.is_file():
        p = CONFIG_DIR / "experiments" / f"{path}.yaml"
    if not p.is_file():
        raise InputError(f"scenario: no such file {p}")
    data = load_yaml_file(p, "scenario")
    return scenario_from_dict(data, source=str(p))
