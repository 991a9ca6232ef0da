"""Reports of runs: ``metrics.json``, the figures and the terminal tables, for in-process runs
and for bags (:class:`~quad_control.analysis.run.Run`) of any controller stack alike.

The position tables follow the run's own setpoints (``segments`` of
:func:`quad_control.analysis.metrics.segment_metrics`): one block per segment between setpoint
changes, saying which axes stepped (rise, settling, overshoot, steady-state error) and which
were held (peak cross-axis deviation). Every column or cell carries its unit (positions m, yaw
and attitude errors deg, times s, shares %); a column whose value is the same on every row of
a table is printed once in the table's header line instead. Runs that tracked an
attitude/altitude reference get paper 003's table (:func:`print_reference_table`: the 2 %
settling time and overshoot per reference step, or the hover ranges).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from quad_control.analysis.figures import plot_attitude_errors, plot_runs, scenario_title
from quad_control.analysis.metrics import AXES, REF_AXES, UNITS
from quad_control.analysis.run import Run, inprocess_run, run_metrics
from quad_control.analysis.trajectory import Trajectory
from quad_control.topics import POSITION_SETPOINT
from quad_sim.validation import InputError

#: Figure formats of ``--format``.
FORMATS = ("png", "pdf", "svg")


def _check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt!r}: allowed: {', '.join(FORMATS)}")
    return fmt


def _write(out: Path, metrics: dict, runs: list[Run], title: str, fmt: str,
           scenario: Any = None, airframe: Any = None,
           descriptions: dict[str, str] | None = None) -> dict:
    """Figures (titles, captions and disturbance windows from ``scenario``; rotor names from
    ``airframe`` or the scenario's; ``descriptions``: label -> what the run is, in the
    legends) and ``metrics.json``."""
    _check_format(fmt)
    descriptions = descriptions or {}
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


def scenario_title_of(scenario: Any) -> str:
    """The figures' title of ``scenario`` ("" without one)."""
    return "" if scenario is None else scenario_title(scenario)


def write_report(out: Path, scenario, runs: list[Trajectory | Run], extra: dict | None = None,
                 fmt: str = "png", descriptions: dict[str, str] | None = None) -> dict:
    """metrics.json and figures for the runs of one scenario (in-process Trajectories, or
    :class:`Run` s of in-process runs or bags): the same keys as :func:`write_bag_report`, plus
    the scenario; ``descriptions``: label -> what the run is (the variant's description)."""
    out.mkdir(parents=True, exist_ok=True)
    rs = [r if isinstance(r, Run) else inprocess_run(r, source=scenario.source) for r in runs]
    metrics: dict[str, Any] = {
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "step_time_s": scenario.step_time,
        "variants": {r.label: run_metrics(r, scenario.hover_from) for r in rs},
        "bags": {r.label: None if r.recovery.get("mode") == "inprocess" else str(r.path)
                 for r in rs},
    }
    if extra:
        metrics.update(extra)
    return _write(out, metrics, rs, scenario.name, fmt, scenario, descriptions=descriptions)


def write_bag_report(out: Path, runs: list[Run], title: str = "",
                     extra: dict | None = None, fmt: str = "png", scenario: Any = None,
                     airframe: Any = None, hover_from: float = 1.0,
                     descriptions: dict[str, str] | None = None) -> dict:
    """``metrics.json`` and the figures of :mod:`quad_control.tools.analyze` for ``runs``
    (``scenario``: the scenario the bags ran, for the figures' titles and shading;
    ``hover_from`` [s]: the hover window of runs without a reference step)."""
    out.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, Any] = {
        "bags": {r.label: str(r.path) for r in runs},
        "step_time_s": next((r.trajectory.step_time for r in runs
                             if POSITION_SETPOINT not in r.missing
                             and r.trajectory.has_position_setpoint), None),
        "variants": {r.label: run_metrics(r, hover_from) for r in runs},
    }
    if extra:
        metrics.update(extra)
    return _write(out, metrics, runs, title, fmt, scenario, airframe, descriptions)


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


