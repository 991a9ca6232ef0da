"""Parameters, parameter files, scenario files and ROS domains.

- ROS domain: ``ROS_DOMAIN_ID`` is respected; otherwise two graphs (one process or two) never
  get the same id (a lock file per id).
- ``quad experiment``: a scenario whose ``params`` fail a node's own rules stops with exit 2,
  naming node, parameter, value and bound, before anything is written.
- Node params files: missing / binary / bad YAML / duplicate key / typo in a section name /
  unknown key / rclpy's own parameter of the wrong type / an environment rcl refuses: exit 2,
  one line naming the cause, no traceback.
- Runtime refusals by rclpy itself (read-only, declared range, undeclared name) are logged.
- Scenario files: binary or with a duplicated key: exit 2 naming the file (and the line).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from quad_control import cli
from quad_control.config import CONFIG_DIR
from quad_control.loop import node_rules
from quad_control.loop.scenario import load_scenario
from quad_control.ros import RosGraph
from quad_control.ros.graph import NodeProcess, claim_domain, ros_env
from quad_control.yaml_load import load_yaml_file, loads
from quad_sim.validation import InputError

ROOT = Path(__file__).resolve().parents[1]
STEP = (CONFIG_DIR / "experiments" / "paper000_step.yaml").read_text()


# ---------------------------------------------------------------------------- item 8: domains
def test_two_graphs_at_once_get_different_domains(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    a, b = RosGraph(), RosGraph()
    try:
        assert a.domain_id != b.domain_id
        assert a.env["ROS_DOMAIN_ID"] == str(a.domain_id)
    finally:
        a.close()
        b.close()


def test_parallel_processes_never_share_a_domain(monkeypatch):
    """A second process holds 30 claims; the 30 this process claims meanwhile are others."""
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    child = subprocess.Popen(
        [sys.executable, "-c",
         "import sys\nfrom quad_control.ros.graph import claim_domain\n"
         "c = [claim_domain() for _ in range(30)]\n"
         "print(' '.join(str(x.domain_id) for x in c), flush=True)\nsys.stdin.read()\n"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        theirs = {int(x) for x in child.stdout.readline().split()}
        assert len(theirs) == 30
        mine = [claim_domain() for _ in range(30)]
        ids = {c.domain_id for c in mine}
        assert len(ids) == 30 and not ids & theirs
        for c in mine:
            c.release()
    finally:
        child.stdin.close()
        child.wait(10)


def test_a_node_that_outlives_its_graph_keeps_the_domain_claimed(monkeypatch, tmp_path):
    """A node process inherits the graph's domain lock: if the runner goes (its claim is
    released) while the node still runs, no new graph takes that id and meets the stray node;
    once the node exits the id is free again."""
    from quad_control.ros.graph import _lock

    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    g = RosGraph(log_dir=tmp_path)
    try:
        d = g.domain_id
        stray = g.start("stray", command=[sys.executable, "-c", "import time; time.sleep(120)"])
        g._claim.release()  # what the kernel does when the runner is killed
        assert _lock(d, exclusive=True) is None  # still held, by the stray node
        stray.stop(signal.SIGKILL)
        fh = _lock(d, exclusive=True)
        assert fh is not None  # free once the node is gone
        fh.close()
    finally:
        g.close()


def test_set_ros_domain_id_is_used(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "142")
    a, b = RosGraph(), RosGraph()
    try:
        assert a.domain_id == b.domain_id == 142
        assert a.env["ROS_DOMAIN_ID"] == "142"
    finally:
        a.close()
        b.close()
    # an automatic claim never takes a domain a user-given graph is on
    monkeypatch.setenv("ROS_DOMAIN_ID", "7")
    user = RosGraph()
    monkeypatch.delenv("ROS_DOMAIN_ID")
    try:
        assert user.domain_id == 7
        autos = [claim_domain() for _ in range(20)]
        assert 7 not in {c.domain_id for c in autos}
        for c in autos:
            c.release()
    finally:
        user.close()


def test_bad_ros_domain_id_is_refused(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_DOMAIN_ID", "abc")
    with pytest.raises(InputError, match="ROS_DOMAIN_ID='abc'"):
        RosGraph()
    out = tmp_path / "out"
    assert cli.main(["experiment", str(CONFIG_DIR / "experiments" / "paper000_step.yaml"),
                     "--out", str(out)]) == 2
    assert not out.exists()


@pytest.mark.integration
def test_open_graphs_do_not_take_each_others_id_from_the_environment(monkeypatch):
    """A graph writes its id into os.environ for this process's rclpy; the next graph must not
    take that for the user's ROS_DOMAIN_ID."""
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    with RosGraph() as a, RosGraph() as b:
        assert a.domain_id != b.domain_id
    import os

    assert "ROS_DOMAIN_ID" not in os.environ  # put back as it was


