"""Table 1 of paper 001: J(P^, C), crossovers f_roll, f_pitch, f_yaw, J_WC, and J on the true
plant, for C_exp and C_RP, on each airframe, next to the paper's figures.

J and J_WC are a sup over a frequency grid, on one of two grids (``grid`` of :func:`rows_for`):

* ``"band"`` (default): the identification band, 0.01 Hz to the top of the model set's grid
  (20 Hz): the 400-point log grid to 0.98 Nyquist plus the grid, cut there, 336 points
  (:meth:`Problem.band_grid`, :func:`quad_control.robust.design.evaluate`);
* ``"paper"``: the paper's identification grid (34) itself, the 13 lines 2 pi {0.25, 0.5,
  0.75, 1, 2, 3, 4, 5, 6, 8, 12, 16, 20} rad/s of the 4 s multisine (harmonics 1, 2, 3, 4, 8,
  ..., 80 of 0.25 Hz, :data:`quad_control.ident.multisine.GRID_HZ`); the paper does not say on
  which frequencies its Table 1 is taken.

The sup of J(P^, C_exp) sits at an edge of the grid on both airframes (``f_peak_hz``, the
column "J at f"): the pitch PI's low-frequency limit sqrt(1 + (k z1 / ki)^2) on the tiltquad,
the yaw PI's proportional gain against the roll-off of W2 at 20 Hz on the x500
(``docs/paper001.md``), so its value depends on where the grid ends. Crossovers, the
stability flags, margins and the last column (J on the whole axis to 0.98 Nyquist) do not
depend on the grid: they are the band evaluation's in every row.
"""

from __future__ import annotations

import math

import numpy as np

from quad_control.config import CONFIG_DIR
from quad_control.ident.multisine import GRID_HZ
from quad_control.robust import criterion as cr
from quad_control.robust import design as dsg
from quad_control.robust.problem import Problem, load_problem
from quad_sim.validation import InputError

#: paper 001, Table 1 (tiltquad): J(P^, C), f_roll, f_pitch, f_yaw [Hz], J_WC(P_dyn, C)
PAPER = {"C_exp": (18.87, 2.0, 2.65, 0.28, 18.88), "C_RP": (3.04, 2.42, 2.31, 0.35, 3.06)}
AIRFRAMES = ("tiltquad", "x500")
#: grids of :func:`rows_for` (module docstring); "both" gives the rows of each, band first
GRIDS = ("band", "paper")
#: markdown label of each grid
GRID_LABELS = {"band": "band", "paper": "paper (34)"}


def paper_grid_hz() -> np.ndarray:
    """The paper's identification grid (34) [Hz]: the lines of the 4 s multisine."""
    return np.asarray(GRID_HZ, float)


def design_path(airframe: str):
    return CONFIG_DIR / "rate" / f"{airframe}_robust.yaml"


def _f(x, nd=2) -> str:
    if x is None:
        return "-"
    x = float(x)
    if math.isinf(x):
        return "inf (unstable)"
    if math.isnan(x):
        return "-"
    return f"{x:.{nd}f}" if abs(x) < 1e4 else f"{x:.3g}"


def cexp_label(prob) -> str:
    kd = prob.rate_params.get("pid.kd", [0.0])
    return "none (PID)" if any(float(x) for x in kd) else "none (PI)"


def on_grid(prob: Problem, C, freq_hz) -> dict:
    """J(P^, C), its arg-sup, J_WC over P_dyn and P_sta and J(P_o, C) as the sup over
    ``freq_hz`` [Hz] (the grid-dependent figures of a row)."""
    f = np.asarray(freq_hz, float)
    nom = cr.criterion(prob, prob.P_hat, C, f)
    wc = cr.worst_case(prob, C, f, dynamic=True)
    return {"J_model": nom["J"], "f_peak_hz": nom["f_peak_hz"], "J_WC_dyn": wc["J_WC"],
            "f_peak_WC_dyn_hz": float(f[np.argmax(wc["per_bin"])]),
            "J_WC_sta": cr.worst_case(prob, C, f, dynamic=False)["J_WC"],
            "J_true": cr.criterion(prob, prob.P_true, C, f)["J"]}


def _grid_rows(prob: Problem, band_rows: list[dict], C_by_row: list, grid: str) -> list[dict]:
    if grid == "band":
        fb = prob.band_grid()
        return [{**r, "grid": "band", "grid_range_hz": [float(fb[0]), float(fb[-1])],
                 "grid_points": int(fb.size)} for r in band_rows]
    f = paper_grid_hz()
    return [{**r, **on_grid(prob, C, f), "grid": "paper",
             "grid_range_hz": [float(f[0]), float(f[-1])], "grid_points": int(f.size)}
            for r, C in zip(band_rows, C_by_row, strict=True)]


