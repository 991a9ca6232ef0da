"""Variants as data: the built-in ones from config/variants.yaml (their overrides exactly as
before, so every reproduced number stays), variants a scenario defines under ``variants:``,
the refusals, and ``quad experiment`` refusing a variant whose AW design does not fit the gains
before any variant runs."""

from __future__ import annotations

import pytest

from quad_control.config import CONFIG_DIR, default_params
from quad_control.loop import variants
from quad_control.loop.configuration import build_config, node_parameters
from quad_control.loop.scenario import load_scenario, scenario_from_dict
from quad_sim.validation import InputError

#: the overrides of the built-in variants as they were hard-coded in loop/variants.py (the
#: mixer named by its method since the method/effectiveness split: sequential -> thrust_raising)
BUILTIN = {
    "baseline": {},
    "sequential_mixer": {"mixer": {"method": "thrust_raising"}},
    "aw_position": {"cascade_controller": {"aw_design": "position"},
                    "rate_controller": {"aw_design": "position"}},
    "aw_yaw": {"cascade_controller": {"aw_design": "yaw"},
               "rate_controller": {"aw_design": "yaw"}},
    "aw_equal": {"cascade_controller": {"aw_design": "equal"},
                 "rate_controller": {"aw_design": "equal"}},
}
SETPOINTS = [{"t_s": 0.0}, {"t_s": 0.1, "position_m": [0.0, 1.0, 0.0]}]


def _sc(**extra):
    return scenario_from_dict({"duration_s": 0.5, "setpoints": SETPOINTS, **extra})


#: the PX4 comparison variants (mixers and attitude law: test_mixer_px4.py, test_attitude_px4.py)
PX4 = ("px4_mixer", "px4_airmode1", "px4_airmode2", "px4_attitude", "px4_full", "px4_defaults")
#: paper 003's controllers, variants of the attitude_altitude stack
PAPER003 = ("aibc", "aibc_fixed", "tlc_pid", "tlc_pid_retuned", "integral_lqr")
#: the same controllers with their anti_windup option (beyond paper 003), after them
SAFE = ("aibc_safe", "tlc_pid_safe", "integral_lqr_safe")
#: paper 001's C_RP in the chain, with and without paper 000's AW over it
CHAIN = ("c_rp", "c_rp_aw_position", "c_rp_aw_yaw")


def test_builtin_variants_come_from_config_with_their_old_overrides():
    assert variants.VARIANTS_FILE == CONFIG_DIR / "variants.yaml"
    # the paper-000 variants keep their old overrides exactly (and their order); the PX4
    # comparison variants come after them
    assert {n: v.params for n, v in variants.VARIANTS.items() if n in BUILTIN} == BUILTIN
    assert list(variants.VARIANTS)[:len(BUILTIN)] == list(BUILTIN)
    assert set(variants.available_variants()) == set(BUILTIN) | set(PX4) | set(PAPER003) \
        | set(SAFE) | set(CHAIN)
    assert [n for n, v in variants.VARIANTS.items() if v.stack == "attitude_altitude"] \
        == [*PAPER003, *SAFE]
    for n in SAFE:  # the paper's variant plus the option, nothing else
        c = n.removesuffix("_safe")
        assert variants.VARIANTS[n].params == {"attitude_altitude_controller": {
            **variants.VARIANTS[c].params["attitude_altitude_controller"],
            f"{c}.anti_windup": True}}
    assert all(variants.VARIANTS[n].stack == "cascade_rate" for n in (*BUILTIN, *PX4, *CHAIN))
    assert all(variants.variant_description(n) for n in BUILTIN)
    assert variants.load_variants() == variants.VARIANTS


def test_scenario_defines_a_variant():
    sc = _sc(variants={"baseline": None,
                       "soft": {"description": "softer velocity loop",
                                "params": {"cascade_controller": {"kp_vel": [3.0, 3.0, 6.0]}}}})
    assert sc.variants == ("baseline", "soft")
    assert variants.available_variants(sc) == sorted([*BUILTIN, *PX4, *PAPER003, *SAFE,
                                                         *CHAIN, "soft"])
    assert variants.available_variants() == sorted([*BUILTIN, *PX4, *PAPER003, *SAFE,
                                                     *CHAIN])  # not global
    p = node_parameters(sc, "soft")
    assert p["cascade_controller"]["kp_vel"] == [3.0, 3.0, 6.0]
    assert node_parameters(sc)["cascade_controller"]["kp_vel"] == \
        default_params("cascade_controller")["kp_vel"]
    assert build_config(sc, "soft").variant == "soft"
    with pytest.raises(InputError, match="'soft' unknown"):
        node_parameters(_sc(), "soft")  # another scenario does not know it


