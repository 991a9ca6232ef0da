"""AW designs as YAML files (``config/aw/*.yaml``) with a fingerprint of what they were made for.

A design stores B_aw, D_aw ((n_c + 4) x 4, n_c = 6 + the rate controller's states; v_y rows
zero), gamma, W, the vertices, t_s (``ts_s``), the airframe name and, as its fingerprint
(:mod:`quad_control.fingerprint`), a copy of every parameter the linearisation uses
(``params``: mass, inertia, X, T_max, motor lag, the tilt servos' lag and bounds, the mixer's
effectiveness when it is not the airframe's own, cascade gains, the rate controller: its type,
the rate PID's gains or the SHA-256 of a state-space design's system) with its SHA-256
(``params_sha256``). Loading against a running configuration rebuilds the fingerprint and
refuses a mismatch, naming the parameters that differ with their values then and now and the
``quad synth-aw`` command that remakes the design. Keys that only some configurations have
(servos, a non-default mixer table, a state-space design) are left out where they do not
apply, so designs made before they existed keep their fingerprint.

A design is named by a path or a name: ``position`` is ``config/aw/position.yaml``, and on
the airframe ``tiltquad`` ``c_rp_position`` is ``config/aw/tiltquad_c_rp_position.yaml`` when
there is no ``config/aw/c_rp_position.yaml`` (``<airframe>_<name>``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from quad_control.aw.filter import LmiAntiWindup
from quad_control.config import CONFIG_DIR, load_airframe
from quad_control.fingerprint import check, make, sha256, shown_path
from quad_control.rate.statespace import design_fingerprint
from quad_control.rate.statespace import load_design as load_rate_design
from quad_sim.validation import InputError

AW_DIR = CONFIG_DIR / "aw"

_AIRFRAME_KEYS = ("airframe", "mass_kg", "gravity_m_s2", "inertia_kg_m2", "effectiveness",
                  "thrust_max_n", "tau_up_s", "tau_down_s")
_CASCADE_GAINS = ("kp_pos", "kp_vel", "ki_vel", "kd_vel", "n_vel", "kp_att")
#: the order of the fingerprint in a design file
#: keys only some configurations have (left out where they do not apply)
_SERVO_KEYS = ("servo_tau_s", "servo_bounds_rad")
_ORDER = (*_AIRFRAME_KEYS, *_SERVO_KEYS, "mixer_effectiveness", "cascade_rate_hz", "rate_hz",
          *_CASCADE_GAINS, "rate_type", "rate_pid", "rate_design")
#: what each field belongs to, for the refusal
_LABELS = {**dict.fromkeys((*_AIRFRAME_KEYS, *_SERVO_KEYS), "airframe"),
           **dict.fromkeys(("ts_s", "cascade_rate_hz", "rate_hz"), "sample time"),
           **dict.fromkeys(_CASCADE_GAINS, "set of cascade gains"),
           "mixer_effectiveness": "mixer", "rate_type": "rate controller type",
           "rate_pid": "set of rate gains", "rate_design": "rate controller design"}


def _airframe_part(af) -> dict:
    p = make(airframe=af.name, mass_kg=af.mass, gravity_m_s2=af.gravity,
             inertia_kg_m2=af.inertia, effectiveness=af.effectiveness,
             thrust_max_n=af.thrust_max, tau_up_s=[x.tau_up for x in af.rotors],
             tau_down_s=[x.tau_down for x in af.rotors])
    if af.servos:
        p.update(make(servo_tau_s=[af.rotors[i].tilt.time_constant for i in af.servos],
                      servo_bounds_rad=[[af.rotors[i].tilt.angle_min,
                                         af.rotors[i].tilt.angle_max] for i in af.servos]))
    return p


def _mixer_part(effectiveness: str) -> dict:
    return {} if effectiveness == "airframe" else make(mixer_effectiveness=effectiveness)


def _cascade_part(rate_hz: float, gains) -> dict:
    return make(cascade_rate_hz=rate_hz, **{k: gains[k] for k in _CASCADE_GAINS})


def _rate_part(rate_hz: float, kind: str, params: dict, airframe: str | None) -> dict:
    """``params``: the rate controller's own options ({kp, ki, kd, n_filter} of the rate PID,
    {design} of a state-space controller)."""
    p = make(rate_hz=rate_hz, rate_type=str(kind),
             rate_pid={k: params[k] for k in ("kp", "ki", "kd", "n_filter")}
             if kind == "pid" else {})
    if kind == "statespace":
        p["rate_design"] = design_fingerprint(load_rate_design(params["design"], airframe)[0])
    return p


def fingerprint_params(config) -> dict:
    """Everything the linear model depends on, as plain lists (numbers to 12 significant
    digits, :func:`quad_control.fingerprint.num`)."""
    cp = config.cascade
    g = cp.gains
    gains = {**{k: getattr(g, k) for k in _CASCADE_GAINS[:-1]}, "kp_att": cp.kp_att}
    p = {**_airframe_part(config.airframe), **_mixer_part(config.mixer.effectiveness),
         **_cascade_part(cp.rate_hz, gains),
         **_rate_part(config.rate_hz, config.rate_type, config.rate_params,
                      config.airframe.name)}
    return {k: p[k] for k in _ORDER if k in p}


def save_design(path, result, config, extra: dict | None = None) -> Path:
    p = fingerprint_params(config)
    data = {
        "kind": "quad_control.aw design (paper 000 (17), Theorem 1)",
        "airframe": p["airframe"],
        "ts_s": 1.0 / config.cascade.rate_hz,
        "weights": [float(x) for x in result.weights],
        "vertices": np.asarray(result.vertices, float).tolist(),
        "gamma": float(result.gamma),
        "structure": result.structure,
        "solver": {"name": result.check.get("solver", "CLARABEL"), "status": result.status,
                   "time_s": round(float(result.solve_time), 3), **(result.check or {})},
        "coords": (f"xi = [x_p - x_rm (16), x_c - x_rm,c ({result.n_c}), x_aw (4), "
                   f"x_rm ({16 + result.n_c}), w (4)]"),
        "B_aw": np.asarray(result.B_aw).tolist(),
        "D_aw": np.asarray(result.D_aw).tolist(),
        # Lyapunov certificate: E = {xi : xi^T Q^-1 xi <= 1}, Q = S Q~ S (for the checks)
        "Q_scaled": None if getattr(result, "Q_scaled", None) is None
        else [[float(f"{x:.10g}") for x in row] for row in np.asarray(result.Q_scaled)],
        "state_scale": None if getattr(result, "scale", None) is None
        else [float(f"{x:.10g}") for x in np.asarray(result.scale)],
        "params_sha256": sha256(p),
        "params": p,
    }
    data.update(extra or {})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as fh:
        yaml.safe_dump(data, fh, sort_keys=False, width=110)
    return path


def resolve(name_or_path, airframe: str | None = None) -> Path:
    """The design file of a name or path (module docstring)."""
    text = str(name_or_path)
    p = Path(text)
    if not p.suffix and len(p.parts) == 1:
        tried = [AW_DIR / f"{text}.yaml"] + ([AW_DIR / f"{airframe}_{text}.yaml"]
                                             if airframe else [])
    else:
        tried = [p] + ([CONFIG_DIR.parent / p] if not p.is_absolute() else [])
    for c in tried:
        if c.is_file():
            return c
    raise InputError(f"aw design: no such file {text!r} (tried "
                     f"{', '.join(str(c) for c in tried)})")


def load_design(name_or_path, config=None, airframe: str | None = None) -> dict:
    """Read a design (``path``: the file read); with ``config``, refuse it unless it was made
    for that configuration (and look a name up for its airframe)."""
    if config is not None:
        airframe = config.airframe.name
    p = resolve(name_or_path, airframe)
    with p.open() as fh:
        data = yaml.safe_load(fh)
    for k in ("B_aw", "D_aw", "params", "params_sha256", "ts_s"):
        if k not in data:
            raise InputError(f"aw design {p}: missing key {k!r}")
    data["B_aw"] = np.asarray(data["B_aw"], float)
    data["D_aw"] = np.asarray(data["D_aw"], float)
    if (data["B_aw"].shape != (4, 4) or data["D_aw"].ndim != 2 or data["D_aw"].shape[1] != 4
            or data["D_aw"].shape[0] < 10):
        raise InputError(f"aw design {p}: B_aw must be 4 x 4 and D_aw (n_c + 4) x 4 with n_c = "
                         "6 + the rate controller's states")
    if np.any(data["D_aw"][-4:] != 0):
        raise InputError(f"aw design {p}: the v_y rows of D_aw must be zero (v_y = x_aw)")
    data["path"] = str(p)
    if config is not None:
        check_match(data, config, f"aw design {shown_path(p)}")
    return data


def _remake(data: dict) -> str:
    w = ",".join(f"{float(x):g}" for x in data.get("weights") or [])
    structure = data.get("structure", "block")
    opt = f" --structure {structure}" if structure != "block" else ""
    return (f"`quad synth-aw --scenario SCENARIO --weights {w}{opt} --out FILE.yaml` (SCENARIO: "
            "the experiment file of this configuration), then aw_design: FILE.yaml")


def _check(data: dict, now: dict, source: str, optional: tuple[str, ...] = ()) -> None:
    """The stored ``ts_s`` and ``params`` against ``now``: its fields, and the ``optional``
    ones (keys that some configurations leave out) whether either side has them (absent on
    one side is a difference: a design over C_RP refused for a rate PID, one for paper 001's
    mixer table refused for the airframe's own)."""
    stored = {"ts_s": data["ts_s"], **data["params"]}
    keys = [k for k in now if k in stored or k in optional]
    keys += [k for k in optional if k in stored and k not in keys]
    check({k: stored.get(k) for k in keys}, {k: now.get(k) for k in keys}, source=source,
          remake=_remake(data), labels=_LABELS,
          sealed=(data["params"], data["params_sha256"]))


def check_match(data: dict, config, source: str = "aw design") -> None:
    """Refuse the design ``data`` unless it was made for ``config`` (its airframe, gains and
    sample time)."""
    ts = 1.0 / config.cascade.rate_hz
    if abs(1.0 / config.rate_hz - ts) > 1e-12:
        raise InputError(f"{source}: the loop runs the cascade at {config.cascade.rate_hz} Hz and "
                         f"the rate loop at {config.rate_hz} Hz; the AW filter needs one rate")
    _check(data, {"ts_s": ts, **fingerprint_params(config)}, source,
           optional=(*_SERVO_KEYS, "mixer_effectiveness", "rate_design"))


def check_mixer(design, airframe: str, effectiveness: str) -> None:
    """Refuse the design unless it was made for the mixer's effectiveness (the nodes check
    the rest; the stack checks this across the mixer and the controllers before a run)."""
    data = load_design(design, airframe=airframe)
    _check(data, _mixer_part(str(effectiveness)),
           f"aw design {design!r} ({shown_path(data['path'])}, mixer)",
           optional=("mixer_effectiveness",))


def filter_for_node(design, node_name: str, params: dict):
    """A fresh :class:`~quad_control.aw.filter.LmiAntiWindup` for one node.

    ``params`` are the node's flattened parameters; the airframe they name and the node's own
    gains / rate must equal those the design was made for (clear error otherwise). Each node keeps
    its own copy of the filter, fed with the same q_X: the cascade node applies v_x[0:6] and
    v_y[0], the rate node v_x[6:] (its controller's states) and v_y[1:4]. The rate node's
    check includes its controller (type, the PID's gains or the state-space design's
    system); the mixer's effectiveness is the cascade node's to check (it is in the node's
    parameters as ``mixer_effectiveness`` when the loop passes it, else not checked here)."""
    if node_name not in ("cascade_controller", "rate_controller"):
        raise InputError(f"aw design: node {node_name!r} applies no AW slice")
    af_name = params.get("airframe")
    data = load_design(design, airframe=af_name)
    rate = float(params["rate_hz"])
    af = load_airframe(af_name if af_name else data["params"].get("airframe"))
    if node_name == "cascade_controller":
        part, optional = _cascade_part(rate, params), _SERVO_KEYS
    else:
        kind = str(params["type"])
        own = {k[len(kind) + 1:]: v for k, v in params.items() if k.startswith(kind + ".")}
        part, optional = _rate_part(rate, kind, own, af.name), (*_SERVO_KEYS, "rate_design")
    _check(data, {"ts_s": 1.0 / rate, **_airframe_part(af), **part},
           f"aw design {design!r} ({shown_path(data['path'])}, {node_name})", optional)
    return LmiAntiWindup(data["B_aw"], data["D_aw"][:-4], name=str(design))
