"""Reports of runs: ``metrics.json``, the figures and the terminal tables, for in-process runs
(:class:`~quad_control.analysis.trajectory.Trajectory`) and for bags
(:class:`~quad_control.analysis.bag.BagRun`) alike.

The tables follow the run's own setpoints (``segments`` of
:func:`quad_control.analysis.metrics.segment_metrics`): one block per segment between setpoint
changes, saying which axes stepped (rise, settling, overshoot, steady-state error) and which
were held (peak cross-axis deviation). Every column or cell carries its unit (positions m, yaw
and attitude errors deg, times s, shares %); a column whose value is the same on every row of
a table is printed once in the table's header line instead.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from quad_control.analysis.bag import BagRun, bag_metrics
from quad_control.analysis.figures import plot_attitude_errors, plot_runs
from quad_control.analysis.metrics import AXES, UNITS
from quad_control.analysis.trajectory import Trajectory
from quad_sim.validation import InputError

#: Figure formats of ``--format``.
FORMATS = ("png", "pdf", "svg")


def _check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt!r}: allowed: {', '.join(FORMATS)}")
    return fmt


def inprocess_run(tr: Trajectory, att_t: np.ndarray | None = None,
                  att_error: np.ndarray | None = None, source: str = "") -> BagRun:
    """An in-process run as a :class:`BagRun` (no bag: no messages, warnings or recovery), so
    that it gets the same metrics keys and figures as a pipeline bag. ``att_t``,
    ``att_error``: the attitude error at the cascade ticks (see
    :func:`quad_control.tools.experiment.run_inprocess_recorded`)."""
    t = np.zeros(0) if att_t is None else np.asarray(att_t, float)
    e = np.zeros((0, 3)) if att_error is None else np.asarray(att_error, float)
    recovery = {"mode": "inprocess", "complete": True, "recovered_messages": 0, "files": [],
                "refused": {}, "missing_topics": [], "tick_gaps_s": [],
                "control_ticks": int(tr.t.size), "chunks_with_crc": [0, 0]}
    return BagRun(tr.variant, Path(source), tr, t, e, {}, [], [], recovery)


def _write(out: Path, metrics: dict, runs: list[BagRun], title: str, fmt: str,
           scenario: Any = None, airframe: Any = None) -> dict:
    """Figures (titles, captions and disturbance windows from ``scenario``; rotor names from
    ``airframe`` or the scenario's) and ``metrics.json``."""
    _check_format(fmt)
    descriptions = {r.label: _variant_description(r.label) for r in runs}
    if scenario is not None:
        title = ""  # the scenario's name and description
    figs = plot_runs(out, [(r.label, r.trajectory) for r in runs], title, scenario=scenario,
                     descriptions=descriptions, airframe=airframe, fmt=fmt)
    if all(r.att_t.size for r in runs):
        figs.append(plot_attitude_errors(
            runs, out / f"attitude_error.{fmt}", title=title or scenario_title_of(scenario),
            descriptions=descriptions,
            disturbances=scenario.disturbances if scenario is not None else (), fmt=fmt))
    metrics["figures"] = [Path(f).name for f in figs]
    with (out / "metrics.json").open("w") as fh:
        json.dump(metrics, fh, indent=2)
    return metrics


def _variant_description(label: str) -> str:
    """A known variant's description ('' for a bag label that is no variant name)."""
    from quad_control.loop import variants

    describe = getattr(variants, "variant_description", None)
    try:
        if describe is not None:
            return str(describe(label))
        return str(variants.VARIANTS[label][0])
    except (KeyError, InputError):
        return ""


def scenario_title_of(scenario: Any) -> str:
    """The figures' title of ``scenario`` ("" without one)."""
    if scenario is None:
        return ""
    try:
        from quad_control.analysis.figures import scenario_title
    except ImportError:
        return scenario.name
    return scenario_title(scenario)


def _variant_metrics(r: BagRun) -> dict:
    m = bag_metrics(r)
    if not r.att_t.size:  # an in-process run without attitude setpoints recorded
        m.pop("attitude_error", None)
    return m


def write_report(out: Path, scenario, runs: list[Trajectory | BagRun], extra: dict | None = None,
                 fmt: str = "png") -> dict:
    """metrics.json and figures for a list of in-process runs of one scenario: Trajectories
    (position/yaw and thrust figures), or :func:`inprocess_run` results with the attitude
    error (then also ``attitude_error.<fmt>`` and the same keys as :func:`write_bag_report`).
    """
    out.mkdir(parents=True, exist_ok=True)
    brs = [r if isinstance(r, BagRun) else inprocess_run(r, source=scenario.source)
           for r in runs]
    metrics: dict[str, Any] = {
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "step_time_s": scenario.step_time,
        "variants": {r.label: _variant_metrics(r) for r in brs},
        "bags": {r.label: None for r in brs},  # no bag: an in-process run
    }
    if extra:
        metrics.update(extra)
    return _write(out, metrics, brs, scenario.name, fmt, scenario)


def write_bag_report(out: Path, runs: list[BagRun], title: str = "",
                     extra: dict | None = None, fmt: str = "png", scenario: Any = None,
                     airframe: Any = None) -> dict:
    """``metrics.json`` and the figures of :mod:`quad_control.tools.analyze` for ``runs``
    (``scenario``: the scenario the bags ran, for the figures' titles and shading)."""
    out.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, Any] = {
        "bags": {r.label: str(r.path) for r in runs},
        "step_time_s": next((r.trajectory.step_time for r in runs
                             if "/control/position_setpoint" not in r.missing), None),
        "variants": {r.label: _variant_metrics(r) for r in runs},
    }
    if extra:
        metrics.update(extra)
    return _write(out, metrics, runs, title, fmt, scenario, airframe)