def fmt_time(v: float | None, t_end: float | None = None) -> str:
    """A settling time [s]: two decimals, or ``> T`` when not settled (None; T the window's
    length when known, else "end")."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return f"> {t_end:.2f}" if t_end is not None else "> end"
    return f"{v:.2f}"


def reference_rows(metrics: dict) -> tuple[dict[str, dict], list[str]]:
    """Of the variants that tracked an attitude/altitude reference: ``{label: {axis: step
    metrics}}`` of those with reference steps (one row per label without its ``#k`` suffix,
    the first bag of that label giving each axis) and the labels of the hover runs."""
    rows: dict[str, dict] = {}
    hover: list[str] = []
    for label, m in metrics["variants"].items():
        r = m.get("reference")
        if r is None:
            continue
        if r.get("metrics") == "hover":
            hover.append(label)
            continue
        row = rows.setdefault(label.split("#")[0], {})
        for a in REF_AXES:
            if a in r and a not in row:
                row[a] = r[a]
    return rows, hover


def print_reference_table(metrics: dict, file: Any = None, hover_from: float | None = None,
                          paper: dict | None = None, labels: dict | None = None) -> None:
    """Paper 003's table of the runs that tracked a reference: per run the 2 % settling time
    [s] and the overshoot [%] of every stepped axis (``paper``: ``{"table2": {label: (roll,
    pitch, yaw, altitude) [s]}, "hover": {label: range [deg]}}``, printed in brackets), or
    the hover ranges max |error| (roll / pitch / yaw [deg], altitude [m]) and the error std.
    ``labels``: printed names of the run labels."""
    file = file or sys.stdout
    paper = paper or {}
    labels = labels or {}
    rows, hover = reference_rows(metrics)
    if rows:
        print("2 % settling time [s] of the reference steps (paper 003 Table 2"
              + (" in brackets" if paper.get("table2") else "") + "); overshoot [%]", file=file)
        print(f"  {'run':22s} " + " | ".join(f"{a:>18s}" for a in REF_AXES), file=file)
        for c, row in rows.items():
            ref = paper.get("table2", {}).get(c)
            cells = []
            for k, a in enumerate(REF_AXES):
                r = row.get(a)
                if r is None:
                    cells.append(f"{'-':>18s}")
                    continue
                cell = fmt_time(r["settling_time_s"]) + (f" ({ref[k]})" if ref else "")
                cells.append(f"{cell:>12s} {r['overshoot_pct']:4.0f}%")
            print(f"  {labels.get(c, c):22s} " + " | ".join(cells), file=file)
    if hover:
        after = f" after {hover_from} s" if hover_from is not None else ""
        print(f"hover: largest |error|{after}, roll / pitch / yaw [deg], altitude [m] (paper "
              "003 Section 5.2: roll/pitch range); error std", file=file)
        for lab in hover:
            m = metrics["variants"][lab]["reference"]
            ref = paper.get("hover", {}).get(lab.split("#")[0])
            rng = " / ".join(f"{m[a]['range_true']:.2f}" for a in REF_AXES)
            std = " / ".join(f"{m[a]['std_true']:.3f}" for a in REF_AXES)
            meas = [m[a].get("range_measured") for a in REF_AXES[:2]]
            seen = (f" (measured +-{meas[0]:.2f} / {meas[1]:.2f})"
                    if None not in meas else "")
            print(f"  {labels.get(lab.split('#')[0], lab):22s} +-{rng}{seen}"
                  + (f" (paper +-{ref} deg)" if ref is not None else "") + f"; std {std}",
                  file=file)


def print_ground_table(metrics: dict, file: Any = None) -> None:
    """Per variant with a ground: the last touchdown (time, speed), the time from it to
    landed, when it was disarmed, and any crash."""
    file = file or sys.stdout
    rows = []
    for n, m in metrics["variants"].items():
        g = m.get("ground")
        if g is None:
            continue
        crash = (f"t = {g['crash_t_s']:.3f} s: {g['crash_reason']}" if g.get("crash")
                 else "none")
        rows.append([n, str(g["touchdowns"]), _num(g.get("touchdown_t_s"), 3),
                     _num(g.get("touchdown_speed_m_s"), 2), _num(g.get("time_to_landed_s"), 3),
                     _num(g.get("disarmed_t_s"), 3), crash])
    table(["variant", "touchdowns", "touchdown [s]", "speed [m/s]", "to landed [s]",
           "disarmed [s]", "crash"], rows, file,
          title="ground (last touchdown; landed: the land detector's last stage)")


def print_tables(metrics: dict, file: Any = None, **reference_kw: Any) -> None:
    """The headline table, the per-axis and attitude-error tables, paper 003's table of the
    runs that tracked a reference (``reference_kw``: see :func:`print_reference_table`) and
    the run table."""
    file = file or sys.stdout
    positions = {n: m for n, m in metrics["variants"].items() if "reference" not in m
                 or m.get("segments")}
    if positions:
        print_table({**metrics, "variants": positions}, file=file)
        print(file=file)
        print_axis_table({**metrics, "variants": positions}, file=file)
        print(file=file)
    if any("reference" in m for m in metrics["variants"].values()):
        print_reference_table(metrics, file=file, **reference_kw)
        print(file=file)
    if any("ground" in m for m in metrics["variants"].values()):
        print_ground_table(metrics, file=file)
        print(file=file)
    print_run_table(metrics, file=file)
