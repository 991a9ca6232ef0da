"""The parameter schema (quad_control/schema.py): the generated config files, the field checks,
the ROS descriptors built from it, and a node started with typed-by-hand parameters."""

from __future__ import annotations

import math
import time

import pytest

from quad_control import schema
from quad_control.config import CONFIG_DIR, load_node_params
from quad_control.schema import SCHEMAS, check, schema_of
from quad_sim.validation import InputError


def _typed(d: dict) -> list:
    """Names, values and types (list entries included), in order: what must not change."""
    return [(k, type(v).__name__, v,
             [type(e).__name__ for e in v] if isinstance(v, list) else None)
            for k, v in d.items()]


# ---------------------------------------------------------------------------- config files
@pytest.mark.parametrize("node", list(SCHEMAS))
def test_schema_round_trips_to_its_config_file(node, tmp_path):
    shipped = CONFIG_DIR / f"{node}.yaml"
    assert shipped.read_text() == schema.to_yaml(node), \
        f"{shipped} is stale: python -m quad_control.schema --write-config"
    assert _typed(load_node_params(shipped, node)) == _typed(SCHEMAS[node].defaults())
    schema.write_config(tmp_path, [node])
    assert _typed(load_node_params(tmp_path / f"{node}.yaml", node)) == \
        _typed(SCHEMAS[node].defaults())


def test_check_command_passes_and_spots_a_stale_file(tmp_path, capsys):
    assert schema.main(["--check"]) == 0
    schema.write_config(tmp_path)
    assert schema.main(["--check", "--config-dir", str(tmp_path)]) == 0
    f = tmp_path / "mixer.yaml"
    f.write_text(f.read_text().replace("method: inverse", "method: thrust_raising"))
    assert schema.main(["--check", "--config-dir", str(tmp_path)]) == 1
    assert "mixer.yaml" in capsys.readouterr().err
    assert schema.main(["--write-config", "--config-dir", str(tmp_path)]) == 0
    assert schema.differing_configs(tmp_path) == []


def test_every_generated_comment_gives_unit_range_and_read_only():
    text = schema.to_yaml("cascade_controller")
    assert "# [Hz] cascade frequency; range [1, 10000]; read-only\n    rate_hz: 250.0" in text
    assert "each in [0, 10000]" in text and "(0, 10]" in text
    assert max(len(line) for line in text.splitlines()) <= 100


# ---------------------------------------------------------------------------- check
def test_typo_is_refused_with_the_close_match():
    with pytest.raises(InputError) as e:
        check("cascade_controller", {"kp_poss": [1.0, 1.0, 1.0]})
    msg = str(e.value)
    assert "cascade_controller" in msg and "'kp_poss'" in msg and "did you mean kp_pos" in msg


def test_unknown_name_without_close_match_lists_the_allowed_ones():
    with pytest.raises(InputError, match=r"allowed: airframe, effectiveness, method, "
                                         r"realtime_priority, sequential_desaturation\.airmode, "
                                         r"sync"):
        check("mixer", {"zzz": 1})


def test_unknown_node_is_refused():
    with pytest.raises(InputError, match="did you mean mixer"):
        schema_of("mixxer")


@pytest.mark.parametrize(("node", "values", "needles"), [
    ("cascade_controller", {"rate_hz": 0.5}, ["cascade_controller.rate_hz", "0.5", "[1.0, "]),
    ("cascade_controller", {"kp_pos": [1.0, 1.0, -2.0]},
     ["cascade_controller.kp_pos[2]", "-2.0", "[0.0, 10000.0]"]),
    ("cascade_controller", {"kp_vel": [4.0, math.nan, 8.0]}, ["kp_vel[1]", "nan"]),
    ("cascade_controller", {"estimator.mocap_position_std": 0.0},
     ["cascade_controller.estimator.mocap_position_std", "0.0", "(0.0, 10.0]"]),
    ("sensor_emulator", {"mocap.dropout_probability": 1.5},
     ["sensor_emulator.mocap.dropout_probability", "1.5", "[0.0, 1.0]"]),
    ("bag_recorder", {"queue_depth": 0}, ["bag_recorder.queue_depth", "0", "[1, 1000000]"]),
    ("dynamics_sim", {"initial_position": [0.0, 0.0]},
     ["dynamics_sim.initial_position", "expected 3 entries, got 2"]),
    ("dynamics_sim", {"mode": "fast"}, ["dynamics_sim.mode", "'fast'", "lockstep, realtime"]),
    ("rate_controller", {"pid.kp": [0.3, 0.3, -1.0]}, ["rate_controller.pid.kp[2]", "[0.0"]),
])
def test_out_of_range_names_the_field_the_value_and_the_bound(node, values, needles):
    with pytest.raises(InputError) as e:
        check(node, values)
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


@pytest.mark.parametrize(("node", "values"), [
    ("cascade_controller", {"rate_hz": True}),
    ("cascade_controller", {"rate_hz": "250"}),
    ("cascade_controller", {"kp_pos": [1.0, "1", 1.0]}),
    ("cascade_controller", {"kp_pos": 1.0}),
    ("cascade_controller", {"airframe": 500}),
    ("bag_recorder", {"queue_depth": 100.0}),
    ("bag_recorder", {"topics": ["/a", 3]}),
    ("dynamics_sim", {"publish_clock": 1}),
])
def test_wrong_type_is_refused_naming_the_field(node, values):
    (name,) = values
    with pytest.raises(InputError, match=f"{node}.{name}"):
        check(node, values)