# --------------------------------------------------------------------------- tables
def _num(v: Any, nd: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "-"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def _q(a: str, v: float | None, nd: int | None = None) -> str:
    """A value of axis ``a`` with its unit: ``0.082 m``, ``12.3 deg``."""
    if v is None:
        return "-"
    u = UNITS[a]
    txt = f"{v:.{nd if nd is not None else (1 if u == 'deg' else 3)}f}"
    if txt.startswith("-") and float(txt) == 0.0:
        txt = txt[1:]  # no "-0.0"
    return f"{txt} {u}"


def _signed(a: str, v: float) -> str:
    return ("+" if v >= 0 else "") + _q(a, v)


def table(cols: list[str], rows: list[list[str]], file: Any = None, title: str = "",
          indent: str = "  ") -> None:
    """Print a right-aligned table; with two rows or more, a column whose cell is the same on
    every row goes into the header line (``col: value``) instead of being repeated."""
    file = file or sys.stdout
    keep = list(range(len(cols)))
    const: list[str] = []
    if len(rows) >= 2:
        keep = [j for j in keep if len({r[j] for r in rows}) > 1]
        const = [f"{cols[j]} {rows[0][j]}" for j in range(len(cols)) if j not in keep]
        if not keep:  # every column constant: keep the first
            keep, const = [0], const[1:]
    head = title + (("; " if title else "") + "on every row: " + ", ".join(const)
                    if const else "")
    if head:
        print(head, file=file)
    if keep == [0] and len(rows) >= 2:  # only the row labels differ: one line
        print(f"{indent}{cols[0]}: " + ", ".join(r[0] for r in rows), file=file)
        return
    widths = [max(len(cols[j]), *(len(r[j]) for r in rows)) for j in keep]
    for r in [cols, *rows]:  # the first (label) column left-aligned, the others right
        print(indent + "  ".join(r[j].ljust(w) if i == 0 else r[j].rjust(w)
                                 for i, (j, w) in enumerate(zip(keep, widths, strict=True))),
              file=file)


def _segment_key(s: dict) -> tuple:
    return (round(s["t_start_s"], 6), tuple(s["stepped"]),
            tuple(round(s["axes"][a].get("setpoint", 0.0), 6) for a in AXES))


def _groups(metrics: dict) -> list[tuple[list[str], list[dict]]]:
    """Variants with the same setpoint schedule, and that schedule's segments."""
    groups: dict[tuple, tuple[list[str], list[dict]]] = {}
    for name, m in metrics["variants"].items():
        segs = m.get("segments") or []
        key = tuple(_segment_key(s) for s in segs)
        groups.setdefault(key, ([], segs))[0].append(name)
    return list(groups.values())


def describe_segment(s: dict) -> str:
    """``t = 1.000 - 8.000 s: step x2 0.000 -> 4.000 m, yaw 0.0 -> 30.0 deg; held x1 0.000 m``."""
    ax = s["axes"]
    parts = [f"t = {s['t_start_s']:.3f} - {s['t_end_s']:.3f} s"]
    if s["stepped"]:
        parts.append("step " + ", ".join(
            f"{a} {_q(a, ax[a]['from']).rsplit(' ', 1)[0]} -> {_q(a, ax[a]['setpoint'])}"
            for a in s["stepped"]))
    else:
        parts.append("no setpoint change")
    if s["held"]:
        parts.append("held " + ", ".join(f"{a} {_q(a, ax[a]['setpoint'])}" for a in s["held"]))
    return parts[0] + ": " + "; ".join(parts[1:])


def _settle_cell(s: dict, a: str) -> str:
    v = s["axes"][a].get("settling_time_s")
    return f"> {s['t_end_s'] - s['t_start_s']:.3f}" if v is None else f"{v:.3f}"


def _dev_col(a: str) -> str:
    return f"{a} dev [{UNITS[a]}]"


def print_table(metrics: dict, file: Any = None) -> None:
    """The headline table: per setpoint segment (its header line says what stepped and what
    was held), one row per variant: the overshoot of every stepped axis, the latest 2 %
    settling time of them (``> T``: not settled within the segment of length T), the peak
    deviation of every held axis (the cross-axis motion; yaw in deg) and the share of ticks
    with a saturated rotor."""
    file = file or sys.stdout
    for names, segs in _groups(metrics):
        if not segs:
            print(f"{', '.join(names)}: no usable position setpoint, no step metrics",
                  file=file)
            continue
        for k, s in enumerate(segs):
            cols = ["variant"] + [f"{a} over [%]" for a in s["stepped"]]
            cols += ["settle [s]"] if s["stepped"] else []
            cols += [_dev_col(a) for a in s["held"]] + ["saturated [%]"]
            rows = []
            for n in names:
                sv = metrics["variants"][n]["segments"][k]
                row = [n] + [_num(sv["axes"][a]["overshoot_pct"], 1) for a in s["stepped"]]
                if s["stepped"]:
                    st = [sv["axes"][a]["settling_time_s"] for a in s["stepped"]]
                    row.append(f"> {sv['t_end_s'] - sv['t_start_s']:.3f}" if None in st
                               else f"{max(st):.3f}")
                row += [_num(sv["axes"][a]["peak_deviation"], 2 if a == "yaw" else 3)
                        for a in s["held"]]
                sat = sv.get("saturation_fraction")
                row.append(_num(None if sat is None else 100.0 * sat, 1))
                rows.append(row)
            if k:
                print(file=file)
            table(cols, rows, file, title=f"segment {k + 1}/{len(segs)}, " + describe_segment(s))


def print_axis_table(metrics: dict, file: Any = None) -> None:
    """Per segment: the stepped axes (step, 10-90 % rise, 2 % settling, overshoot,
    steady-state error), the held axes (peak deviation, its time, steady-state error), then
    the attitude error per variant and axis (RMS, std, peak [deg])."""
    file = file or sys.stdout
    for names, segs in _groups(metrics):
        for k, s in enumerate(segs):
            print(f"segment {k + 1}/{len(segs)}, {describe_segment(s)}", file=file)
            rows_s, rows_h = [], []
            for n in names:
                sv = metrics["variants"][n]["segments"][k]
                for a in s["stepped"]:
                    x = sv["axes"][a]
                    rows_s.append([n, a, _signed(a, x["step"]), _num(x["rise_time_s"]),
                                   _settle_cell(sv, a), _num(x["overshoot_pct"], 1),
                                   _q(a, x["steady_state_error"], 4)])
                for a in s["held"]:
                    x = sv["axes"][a]
                    rows_h.append([n, a, _q(a, x["peak_deviation"], 4), _num(x["peak_time_s"]),
                                   _q(a, x["steady_state_error"], 4)])
            if rows_s:
                table(["variant", "stepped", "step", "rise [s]", "settle [s]", "over [%]",
                       "ss error"], rows_s, file)
            if rows_h:
                table(["variant", "held", "peak dev", "at t [s]", "ss error"], rows_h, file)
    rows = []
    first_name, first = next(((n, m["attitude_error"]) for n, m in metrics["variants"].items()
                              if m.get("attitude_error")), ("", {}))
    several = sum(1 for m in metrics["variants"].values() if m.get("attitude_error")) > 1
    for n, m in metrics["variants"].items():
        for a, e in (m.get("attitude_error") or {}).items():
            row = [n, a, _num(e["rms_deg"]), _num(e["std_deg"]), _num(e["peak_abs_deg"])]
            if several:
                ref = (first.get(a) or {}).get("std_deg")
                row.append(_num(None if not ref else 100.0 * (e["std_deg"] - ref) / ref, 1))
            rows.append(row)
    if rows:
        print(file=file)
        cols = ["variant", "att. error", "rms [deg]", "std [deg]", "peak [deg]"]
        if several:
            cols.append(f"std vs {first_name} [%]")
        table(cols, rows, file,
              title="attitude error q_e = q_sp^-1 q (truth vs. /control/attitude_setpoint), "
                    "ZYX angles")


def print_run_table(metrics: dict, file: Any = None) -> None:
    """Per variant: how it ran (``runs.<variant>``: mode, wall time, the simulator's real-time
    factor, the share of fresh ticks and the sensor-to-actuator latency) and the share of
    saturated ticks over the whole run."""
    file = file or sys.stdout
    runs = metrics.get("runs") or {}
    rows = []
    for n, m in metrics["variants"].items():
        rt = (runs.get(n) or {}).get("realtime") or {}
        lat = rt.get("sensor_to_actuator_ms") or {}
        fresh = rt.get("fresh_tick_fraction", rt.get("fresh_command_fraction"))
        rows.append([n, str(rt.get("mode", "-")), _num((runs.get(n) or {}).get("wall_time_s"), 2),
                     _num(rt.get("real_time_factor"), 3),
                     _num(None if fresh is None else 100.0 * fresh, 1),
                     _num(lat.get("median"), 2), _num(lat.get("p99"), 2), _num(lat.get("max"), 1),
                     _num(100.0 * m["saturation_fraction"], 1)])
    cols = ["variant", "mode", "wall [s]", "real-time factor", "fresh ticks [%]",
            "latency median [ms]", "p99 [ms]", "max [ms]", "saturated [%]"]
    if not runs:  # bags alone: no run facts
        cols, rows = [cols[0], cols[-1]], [[r[0], r[-1]] for r in rows]
    table(cols, rows, file, title="runs (fresh ticks: motor command computed from that tick's "
                                  "own sensor sample; latency: sensor to actuator, wall time)"
          if runs else "runs")


def print_tables(metrics: dict, file: Any = None) -> None:
    """The headline table, the per-axis and attitude-error tables and the run table."""
    file = file or sys.stdout
    print_table(metrics, file=file)
    print(file=file)
    print_axis_table(metrics, file=file)
    print(file=file)
    print_run_table(metrics, file=file)
