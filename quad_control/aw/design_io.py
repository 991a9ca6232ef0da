"""AW designs as YAML files (``config/aw/*.yaml``) with a fingerprint of what they were made for.

A design stores B_aw, D_aw (16 x 4, v_y rows zero), gamma, W, the vertices, t_s, the airframe name
and a copy of every parameter the linearisation uses (mass, inertia, X, hover, T_max, motor lag,
cascade and rate gains) with its SHA-256. Loading against a running configuration recomputes the
fingerprint and refuses a mismatch, naming the parameters that differ.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import yaml

from quad_control.aw.filter import LmiAntiWindup
from quad_control.config import CONFIG_DIR, load_airframe
from quad_sim.validation import InputError

AW_DIR = CONFIG_DIR / "aw"


def fingerprint_params(config) -> dict:
    """Everything the linear model depends on, as plain lists (rounded to 12 significant digits)."""
    af = config.airframe
    cp = config.cascade
    g = cp.gains

    def r(a):
        return [float(f"{x:.12g}") for x in np.asarray(a, float).ravel()]

    return {
        "airframe": af.name,
        "mass_kg": r([af.mass])[0],
        "gravity_m_s2": r([af.gravity])[0],
        "inertia_kg_m2": r(af.inertia),
        "effectiveness": r(af.effectiveness),
        "thrust_max_n": r(af.thrust_max),
        "tau_up_s": r([x.tau_up for x in af.rotors]),
        "tau_down_s": r([x.tau_down for x in af.rotors]),
        "cascade_rate_hz": r([cp.rate_hz])[0],
        "rate_hz": r([config.rate_hz])[0],
        "kp_pos": r(g.kp_pos), "kp_vel": r(g.kp_vel), "ki_vel": r(g.ki_vel),
        "kd_vel": r(g.kd_vel), "n_vel": r(g.n_vel), "kp_att": r(cp.kp_att),
        "rate_type": str(config.rate_type),
        "rate_pid": {k: r(config.rate_params[k]) for k in ("kp", "ki", "kd", "n_filter")}
        if config.rate_type == "pid" else {},
    }


def params_hash(p: dict) -> str:
    return hashlib.sha256(json.dumps(p, sort_keys=True).encode()).hexdigest()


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
        "params_sha256": params_hash(p),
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
    """Read a design; with ``config``, refuse it unless it was made for that configuration."""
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
    if config is not None:
        check_match(data, config, str(p))
    return data


def check_match(data: dict, config, source: str = "aw design") -> None:
    ts = 1.0 / config.cascade.rate_hz
    if abs(1.0 / config.rate_hz - ts) > 1e-12:
        raise InputError(f"{source}: the loop runs the cascade at {config.cascade.rate_hz} Hz and "
                         f"the rate loop at {config.rate_hz} Hz; the AW filter needs one rate")
    if abs(float(data["ts_s"]) - ts) > 1e-12:
        raise InputError(f"{source}: designed for t_s = {data['ts_s']} s, the loop runs at "
                         f"t_s = {ts} s; re-run `quad synth-aw`")
    now = fingerprint_params(config)
    if params_hash(now) != data["params_sha256"]:
        made = data.get("params", {})
        diff = sorted(k for k in set(now) | set(made) if now.get(k) != made.get(k))
        raise InputError(
            f"{source}: made for airframe {made.get('airframe')!r} with other parameters than the "
            f"running configuration (airframe {now['airframe']!r}); differing: {diff}. Re-run "
            "`quad synth-aw` for this configuration")


#: fingerprint keys each node can check from its own parameters
_NODE_KEYS = {
    "cascade_controller": ("cascade_rate_hz", "kp_pos", "kp_vel", "ki_vel", "kd_vel", "n_vel",
                           "kp_att"),
    "rate_controller": ("rate_hz", "rate_type", "rate_pid"),
}
_AIRFRAME_KEYS = ("airframe", "mass_kg", "gravity_m_s2", "inertia_kg_m2", "effectiveness",
                  "thrust_max_n", "tau_up_s", "tau_down_s")


def filter_for_node(design, node_name: str, params: dict):
    """A fresh :class:`~quad_control.aw.filter.LmiAntiWindup` for one node.

    ``params`` are the node's flattened parameters; the airframe they name and the node's own
    gains / rate must equal those the design was made for (clear error otherwise). Each node keeps
    its own copy of the filter, fed with the same q_X: the cascade node applies v_x[0:6] and
    v_y[0], the rate node v_x[6:12] and v_y[1:4]."""
    data = load_design(design)
    made = data["params"]
    rate = float(params["rate_hz"])
    if abs(1.0 / rate - float(data["ts_s"])) > 1e-12:
        raise InputError(f"aw design {design!r}: made for t_s = {data['ts_s']} s, "
                         f"{node_name}.rate_hz = {rate} gives t_s = {1.0 / rate} s; re-run "
                         "`quad synth-aw`")
    af = load_airframe(params.get("airframe", made.get("airframe")))
    now: dict = {}

    def r(a):
        return [float(f"{x:.12g}") for x in np.asarray(a, float).ravel()]

    now.update({"airframe": af.name, "mass_kg": r([af.mass])[0],
                "gravity_m_s2": r([af.gravity])[0], "inertia_kg_m2": r(af.inertia),
                "effectiveness": r(af.effectiveness), "thrust_max_n": r(af.thrust_max),
                "tau_up_s": r([x.tau_up for x in af.rotors]),
                "tau_down_s": r([x.tau_down for x in af.rotors])})
    if node_name == "cascade_controller":
        now["cascade_rate_hz"] = r([rate])[0]
        for k in ("kp_pos", "kp_vel", "ki_vel", "kd_vel", "n_vel", "kp_att"):
            now[k] = r(params[k])
    elif node_name == "rate_controller":
        now["rate_hz"] = r([rate])[0]
        now["rate_type"] = str(params["type"])
        now["rate_pid"] = {k: r(params[f"pid.{k}"]) for k in ("kp", "ki", "kd", "n_filter")}
    else:
        raise InputError(f"aw design: node {node_name!r} applies no AW slice")
    keys = _AIRFRAME_KEYS + _NODE_KEYS[node_name]
    diff = [k for k in keys if now.get(k) != made.get(k)]
    if diff:
        raise InputError(f"aw design {design!r}: made for airframe {made.get('airframe')!r} and "
                         f"other {node_name} parameters than the running ones; differing: {diff}."
                         " Re-run `quad synth-aw` for this configuration")
    return LmiAntiWindup(data["B_aw"], data["D_aw"][:12], name=str(design))