# ---------------------------------------------------------------------------- item 9: runner
def _scenario(tmp_path: Path, params: dict | None = None, **fields) -> Path:
    d = yaml.safe_load(STEP)
    d["duration_s"] = 1.0
    d.update(fields)
    if params is not None:
        d["params"] = params
    f = tmp_path / "scenario.yaml"
    f.write_text(yaml.safe_dump(d))
    return f


@pytest.mark.parametrize("fields, expected", [
    ({"physics_rate_hz": 333.0},
     ["dynamics_sim", "control_rate_hz", "250.0", "must divide", "physics_rate_hz 333.0"]),
    ({"params": {"mixer": {"method": "fastest"}}},
     ["mixer.method", "'fastest'", "inverse", "thrust_raising", "sequential_desaturation"]),
    ({"airframe": "tiltquad",
      "params": {"mixer": {"method": "thrust_raising", "effectiveness": "paper001_29"}}},
     ["mixer.method 'thrust_raising'", "mixer.effectiveness 'paper001_29'"]),
    ({"params": {"rate_controller": {"pid.kp": [0.3, 0.3, -1.0]}}},
     ["rate_controller.pid.kp[2]", "-1.0", "[0.0, 1000000.0]"]),
    ({"params": {"cascade_controller": {"rate_hz": 300.0}}},
     ["cascade_controller", "rate_hz", "300.0", "must divide imu_rate_hz 250.0"]),
    ({"params": {"sensor_emulator": {"mocap.dropout_probability": 1.5}}},
     ["sensor_emulator.mocap.dropout_probability", "1.5", "[0.0, 1.0]"]),
])
@pytest.mark.parametrize("mode", [[], ["--inprocess"]])
def test_experiment_refuses_bad_node_parameters_before_writing(tmp_path, capsys, fields,
                                                               expected, mode):
    fields = dict(fields)
    params = fields.pop("params", None)
    f = _scenario(tmp_path, params, **fields)
    out = tmp_path / "out"
    t0 = time.monotonic()
    assert cli.main(["experiment", str(f), "--out", str(out), *mode]) == 2
    assert time.monotonic() - t0 < 20  # refused up front, no node started
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    for text in expected:
        assert text in err, (text, err)
    assert str(f) in err and "variant baseline" in err
    assert not out.exists()


def test_node_and_runner_apply_one_rule_set():
    """The runner's check is the node's validate: same function, same message."""
    from quad_control.config import default_params

    p = default_params("dynamics_sim")
    p["physics_rate_hz"] = 333.0
    with pytest.raises(InputError) as runner:
        node_rules.validate("dynamics_sim", p)
    with pytest.raises(InputError) as rule:
        node_rules.dynamics_sim(p)
    assert str(runner.value) == f"dynamics_sim: {rule.value}"
    for node in node_rules.RULES:  # the shipped files pass
        node_rules.validate(node, default_params(node))


@pytest.mark.integration
def test_node_refuses_what_the_runner_refuses(tmp_path):
    from quad_control.config import default_params

    p = default_params("dynamics_sim")
    p["physics_rate_hz"] = 333.0
    with pytest.raises(InputError) as runner:
        node_rules.validate("dynamics_sim", p)
    with RosGraph(log_dir=tmp_path / "logs") as g:
        sim = g.start("dynamics_sim", params={"physics_rate_hz": 333.0})
        sim.popen.wait(30)
        assert sim.returncode == 2
        assert str(runner.value).removeprefix("dynamics_sim: ") in sim.log_text()


