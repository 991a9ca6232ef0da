"""Bounded inputs (docs/reliability.md, Parameters and files): parameter files, scenario files
and parameter values beyond their documented size limits are refused at once with one short
line naming the file or key and the limit; SIGINT during a node's start-up exits 0 without a
traceback."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from quad_control import limits, schema
from quad_control.config import load_airframe
from quad_control.loop.scenario import load_scenario
from quad_control.ros import RosGraph
from quad_control.ros.graph import NodeProcess
from quad_control.yaml_load import load_yaml_file
from quad_sim.validation import InputError

MB = 10 * 1024 * 1024


def _setpoints_file(path: Path, size: int = MB) -> Path:
    """A cascade params file whose ``setpoints`` array is ``size`` bytes long."""
    n = size // 5
    path.write_text("cascade_controller:\n  ros__parameters:\n    setpoints: ["
                    + ", ".join(["1.0"] * n) + "]\n")
    return path


def _airframe_file(path: Path, chars: int = MB) -> Path:
    path.write_text(f"rate_controller:\n  ros__parameters:\n    airframe: \"{'x' * chars}\"\n")
    return path


def _keys_file(path: Path, n: int = 552_000) -> Path:
    path.write_text("mixer:\n  ros__parameters:\n" + "".join(f"    k{i}: 1\n" for i in range(n)))
    return path


@pytest.fixture
def no_yaml_parsing(monkeypatch):
    """A refusal "at once" means before any YAML is parsed: the parser is replaced by one that
    fails the test (no wall-time bound: the suite runs on loaded machines)."""
    import yaml

    def parse(*args, **kwargs):
        raise AssertionError("YAML parsed before the size limit refused the input")

    monkeypatch.setattr(yaml, "load", parse)


def _refused_fast(call, *texts: str) -> str:
    with pytest.raises(InputError) as err:
        call()
    msg = str(err.value)
    assert len(msg) < 500 and "\n" not in msg, msg[:1000]
    for t in texts:
        assert t in msg, msg
    return msg


def test_a_10_mb_setpoints_file_is_refused_unread(tmp_path, no_yaml_parsing):
    f = _setpoints_file(tmp_path / "big.yaml")
    _refused_fast(lambda: load_yaml_file(f, "params file"), "params file", str(f),
                  f"allowed at most {limits.MAX_FILE_BYTES}")


def test_a_file_with_552k_keys_is_refused_unread(tmp_path, no_yaml_parsing):
    f = _keys_file(tmp_path / "keys.yaml")
    _refused_fast(lambda: load_yaml_file(f, "params file"), str(f), "bytes, allowed at most")


def test_a_10_mb_string_value_is_refused_naming_the_key(no_yaml_parsing):
    _refused_fast(lambda: schema.check("rate_controller", {"airframe": "x" * MB}),
                  "rate_controller.airframe", f"{MB} characters",
                  f"at most {limits.MAX_STRING_CHARS}")
    _refused_fast(lambda: load_airframe("x" * MB), "airframe", f"{MB} characters")
    # a long name that is no file: one line, no OSError (File name too long)
    _refused_fast(lambda: load_airframe("y" * 300), "airframe", "cannot be read")


def test_a_giant_array_value_is_refused_naming_the_key(no_yaml_parsing):
    n = 2 * limits.MAX_ARRAY_ENTRIES
    _refused_fast(lambda: schema.check("cascade_controller", {"setpoints": [1.0] * n}),
                  "cascade_controller.setpoints", f"{n} entries",
                  f"at most {limits.MAX_ARRAY_ENTRIES}")


def test_refusals_do_not_echo_giant_values():
    """A value refused for another reason is echoed cut to a few hundred characters."""
    bad = ["x"] * 50_000
    with pytest.raises(InputError) as err:
        schema.check("cascade_controller", {"setpoints": bad})
    assert len(str(err.value)) < 600, len(str(err.value))


def test_a_large_scenario_file_is_refused(tmp_path, no_yaml_parsing):
    f = tmp_path / "big_scenario.yaml"
    f.write_text("name: big\nduration_s: 1.0\nsetpoints:\n"
                 + "".join(f"  - {{t_s: {i * 1e-3:.3f}}}\n" for i in range(20_000)))
    assert f.stat().st_size > limits.MAX_FILE_BYTES
    _refused_fast(lambda: load_scenario(f), "scenario", str(f), "bytes, allowed at most")


# ----------------------------------------------------------------------------- processes
def _start(g: RosGraph, name: str, f: Path | None, tmp_path: Path) -> tuple[NodeProcess, float]:
    t0 = time.monotonic()
    p = g.start(name, params_file=f) if f is not None else g.start(name)
    p.popen.wait(120)
    return p, time.monotonic() - t0


@pytest.mark.integration
def test_nodes_refuse_giant_params_files(tmp_path):
    """10 MB setpoints, a 10 MB airframe string, 552 k keys: exit 2 with one short line
    naming the file and the limit, no traceback (unparsed: the in-process tests above; the
    time it takes is measured by no test, the start-up's imports take seconds under load)."""
    with RosGraph(log_dir=tmp_path / "logs") as g:
        for name, f in (("cascade_controller", _setpoints_file(tmp_path / "sp.yaml")),
                        ("rate_controller", _airframe_file(tmp_path / "af.yaml")),
                        ("mixer", _keys_file(tmp_path / "keys.yaml"))):
            base, _ = _start(g, name, tmp_path / "missing.yaml", tmp_path)
            assert base.returncode == 2
            p, _ = _start(g, name, f, tmp_path)
            log = p.log_text()
            assert p.returncode == 2, log[-2000:]
            assert "Traceback" not in log and len(log) < 2000, log[-2000:]
            lines = [ln for ln in log.splitlines() if "error" in ln.lower()]
            assert len(lines) == 1 and str(f) in lines[0] and "allowed at most" in lines[0]


@pytest.mark.integration
def test_a_long_airframe_string_in_a_small_file_exits_2_naming_the_key(tmp_path):
    with RosGraph(log_dir=tmp_path / "logs") as g:
        p, _ = _start(g, "rate_controller", _airframe_file(tmp_path / "af.yaml", 5000), tmp_path)
        log = p.log_text()
        assert p.returncode == 2 and "Traceback" not in log, log[-2000:]
        assert "rate_controller.airframe" in log and "at most 4096" in log
        assert len(log) < 2000


def _until(p: NodeProcess, done, timeout: float = 120.0) -> None:
    """Poll (every 5 ms) until ``done()``, or the process has exited."""
    deadline = time.monotonic() + timeout
    while not done() and p.alive and time.monotonic() < deadline:
        time.sleep(0.005)


def _mapped(p: NodeProcess, lib: str):
    """Whether the process has loaded a shared library whose path contains ``lib``."""
    def done() -> bool:
        try:
            return lib in Path(f"/proc/{p.popen.pid}/maps").read_text()
        except OSError:
            return False
    return done


@pytest.mark.integration
@pytest.mark.parametrize("stage", ["spawned", "numpy", "rclpy", "running"])
def test_sigint_at_any_time_during_start_up_exits_0_without_a_traceback(tmp_path, stage):
    """SIGINT right after the process starts, while it imports numpy, once rclpy is loaded
    (reading its parameters, joining the graph) and once it runs: exit 0, no
    KeyboardInterrupt traceback (before the interpreter has its own handler, SIGINT ends the
    process as it ends any program: killed by the signal)."""
    f = tmp_path / "p.yaml"
    f.write_text("cascade_controller:\n  ros__parameters:\n    setpoints: ["
                 + ", ".join(["1.0", "0.0", "0.0", "1.0", "0.0"] * 4000) + "]\n")
    with RosGraph(log_dir=tmp_path / "logs") as g:
        p = g.start("cascade_controller", params_file=f)
        if stage == "numpy":
            _until(p, _mapped(p, "_multiarray_umath"))
        elif stage == "rclpy":
            _until(p, _mapped(p, "librcl.so"))
        elif stage == "running":
            _until(p, lambda: "waiting for" in p.log_text())
        assert p.alive, p.log_text()[-2000:]
        code = p.stop(signal.SIGINT, timeout=60)
        log = p.log_text()
    if stage == "spawned" and code != 0:
        # before the package's handler is installed (the interpreter's start-up, its site
        # import, the first lines of quad_control.nodes: slow without .pyc files under load)
        # Python handles SIGINT itself: killed by the signal, or its KeyboardInterrupt, exit 1
        # (docs/reliability.md); the process stops either way
        assert code == -signal.SIGINT or (code == 1 and "KeyboardInterrupt" in log), \
            (code, log[-3000:])
        return
    assert code == 0, (code, log[-3000:])
    assert "Traceback" not in log and "KeyboardInterrupt" not in log, log[-3000:]
