"""The fingerprint of a synthesised rate controller and its check (the pattern of
:mod:`quad_control.aw.design_io` and :mod:`quad_control.ident.modelset`).

A design file of :mod:`quad_control.rate.statespace` written by ``quad synth-rate`` carries::

    fingerprint:
      airframe: tiltquad
      airframe_params: {airframe.mass_kg: 2.7, ...}   # every value of the airframe file
      airframe_sha256: ...                             # of airframe_params
      dt_s: 0.004                                      # rate-loop sample time [s]
      model_file: config/rate/tiltquad_model.yaml      # the model set it was designed on
      model_file_sha256: ...                           # SHA-256 of its content (P^, weights,
                                                       # grid, gamma, W_gamma)
      model_fingerprint_sha256: ...                    # the model set's own fingerprint

:func:`check_design` refuses it for another airframe (naming the values that differ) or sample
time; :func:`check_model` for another model file (the stored Table 1 figures would no longer
be those of this design).
"""

from __future__ import annotations

from pathlib import Path

from quad_control.ident.modelset import airframe_values
from quad_control.ident.modelset import fingerprint_hash as _sha
from quad_sim.validation import InputError


def make_fingerprint(prob) -> dict:
    vals = airframe_values(prob.airframe)
    try:
        mf = str(Path(prob.model_path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        mf = str(prob.model_path)
    return {"airframe": prob.airframe, "airframe_sha256": _sha(vals), "dt_s": prob.dt,
            "model_file": mf, "model_file_sha256": prob.model_file_sha256,
            "model_fingerprint_sha256": prob.model_sha256, "airframe_params": vals}


def check_design(fp: dict, airframe: str, dt: float, source: str) -> None:
    """Refuse a design fingerprint made for another airframe file or sample time."""
    if abs(float(fp.get("dt_s", dt)) - dt) > 1e-12:
        raise InputError(f"{source}: made for the sample time {fp.get('dt_s')} s, the rate loop "
                         f"runs at {dt} s; re-run `quad synth-rate`")
    if fp.get("airframe") not in (None, airframe):
        raise InputError(f"{source}: made for airframe {fp.get('airframe')!r}, this is "
                         f"{airframe!r}")
    try:
        now = airframe_values(airframe)
    except InputError:
        return                          # an airframe given by path only: the name was checked
    if fp.get("airframe_sha256") and _sha(now) != fp["airframe_sha256"]:
        made = fp.get("airframe_params", {})
        diff = sorted(k for k in set(now) | set(made) if now.get(k) != made.get(k))
        raise InputError(f"{source}: made for another {airframe!r} airframe file; differing: "
                         f"{diff[:12]}{' ...' if len(diff) > 12 else ''}. Re-run "
                         "`quad synth-rate` for this airframe")


def check_model(fp: dict, prob, source: str) -> None:
    """Refuse a design made on another model-set file than ``prob``'s."""
    if fp.get("model_file_sha256") not in (None, prob.model_file_sha256):
        raise InputError(f"{source}: designed on another model set ({fp.get('model_file')}, "
                         f"SHA-256 {str(fp.get('model_file_sha256'))[:12]}...), not "
                         f"{prob.model_path} ({prob.model_file_sha256[:12]}...); re-run "
                         "`quad synth-rate`")
