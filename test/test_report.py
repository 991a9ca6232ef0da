"""Reports for any scenario: the step finding and per-axis segment metrics on closed-form
signals, the tables of ``quad experiment`` on user scenarios (a 1.5 m x1 step, a climb, a
gust without a step), and the parity of ``--inprocess`` with the ROS pipeline."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_control.analysis.metrics import (
    axis_segment_metrics,
    find_changes,
    segment_metrics,
)
from quad_control.analysis.report import table
from quad_control.cli import main

DT = 0.001


def _first_order(t, t0, amp, tau):
    return np.where(t >= t0, amp * (1.0 - np.exp(-(t - t0) / tau)), 0.0)


def _second_order(t, t0, amp, zeta, wn):
    s = np.clip(t - t0, 0.0, None)
    wd = wn * math.sqrt(1.0 - zeta**2)
    y = 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s)
                                        + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * s))
    return amp * y


def test_first_order_step_rise_settling_no_overshoot():
    t = np.arange(0.0, 12.0, DT)
    tau, t0 = 0.5, 1.0
    y = _first_order(t, t0, 2.0, tau)
    sp = np.where(t >= t0, 2.0, 0.0)
    m = axis_segment_metrics(t, y, sp, t0, math.inf, 0.0)
    assert m["stepped"] and m["step"] == 2.0 and m["unit"] == "m"
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9.0), abs=2 * DT)  # 10 -> 90 %
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50.0), abs=2 * DT)  # 2 %
    assert m["overshoot_pct"] == 0.0
    assert m["steady_state_error"] < 1e-6


def test_second_order_overshoot_and_negative_step():
    t = np.arange(0.0, 10.0, DT)
    zeta, wn = 0.3, 6.0
    over = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    for amp in (1.5, -0.7):
        y = 3.0 + _second_order(t, 0.5, amp, zeta, wn)
        sp = np.where(t >= 0.5, 3.0 + amp, 3.0)
        m = axis_segment_metrics(t, y, sp, 0.5, math.inf, 3.0)
        assert m["step"] == pytest.approx(amp)
        assert m["overshoot_pct"] == pytest.approx(over, rel=1e-3)
        assert m["settling_time_s"] == pytest.approx(4.0 / (zeta * wn), rel=0.25)


def test_yaw_in_degrees_and_wrapped():
    t = np.arange(0.0, 5.0, DT)
    to = math.radians(170.0)
    y = _first_order(t, 1.0, to, 0.3)
    sp = np.where(t >= 1.0, to, 0.0)
    m = axis_segment_metrics(t, y, sp, 1.0, math.inf, 0.0, angle=True)
    assert m["unit"] == "deg" and m["step"] == pytest.approx(170.0)
    assert m["setpoint"] == pytest.approx(170.0)
    # a setpoint across +-180 deg: the wrapped step, not the 340 deg detour
    m = axis_segment_metrics(t, np.full_like(t, math.radians(-175.0)),
                             np.full_like(t, math.radians(-175.0)), 0.0, math.inf,
                             math.radians(175.0), angle=True)
    assert m["step"] == pytest.approx(10.0) and m["peak_deviation"] == pytest.approx(0.0)


def test_segments_find_steps_and_cross_axis_motion():
    """Two setpoint changes; the held axes report their peak deviation."""
    t = np.arange(0.0, 6.0, DT)
    sp = np.zeros((t.size, 3))
    sp[t >= 1.0, 0] = 1.5
    sp[t >= 3.0, 2] = 2.0
    pos = np.column_stack([_first_order(t, 1.0, 1.5, 0.2), 0.1 * np.sin(t),
                           _first_order(t, 3.0, 2.0, 0.2)])
    yaw_sp = np.zeros(t.size)
    yaw = np.radians(2.0) * np.sin(3 * t)
    sat = t > 5.0
    assert find_changes(t, sp, yaw_sp) == pytest.approx([1.0, 3.0])
    segs = segment_metrics(t, pos, yaw, sp, yaw_sp, sat)
    assert [s["stepped"] for s in segs] == [[], ["x1"], ["x3"]]
    assert [s["t_start_s"] for s in segs] == pytest.approx([0.0, 1.0, 3.0])
    assert [s["t_end_s"] for s in segs] == pytest.approx([1.0, 3.0, t[-1]])
    s1 = segs[1]
    assert s1["held"] == ["x2", "x3", "yaw"]
    assert s1["axes"]["x2"]["peak_deviation"] == pytest.approx(0.1, abs=1e-6)
    assert s1["axes"]["yaw"]["peak_deviation"] == pytest.approx(2.0, abs=1e-4)  # deg
    assert s1["axes"]["x1"]["rise_time_s"] == pytest.approx(0.2 * math.log(9.0), abs=2 * DT)
    assert segs[2]["axes"]["x1"]["setpoint"] == 1.5 and not segs[2]["axes"]["x1"]["stepped"]
    assert segs[2]["saturation_fraction"] == pytest.approx(1.0 / 3.0, abs=1e-3)
    # no setpoint (a bag without /control/position_setpoint): nothing made up
    assert segment_metrics(t, pos, yaw, np.full_like(sp, np.nan), yaw_sp, sat) == []


def test_start_away_from_the_first_setpoint_is_a_step_at_zero():
    t = np.arange(0.0, 3.0, DT)
    sp = np.full((t.size, 3), [0.0, 0.0, 1.0])
    pos = np.column_stack([np.zeros(t.size), np.zeros(t.size),
                           1.0 - np.exp(-t / 0.3)])
    segs = segment_metrics(t, pos, np.zeros(t.size), sp, np.zeros(t.size), np.zeros(t.size))
    assert len(segs) == 1 and segs[0]["stepped"] == ["x3"]


def test_table_folds_constant_columns(capsys):
    table(["variant", "a [m]", "b [s]"], [["v1", "1.0", "2.0"], ["v2", "1.5", "2.0"]],
          title="T")
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "T; on every row: b [s] 2.0"
    assert "b [s]" not in out[1] and out[2].split() == ["v1", "1.0"]


SCENARIOS = {
    "x1_step": {"duration_s": 2.5, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.5, "position_m": [1.5, 0.0, 0.0]}]},
    "climb": {"duration_s": 2.5, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.5, "position_m": [0.0, 0.0, 1.0]},
        {"t_s": 1.5, "position_m": [0.0, 0.0, 2.0], "yaw_deg": 20.0}]},
    "gust": {"duration_s": 2.5, "initial": {"position_m": [0.0, 0.0, 1.0]},
             "setpoints": [{"t_s": 0.0, "position_m": [0.0, 0.0, 1.0]}],
             "disturbances": [{"t_start_s": 0.5, "t_end_s": 1.5, "force_n": [3.0, 0.0, 0.0]}]},
}
#: (stepped axes, held axes) of each segment after the first
EXPECTED = {"x1_step": [(["x1"], ["x2", "x3", "yaw"])],
            "climb": [(["x3"], ["x1", "x2", "yaw"]), (["x3", "yaw"], ["x1", "x2"])],
            "gust": []}


def _scenario(tmp_path: Path, name: str) -> Path:
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump({"name": name, **SCENARIOS[name]}))
    return f


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_experiment_table_for_user_scenarios(tmp_path, capsys, name):
    out = tmp_path / "o"
    assert main(["experiment", str(_scenario(tmp_path, name)), "--inprocess", "--out",
                 str(out), "--format", "svg"]) == 0
    text = capsys.readouterr().out
    assert "None" not in text and "nan" not in text.lower()
    m = json.loads((out / "metrics.json").read_text())
    segs = m["variants"]["baseline"]["segments"]
    assert [(s["stepped"], s["held"]) for s in segs[1:]] == EXPECTED[name]
    assert segs[0]["stepped"] == [] and segs[0]["held"] == ["x1", "x2", "x3", "yaw"]
    for k, (stepped, held) in enumerate(EXPECTED[name], start=2):
        head = next(ln for ln in text.splitlines() if ln.startswith(f"segment {k}/"))
        cols = text.splitlines()[text.splitlines().index(head) + 1]
        for a in stepped:
            assert f"{a} over [%]" in cols
        for a in held:
            assert f"{a} dev [{'deg' if a == 'yaw' else 'm'}]" in cols
        assert "settle [s]" in cols and "saturated [%]" in cols
    if name == "gust":  # no step: the cross-axis motion of the gust on x1
        assert "no setpoint change" in text
        assert segs[0]["axes"]["x1"]["peak_deviation"] > 0.1
    if name == "x1_step":  # the step is not reported as a deviation
        assert segs[1]["axes"]["x1"]["step"] == 1.5 and "x1 dev" not in cols
    # units in every column of the per-axis and run tables
    assert "ss error" in text and " m " in text + " " and "rms [deg]" in text
    assert "real-time factor" in text and "fresh ticks [%]" in text
    assert "latency median [ms]" in text
    assert {f.rsplit(".", 1)[1] for f in m["figures"]} == {"svg"}
    assert "attitude_error.svg" in m["figures"]
    for f in m["figures"]:
        assert (out / f).stat().st_size > 1000


def test_yaw150_columns_print_values(tmp_path, capsys):
    sc = Path(__file__).resolve().parents[1] / "config" / "experiments" / "paper000_yaw150.yaml"
    d = yaml.safe_load(sc.read_text())
    d["duration_s"] = 3.0
    f = tmp_path / "yaw150.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["experiment", str(f), "--inprocess", "--variant", "baseline", "--out",
                 str(tmp_path / "o")]) == 0
    text = capsys.readouterr().out
    seg = text[text.index("segment 2/2"):]
    assert "step yaw 0.0 -> 150.0 deg" in seg.splitlines()[0]
    row = next(ln for ln in seg.splitlines() if ln.strip().startswith("baseline"))
    assert "None" not in text and " - " not in row
    # variant, yaw over, settle, x1/x2/x3 dev, saturated
    assert len(row.replace("> ", ">").split()) == 7


def _key_paths(d, p=""):
    """Every key path of a metrics.json (list entries: the first; the contents of per-topic
    and per-node mappings are data, not keys)."""
    out: set[str] = set()
    if p.endswith(("/messages", "/refused", "/exit_codes", "/bags")):
        return out
    if isinstance(d, dict):
        for k, v in d.items():
            out.add(f"{p}/{k}")
            out |= _key_paths(v, f"{p}/{k}")
    elif isinstance(d, list) and d:
        out |= _key_paths(d[0], p + "[]")
    return out


@pytest.mark.integration
def test_inprocess_and_pipeline_give_the_same_report(tmp_path, capsys):
    """Same tables (but the run table), figures and metrics.json keys; lockstep equals the
    in-process loop, so the numbers agree too (the attitude error bit for bit)."""
    f = tmp_path / "x1.yaml"
    f.write_text(yaml.safe_dump({"name": "x1", "duration_s": 1.5, "setpoints": [
        {"t_s": 0.0}, {"t_s": 0.5, "position_m": [1.5, 0.0, 0.0]}]}))
    ip, pl = tmp_path / "ip", tmp_path / "pl"
    assert main(["experiment", str(f), "--inprocess", "--out", str(ip)]) == 0
    t_ip = capsys.readouterr().out
    assert main(["experiment", str(f), "--out", str(pl)]) == 0
    t_pl = capsys.readouterr().out

    def tables(text):
        lines = [ln for ln in text.splitlines() if not ln.startswith("[quad experiment]")]
        return lines[:next(i for i, ln in enumerate(lines) if ln.startswith("runs"))]

    assert tables(t_ip) == tables(t_pl)
    assert "lockstep" in t_pl and "inprocess" in t_ip
    a = json.loads((ip / "metrics.json").read_text())
    b = json.loads((pl / "metrics.json").read_text())
    assert _key_paths(a) == _key_paths(b)
    assert sorted(a["figures"]) == sorted(b["figures"])
    assert "attitude_error.png" in a["figures"]
    assert sorted(p.name for p in ip.iterdir()) == sorted(
        p.name for p in pl.iterdir() if p.name not in ("bags", "logs"))
    va, vb = a["variants"]["baseline"], b["variants"]["baseline"]
    assert va["attitude_error"] == vb["attitude_error"]
    assert va["segments"] == vb["segments"]
    rt = b["runs"]["baseline"]["realtime"]
    assert rt["mode"] == "lockstep" and rt["real_time_factor"] > 0
    assert rt["fresh_command_fraction"] == 1.0