# ---------------------------------------------------------------------------- items 10, 11
def _run_node(g: RosGraph, name: str, text: str | bytes | None, tmp_path: Path,
              args: list[str] | None = None, timeout: float = 30.0) -> NodeProcess:
    f = tmp_path / f"{name}_{len(g.processes)}.yaml"
    if isinstance(text, bytes):
        f.write_bytes(text)
    elif text is not None:
        f.write_text(text)
    p = g.start(name, params_file=f, extra_args=args)
    try:
        p.popen.wait(timeout)
    except subprocess.TimeoutExpired:  # (the old code ran on regardless)
        p.stop()
    return p


def _refused(p: NodeProcess, *texts: str) -> None:
    log = p.log_text()
    assert p.returncode == 2, log
    assert "Traceback" not in log and "RCLError" not in log, log
    lines = [ln for ln in log.splitlines() if "error" in ln.lower()]
    assert len(lines) == 1, log  # one line naming the cause
    for t in texts:
        assert t in lines[0], (t, log)


@pytest.mark.integration
def test_bad_params_files_exit_2_with_one_line(tmp_path):
    with RosGraph(log_dir=tmp_path / "logs") as g:
        missing = g.start("rate_controller", params_file=tmp_path / "nope.yaml")
        missing.popen.wait(30)
        _refused(missing, "nope.yaml", "no such file")
        _refused(_run_node(g, "rate_controller", "rate_controller:\n  ros__parameters:\n"
                           "    rate_hz: [1.0,\n", tmp_path), "not valid YAML", "line ")
        _refused(_run_node(g, "rate_controller", b"\x89PNG\r\n\x1a\n\x00\x00\x00", tmp_path),
                 "not a text file")
        _refused(_run_node(g, "rate_controller", "rate_controller:\n  ros__parameters:\n"
                           "    rate_hz: 0\n", tmp_path), "rate_controller.rate_hz", "0.0",
                 "[1.0, 10000.0]")
        # rclpy's own parameter of the wrong type: was an InvalidParameterTypeException, exit 1
        _refused(_run_node(g, "rate_controller", "/**:\n  ros__parameters:\n"
                           "    use_sim_time: 5\n", tmp_path), "use_sim_time")
        _refused(_run_node(g, "rate_controller", "rate_controller:\n  ros__parameters:\n"
                           "    rate_hz: 250.0\n    rate_hz: 500.0\n", tmp_path),
                 "duplicate key 'rate_hz'", "line 4")


@pytest.mark.integration
def test_environment_rcl_refuses_exits_2(tmp_path):
    env = ros_env(0)
    env["ROS_DOMAIN_ID"] = "abc"
    p = NodeProcess("mixer", [], env, tmp_path / "mixer.log")
    p.popen.wait(30)
    _refused(p, "ROS_DOMAIN_ID")
    p.stop()


@pytest.mark.integration
@pytest.mark.parametrize("section", ["/**", "cascade_controller", "/cascade_controller"])
def test_unknown_key_in_params_file_is_refused_with_close_matches(tmp_path, section):
    text = f"{section}:\n  ros__parameters:\n    kp_poss: [1.0, 1.0, 1.0]\n"
    with RosGraph(log_dir=tmp_path / "logs") as g:
        _refused(_run_node(g, "cascade_controller", text, tmp_path), "'kp_poss'",
                 "did you mean kp_pos")


@pytest.mark.integration
def test_misnamed_section_of_params_file_is_refused(tmp_path):
    with RosGraph(log_dir=tmp_path / "logs") as g:
        # a typo in the node name: rcl applies the file to nothing and the node runs on defaults
        _refused(_run_node(g, "cascade_controller", "cascade_controler:\n  ros__parameters:\n"
                           "    kp_pos: [0.5, 0.5, 0.5]\n", tmp_path),
                 "'cascade_controler'", "did you mean 'cascade_controller'")
        _refused(_run_node(g, "cascade_controller", "cascade_controller:\n  ros_parameters:\n"
                           "    kp_pos: [0.5, 0.5, 0.5]\n", tmp_path),
                 "did you mean ros__parameters")
        # a file with sections for several nodes is still fine
        ok = g.start("mixer", params_file=_write(
            tmp_path / "all.yaml", "mixer:\n  ros__parameters:\n    method: thrust_raising\n"
            "rate_controller:\n  ros__parameters:\n    rate_hz: 250.0\n"))
        _wait_for(ok, "waiting for")
        assert ok.stop() == 0


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _wait_for(p: NodeProcess, text: str, timeout: float = 20.0) -> str:
    deadline = time.monotonic() + timeout
    while text not in p.log_text():
        assert p.alive(), p.log_text()
        assert time.monotonic() < deadline, p.log_text()
        time.sleep(0.1)
    return p.log_text()