def test_int_for_float_is_accepted_and_converted():
    p = check("cascade_controller", {"rate_hz": 250, "kp_pos": [0.9, 0.9, 1],
                                     "kp_vel": [4, 4, 8]})
    assert p["rate_hz"] == 250.0 and type(p["rate_hz"]) is float
    assert p["kp_pos"] == [0.9, 0.9, 1.0] and [type(x) for x in p["kp_pos"]] == [float] * 3
    assert [type(x) for x in p["kp_vel"]] == [float] * 3


def test_missing_keys_get_the_defaults():
    for node, s in SCHEMAS.items():
        assert _typed(check(node, {})) == _typed(s.defaults()), node
    p = check("mixer", {"method": "thrust_raising"})
    assert p == {"sync": "lockstep", "realtime_priority": -1, "airframe": "x500",
                 "method": "thrust_raising", "effectiveness": "airframe",
                 "sequential_desaturation.airmode": 0}


def test_empty_lists_as_rclpy_gives_them():
    for empty in (None, b"", [], ()):
        assert check("bag_player", {"topics": empty, "remap": empty})["topics"] == []
    assert check("bag_recorder", {"topics": "/imu"})["topics"] == ["/imu"]
    assert check("cascade_controller", {"setpoints": None})["setpoints"] == []


def test_defaults_are_not_shared_between_checks():
    a = check("dynamics_sim", {})
    a["initial_position"].append(1.0)
    assert check("dynamics_sim", {})["initial_position"] == [0.0, 0.0, 0.0]


def test_bad_schema_is_refused_at_definition():
    with pytest.raises(InputError):
        schema.NodeSchema("n", "", (schema.Param("x", "float", 5.0, lo=0.0, hi=1.0),))
    with pytest.raises(ValueError, match="contiguous"):
        schema.NodeSchema("n", "", (schema.Param("a.x", "int", 0), schema.Param("b", "int", 0),
                                    schema.Param("a.y", "int", 0)))


# ---------------------------------------------------------------------------- descriptors
def test_descriptor_of_a_scalar_carries_the_range():
    pytest.importorskip("rcl_interfaces")
    from quad_control.nodes.common import descriptor

    d = descriptor(schema_of("cascade_controller").param("rate_hz"))
    assert d.read_only and d.dynamic_typing
    (r,) = d.floating_point_range
    assert (r.from_value, r.to_value) == (1.0, 10000.0)
    assert "[Hz]" in d.description and "range [1, 10000]" in d.description
    d = descriptor(schema_of("bag_recorder").param("queue_depth"))
    (r,) = d.integer_range
    assert (r.from_value, r.to_value, r.step) == (1, 1_000_000, 1)
    d = descriptor(schema_of("bag_player").param("wait_for_subscribers"))  # no upper bound
    assert d.integer_range[0].from_value == 0 and d.integer_range[0].to_value == 2**63 - 1
    d = descriptor(schema_of("cascade_controller").param("kp_pos"))  # arrays: in the text
    assert not d.floating_point_range and "each in [0, 10000]" in d.description
    assert not d.read_only


# ---------------------------------------------------------------------------- a real node
@pytest.mark.integration
def test_node_takes_ints_for_floats_and_refuses_typos(tmp_path):
    from rcl_interfaces.srv import DescribeParameters

    from quad_control.ros import RosGraph

    with RosGraph(log_dir=tmp_path / "logs") as g:
        typo = g.start("cascade_controller", params={"kp_poss": [1.0, 1.0, 1.0]})
        # (ints among floats are taken as floats: test_cli.py; a string among them is not)
        mixed = g.start("cascade_controller", extra_args=["-p", "kp_pos:=[0.9, 'a', 1]"])
        for p in (typo, mixed):
            p.popen.wait(30)
        assert typo.returncode == 2 and "did you mean kp_pos" in typo.log_text()
        assert mixed.returncode == 2 and "a list holds one type" in mixed.log_text()
        assert "Traceback" not in typo.log_text() + mixed.log_text()

        ok = g.start("cascade_controller", params={"kp_pos": [1, 1, 1], "rate_hz": 125})
        deadline = time.monotonic() + 30
        while "waiting for" not in ok.log_text() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert ok.alive(), ok.log_text()
        res = g.set_parameters("cascade_controller", {"kp_vel": [5, 5, 9]})
        assert res[0].successful, res[0].reason
        res = g.set_parameters("cascade_controller", {"kp_vel": [5.0, -5.0, 9.0]})
        assert not res[0].successful and "cascade_controller.kp_vel[1]" in res[0].reason
        cli = g.node.create_client(DescribeParameters, "/cascade_controller/describe_parameters")
        assert cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(DescribeParameters.Request(names=["rate_hz"]))
        while not fut.done() and time.monotonic() < deadline + 10:
            time.sleep(0.01)
        (d,) = fut.result().descriptors
        assert d.read_only and d.floating_point_range[0].to_value == 10000.0
        assert "parameters changed: kp_vel = [5, 5, 9]" in ok.log_text()
        assert ok.stop() == 0, ok.log_text()
