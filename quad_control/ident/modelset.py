"""Model sets as YAML files (``config/rate/<name>_model.yaml``) with a fingerprint of what they
were made for: the airframe (every value of its file), the experiment controller C_exp (type,
gains, rate) and the sample time. :func:`load_model_set` with an airframe and rate parameters
refuses a file made for another configuration, naming the values that differ (the pattern of
:mod:`quad_control.aw.design_io`)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import yaml

from quad_control.config import CONFIG_DIR, airframe_path
from quad_sim.validation import InputError

RATE_DIR = CONFIG_DIR / "rate"
KIND = "quad_control rate model set v1 (paper 001 (18)-(20), (38)-(40))"


def _flat(d, prefix=""):
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}{k}."))
    elif isinstance(d, list | tuple):
        if all(not isinstance(x, dict | list) for x in d):
            out[prefix[:-1]] = [_num(x) for x in d]
        else:
            for i, v in enumerate(d):
                out.update(_flat(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = _num(d)
    return out


def _num(x):
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    return float(f"{float(x):.12g}")


def _airframe_file(airframe: str):
    """The content of the airframe file (name or path); InputError when there is none."""
    p = airframe_path(airframe)
    if not p.is_file():
        raise InputError(f"airframe {airframe!r}: no such file {p}")
    with p.open() as fh:
        return yaml.safe_load(fh)


def airframe_values(airframe: str) -> dict:
    """The airframe file's values, flattened (``airframe.<key>``: numbers to 12 digits): what a
    fingerprint holds of the vehicle (model sets here, robust designs in
    :mod:`quad_control.robust.design_io`)."""
    return {f"airframe.{k}": v for k, v in _flat(_airframe_file(airframe)).items()}


def fingerprint(airframe: str, rate_params: dict) -> dict:
    """Airframe file values (flattened), C_exp and the sample time, as plain data."""
    af = _airframe_file(airframe)
    kind = str(rate_params["type"])
    ctrl = {k: ([_num(x) for x in v] if isinstance(v, list | tuple) else _num(v))
            for k, v in sorted(rate_params.items()) if k.startswith(kind + ".")}
    return {
        "airframe": str(af.get("name", Path(airframe).stem)) if isinstance(af, dict) else airframe,
        "airframe_params": airframe_values(airframe),
        "controller": {"type": kind, **{f"controller.{k}": v for k, v in ctrl.items()}},
        "dt_s": _num(1.0 / float(rate_params["rate_hz"])),
    }


def fingerprint_hash(fp: dict) -> str:
    """SHA-256 of a fingerprint's canonical JSON (sorted keys)."""
    return hashlib.sha256(json.dumps(fp, sort_keys=True).encode()).hexdigest()


def _diff(now: dict, made: dict) -> list[str]:
    a = {**now["airframe_params"], **now["controller"], "dt_s": now["dt_s"]}
    b = {**made.get("airframe_params", {}), **made.get("controller", {}),
         "dt_s": made.get("dt_s")}
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def cplx(a) -> dict:
    a = np.asarray(a)
    return {"re": np.round(a.real, 12).tolist(), "im": np.round(a.imag, 12).tolist()}


def uncplx(d) -> np.ndarray:
    return np.asarray(d["re"], float) + 1j * np.asarray(d["im"], float)


def save_model_set(path, data: dict, airframe: str, rate_params: dict) -> Path:
    fp = fingerprint(airframe, rate_params)
    out = {"kind": KIND, "airframe": fp["airframe"], "dt_s": fp["dt_s"],
           "fingerprint_sha256": fingerprint_hash(fp), **data, "fingerprint": fp}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = yaml.safe_dump(out, sort_keys=False, width=110)
    path.write_text(text)
    return path


def resolve(name_or_path) -> Path:
    p = Path(name_or_path)
    if not p.suffix:
        p = RATE_DIR / f"{name_or_path}_model.yaml"
    if not p.is_file():
        raise InputError(f"model set: no such file {p}")
    return p


def load_model_set(name_or_path, airframe: str | None = None,
                   rate_params: dict | None = None) -> dict:
    """Read a model set; with ``airframe`` and ``rate_params`` (flat ``rate_controller``
    parameters), refuse it unless it was made for them. Arrays are numpy on return."""
    p = resolve(name_or_path)
    with p.open() as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise InputError(f"model set {p}: not a {KIND!r} file")
    for k in ("model", "fingerprint", "fingerprint_sha256", "dt_s", "grid_hz", "gamma"):
        if k not in data:
            raise InputError(f"model set {p}: missing key {k!r}")
    if (airframe is None) != (rate_params is None):
        raise InputError("load_model_set: pass both airframe and rate_params, or neither")
    if airframe is not None:
        check_match(data, airframe, rate_params, str(p))
    m = data["model"]
    for k in ("A", "B", "C", "D"):
        m[k] = np.asarray(m[k], float)
    return data


def check_match(data: dict, airframe: str, rate_params: dict, source: str = "model set") -> None:
    now = fingerprint(airframe, rate_params)
    if fingerprint_hash(now) == data["fingerprint_sha256"]:
        return
    made = data["fingerprint"]
    diff = _diff(now, made)
    what = []
    if now["airframe"] != made.get("airframe") or any(k.startswith("airframe.") for k in diff):
        what.append(f"airframe ({made.get('airframe')!r} -> {now['airframe']!r})")
    if now["controller"].get("type") != made.get("controller", {}).get("type") \
            or any(k.startswith("controller.") for k in diff):
        what.append("controller C_exp")
    if "dt_s" in diff:
        what.append(f"sample time ({made.get('dt_s')} s -> {now['dt_s']} s)")
    raise InputError(f"{source}: made for another {', '.join(what) or 'configuration'}; "
                     f"differing: {diff[:20]}{' ...' if len(diff) > 20 else ''}. Re-run "
                     "`quad identify` and `quad fit-model` for this configuration")