def rows_for(airframe: str, model=None, design=None, log=None, grid: str = "band") -> list[dict]:
    """Table rows of one airframe (C_exp and, when a design exists, C_RP) with J and J_WC on
    ``grid``: "band", "paper" or "both" (the band rows, then the paper-grid rows; module
    docstring). A band row has the keys of :func:`quad_control.robust.design.evaluate` plus
    ``grid``, ``grid_range_hz``, ``grid_points``; a paper-grid row the same keys, with
    ``J_model``, ``f_peak_hz``, ``J_WC_dyn``, ``J_WC_sta``, ``J_true`` taken on the grid (34)
    and ``f_peak_WC_dyn_hz`` (the arg-sup of J_WC over P_dyn) besides."""
    if grid not in (*GRIDS, "both"):
        raise InputError(f"grid: {grid!r}, allowed: {[*GRIDS, 'both']}")
    prob = load_problem(airframe, model)
    rows = [{"airframe": airframe, "controller": "C_exp", "minimised": cexp_label(prob),
             **dsg.evaluate(prob, prob.C_exp)}]
    ctrls = [prob.C_exp]
    p = design or design_path(airframe)
    if p is not None and p.is_file():
        C, data = dsg.load(p, prob)
        rows.append({"airframe": airframe, "controller": "C_RP",
                     "minimised": f"{data.get('method')}"
                                  + (" per axis" if data.get("structure") == "per-axis" else "")
                                  + ": "
                                  + ("J_WC" if data.get("method") == "skewmu" else "J (GMcF)"),
                     "order": C.nstates, "design": str(p),
                     "gamma_opt": float(data["synthesis"]["gamma_opt_loopshape"]),
                     **dsg.evaluate(prob, C)})
        ctrls.append(C)
    elif log:
        log(f"{airframe}: no design {p} (run `quad synth-rate --airframe {airframe}`)")
    grids = GRIDS if grid == "both" else (grid,)
    return [r for g in grids for r in _grid_rows(prob, rows, ctrls, g)]


def grid_label(r: dict) -> str:
    """The grid of a row for the table: "band 0.01-20 Hz" or "paper (34) 0.25-20 Hz"."""
    g = r.get("grid", "band")
    rng = r.get("grid_range_hz")
    span = f" {rng[0]:g}-{rng[1]:g} Hz" if rng else ""
    return GRID_LABELS.get(g, g) + span


def markdown(rows: list[dict], paper: bool = True) -> str:
    """Table 1 of ``rows`` (either grid, or both: the last column names it), and the paper's
    rows (``paper``)."""
    head = ("| airframe | controller | minimised | J(P^, C) | J at f [Hz] | f_roll [Hz] | "
            "f_pitch [Hz] | f_yaw [Hz] | J_WC(P_dyn, C) | J_WC(P_sta, C) | J(P_o, C) true | "
            "J(P^, C) to Nyquist | grid of J, J_WC |")
    lines = [head, "| " + " | ".join(["---"] * 13) + " |"]
    for r in rows:
        fc = r["crossovers_hz"]
        lines.append(f"| {r['airframe']} | {r['controller']} | {r['minimised']} | "
                     f"{_f(r['J_model'])} | {_f(r.get('f_peak_hz'))} | {_f(fc[0])} | "
                     f"{_f(fc[1])} | {_f(fc[2])} | "
                     f"{_f(r['J_WC_dyn'])} | {_f(r['J_WC_sta'])} | {_f(r.get('J_true'))} | "
                     f"{_f(r.get('J_model_full'))} | {grid_label(r)} |")
    if paper:
        for k, v in PAPER.items():
            lines.append(f"| paper (tiltquad) | {k} | {'none (PI)' if k == 'C_exp' else 'J_WC'}"
                         f" | {v[0]:.2f} | - | {v[1]:.2f} | {v[2]:.2f} | {v[3]:.2f} | "
                         f"{v[4]:.2f} | - | - | - | not stated |")
    return "\n".join(lines)


def summary(rows: list[dict]) -> list[str]:
    """What Table 1 says per airframe (and grid, band first as the rows come): the ratio
    J(C_RP) / J(C_exp) (the paper's vehicle reaches 0.16; when it stays above 1/4 and the
    Glover-McFarlane gamma_opt is above J(C_exp) / 4, no controller could go lower), the gap
    between J_WC and J, and stability on the true plant."""
    out = []
    for af, grid in dict.fromkeys((r["airframe"], r.get("grid", "band")) for r in rows):
        mine = [r for r in rows if r["airframe"] == af and r.get("grid", "band") == grid]
        ce = next((r for r in mine if r["controller"] == "C_exp"), None)
        rp = next((r for r in mine if r["controller"] == "C_RP"), None)
        if ce is None or rp is None:
            continue
        name = af if grid == "band" else f"{af} [J, J_WC on the grid {GRID_LABELS.get(grid, grid)}]"
        ratio = rp["J_model"] / ce["J_model"]
        gap = rp["J_WC_dyn"] / rp["J_model"] - 1.0
        why = ""
        g0 = rp.get("gamma_opt")
        if ratio > 0.25 and g0 is not None and g0 > ce["J_model"] / 4:
            why = (f"; no controller has J(P^, C) below the Glover-McFarlane gamma_opt = "
                   f"{g0:.3f} > J(C_exp) / 4 = {ce['J_model'] / 4:.3f}")
        out.append(f"{name}: J(C_RP) / J(C_exp) = {ratio:.3f}{why}; J_WC(P_dyn) / J - 1 = "
                   f"{100 * gap:.1f} %; stable on the true plant: {rp.get('stable_true')}")
    return out
