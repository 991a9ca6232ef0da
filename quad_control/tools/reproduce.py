"""``quad reproduce paper000|paper001|paper003|chain [--pipeline] [--only NAME ...] [--out DIR]``.

Flies each paper's experiments (in process, or through the ROS nodes with ``--pipeline``: the
same numbers in lockstep) with the one experiment runner (:func:`quad_control.tools.
experiment.fly`: every experiment's full report, bags with ``--pipeline``, in
``OUT/<experiment>/``), and prints our tables beside the paper's:

- ``paper000``: the step of Section 4 and the 150 deg yaw step, baseline against the three
  AW designs (``paper000_step``, ``paper000_yaw150``), and the paper's claims beside ours
  (``paper000.json``);
- ``paper001``: Table 1 (J, crossovers, J_WC of C_exp and C_RP on both airframes, from the
  model sets and designs in ``config/rate``: ``table1``), Tables 2-3 (attitude-error std of
  C_exp and C_RP in hover and under torque pulses, tiltquad and x500: ``table2``,
  ``table3``);
- ``paper003``: Table 2 (2 % settling times of the four steps, ``table2``), the hover test
  (``hover``, Figs. 9-10), every controller of the package on paper 000's step
  (``compare``) and, beyond the paper, paper 003's controllers on that step without and with
  their ``anti_windup`` option, with PX4's and the inverse mixer (``compare_safe``: the
  ``compare`` table, ``compare_safe.json``, the runs in ``OUT/compare_safe/``);
- ``chain``: the whole chain, paper 000's AW filter over paper 001's robust rate controller:
  the rate PID against C_RP and C_RP with the position- and yaw-priority AW on paper 000's
  step on the x500 (``x500_step``), on twice that step on the tiltquad (``tiltquad_step``)
  and under paper 001's torque pulses at an amplitude that saturates (``x500_pulses``,
  ``tiltquad_pulses``), with paper 000's metrics (cross-axis peak, overshoots, saturated
  share) and paper 001's (attitude-error std per axis).

``--only`` selects tables or single experiments by name (repeatable; default: all of the
paper's). Output per table: ``<table>.json`` with ``ours`` and ``paper``; per experiment
``<experiment>.json`` with its ``results`` per variant (what the tables are made of).
A bad name or file: exit code 2, nothing flown; a failed pipeline run: exit code 1.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from quad_control.analysis.figures import FORMATS, plot_attitude_altitude, plot_step_comparison
from quad_control.analysis.metrics import REF_AXES, step_metrics, tilt_metrics
from quad_control.analysis.report import fmt_time, reference_rows
from quad_control.config import CONFIG_DIR
from quad_control.loop.scenario import Scenario, load_scenario
from quad_control.loop.variants import parse_variant
from quad_control.tools.experiment import RunFailedError, fly
from quad_sim.validation import InputError

AW_VARIANTS = ("baseline", "aw_position", "aw_yaw", "aw_equal")
#: paper 000, Section 4 (its text and Figs. 3-7): what each design does on the step
PAPER000 = {
    "baseline": {"x1_peak_m": "> 0.20", "x2_overshoot_pct": 19},
    "aw_position": {"x1_peak_m": "almost disappears", "x2_overshoot_pct": 11,
                    "yaw": "worse than the baseline"},
    "aw_yaw": {"yaw_overshoot_pct": 0, "yaw": "faster than the baseline and than position "
               "priority", "x1_peak_m": "larger than position priority"},
    "aw_equal": {"between": "position and yaw priority"},
}
#: paper 001, Tables 2-3 (tiltquad): C_exp's attitude-error std [deg] roll / pitch / yaw and
#: C_RP's change against it [%]
PAPER001 = {"table2": {"c_exp_deg": (1.02, 1.1, 3.55), "change_pct": (-40, -55, -62)},
            "table3": {"c_exp_deg": (6.51, 3.27, 12.56), "change_pct": (-57, -56, -35)}}
#: paper 003 Table 2, 2 % settling times [s] (roll, pitch, yaw, altitude)
PAPER003_TABLE2 = {"aibc": (0.61, 0.56, 0.70, 2.07), "tlc_pid": (0.76, 1.08, 1.33, 16.5),
                   "integral_lqr": (1.08, 0.95, 0.90, 8.2)}
#: paper 003 Section 5.2: hover ranges of roll / pitch [deg]
PAPER003_HOVER = {"aibc": 1.0, "tlc_pid": 2.0, "integral_lqr": 1.5}
PAPER003 = ("aibc", "tlc_pid", "integral_lqr")
LABELS = {"aibc": "AIBC", "aibc_fixed": "AIBC, no adaptation", "tlc_pid": "PID (Table 1)",
          "tlc_pid_retuned": "PID (TLC retune)", "integral_lqr": "integral LQR"}
TABLE2_FILES = {"roll": "paper003_roll_step", "pitch": "paper003_pitch_step",
                "yaw": "paper003_yaw_step", "altitude": "paper003_altitude_step"}
TABLE23_FILES = {"table2": ("paper001_hover", "paper001_hover_x500"),
                 "table3": ("paper001_disturbance", "paper001_disturbance_x500")}


# ----------------------------------------------------------------------------- helpers
def _out_dir(path: str) -> Path:
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"--out: {p} exists and is not a folder")
    return p


def _write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, default=float))


def _select(only: list[str] | None, tables: dict[str, tuple[str, ...]]) -> dict[str, list[str]]:
    """``{table: [experiment, ...]}`` of ``--only`` (tables or experiment names)."""
    if not only:
        return {t: list(e) for t, e in tables.items()}
    known = {e for es in tables.values() for e in es}
    out: dict[str, list[str]] = {}
    for name in only:
        if name in tables:
            out.setdefault(name, []).extend(e for e in tables[name]
                                            if e not in out.get(name, []))
        elif name in known:
            t = next(t for t, es in tables.items() if name in es)
            if name not in out.setdefault(t, []):
                out[t].append(name)
        else:
            raise InputError(f"--only: {name!r} unknown, allowed: "
                             f"{sorted(set(tables) | known)}")
    return out


def _fly(sc: Scenario, variants, out: Path, args, folder: str | None = None) -> dict:
    """Fly ``variants`` of ``sc`` into ``out/<folder>`` (default ``out/<scenario>``); the
    metrics (``metrics.json``)."""
    print(f"[quad reproduce] {sc.name}: {', '.join(variants)}"
          f" ({'ROS pipeline' if args.pipeline else 'in process'})", flush=True)
    metrics, runs = fly(sc, list(variants), out / (folder or sc.name), pipeline=args.pipeline,
                        fmt=args.format, tables=False)
    metrics["_runs"] = runs
    return metrics


def _results(metrics: dict, key: str | None = None) -> dict:
    return {v: (m[key] if key else m) for v, m in metrics["variants"].items()
            if key is None or key in m}


def _with_variants(sc: Scenario, defs: dict[str, dict]) -> Scenario:
    """``sc`` with the variants ``defs`` (name -> {description, stack, params}) defined."""
    return replace(sc, variant_defs={**sc.variant_defs,
                                     **{n: parse_variant(n, d, "reproduce")
                                        for n, d in defs.items()}})


# ----------------------------------------------------------------------------- paper 000
def paper000(args) -> int:
    out = _out_dir(args.out)
    sel = _select(args.only, {"paper000_step": ("paper000_step",),
                              "paper000_yaw150": ("paper000_yaw150",)})
    ours: dict = {}
    for name in (e for es in sel.values() for e in es):
        m = _fly(load_scenario(name), AW_VARIANTS, out, args)
        res = {}
        for v, r in m["variants"].items():
            ax = r["axes"]
            res[v] = {"x1_peak_m": r["x1_peak_abs_m"], "x2_peak_m": r["x2_peak_abs_m"],
                      "x3_peak_m": ax["x3"]["peak_abs_error"],
                      "x2_overshoot_pct": r["x2_overshoot_pct"],
                      "yaw_overshoot_pct": r["yaw_overshoot_pct"],
                      "yaw_rise_s": ax["yaw"]["rise_time_s"],
                      "yaw_settling_s": ax["yaw"]["settling_time_s"],
                      "saturation_fraction": r["saturation_fraction"]}
        ours[name] = res
        _write(out / f"{name}.json", {"experiment": name, "results": _results(m)})
        print(f"{name}: x1 peak [m] | x2 overshoot [%] | yaw overshoot [%] | yaw rise [s] | "
              "yaw 2 % settling [s] | saturated [%]")
        for v, r in res.items():
            print(f"  {v:12s} {r['x1_peak_m']:7.3f} | {_pct(r['x2_overshoot_pct'])} | "
                  f"{_pct(r['yaw_overshoot_pct'])} | {_s(r['yaw_rise_s'])} | "
                  f"{_s(r['yaw_settling_s'])} | {100 * r['saturation_fraction']:5.1f}")
    if "paper000_step" in ours:
        r = ours["paper000_step"]
        gain = r["baseline"]["x1_peak_m"] / max(r["aw_position"]["x1_peak_m"], 1e-12)
        print("against the paper (Section 4):")
        print(f"  position priority cuts the x1 peak {gain:.1f}x "
              f"({r['baseline']['x1_peak_m']:.3f} -> {r['aw_position']['x1_peak_m']:.3f} m; "
              "paper: > 0.20 m -> 'almost disappears')")
        print(f"  x2 overshoot baseline {_pct(r['baseline']['x2_overshoot_pct'])} %, position "
              f"priority {_pct(r['aw_position']['x2_overshoot_pct'])} % (paper: 19 %, 11 %)")
        print(f"  yaw priority: yaw overshoot {_pct(r['aw_yaw']['yaw_overshoot_pct'])} % "
              "(paper: none); yaw rise "
              f"{_s(r['aw_yaw']['yaw_rise_s'])} s vs baseline {_s(r['baseline']['yaw_rise_s'])} "
              f"s and position priority {_s(r['aw_position']['yaw_rise_s'])} s (paper: faster "
              "than both)")
    _write(out / "paper000.json", {"ours": ours, "paper": PAPER000})
    print(f"[quad reproduce] wrote {out / 'paper000.json'}")
    return 0


def _pct(v) -> str:
    return "   -" if v is None else f"{v:5.1f}"


def _s(v) -> str:
    return "   -" if v is None else f"{v:5.2f}"


# ----------------------------------------------------------------------------- paper 001
def paper001(args) -> int:
    from quad_control.robust import table  # (python-control and slycot: only here)

    out = _out_dir(args.out)
    sel = _select(args.only, {"table1": (), **TABLE23_FILES})
    result: dict = {}
    if "table1" in sel:
        rows = []
        for af in table.AIRFRAMES:
            try:
                rows += table.rows_for(af, grid="both", log=lambda m: print(m, file=sys.stderr))
            except InputError as exc:
                print(f"[quad reproduce] table 1: {af} skipped ({exc})", file=sys.stderr)
        print("Table 1 (paper 001): J(P^, C) and where it peaks, crossovers, J_WC, J on the "
              "true plant; on the identification band (0.01-20 Hz) and on the paper's grid "
              "(34) (0.25-20 Hz)")
        print(table.markdown(rows))
        for g in table.summary(rows):
            print(g)
        _write(out / "table1.json", {"ours": _clean(rows), "paper": table.PAPER})
        result["table1"] = rows
    for t in ("table2", "table3"):
        if t not in sel:
            continue
        ours: dict = {}
        for name in sel[t]:
            sc = load_scenario(name)
            m = _fly(sc, sc.variants, out, args)
            std = {v: [r["attitude_error"][a]["std_deg"] for a in ("roll", "pitch", "yaw")]
                   for v, r in m["variants"].items()}
            base, *others = list(std)
            ours[name] = {"airframe": sc.airframe, "std_deg": std,
                          "change_pct": {v: [100.0 * (s - b) / b
                                             for s, b in zip(std[v], std[base], strict=True)]
                                         for v in others}}
            _write(out / f"{name}.json", {"experiment": name, "results": _results(m)})
        label = "hover" if t == "table2" else "torque pulses"
        print(f"Table {t[-1]} (paper 001, {label}): attitude-error std [deg] roll / pitch / yaw")
        for name, r in ours.items():
            for v, s in r["std_deg"].items():
                ch = r["change_pct"].get(v)
                print(f"  {name:28s} {v:6s} " + " / ".join(f"{x:.3f}" for x in s)
                      + ("" if ch is None else "  (" + " / ".join(f"{x:+.1f}" for x in ch)
                         + " %)"))
        p = PAPER001[t]
        print(f"  paper (tiltquad): C_exp {' / '.join(map(str, p['c_exp_deg']))} deg, C_RP "
              f"{' / '.join(f'{x:+d}' for x in p['change_pct'])} %")
        _write(out / f"{t}.json", {"ours": ours, "paper": p})
        result[t] = ours
    print(f"[quad reproduce] wrote {', '.join(f'{t}.json' for t in result)} in {out}")
    return 0


def _clean(o):
    """JSON-safe: NaN -> None, +-inf -> "inf" / "-inf" (an unstable loop's J)."""
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    if isinstance(o, float) and o != o:
        return None
    if isinstance(o, float) and math.isinf(o):
        return str(o)
    return o


# ----------------------------------------------------------------------------- paper 003
#: PX4's sequential desaturation, MC_AIRMODE 0 (the mixer of the comparison's PX4 rows)
PX4_MIXER = {"mixer": {"method": "sequential_desaturation", "sequential_desaturation.airmode": 0}}


#: the runs of ``compare``: label -> (variant, its definition or None for a built-in one)
def compare_variants(airframe: str) -> dict[str, tuple[str, dict | None]]:
    """Every controller of the package on a position step: the cascade with the rate PID
    (saturated inverse, then PX4's mixer), with C_RP (PX4's mixer; when the airframe has a
    design ``config/rate/<airframe>_robust.yaml``), and paper 003's controllers under paper
    000's position loop (tilt references within 45 deg, PX4's mixer)."""
    out: dict[str, tuple[str, dict | None]] = {
        "cascade + rate PID": ("baseline", None),
        "cascade + rate PID, PX4 mixer": ("px4_mixer", None)}
    robust = CONFIG_DIR / "rate" / f"{airframe}_robust.yaml"
    if robust.is_file():
        out["cascade + C_RP, PX4 mixer"] = ("compare_c_rp", {
            "description": "cascade + C_RP (config/rate/<airframe>_robust.yaml), PX4's mixer",
            "params": {**PX4_MIXER, "rate_controller": {"type": "statespace",
                                                        "statespace.design": str(robust)}}})
    for c in PAPER003:
        out[f"position loop + {c}, PX4 mixer"] = _px4_row(c)
    return out


def _px4_row(c: str, anti_windup: bool = False) -> tuple[str, dict]:
    """The variant of paper-003 controller ``c`` under the position loop with PX4's mixer."""
    aa = {"controller": c, **({f"{c}.anti_windup": True} if anti_windup else {})}
    return (f"compare_{c}" + ("_safe" if anti_windup else ""), {
        "description": f"paper 000's position loop above {c}"
                       + (" with anti_windup" if anti_windup else "") + ", PX4's mixer",
        "stack": "attitude_altitude",
        "params": {**PX4_MIXER, "attitude_altitude_controller": aa}})


def safe_variants() -> dict[str, tuple[str, dict | None]]:
    """Paper 003's controllers under paper 000's position loop without and with their
    ``anti_windup`` option (``<controller>.anti_windup``): with PX4's mixer (MC_AIRMODE 0; the
    rows without the option are those of :func:`compare_variants`), then with the inverse
    mixer (the variants ``<controller>`` and ``<controller>_safe`` as shipped)."""
    out: dict[str, tuple[str, dict | None]] = {}
    for c in PAPER003:
        out[f"position loop + {c}, PX4 mixer"] = _px4_row(c)
    for c in PAPER003:
        out[f"position loop + {c}, anti_windup, PX4 mixer"] = _px4_row(c, anti_windup=True)
    for c in PAPER003:
        out[f"position loop + {c}, inverse mixer"] = (c, None)
    for c in PAPER003:
        out[f"position loop + {c}, anti_windup, inverse mixer"] = (f"{c}_safe", None)
    return out


COMPARE_AXES = (("x2", 1), ("x3", 2), ("yaw", None))


def compare_metrics(tr, sc: Scenario) -> tuple[dict, dict]:
    """(metrics, signals) of one run of ``compare``: per axis x2, x3, yaw the step metrics
    (:func:`~quad_control.analysis.metrics.step_metrics`, against the scenario's setpoints),
    the share of saturated ticks, the largest tilt [deg] and whether it exceeds 90 deg (lost)."""
    sps = [sc.setpoint_at(float(x)) for x in tr.t]
    p_sp = np.array([s.position for s in sps])
    y_sp = np.degrees(np.unwrap(np.array([s.yaw for s in sps])))
    yaw = tr.yaw if tr.stack == "cascade_rate" else tr.euler[:, 2]
    sig = {name: ((np.degrees(np.unwrap(yaw)), y_sp) if i is None
                  else (tr.position[:, i], p_sp[:, i])) for name, i in COMPARE_AXES}
    m: dict = {name: step_metrics(tr.t, y, ysp, sc.step_time) for name, (y, ysp) in sig.items()}
    m["saturation_fraction"] = float(np.mean(tr.saturated))
    m.update(tilt_metrics(tr.euler))
    return m, sig


def _cell(v, nd: int = 2) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def print_compare(runs: dict) -> None:
    """The comparison table (a lost run: 'lost' in every cell)."""
    cols = ["run"] + [f"{a} {k}" for a, _ in COMPARE_AXES
                      for k in ("rise [s]", "settle [s]", "over [%]")]
    cols += ["max tilt [deg]", "saturated [%]"]
    rows = []
    for label, m in runs.items():
        row = [label]
        for a, _ in COMPARE_AXES:
            row += (["lost"] * 3 if m["lost"] else
                    [_cell(m[a]["rise_time_s"]), _cell(m[a]["settling_time_s"]),
                     _cell(m[a]["overshoot_pct"], 1)])
        row += [_cell(m["max_tilt_deg"], 1), _cell(100.0 * m["saturation_fraction"], 1)]
        rows.append(row)
    w = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    print("  ".join(c.rjust(w[i]) if i else c.ljust(w[i]) for i, c in enumerate(cols)))
    for r in rows:
        print("  ".join(x.rjust(w[i]) if i else x.ljust(w[i]) for i, x in enumerate(r)))


def paper003(args) -> int:
    out = _out_dir(args.out)
    sel = _select(args.only, {"table2": tuple(TABLE2_FILES.values()),
                              "hover": ("paper003_hover",), "compare": ("paper000_step",),
                              "compare_safe": ("paper000_step",)})
    for t, names in sel.items():
        if t == "table2":
            table: dict = {c: {} for c in PAPER003}
            for name in names:
                axis = next(a for a, f in TABLE2_FILES.items() if f == name)
                sc = load_scenario(name)
                m = _fly(sc, PAPER003, out, args)
                res = _results(m, "reference")
                for c in PAPER003:
                    table[c][axis] = res[c][axis]["settling_time_s"]
                _write(out / f"{name}.json", {"experiment": name, "results": res})
                plot_attitude_altitude([(r.label, r.trajectory) for r in m["_runs"]],
                                       out / f"step_{axis}.png", f"{sc.name}: {sc.description}",
                                       labels=LABELS, fmt=args.format)
            _write(out / "table2.json", {"ours": table, "paper": PAPER003_TABLE2})
            print(f"Table 2 (paper 003): 2 % settling time [s], ours (paper), "
                  f"{' / '.join(a for a in TABLE2_FILES if any(a in r for r in table.values()))}")
            for c in PAPER003:
                cells = [f"{fmt_time(table[c][a])} ({p})"
                         for a, p in zip(TABLE2_FILES, PAPER003_TABLE2[c], strict=True)
                         if a in table[c]]
                print(f"  {LABELS[c]:18s} " + " | ".join(cells))
        elif t == "hover":
            sc = load_scenario(names[0])
            m = _fly(sc, PAPER003, out, args)
            res = _results(m, "reference")
            _write(out / f"{sc.name}.json", {"experiment": sc.name, "results": res,
                                             "paper": PAPER003_HOVER})
            plot_attitude_altitude([(r.label, r.trajectory) for r in m["_runs"]],
                                   out / f"{sc.name}.png", f"{sc.name}: {sc.description}",
                                   labels=LABELS, fmt=args.format)
            _, hover = reference_rows(m)
            print(f"hover (paper 003 Section 5.2): largest |error| after {sc.hover_from} s, "
                  "roll / pitch / yaw [deg], altitude [m]; paper roll/pitch range in brackets")
            for c in hover:
                r = res[c]
                print(f"  {LABELS.get(c, c):22s} +-" + " / ".join(
                    f"{r[a]['range_true']:.2f}" for a in REF_AXES)
                    + (f" (measured +-{r['roll']['range_measured']:.2f} / "
                       f"{r['pitch']['range_measured']:.2f})" if "range_measured" in r["roll"]
                       else "") + f" (paper +-{PAPER003_HOVER.get(c, '-')})")
        elif t == "compare":
            sc = load_scenario(names[0])
            _compare(sc, compare_variants(sc.airframe), out, args, "compare",
                     f"{sc.name}: every controller of the package")
        else:  # compare_safe
            sc = load_scenario(names[0])
            rows = safe_variants()
            print(f"{sc.name} ({sc.airframe}): paper 003's controllers under the position loop, "
                  "without and with anti_windup")
            _compare(sc, rows, out, args, "compare_safe",
                     f"{sc.name}: paper 003's controllers without (solid) and with (dashed) "
                     "anti_windup, PX4's mixer", plotted=[lb for lb in rows if "PX4" in lb])
    print(f"[quad reproduce] wrote {out}")
    return 0


def _compare(sc: Scenario, rows: dict[str, tuple[str, dict | None]], out: Path, args,
             name: str, title: str, plotted: list[str] | None = None) -> dict:
    """Fly the runs ``rows`` (label -> (variant, its definition or None)) of the position step
    ``sc`` (the experiment's report in ``out/<scenario>`` for ``compare``, else in
    ``out/<name>``), write ``<name>.json`` (:func:`compare_metrics` per label) and
    ``<name>.png`` (the runs ``plotted``, default all), print the table
    (:func:`print_compare`)."""
    sc = _with_variants(sc, {v: d for v, d in rows.values() if d is not None})
    m = _fly(sc, list(dict.fromkeys(v for v, _ in rows.values())), out, args,
             None if name == "compare" else name)
    by_variant = {r.label: r.trajectory for r in m["_runs"]}
    runs, sigs = {}, {}
    for label, (v, _) in rows.items():
        runs[label], sig = compare_metrics(by_variant[v], sc)
        sigs[label] = (by_variant[v].t, sig)
    _write(out / f"{name}.json", runs)
    shown = {lb: sigs[lb] for lb in (plotted if plotted is not None else sigs)}
    plot_step_comparison(shown, out / f"{name}.png", title,
                         lost=[lb for lb in shown if runs[lb]["lost"]],
                         units={"yaw": "deg"}, fmt=args.format)
    print_compare(runs)
    return runs


# ----------------------------------------------------------------------------- CLI
# ----------------------------------------------------------------------------- the chain
#: experiment name -> (scenario, variants): PID, C_RP, C_RP + AW (position, yaw priority)
CHAIN = {
    "x500_step": ("paper000_step", ("baseline", "aw_position", "c_rp", "c_rp_aw_position",
                                    "c_rp_aw_yaw")),
    "tiltquad_step": ("tiltquad_step_saturating", ("baseline", "c_rp", "c_rp_aw_position",
                                                   "c_rp_aw_yaw")),
    "x500_pulses": ("paper001_disturbance_x500_saturating", ("c_exp", "c_rp",
                                                             "c_rp_aw_position",
                                                             "c_rp_aw_yaw")),
    "tiltquad_pulses": ("paper001_disturbance_saturating", ("c_exp", "c_rp",
                                                           "c_rp_aw_position", "c_rp_aw_yaw")),
}


def missing_aw_designs(sc: Scenario, variants) -> dict[str, str]:
    """variant -> the AW design name it needs and that is not shipped for ``sc``'s airframe
    (``quad synth-aw`` makes it, docs/chain.md); the other variants are absent."""
    from quad_control.aw.design_io import resolve
    from quad_control.loop.variants import VARIANTS

    defs = {**VARIANTS, **(sc.variant_defs or {})}
    missing = {}
    for v in variants:
        names = {str(p["aw_design"]) for p in defs[v].params.values()
                 if p.get("aw_design") not in (None, "")}
        for name in sorted(names):
            try:
                resolve(name, sc.airframe)
            except InputError:
                missing[v] = name
    return missing


def chain_row(r: dict) -> dict:
    """The chain table's figures of one run's metrics (``metrics.json``'s variant entry)."""
    att = r.get("attitude_error") or {}
    return {"x1_peak_m": r["x1_peak_abs_m"], "x2_overshoot_pct": r["x2_overshoot_pct"],
            "x3_overshoot_pct": r["x3_overshoot_pct"],
            "yaw_overshoot_pct": r["yaw_overshoot_pct"],
            "saturation_fraction": r["saturation_fraction"],
            "attitude_std_deg": [att[a]["std_deg"] if a in att else None
                                 for a in ("roll", "pitch", "yaw")],
            "max_tilt_deg": r.get("max_tilt_deg"),
            "lost": bool(r.get("lost", False))}


def chain(args) -> int:
    out = _out_dir(args.out)
    sel = _select(args.only, {name: (name,) for name in CHAIN})
    ours: dict = {}
    for name in (e for es in sel.values() for e in es):
        scenario, variants = CHAIN[name]
        sc = load_scenario(scenario)
        missing = missing_aw_designs(sc, variants)
        for v, d in missing.items():
            print(f"[quad reproduce] {name}: {v} not flown: no AW design '{d}' for the "
                  f"{sc.airframe} (config/aw/{sc.airframe}_{d}.yaml; quad synth-aw makes it, "
                  "docs/chain.md)", file=sys.stderr)
        variants = tuple(v for v in variants if v not in missing)
        m = _fly(sc, variants, out, args)
        rows = {v: chain_row(r) for v, r in m["variants"].items()}
        ours[name] = {"scenario": scenario, "results": rows,
                      "not_flown": {v: f"no AW design {d!r}" for v, d in missing.items()}}
        _write(out / f"{name}.json", {"experiment": name, "scenario": scenario,
                                      "results": _results(m)})
        print(f"{name} ({scenario}): x1 peak [m] | overshoot x2 / x3 / yaw [%] | saturated "
              "[%] | attitude-error std roll / pitch / yaw [deg]")
        for v, r in rows.items():
            std = " / ".join("-" if x is None else f"{x:.3f}" for x in r["attitude_std_deg"])
            print(f"  {v:18s} {r['x1_peak_m']:7.3f} | {_pct(r['x2_overshoot_pct'])} / "
                  f"{_pct(r['x3_overshoot_pct'])} / {_pct(r['yaw_overshoot_pct'])} | "
                  f"{100 * r['saturation_fraction']:5.1f} | {std}"
                  + ("  LOST" if r["lost"] else ""))
        res = ours[name]["results"]
        if name.endswith("_step") and "c_rp" in res and "c_rp_aw_position" in res:
            a, b = res["c_rp"]["x1_peak_m"], res["c_rp_aw_position"]["x1_peak_m"]
            print(f"  C_RP + position-priority AW: x1 peak {a:.3f} -> {b:.3f} m "
                  f"({a / max(b, 1e-12):.1f}x lower)")
    _write(out / "chain.json", {"ours": ours})
    print(f"[quad reproduce] wrote {out / 'chain.json'}")
    return 0


PAPERS = {"paper000": paper000, "paper001": paper001, "paper003": paper003, "chain": chain}


def run(args) -> int:
    if args.out is None:
        args.out = str(Path("out") / args.paper)
    try:
        return PAPERS[args.paper](args)
    except RunFailedError as exc:
        print(f"quad reproduce: error: {exc}", file=sys.stderr)
        return 1


def add_subcommands(sub) -> None:
    p = sub.add_parser("reproduce", help="fly a paper's experiments and print its tables "
                       "beside ours", description=__doc__.split("\n")[0])
    p.add_argument("paper", choices=tuple(PAPERS),
                   help="paper000 (LMI anti-windup), paper001 (robust rate control), paper003 "
                        "(attitude/altitude controllers), chain (paper 000's AW over paper "
                        "001's C_RP)")
    p.add_argument("--pipeline", action="store_true",
                   help="fly through the ROS nodes in lockstep, bags in OUT/<experiment>/bags "
                        "(else in process: the same numbers)")
    p.add_argument("--only", action="append", metavar="NAME",
                   help="a table (paper000_step, table1, table2, hover, compare, "
                        "compare_safe, ...) or one of "
                        "the paper's experiments (repeatable; default: all)")
    p.add_argument("--out", default=None,
                   help="output folder (default out/<paper>)")
    p.add_argument("--format", choices=FORMATS, default="png",
                   help="figure format (default png)")
    p.set_defaults(func=run)


__all__ = ["CHAIN", "LABELS", "PAPER000", "PAPER001", "PAPER003_HOVER", "PAPER003_TABLE2",
           "PX4_MIXER", "add_subcommands", "compare_metrics", "compare_variants",
           "safe_variants"]
