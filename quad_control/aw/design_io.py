"""AW designs as YAML files (``config/aw/*.yaml``) with a fingerprint of what they were made for.

A design stores B_aw, D_aw (16 x 4, v_y rows zero), gamma, W, the vertices, t_s (``ts_s``), the
airframe name and, as its fingerprint (:mod:`quad_control.fingerprint`), a copy of every
parameter the linearisation uses (``params``: mass, inertia, X, hover, T_max, motor lag,
cascade and rate gains) with its SHA-256 (``params_sha256``). Loading against a running
configuration rebuilds the fingerprint and refuses a mismatch, naming the parameters that differ
with their values then and now and the ``quad synth-aw`` command that remakes the design.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from quad_control.aw.filter import LmiAntiWindup
from quad_control.config import CONFIG_DIR, load_airframe
from quad_control.fingerprint import check, make, sha256, shown_path
from quad_sim.validation import InputError

AW_DIR = CONFIG_DIR / "aw"

_AIRFRAME_KEYS = ("airframe", "mass_kg", "gravity_m_s2", "inertia_kg_m2", "effectiveness",
                  "thrust_max_n", "tau_up_s", "tau_down_s")
_CASCADE_GAINS = ("kp_pos", "kp_vel", "ki_vel", "kd_vel", "n_vel", "kp_att")
#: the order of the fingerprint in a design file
_ORDER = (*_AIRFRAME_KEYS, "cascade_rate_hz", "rate_hz", *_CASCADE_GAINS, "rate_type", "rate_pid")
#: what each field belongs to, for the refusal
_LABELS = {**dict.fromkeys(_AIRFRAME_KEYS, "airframe"),
           **dict.fromkeys(("ts_s", "cascade_rate_hz", "rate_hz"), "sample time"),
           **dict.fromkeys(_CASCADE_GAINS, "set of cascade gains"),
           "rate_type": "rate controller type", "rate_pid": "set of rate gains"}


def _airframe_part(af) -> dict:
    return make(airframe=af.name, mass_kg=af.mass, gravity_m_s2=af.gravity,
                inertia_kg_m2=af.inertia, effectiveness=af.effectiveness,
                thrust_max_n=af.thrust_max, tau_up_s=[x.tau_up for x in af.rotors],
                tau_down_s=[x.tau_down for x in af.rotors])


def _cascade_part(rate_hz: float, gains) -> dict:
    return make(cascade_rate_hz=rate_hz, **{k: gains[k] for k in _CASCADE_GAINS})


def _rate_part(rate_hz: float, kind: str, pid) -> dict:
    """``pid``: {kp, ki, kd, n_filter} of the rate PID (read only when ``kind`` is pid)."""
    return make(rate_hz=rate_hz, rate_type=str(kind),
                rate_pid={k: pid[k] for k in ("kp", "ki", "kd", "n_filter")}
                if kind == "pid" else {})


def fingerprint_params(config) -> dict:
    """Everything the linear model depends on, as plain lists (numbers to 12 significant
    digits, :func:`quad_control.fingerprint.num`)."""
    cp = config.cascade
    g = cp.gains
    gains = {**{k: getattr(g, k) for k in _CASCADE_GAINS[:-1]}, "kp_att": cp.kp_att}
    p = {**_airframe_part(config.airframe), **_cascade_part(cp.rate_hz, gains),
         **_rate_part(config.rate_hz, config.rate_type, config.rate_params)}
    return {k: p[k] for k in _ORDER}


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
        "coords": "xi = [x_p - x_rm (16), x_c - x_rm,c (12), x_aw (4), x_rm (28), w (4)]",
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


def resolve(name_or_path) -> Path:
    p = Path(name_or_path)
    if not p.suffix:
        p = AW_DIR / f"{name_or_path}.yaml"
    if not p.is_file():
        raise InputError(f"aw design: no such file {p}")
    return p


def load_design(name_or_path, config=None) -> dict:
    """Read a design (``path``: the file read); with ``config``, refuse it unless it was made
    for that configuration."""
    p = resolve(name_or_path)
    with p.open() as fh:
        data = yaml.safe_load(fh)
    for k in ("B_aw", "D_aw", "params", "params_sha256", "ts_s"):
        if k not in data:
            raise InputError(f"aw design {p}: missing key {k!r}")
    data["B_aw"] = np.asarray(data["B_aw"], float)
    data["D_aw"] = np.asarray(data["D_aw"], float)
    if data["B_aw"].shape != (4, 4) or data["D_aw"].shape != (16, 4):
        raise InputError(f"aw design {p}: B_aw must be 4x4 and D_aw 16x4")
    if np.any(data["D_aw"][12:] != 0):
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


def _check(data: dict, now: dict, source: str) -> None:
    """The stored ``ts_s`` and ``params`` against ``now`` (its fields only)."""
    stored = {"ts_s": data["ts_s"], **data["params"]}
    check({k: stored[k] for k in now if k in stored}, now, source=source,
          remake=_remake(data), labels=_LABELS,
          sealed=(data["params"], data["params_sha256"]))


def check_match(data: dict, config, source: str = "aw design") -> None:
    """Refuse the design ``data`` unless it was made for ``config`` (its airframe, gains and
    sample time)."""
    ts = 1.0 / config.cascade.rate_hz
    if abs(1.0 / config.rate_hz - ts) > 1e-12:
        raise InputError(f"{source}: the loop runs the cascade at {config.cascade.rate_hz} Hz and "
                         f"the rate loop at {config.rate_hz} Hz; the AW filter needs one rate")
    _check(data, {"ts_s": ts, **fingerprint_params(config)}, source)


def filter_for_node(design, node_name: str, params: dict):
    """A fresh :class:`~quad_control.aw.filter.LmiAntiWindup` for one node.

    ``params`` are the node's flattened parameters; the airframe they name and the node's own
    gains / rate must equal those the design was made for (clear error otherwise). Each node keeps
    its own copy of the filter, fed with the same q_X: the cascade node applies v_x[0:6] and
    v_y[0], the rate node v_x[6:12] and v_y[1:4]."""
    if node_name not in ("cascade_controller", "rate_controller"):
        raise InputError(f"aw design: node {node_name!r} applies no AW slice")
    data = load_design(design)
    rate = float(params["rate_hz"])
    af = load_airframe(params.get("airframe", data["params"].get("airframe")))
    if node_name == "cascade_controller":
        part = _cascade_part(rate, params)
    else:
        part = _rate_part(rate, params["type"], {k: params[f"pid.{k}"]
                                                 for k in ("kp", "ki", "kd", "n_filter")})
    _check(data, {"ts_s": 1.0 / rate, **_airframe_part(af), **part},
           f"aw design {design!r} ({shown_path(data['path'])}, {node_name})")
    return LmiAntiWindup(data["B_aw"], data["D_aw"][:12], name=str(design))
