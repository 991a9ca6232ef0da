"""Table 1 of paper 001: J(P^, C), crossovers f_roll, f_pitch, f_yaw, J_WC, and J on the true
plant, for C_exp and C_RP, on each airframe, next to the paper's figures. J and J_WC are the
sup over the identification band (to 20 Hz, where the model set is defined); the last column
is J on the whole axis to 0.98 Nyquist (:func:`quad_control.robust.design.evaluate`)."""

from __future__ import annotations

import math

from quad_control.config import CONFIG_DIR
from quad_control.robust import design as dsg
from quad_control.robust.problem import load_problem

#: paper 001, Table 1 (tiltquad): J(P^, C), f_roll, f_pitch, f_yaw [Hz], J_WC(P_dyn, C)
PAPER = {"C_exp": (18.87, 2.0, 2.65, 0.28, 18.88), "C_RP": (3.04, 2.42, 2.31, 0.35, 3.06)}
AIRFRAMES = ("tiltquad", "x500")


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


def rows_for(airframe: str, model=None, design=None, log=None) -> list[dict]:
    """Table rows of one airframe (C_exp and, when a design exists, C_RP)."""
    prob = load_problem(airframe, model)
    rows = [{"airframe": airframe, "controller": "C_exp", "minimised": cexp_label(prob),
             **dsg.evaluate(prob, prob.C_exp)}]
    p = design or design_path(airframe)
    if p is not None and p.is_file():
        C, data = dsg.load(p, prob)
        rows.append({"airframe": airframe, "controller": "C_RP",
                     "minimised": f"{data.get('method')}: "
                                  + ("J_WC" if data.get("method") == "skewmu" else "J (GMcF)"),
                     "order": C.nstates, "design": str(p),
                     "gamma_opt": float(data["synthesis"]["gamma_opt_loopshape"]),
                     **dsg.evaluate(prob, C)})
    elif log:
        log(f"{airframe}: no design {p} (run `quad synth-rate --airframe {airframe}`)")
    return rows


def markdown(rows: list[dict], paper: bool = True) -> str:
    head = ("| airframe | controller | minimised | J(P^, C) | f_roll [Hz] | f_pitch [Hz] | "
            "f_yaw [Hz] | J_WC(P_dyn, C) | J_WC(P_sta, C) | J(P_o, C) true | "
            "J(P^, C) to Nyquist |")
    lines = [head, "| " + " | ".join(["---"] * 11) + " |"]
    for r in rows:
        fc = r["crossovers_hz"]
        lines.append(f"| {r['airframe']} | {r['controller']} | {r['minimised']} | "
                     f"{_f(r['J_model'])} | {_f(fc[0])} | {_f(fc[1])} | {_f(fc[2])} | "
                     f"{_f(r['J_WC_dyn'])} | {_f(r['J_WC_sta'])} | {_f(r.get('J_true'))} | "
                     f"{_f(r.get('J_model_full'))} |")
    if paper:
        for k, v in PAPER.items():
            lines.append(f"| paper (tiltquad) | {k} | {'none (PI)' if k == 'C_exp' else 'J_WC'}"
                         f" | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} | {v[3]:.2f} | {v[4]:.2f} |"
                         " - | - | - |")
    return "\n".join(lines)


def goals(rows: list[dict]) -> list[str]:
    """The issue's goals per airframe: J(C_RP) <= J(C_exp) / 4, J_WC within 5 % of J."""
    out = []
    for af in dict.fromkeys(r["airframe"] for r in rows):
        ce = next((r for r in rows if r["airframe"] == af and r["controller"] == "C_exp"), None)
        rp = next((r for r in rows if r["airframe"] == af and r["controller"] == "C_RP"), None)
        if ce is None or rp is None:
            continue
        ratio = rp["J_model"] / ce["J_model"]
        gap = rp["J_WC_dyn"] / rp["J_model"] - 1.0
        why = ""
        g0 = rp.get("gamma_opt")
        if ratio > 0.25 and g0 is not None and g0 > ce["J_model"] / 4:
            why = (f" and out of reach: no controller has J(P^, C) below the Glover-McFarlane "
                   f"gamma_opt = {g0:.3f} > J(C_exp) / 4 = {ce['J_model'] / 4:.3f}")
        out.append(f"{af}: J(C_RP) / J(C_exp) = {ratio:.3f} (goal <= 0.25: "
                   f"{'met' if ratio <= 0.25 else 'NOT met'}{why}); J_WC(P_dyn) / J - 1 = "
                   f"{100 * gap:.1f} % (goal <= 5 %: {'met' if gap <= 0.05 else 'NOT met'}); "
                   f"stable on the true plant: {rp.get('stable_true')}")
    return out
