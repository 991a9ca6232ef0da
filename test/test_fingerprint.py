"""The one fingerprint helper (quad_control.fingerprint) and the refusal it gives for each design
kind: an AW design, a model set, a rate-controller design of ``quad synth-rate``."""

from __future__ import annotations

import copy
import hashlib

import numpy as np
import pytest
import yaml

from quad_control import fingerprint as fpr
from quad_control.config import CONFIG_DIR, default_params
from quad_sim.validation import InputError

RATE = CONFIG_DIR / "rate"


def test_make_rounds_numbers_flattens_arrays_and_keeps_the_rest():
    fp = fpr.make(dt_s=1.0 / 250.0, gains=np.array([[0.1, 0.2], [0.3, 1 / 3]]),
                  ctrl={"type": "pid", "kp": (1, 2.000000000000001)}, name="x500", flag=True,
                  none=None)
    assert fp == {"dt_s": 0.004, "gains": [0.1, 0.2, 0.3, 0.333333333333],
                  "ctrl": {"type": "pid", "kp": [1.0, 2.0]}, "name": "x500", "flag": True,
                  "none": None}
    assert list(fp) == ["dt_s", "gains", "ctrl", "name", "flag", "none"]   # the parts' order
    assert fpr.make(**fp) == fp                                           # idempotent


def test_sha256_is_canonical_and_stable():
    a = {"b": [1.0, 2.0], "a": {"y": "s", "x": 0.004}}
    b = {"a": {"x": 0.004, "y": "s"}, "b": [1.0, 2.0]}
    assert fpr.sha256(a) == fpr.sha256(b)
    # the digest the design files have always stored: SHA-256 of the sorted-keys JSON
    assert fpr.sha256(b) == hashlib.sha256(b'{"a": {"x": 0.004, "y": "s"}, "b": [1.0, 2.0]}'
                                           ).hexdigest()
    assert fpr.sha256({"x": np.float64(1.0)}) == fpr.sha256({"x": 1.0})


def test_fields_and_differences():
    made = {"airframe": "x500", "airframe_params": {"airframe.mass_kg": 2.0},
            "controller": {"type": "pid", "controller.pid.kp": [0.3, 0.3]}, "rate_pid": {
                "kp": [0.3]}, "dt_s": 0.004}
    assert list(fpr.fields(made)) == ["airframe", "airframe.mass_kg", "controller.type",
                                      "controller.pid.kp", "rate_pid.kp", "dt_s"]
    now = copy.deepcopy(made)
    now["dt_s"] = 1.0 / 250.0 * (1 + 1e-15)          # equal to 12 significant digits
    assert fpr.differences(made, now) == []
    now["airframe_params"]["airframe.mass_kg"] = 2.2
    now["extra"] = 1.0
    del now["rate_pid"]
    assert fpr.differences(made, now) == [("airframe.mass_kg", 2.0, 2.2),
                                          ("rate_pid.kp", [0.3], fpr.MISSING),
                                          ("extra", fpr.MISSING, 1.0)]
    assert fpr.differences({"a": 1.0}, {"a": "1.0"}) == [("a", 1.0, "1.0")]
    assert fpr.differences({"a": [1.0, 2.0]}, {"a": [1.0]}) == [("a", [1.0, 2.0], [1.0])]


def test_check_one_error_style():
    made = {"airframe": "x500", "dt_s": 0.004, "gains": {"kp": [0.3, 0.3, 0.25]}}
    now = {"airframe": "x500", "dt_s": 0.002, "gains": {"kp": [0.31, 0.3, 0.25]}}
    fpr.check(made, copy.deepcopy(made), source="design d.yaml", remake="`make it`")
    with pytest.raises(fpr.MismatchError) as e:
        fpr.check(made, now, source="design d.yaml", remake="`make it`",
                  labels={"dt_s": "sample time", "gains": "set of gains"})
    msg = str(e.value)
    assert msg == ("design d.yaml: made for another sample time, set of gains; differing "
                   "(then -> now): dt_s: 0.004 -> 0.002; gains.kp: [0.3, 0.3, 0.25] -> "
                   "[0.31, 0.3, 0.25]. Remake it for this configuration: `make it`")
    assert isinstance(e.value, InputError) and e.value.source == "design d.yaml"
    assert [d[0] for d in e.value.differences] == ["dt_s", "gains.kp"]
    # many differences: the first SHOWN with values, then a count (all on the exception)
    big_made = {f"v{i}": float(i) for i in range(20)}
    big_now = {f"v{i}": float(i + 1) for i in range(20)}
    with pytest.raises(fpr.MismatchError, match=r"v11: 11\.0 -> 12\.0; and 8 more\. Remake"):
        fpr.check(big_made, big_now, source="s", remake="r")
    # a stored fingerprint edited after its hash was taken
    with pytest.raises(fpr.MismatchError, match=r"s: its fingerprint no longer matches its "
                                                r"stored SHA-256 abcdefabcdef\.\.\."):
        fpr.check(made, made, source="s", remake="r", sealed=(made, "abcdef" * 10 + "abcd"))
    fpr.check(made, made, source="s", remake="r", sealed=(made, fpr.sha256(made)))