def test_list_form_unchanged_and_checked():
    assert _sc().variants == ("baseline",)
    assert _sc(variants="aw_yaw").variants == ("aw_yaw",)
    assert _sc(variants=["baseline", "aw_position"]).variants == ("baseline", "aw_position")
    with pytest.raises(InputError, match=r"variants: 'nope' unknown, allowed: \["):
        _sc(variants=["baseline", "nope"])
    with pytest.raises(InputError, match=r"variants: 'nope' unknown"):
        _sc(variants={"nope": None})


@pytest.mark.parametrize("defs, match", [
    ({"aw_position": {"params": {"mixer": {"method": "thrust_raising"}}}},
     r"variants.aw_position: a built-in variant \(variants.yaml\) may not be redefined"),
    ({"a/b": {"params": {}}}, r"variant name 'a/b': allowed letters"),
    ({"x": [1, 2]}, r"variants.x: expected a mapping"),
    ({"x": {"parms": {}}}, r"variants.x: unknown key\(s\) \['parms'\]"),
    ({"x": {"params": {"mixer": "thrust_raising"}}},
     r"variants.x.params.mixer: expected a mapping"),
    ({"x": {"params": [1]}}, r"variants.x.params: expected a mapping"),
])
def test_bad_variant_definitions_refused(defs, match):
    with pytest.raises(InputError, match=match):
        _sc(variants=defs)


def test_a_defined_variant_is_checked_like_scenario_params():
    sc = _sc(variants={"x": {"params": {"dynamics_sim": {"duration_s": 3.0}}}})
    with pytest.raises(InputError, match=r"variant x: params.dynamics_sim.duration_s: set by the "
                                         r"scenario \(duration_s\)"):
        node_parameters(sc, "x")
    sc = _sc(variants={"x": {"params": {"mixer": {"method_": "thrust_raising"}}}})
    with pytest.raises(InputError, match=r"params.mixer: unknown parameter 'method_'"):
        node_parameters(sc, "x")
    sc = _sc(variants={"x": {"params": {"mixer": {"method": "thrust_raising"}}}},
             params={"mixer": {"method": "inverse"}})
    with pytest.raises(InputError, match=r"contradicts variant 'x'"):
        node_parameters(sc, "x")


def test_register_variant_validates():
    try:
        variants.register_variant("tmp_variant", "test", {"mixer": {"method": "thrust_raising"}})
        assert node_parameters(_sc(), "tmp_variant")["mixer"]["method"] == "thrust_raising"
        with pytest.raises(InputError, match=r"register_variant.bad.params.mixer: expected"):
            variants.register_variant("bad", "", {"mixer": ["x"]})  # params.mixer not a mapping
    finally:
        variants.VARIANTS.pop("tmp_variant", None)
        variants.VARIANTS.pop("bad", None)


MISFIT = """\
name: misfit
duration_s: 0.5
setpoints:
  - {t_s: 0.0}
  - {t_s: 0.1, position_m: [0, 1, 0]}
params:
  cascade_controller: {kp_pos: [1.2, 1.2, 1.2]}   # the shipped designs were made for 1.1
variants: [baseline, aw_position]
"""


@pytest.mark.parametrize("inprocess", [True, False], ids=["inprocess", "pipeline"])
def test_aw_misfit_refused_before_any_variant_runs(tmp_path, capsys, monkeypatch, inprocess):
    """baseline (fits) then aw_position (does not): exit 2 naming the variant, the output
    folder not created, and neither run started (the runners are replaced by tripwires)."""
    from quad_control.cli import main
    from quad_control.tools import experiment

    def tripwire(*a, **k):
        raise AssertionError("a variant ran before every variant was checked")

    for name in ("run_pipeline", "run_inprocess"):
        if hasattr(experiment, name):
            monkeypatch.setattr(experiment, name, tripwire)
    f = tmp_path / "misfit.yaml"
    f.write_text(MISFIT)
    out = tmp_path / "out"
    argv = ["experiment", str(f), "--variant", "baseline", "--variant", "aw_position",
            "--out", str(out)] + (["--inprocess"] if inprocess else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "variant aw_position" in err and "aw design 'position'" in err, err
    assert "kp_pos: [1.1, 1.1, 1.1] -> [1.2, 1.2, 1.2]" in err and "quad synth-aw" in err, err
    assert not out.exists()
    assert main(["experiment", str(f), "--out", str(out)]) == 2  # the scenario's own list
    assert "variant aw_position" in capsys.readouterr().err


def test_shipped_scenarios_still_resolve():
    for f in sorted((CONFIG_DIR / "experiments").glob("*.yaml")):
        sc = load_scenario(f)  # one format: setpoints or references
        for v in sc.variants:
            node_parameters(sc, v)
