"""Model sets as YAML files (``config/rate/<name>_model.yaml``) with a fingerprint of what they
were made for: the airframe (every value of its file), the experiment controller C_exp (type,
gains, rate) and the sample time. :func:`load_model_set` with an airframe and rate parameters
refuses a file made for another configuration, naming the values that differ
(:mod:`quad_control.fingerprint`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from quad_control.config import CONFIG_DIR
from quad_control.fingerprint import airframe_values, check, make, sha256, shown_path
from quad_sim.validation import InputError

RATE_DIR = CONFIG_DIR / "rate"
KIND = "quad_control rate model set v1 (paper 001 (18)-(20), (38)-(40))"
#: what each fingerprint field belongs to, for the refusal
_LABELS = {"airframe": "airframe", "controller": "controller C_exp", "dt_s": "sample time"}


def fingerprint(airframe: str, rate_params: dict) -> dict:
    """Airframe file values (flattened), C_exp and the sample time, as plain data."""
    vals = airframe_values(airframe)
    kind = str(rate_params["type"])
    ctrl = {f"controller.{k}": v for k, v in sorted(rate_params.items())
            if k.startswith(kind + ".")}
    return make(airframe=str(vals.get("airframe.name", Path(airframe).stem)),
                airframe_params=vals, controller={"type": kind, **ctrl},
                dt_s=1.0 / float(rate_params["rate_hz"]))


def cplx(a) -> dict:
    a = np.asarray(a)
    return {"re": np.round(a.real, 12).tolist(), "im": np.round(a.imag, 12).tolist()}


def uncplx(d) -> np.ndarray:
    return np.asarray(d["re"], float) + 1j * np.asarray(d["im"], float)


def save_model_set(path, data: dict, airframe: str, rate_params: dict) -> Path:
    fp = fingerprint(airframe, rate_params)
    out = {"kind": KIND, "airframe": fp["airframe"], "dt_s": fp["dt_s"],
           "fingerprint_sha256": sha256(fp), **data, "fingerprint": fp}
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
    """Read a model set (``path``: the file read); with ``airframe`` and ``rate_params`` (flat
    ``rate_controller`` parameters), refuse it unless it was made for them. Arrays are numpy
    on return."""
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
    data["path"] = str(p)
    if airframe is not None:
        check_match(data, airframe, rate_params, f"model set {shown_path(p)}")
    m = data["model"]
    for k in ("A", "B", "C", "D"):
        m[k] = np.asarray(m[k], float)
    return data


def check_match(data: dict, airframe: str, rate_params: dict, source: str = "model set") -> None:
    """Refuse the model set ``data`` unless it was made for ``airframe``, C_exp (flat
    ``rate_controller`` parameters ``rate_params``) and their sample time."""
    check(data["fingerprint"], fingerprint(airframe, rate_params), source=source,
          remake="`quad identify` with this configuration, then `quad fit-model FRF [FRF ...] "
                 "--out FILE.yaml`", labels=_LABELS,
          sealed=(data["fingerprint"], data["fingerprint_sha256"]))
