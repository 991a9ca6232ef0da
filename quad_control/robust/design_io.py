"""The fingerprint of a synthesised rate controller and its checks
(:mod:`quad_control.fingerprint`).

A design file of :mod:`quad_control.rate.statespace` written by ``quad synth-rate`` carries::

    fingerprint:
      airframe: tiltquad
      airframe_sha256: ...                             # of airframe_params
      dt_s: 0.004                                      # rate-loop sample time [s]
      model_file: config/rate/tiltquad_model.yaml      # the model set it was designed on
      model_file_sha256: ...                           # SHA-256 of its content (P^, weights,
                                                       # grid, gamma, W_gamma)
      model_fingerprint_sha256: ...                    # the model set's own fingerprint
      airframe_params: {airframe.mass_kg: 2.7, ...}   # every value of the airframe file

:func:`check_design` refuses it for another airframe (naming the values that differ) or sample
time; :func:`check_model` for another model file (the stored Table 1 figures would no longer
be those of this design).
"""

from __future__ import annotations

from quad_control.fingerprint import airframe_values, check, make, sha256, shown_path
from quad_sim.validation import InputError

#: what each fingerprint field belongs to, for the refusal
_LABELS = {"airframe": "airframe", "dt_s": "sample time", "model_file_sha256": "model set"}


def make_fingerprint(prob) -> dict:
    vals = airframe_values(prob.airframe)
    return make(airframe=prob.airframe, airframe_sha256=sha256(vals), dt_s=prob.dt,
                model_file=shown_path(prob.model_path),
                model_file_sha256=prob.model_file_sha256,
                model_fingerprint_sha256=prob.model_sha256, airframe_params=vals)


def remake(airframe: str, model=None) -> str:
    """How to make a design for ``airframe`` (on the model set ``model``)."""
    on = f" --model {shown_path(model)}" if model else ""
    return (f"`quad synth-rate --airframe {airframe}{on} --out FILE.yaml`, then "
            "statespace.design: FILE.yaml")


def check_design(fp: dict, airframe: str, dt: float, source: str) -> None:
    """Refuse a design fingerprint made for another airframe, airframe file or sample time (the
    parts of ``fp`` it holds; an airframe given by path only is checked by name)."""
    try:
        vals = airframe_values(airframe)
    except InputError:
        vals = None
    now = {"airframe": airframe, "dt_s": dt, "airframe_params": vals}
    keys = [k for k in now if fp.get(k) is not None and (k != "airframe_params" or vals)]
    sealed = (fp["airframe_params"], fp["airframe_sha256"]) \
        if fp.get("airframe_sha256") and fp.get("airframe_params") is not None else None
    check({k: fp[k] for k in keys}, {k: now[k] for k in keys}, source=source,
          remake=remake(airframe), labels=_LABELS, sealed=sealed)


def check_model(fp: dict, prob, source: str) -> None:
    """Refuse a design made on another model-set file than ``prob``'s (by its content's
    SHA-256, wherever the file lies)."""
    if fp.get("model_file_sha256") is None:
        return
    check({"model_file_sha256": fp["model_file_sha256"]},
          {"model_file_sha256": prob.model_file_sha256}, source=source,
          remake=remake(prob.airframe, prob.model_path),
          labels=_LABELS)