# ---------------------------------------------------------------------------- item 12
@pytest.mark.integration
def test_runtime_refusals_by_rclpy_are_logged(tmp_path):
    with RosGraph(log_dir=tmp_path / "logs") as g:
        node = g.start("cascade_controller")
        _wait_for(node, "waiting for")
        res = g.set_parameters("cascade_controller", {"rate_hz": 125.0})  # read-only
        assert not res[0].successful
        res = g.set_parameters("cascade_controller", {"estimator.attitude_gain": 5.0})
        assert not res[0].successful  # declared range [0, 1]
        res = g.set_parameters("cascade_controller", {"kp_poss": [1.0, 1.0, 1.0]})
        assert not res[0].successful  # not declared
        res = g.set_parameters("cascade_controller", {"estimator.attitude_gain": 0.5})
        assert res[0].successful, res[0].reason
        log = _wait_for(node, "kp_poss")
        assert "refused parameter change rate_hz = 125.0: read-only" in log
        assert ("refused parameter change estimator.attitude_gain = 5.0: 5.0 is outside the "
                "declared range [0, 1]") in log
        assert "refused parameter change kp_poss = [1.0, 1.0, 1.0]" in log
        assert "did you mean kp_pos" in log
        errors = [ln for ln in log.splitlines() if "refused parameter change" in ln]
        assert len(errors) == 3 and all("[ERROR]" in ln for ln in errors), errors
        assert "parameters changed: estimator.attitude_gain = 0.5" in log
        assert node.stop() == 0


# ---------------------------------------------------------------------------- item 13
def test_binary_scenario_file_exits_2(tmp_path, capsys):
    f = tmp_path / "scenario.yaml"
    f.write_bytes(bytes(range(256)) * 4)
    assert cli.main(["experiment", str(f), "--inprocess", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "not a text file" in err and "Traceback" not in err
    f.write_bytes(b"name: x\n\xff\xfe duration_s: 1\n")  # not UTF-8, no NUL
    assert cli.main(["experiment", str(f), "--inprocess"]) == 2
    assert "not a text file" in capsys.readouterr().err


def test_duplicated_key_in_scenario_exits_2(tmp_path, capsys):
    f = tmp_path / "scenario.yaml"
    f.write_text("name: dup\nduration_s: 2.0\nsetpoints:\n  - {t_s: 0.0}\n"
                 "duration_s: 8.0\n")
    out = tmp_path / "o"
    assert cli.main(["experiment", str(f), "--inprocess", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "duplicate key 'duration_s' at line 5 (first at line 2)" in err
    f.write_text("name: dup\nduration_s: 2.0\nsetpoints:\n  - {t_s: 0.0, t_s: 1.0}\n")
    with pytest.raises(InputError, match="duplicate key 't_s' at line 4"):
        load_scenario(f)
    assert not out.exists()


def test_unique_key_loader():
    assert loads("a: 1\nb: {c: [1, 2]}\n") == {"a": 1, "b": {"c": [1, 2]}}
    # a merge key may be overridden (YAML's merge semantics), a plain key may not repeat
    assert loads("x: &m {a: 1, b: 2}\ny: {<<: *m, a: 3}\n")["y"] == {"a": 3, "b": 2}
    with pytest.raises(InputError, match=r"f: duplicate key 'a' at line 2 \(first at line 1\)"):
        loads("a: 1\na: 2\n", "f")
    with pytest.raises(InputError, match="f: not valid YAML at line 2"):
        loads("a: [1,\n", "f")
    with pytest.raises(InputError, match="no such file"):
        load_yaml_file("/nonexistent/x.yaml", "scenario")
    # the shipped files pass
    for f in sorted(CONFIG_DIR.glob("*.yaml")) + sorted(CONFIG_DIR.glob("experiments/*.yaml")):
        assert load_yaml_file(f) == yaml.safe_load(f.read_text()), f
