"""Figures a paper can use (unit, no ROS): formats, titles that say what was flown, shaded
disturbance and saturation intervals, rotors named by position, the attitude error's
definition and sign, a readable Monte Carlo figure, and ``quad montecarlo --help``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from conftest import ROOT

from quad_control.analysis import figures
from quad_control.analysis.figures import (
    ATTITUDE_ERROR_NOTE,
    FORMATS,
    Series,
    flag_intervals,
    plot_attitude_errors,
    plot_position_yaw,
    plot_runs,
    plot_thrust_comparison,
    plot_thrusts,
    rotor_names,
    scenario_caption,
    setpoint_caption,
)
from quad_control.loop.scenario import scenario_from_dict
from quad_control.tools import studies
from quad_sim.validation import InputError

MAGIC = {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<?xml"}
DESC = {"baseline": "PX4-like cascade, saturated inverse mixer",
        "aw_position": "position priority anti-windup W = diag(1,1,1,0)"}


def _scenario():
    return scenario_from_dict({
        "name": "gust_step", "description": "lateral step with a gust", "duration_s": 2.0,
        "setpoints": [{"t_s": 0.0}, {"t_s": 0.5, "position_m": [0.0, 4.0, 0.0],
                                     "yaw_deg": 30.0}],
        "disturbances": [{"t_start_s": 1.2, "t_end_s": 1.6, "force_n": [2.0, 0.0, 0.0]}]})


def _trajectory(label: str, sat_from: float, sat_to: float, t_end: float = 2.0):
    """A fake run: x2 rises to the 0.5 s step, one rotor command held at T_max over
    [sat_from, sat_to)."""
    t = np.arange(0.0, t_end, 0.004)
    n = t.size
    step = t >= 0.5
    pos_sp = np.zeros((n, 3))
    pos_sp[step, 1] = 4.0
    yaw_sp = np.where(step, math.radians(30.0), 0.0)
    pos = np.zeros((n, 3))
    pos[:, 1] = 4.0 * np.clip((t - 0.5) / 1.0, 0.0, 1.0)
    pos[:, 0] = 0.1 * np.sin(3 * t) * step
    tmax = np.full(4, 8.55)
    cmd = np.full((n, 4), 4.9)
    sat = (t >= sat_from) & (t < sat_to)
    cmd[sat, 0] = tmax[0]
    return SimpleNamespace(variant=label, t=t, position=pos, yaw=0.9 * yaw_sp, position_sp=pos_sp,
                           yaw_sp=yaw_sp, thrust_cmd=cmd, thrust_max=tmax, saturated=sat,
                           att_t=t, att_error=np.c_[0.01 * np.sin(t), 0.02 * np.cos(t), 0.01 * t],
                           label=label)


def _series(tr, description: str = "") -> Series:
    return Series(tr.variant, tr.t, tr.position, tr.yaw, tr.position_sp, tr.yaw_sp,
                  tr.thrust_cmd, tr.thrust_max, tr.saturated, description)


def _mc_runs(n: int = 60) -> list[dict]:
    rng = np.random.default_rng(3)
    runs = [{"baseline": {"x1_peak_abs_m": float(np.exp(rng.normal(np.log(0.3), 0.3)))},
             "aw_position": {"x1_peak_abs_m": float(np.exp(rng.normal(np.log(0.01), 1.2)))}}
            for _ in range(n)]
    runs.append({"baseline": {"x1_peak_abs_m": 0.3}, "aw_position": {"diverged": True}})
    return runs


@pytest.fixture
def captured(monkeypatch):
    """The figures handed to ``figures._save`` (inspected after the file is written)."""
    figs: list = []
    save = figures._save

    def keep(fig, path, fmt):
        figs.append(fig)
        return save(fig, path, fmt)  # savefig draws: tick labels and extents are set

    monkeypatch.setattr(figures, "_save", keep)
    return figs


def _texts(fig) -> str:
    """Every text of a figure: suptitle, footnote, axis labels, titles, legends."""
    parts = [t.get_text() for t in fig.texts]
    for name in ("_suptitle", "_supxlabel"):
        t = getattr(fig, name, None)
        if t is not None:
            parts.append(t.get_text())
    for ax in fig.axes:
        parts += [ax.get_title(), ax.get_ylabel(), ax.get_xlabel()]
        leg = ax.get_legend()
        if leg is not None:
            parts += [t.get_text() for t in leg.get_texts()]
        parts += [t.get_text() for t in ax.get_yticklabels()]
    return "\n".join(parts)


def _one_line(s: str) -> str:
    return " ".join(s.split())


# ------------------------------------------------------------------------------- formats


def _all_figures(out: Path, fmt: str) -> list[Path]:
    a, b = _trajectory("baseline", 0.5, 0.8), _trajectory("aw_position", 0.5, 0.6)
    sa, sb = _series(a), _series(b)
    return [
        plot_position_yaw([sa, sb], out / "position_yaw.png", "t", fmt=fmt),
        plot_thrusts(sa, out / "thrusts_baseline.png", fmt=fmt),
        plot_thrust_comparison([sa, sb], out / "rotor_thrusts.png", fmt=fmt),
        plot_attitude_errors([a, b], out / "attitude_error.png", fmt=fmt),
        studies.histogram(_mc_runs(), "baseline", "aw_position",
                             out / "montecarlo_x1_gain.png", fmt=fmt),
        *plot_runs(out, [("baseline", a), ("aw#2", b)], fmt=fmt),
    ]


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_figure_function_writes_each_format(tmp_path, fmt):
    paths = _all_figures(tmp_path, fmt)
    names = sorted(p.name for p in paths)
    assert names == sorted(f"{s}.{fmt}" for s in (
        "position_yaw", "thrusts_baseline", "rotor_thrusts", "attitude_error",
        "montecarlo_x1_gain", "position_yaw", "thrusts_baseline", "thrusts_aw_2",
        "rotor_thrusts"))
    for p in paths:
        assert p.read_bytes()[:5].startswith(MAGIC[fmt]), p
        assert p.stat().st_size > 5_000, p
    assert not list(tmp_path.glob(f"*.{'png' if fmt != 'png' else 'pdf'}"))  # only <stem>.<fmt>


@pytest.mark.parametrize("fmt", ["jpg", "PNG", "", "eps"])
def test_invalid_format_refused_before_anything_is_written(tmp_path, fmt):
    a = _trajectory("baseline", 0.5, 0.8)
    s = _series(a)
    calls = [lambda: plot_position_yaw([s], tmp_path / "p.png", fmt=fmt),
             lambda: plot_thrusts(s, tmp_path / "t.png", fmt=fmt),
             lambda: plot_thrust_comparison([s], tmp_path / "c.png", fmt=fmt),
             lambda: plot_attitude_errors([a], tmp_path / "a.png", fmt=fmt),
             lambda: plot_runs(tmp_path, [("baseline", a)], fmt=fmt),
             lambda: studies.histogram(_mc_runs(5), "baseline", "aw_position",
                                          tmp_path / "m.png", fmt=fmt)]
    for call in calls:
        with pytest.raises(InputError, match="png, pdf, svg"):
            call()
    assert not list(tmp_path.iterdir())


# -------------------------------------------------------------------- what was flown


def test_titles_name_the_scenario_and_the_variants(tmp_path, captured):
    sc = _scenario()
    runs = [("baseline", _trajectory("baseline", 0.5, 0.8)),
            ("aw_position", _trajectory("aw_position", 0.5, 0.6))]
    paths = plot_runs(tmp_path, runs, scenario=sc, descriptions=DESC, airframe="x500")
    assert [p.name for p in paths] == ["position_yaw.png", "thrusts_baseline.png",
                                       "thrusts_aw_position.png", "rotor_thrusts.png"]
    assert len(captured) == 4
    for fig, path in zip(captured, paths, strict=True):
        head = _one_line(fig._suptitle.get_text())
        assert "gust_step: lateral step with a gust" in head, path
        assert tmp_path.name not in head and path.stem not in head
        foot = _one_line(fig._supxlabel.get_text())
        assert "step at 0.5 s: x2 0 -> 4 m, yaw 0 -> 30 deg" in foot, path
        assert "disturbance 1.2-1.6 s: force (2, 0, 0) N world" in foot, path
    overlaid = _one_line(_texts(captured[0]))
    for label, desc in DESC.items():
        assert f"{label}: {desc}" in overlaid
    assert f"baseline ({DESC['baseline']})" in _one_line(captured[1]._suptitle.get_text())
    assert "aw_position" in _one_line(captured[2]._suptitle.get_text())
    assert "runs compared" in _one_line(captured[3]._suptitle.get_text())


def test_captions_from_a_scenario_and_from_recorded_setpoints():
    sc = _scenario()
    assert scenario_caption(sc) == ("step at 0.5 s: x2 0 -> 4 m, yaw 0 -> 30 deg; "
                                    "disturbance 1.2-1.6 s: force (2, 0, 0) N world")
    tr = _trajectory("baseline", 0.5, 0.8)
    assert setpoint_caption(tr.t, tr.position_sp, tr.yaw_sp) == \
        "step at 0.5 s: x2 0 -> 4 m, yaw 0 -> 30 deg"
    nan = np.full_like(tr.position_sp, np.nan)
    assert setpoint_caption(tr.t, nan, tr.yaw_sp) == "no setpoint recorded"


# ------------------------------------------------------------------------------ shading


def test_flag_intervals():
    t = np.arange(10) * 0.1
    f = np.array([0, 1, 1, 0, 0, 1, 0, 0, 1, 1], bool)
    iv = flag_intervals(t, f)
    assert [(round(a, 9), round(b, 9)) for a, b in iv] == [(0.1, 0.3), (0.5, 0.6), (0.8, 1.0)]
    assert flag_intervals(t, np.zeros(10, bool)) == []


def test_disturbance_windows_and_saturation_intervals_are_shaded(tmp_path, captured):
    a, b = _trajectory("baseline", 0.5, 0.8), _trajectory("aw_position", 0.5, 0.6)
    b.saturated = b.saturated.copy()
    b.saturated[(b.t >= 1.0) & (b.t < 1.1)] = True  # a second interval
    sa, sb = _series(a), _series(b)
    sc = _scenario()
    plot_position_yaw([sa, sb], tmp_path / "p.png", disturbances=sc.disturbances)
    plot_thrusts(sb, tmp_path / "t.png", disturbances=sc.disturbances)
    plot_thrust_comparison([sa, sb], tmp_path / "c.png", disturbances=[(1.2, 1.6)])
    plot_attitude_errors([a, b], tmp_path / "a.png", disturbances=sc.disturbances)
    pos, thr, cmp_, att = captured
    # position/yaw: one window per panel; the strip holds one bar collection per run
    for ax in pos.axes[:4]:
        assert len(ax.patches) == 1
    strip = pos.axes[4]
    assert len(strip.collections) == 2
    assert [len(c.get_paths()) for c in strip.collections] == [1, 2]
    assert "rotor at" in strip.get_ylabel()
    # per-run thrusts: the window plus the two saturation intervals on every rotor panel
    for ax in thr.axes:
        assert len(ax.patches) == 3
    assert "at a bound" in _texts(thr)
    for ax in cmp_.axes[:4]:
        assert len(ax.patches) == 1
    assert len(cmp_.axes[4].collections) == 2
    for ax in att.axes:
        assert len(ax.patches) == 1
    # and nothing shaded without disturbances or saturation
    quiet = _trajectory("quiet", 9.0, 9.0)
    plot_position_yaw([_series(quiet)], tmp_path / "q.png")
    plot_thrusts(_series(quiet), tmp_path / "qt.png")
    for ax in captured[-2].axes[:4] + captured[-1].axes:
        assert len(ax.patches) == 0
    assert [len(c.get_paths()) for c in captured[-2].axes[4].collections] == [0]


# ------------------------------------------------------------------------------- rotors


def test_rotor_names_from_positions():
    from quad_control.config import load_airframe

    assert rotor_names(load_airframe("x500")) == [
        "rotor 0 (front left)", "rotor 1 (back left)", "rotor 2 (back right)",
        "rotor 3 (front right)"]
    plus = [[0.2, 0, 0], [0, 0.2, 0], [-0.2, 0, 0], [0, -0.2, 0]]
    assert rotor_names(plus) == ["rotor 0 (front)", "rotor 1 (left)", "rotor 2 (back)",
                                 "rotor 3 (right)"]


def test_thrust_figures_name_the_rotors(tmp_path, captured):
    runs = [("baseline", _trajectory("baseline", 0.5, 0.8)),
            ("aw_position", _trajectory("aw_position", 0.5, 0.6))]
    plot_runs(tmp_path, runs, airframe="x500")
    per_run, comparison = captured[1], captured[3]
    for fig in (per_run, comparison):
        labels = [" ".join(ax.get_ylabel().split()) for ax in fig.axes[:4]]
        assert [x.split(" $")[0] for x in labels] == [
            "rotor 0 (front left)", "rotor 1 (back left)", "rotor 2 (back right)",
            "rotor 3 (front right)"]
    # every variant on every rotor panel of the comparison
    for ax in comparison.axes[:4]:
        assert {line.get_label() for line in ax.get_lines()} >= {"baseline", "aw_position"}


# ------------------------------------------------------------------------ attitude error


def test_attitude_error_definition_and_sign_are_stated(tmp_path, captured):
    a = _trajectory("baseline", 0.5, 0.8)
    plot_attitude_errors([a], tmp_path / "a.png", "gust_step: lateral step with a gust",
                         descriptions={"baseline": DESC["baseline"]})
    fig = captured[0]
    for ax, angle in zip(fig.axes, ("roll", "pitch", "yaw"), strict=True):
        assert f"{angle} of $R_p^\\top R$ [deg]" in ax.get_ylabel()
    text = _one_line(_texts(fig))
    assert "R_e = R_p^T R" in text and "q_e = q_p^-1 * q" in text
    assert "actual - setpoint" in text
    assert f"baseline: {DESC['baseline']}" in text
    assert "gust_step: lateral step with a gust" in text


def test_attitude_error_sign_matches_the_analysis():
    """The stated sign is the computed one: a vehicle rolled +5 deg beyond a level setpoint
    (and yawed +10 deg beyond it) has e_phi = +5 deg, e_psi = +10 deg."""
    from quad_control.analysis.bag import attitude_errors
    from quad_sim.rotation import quat_from_euler

    def msg(q, odom: bool):
        stamp = SimpleNamespace(sec=1, nanosec=0)
        qq = SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])
        pose = SimpleNamespace(pose=SimpleNamespace(orientation=qq)) if odom else \
            SimpleNamespace(orientation=qq)
        return SimpleNamespace(header=SimpleNamespace(stamp=stamp), pose=pose)

    sp = quat_from_euler(0.0, 0.0, math.radians(20.0))
    truth = quat_from_euler(math.radians(5.0), 0.0, math.radians(30.0))
    _, e = attitude_errors({"/sim/odom": [msg(truth, True)],
                            "/control/attitude_setpoint": [msg(sp, False)]})
    assert np.degrees(e[0]) == pytest.approx([5.0, 0.0, 10.0], abs=1e-9)
    assert "R_p^T R" in ATTITUDE_ERROR_NOTE


# ------------------------------------------------------------------------- Monte Carlo


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_montecarlo_figure_is_readable(tmp_path, captured):
    runs = _mc_runs(100)
    path = studies.histogram(runs, "baseline", "aw_position", tmp_path / "mc.png",
                                title="Monte Carlo, aw_position vs baseline: paper000_step")
    assert path == tmp_path / "mc.png"
    fig = captured[0]
    assert len(fig.axes) == 2
    for ax in fig.axes:
        assert ax.get_xscale() == "log"
        assert ax.get_ylabel() == "runs"
        lo, hi = ax.get_ylim()
        ticks = [v for v in ax.get_yticks() if lo <= v <= hi]
        assert ticks and all(float(v).is_integer() for v in ticks), ticks
        x0, x1 = ax.get_xlim()
        labels = [t for t in ax.get_xticklabels() if t.get_text() and x0 <= t.get_position()[0]
                  <= x1]
        assert 3 <= len(labels) <= 7
        boxes = [t.get_window_extent() for t in labels]
        assert not any(_overlap(boxes[i], boxes[j]) for i in range(len(boxes))
                       for j in range(i + 1, len(boxes)))
        minor = [t for t in ax.get_xticklabels(minor=True) if t.get_text()]
        assert not minor
        n_bins = len(ax.patches) if ax is fig.axes[0] else None
        if n_bins is not None:
            assert 5 <= n_bins <= 30
    assert "paper000_step" in fig._suptitle.get_text()
    assert "1 with a diverged run" in fig._supxlabel.get_text()
    # counts: every run without a diverged variant is in the gain histogram
    assert sum(p.get_height() for p in fig.axes[0].patches) == 100


def test_montecarlo_help_texts_and_format(tmp_path):
    from quad_control.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    mc = sub.choices["montecarlo"]
    opts = [a for a in mc._actions if not isinstance(a, argparse._HelpAction)]
    assert {o for a in opts for o in a.option_strings} >= {
        "--runs", "--scenario", "--baseline", "--variant", "--out", "--seed", "--jobs",
        "--per-rotor", "--format"}
    for a in opts:
        assert a.help and a.help.strip() and a.help != argparse.SUPPRESS, a.option_strings
    fmt = next(a for a in opts if "--format" in a.option_strings)
    assert tuple(fmt.choices) == FORMATS and fmt.default == "png"
    text = mc.format_help()
    for a in opts:
        assert a.help.split("%")[0][:20] in " ".join(text.split())


def test_montecarlo_cli_two_runs_pdf(tmp_path, capsys):
    from quad_control.cli import main

    sc = yaml.safe_load((ROOT / "config" / "experiments" / "paper000_step.yaml").read_text())
    sc["duration_s"] = 1.5
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(sc))
    out = tmp_path / "mc"
    assert main(["montecarlo", "--runs", "2", "--scenario", str(path), "--out", str(out),
                 "--format", "pdf"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["montecarlo.json", "montecarlo_x1_gain.pdf",
                                                     "runs.jsonl"]
    assert (out / "montecarlo_x1_gain.pdf").read_bytes()[:4] == b"%PDF"
    assert "montecarlo_x1_gain.pdf" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["montecarlo", "--runs", "2", "--format", "jpg", "--out", str(out)])