def test_airframe_values():
    v = fpr.airframe_values("x500")
    assert v["airframe.name"] == "x500" and v["airframe.mass_kg"] == 2.0
    assert v["airframe.rotors.0.thrust_max_n"] == 8.55
    assert v == fpr.airframe_values(CONFIG_DIR / "airframes" / "x500.yaml")
    with pytest.raises(InputError, match="no such file"):
        fpr.airframe_values("nope")


# --------------------------------------------------------------------------- the design kinds
def test_aw_design_refused_naming_the_field():
    from quad_control.aw.design_io import check_match, filter_for_node, load_design
    from quad_control.loop.configuration import build_config
    from quad_control.loop.scenario import load_scenario

    cfg = build_config(load_scenario(CONFIG_DIR / "experiments" / "paper000_step.yaml"))
    d = load_design("position", cfg)             # the shipped design passes
    assert fpr.sha256(d["params"]) == d["params_sha256"]
    params = dict(cfg.node_params["rate_controller"], **{"pid.ki": [0.3, 0.35, 0.1]})
    with pytest.raises(fpr.MismatchError, match=r"aw design 'position' \(config/aw/position\.yaml"
                                                r", rate_controller\): made for another set of "
                                                r"rate gains; differing \(then -> now\): "
                                                r"rate_pid\.ki: \[0\.3, 0\.3, 0\.1\] -> \[0\.3, "
                                                r"0\.35, 0\.1\]\. Remake .*quad synth-aw"):
        filter_for_node("position", "rate_controller", params)
    d2 = copy.deepcopy(d)
    d2["ts_s"] = 0.002
    with pytest.raises(fpr.MismatchError, match=r"another sample time; .*ts_s: 0\.002 -> 0\.004"):
        check_match(d2, cfg, "aw design x")


def test_model_set_refused_naming_the_field(tmp_path):
    from quad_control.ident.modelset import fingerprint, load_model_set, save_model_set

    params = default_params("rate_controller")
    data = yaml.safe_load((RATE / "x500_model.yaml").read_text())
    # the builder gives the shipped file's fingerprint and hash (made with these parameters)
    assert fingerprint("x500", params) == data["fingerprint"]
    assert fpr.sha256(data["fingerprint"]) == data["fingerprint_sha256"]
    out = save_model_set(tmp_path / "m.yaml", {"model": {k: [[0.0]] for k in "ABCD"},
                                               "grid_hz": [1.0], "gamma": 0.1}, "x500", params)
    load_model_set(out, "x500", params)
    with pytest.raises(fpr.MismatchError, match=r"model set .*m\.yaml: made for another "
                                                r"controller C_exp; differing \(then -> now\): "
                                                r"controller\.pid\.kd: \[0\.004, 0\.004, 0\.0\] "
                                                r"-> \[0\.0, 0\.004, 0\.0\]\. Remake .*quad "
                                                r"fit-model"):
        load_model_set(out, "x500", dict(params, **{"pid.kd": [0.0, 0.004, 0.0]}))


def test_rate_design_refused_naming_the_field():
    from quad_control.robust.design_io import check_design

    data = yaml.safe_load((RATE / "tiltquad_robust.yaml").read_text())
    fp = data["fingerprint"]
    check_design(fp, "tiltquad", 0.004, "design t")
    fp2 = copy.deepcopy(fp)
    fp2["airframe_params"]["airframe.rotors.2.tau_up_s"] = 0.03
    fp2["airframe_sha256"] = fpr.sha256(fp2["airframe_params"])
    with pytest.raises(fpr.MismatchError) as e:
        check_design(fp2, "tiltquad", 0.004, "design t")
    assert [d[0] for d in e.value.differences] == ["airframe.rotors.2.tau_up_s"]
    assert "made for another airframe" in str(e.value) and "quad synth-rate --airframe " \
        "tiltquad" in str(e.value)
