"""Synthesis of the robust rate controller C_RP and its design file (paper 001, Sections 5, 7.3).

:func:`synthesize` runs, for a :class:`~quad_control.robust.problem.Problem`:

1. the shaped plant Ps(w) = W2 P^ W1 (Tustin variable of dt);
2. ``loopshape``: the Glover-McFarlane central controller at 1.1 gamma_opt
   (:mod:`quad_control.robust.loopshape`); ``skewmu``: D-K iterations from it
   (:mod:`quad_control.robust.skewmu`);
3. order reduction of the shaped controller Cs by balanced truncation (python-control
   ``balred``, slycot ab09md; an unstable part is kept whole): the smallest order of
   ``REDUCTION_ORDERS`` whose J(P^, C) is within ``REDUCTION_TOL`` of the full order's and
   which stabilises P^ and the true plant (``order`` fixes it instead);
4. C = W1 Cs W2, mapped to z by the bilinear map at dt (exact on the warped axis), and the
   two-degree-of-freedom form of the rate controller plug-in: tau = C (omega^d - omega), so the
   design's B = [B_C, -B_C], D = [D_C, -D_C] on the inputs [omega^d, omega];
5. the figures: J on the model and on the true linearised plant, crossovers, J_WC over P_dyn
   and P_sta, per-axis loop-at-a-time gain / phase margins on the true plant.

:func:`synthesize_per_axis` does steps 1-4 once per axis on the single-axis problems of a
``diagonal`` model set (:func:`quad_control.robust.problem.axis_problem`: P^_ii, the axis's
weights and C_exp, the same gamma), with the same method, and assembles the block-diagonal
controller: states roll block, then pitch, then yaw, every entry between axes an exact zero (a
downstream synthesis can keep its matrices block-diagonal per axis). The reduction keeps, per
axis, the smallest order of ``AXIS_REDUCTION_ORDERS`` within ``REDUCTION_TOL`` of that axis's
full-order J which stabilises P^_ii and the true (3-axis) plant with the other two axes at full
order. The figures (step 5) are taken on the 3-axis problem, as for :func:`synthesize`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from quad_control.blocks import StateSpace
from quad_control.rate.statespace import check_made_for, load_design, save_design
from quad_control.robust import criterion as cr
from quad_control.robust import loopshape, lti, problem, skewmu
from quad_control.robust.design_io import check_model, make_fingerprint
from quad_sim.validation import InputError

REDUCTION_ORDERS = (6, 9, 12, 15, 18, 21, 24, 30, 36)
AXIS_REDUCTION_ORDERS = (2, 3, 4, 5, 6, 7, 8, 10, 12)   #: per axis (:func:`synthesize_per_axis`)
AXIS_NAMES = ("roll", "pitch", "yaw")
#: the axis of each input ([omega^d (3), omega (3)]) and output (tau (3)) of a design
DESIGN_INPUT_AXES, DESIGN_OUTPUT_AXES = [0, 1, 2, 0, 1, 2], [0, 1, 2]
REDUCTION_TOL = 0.01
METHODS = ("loopshape", "skewmu")


def shaped_to_rate(prob, Cs: StateSpace) -> StateSpace:
    """C(z) = W1 Cs W2 at dt (1-DOF, error -> torque)."""
    return lti.c2d(lti.series(prob.w1_ss(), lti.series(Cs, prob.w2_ss())), prob.dt)


def two_dof(C: StateSpace) -> StateSpace:
    """[omega^d, omega] -> tau of tau = C (omega^d - omega)."""
    return StateSpace(C.A, np.hstack([C.B, -C.B]), C.C, np.hstack([C.D, -C.D]), C.dt)


def one_dof(C2: StateSpace) -> StateSpace:
    """C_y of a [omega^d, omega] -> tau controller (tau = C_r omega^d - C_y omega)."""
    return StateSpace(C2.A, -C2.B[:, 3:], C2.C, -C2.D[:, 3:], C2.dt)


def loop_margins(P: StateSpace, C: StateSpace, n: int = 3000) -> list[dict]:
    """Per input channel, loop at a time (the other two closed): upper gain margin, phase
    margin [deg] and crossover [Hz] of L_i = L_ii - L_io (I + L_oo)^-1 L_oi, L = C P (discrete,
    sample time dt), on a dense log grid 0.05 Hz .. 0.499 / dt."""
    dt = lti.common_dt(P, C)
    f = np.logspace(np.log10(0.05), np.log10(0.499 / dt), n)
    L = cr.frf_z(C, f) @ cr.frf_z(P, f)
    out = []
    for i in range(3):
        o = [j for j in range(3) if j != i]
        li = np.array([Lk[i, i] - Lk[i, o] @ np.linalg.solve(np.eye(2) + Lk[np.ix_(o, o)],
                                                             Lk[o, i]) for Lk in L])
        mag, ph = np.abs(li), np.unwrap(np.angle(li))
        pm, fc = np.inf, float("nan")
        for k in np.nonzero((mag[:-1] >= 1) & (mag[1:] < 1))[0]:
            t = np.log(mag[k]) / (np.log(mag[k]) - np.log(mag[k + 1]))
            p = ph[k] + t * (ph[k + 1] - ph[k])
            m = np.degrees((p + np.pi) % (2 * np.pi))
            m = m - 360.0 if m > 180.0 else m
            if m < pm:
                pm, fc = m, float(f[k] * (f[k + 1] / f[k]) ** t)
        gm = np.inf
        x = (ph + np.pi) / (2 * np.pi)                # phase crossings of -180 (mod 360)
        for k in np.nonzero(np.floor(x[:-1]) != np.floor(x[1:]))[0]:
            t = (np.round(x[k + 1]) - x[k]) / (x[k + 1] - x[k]) if x[k + 1] != x[k] else 0.0
            t = min(max(t, 0.0), 1.0)
            g = np.exp(np.log(mag[k]) + t * (np.log(mag[k + 1]) - np.log(mag[k])))
            if g < 1.0:
                gm = min(gm, 1.0 / g)
        out.append({"gain_margin": float(gm), "phase_margin_deg": float(pm),
                    "crossover_hz": fc})
    return out


def evaluate(prob, C: StateSpace, true: bool = True) -> dict:
    """Table 1 figures of a 1-DOF controller C(z). J and J_WC are taken on the identification
    band (0.01 Hz to the top of the model set's grid, :meth:`Problem.band_grid`); ``*_full``
    on the whole axis to 0.98 Nyquist, where the Tustin-discretised W2^-1 grows without
    bound (it has a pole at z = -1), so any controller that does not roll off at Nyquist (the
    PI / PID C_exp) has a J there that only measures how close the grid comes to Nyquist."""
    fb, ff = prob.band_grid(), prob.dense_grid()
    nom = cr.criterion(prob, prob.P_hat, C, fb)
    out = {"J_model": nom["J"], "J_model_full": cr.criterion(prob, prob.P_hat, C, ff)["J"],
           "f_peak_hz": nom["f_peak_hz"], "crossovers_hz": nom["crossovers_hz"],
           "stable_model": nom["stable"],
           "J_WC_dyn": cr.worst_case(prob, C, fb, dynamic=True)["J_WC"],
           "J_WC_sta": cr.worst_case(prob, C, fb, dynamic=False)["J_WC"]}
    if true:
        tr = cr.criterion(prob, prob.P_true, C, fb)
        out.update({"J_true": tr["J"],
                    "J_true_full": cr.criterion(prob, prob.P_true, C, ff)["J"],
                    "stable_true": tr["stable"], "cl_radius_true": tr["cl_radius"],
                    "crossovers_true_hz": tr["crossovers_hz"],
                    "margins_true": loop_margins(prob.P_true, C)})
    return out


@dataclass
class Synthesis:
    method: str
    C: StateSpace                 # 1-DOF discrete
    Cs_full_order: int
    order: int                    # states of C (after reduction)
    gamma_opt: float
    gamma: float
    reduction: list = field(default_factory=list)
    dk: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)
    structure: str = "full"       # "per-axis": block-diagonal by axis (synthesize_per_axis)
    axes: list = field(default_factory=list)      # per axis: gamma_opt, orders, reduction, D-K


def synthesize(prob, method: str = "loopshape", order: int | None = None, iterations: int = 3,
               gamma_factor: float = loopshape.GAMMA_FACTOR, d_order: int = 2,
               log: Callable[[str], None] | None = None) -> Synthesis:
    """C_RP for ``prob`` by ``method`` (module docstring); ``order``: states of the shaped
    controller Cs after reduction (None: automatic, 0: no reduction)."""
    say = log or (lambda _m: None)
    t0 = time.perf_counter()
    Ps = skewmu.shaped_plant_w(prob)
    Cs, g, g0 = loopshape.central(Ps, factor=gamma_factor)
    secs = {"loopshape_s": time.perf_counter() - t0}
    say(f"shaped plant: {Ps.nstates} states; Glover-McFarlane gamma_opt {g0:.4f} "
        f"(b_opt {1 / g0:.4f}), central controller at {g:.4f}")
    dk = []
    if method == "skewmu":
        t1 = time.perf_counter()
        r = skewmu.dk_iteration(prob, Cs, iterations=iterations, d_order=d_order, log=say)
        Cs, dk = r.Cs, r.history
        secs["dk_s"] = time.perf_counter() - t1
    elif method != "loopshape":
        raise ValueError(method)
    n_full = Cs.nstates
    # ---- reduction
    t2 = time.perf_counter()
    fgrid = prob.band_grid(200)

    def score(Cs_r):
        C = shaped_to_rate(prob, Cs_r)
        ok = cr.loop_stable(prob.P_hat, C)[0] and cr.loop_stable(prob.P_true, C)[0]
        j = cr.criterion(prob, prob.P_hat, C, fgrid)["J"] if ok else float("inf")
        return j, C

    Cs_r, C, red = _reduce(score, Cs, REDUCTION_ORDERS, order)
    j_full = red[0]["J_model"]
    secs["reduction_s"] = time.perf_counter() - t2
    say(f"order: shaped controller {n_full} -> {Cs_r.nstates} states (rate controller "
        f"{C.nstates}); J(P^, C) {j_full:.4f} -> "
        f"{next(r['J_model'] for r in reversed(red) if 'J_model' in r):.4f}")
    secs["total_s"] = time.perf_counter() - t0
    return Synthesis(method, C, n_full, C.nstates, g0, g, red, dk, secs)


def _reduce(score, Cs, orders, order):
    """(Cs_r, C, reduction log) by the rule of :func:`synthesize`: ``score(Cs_r) -> (J, C)``
    (J inf when a loop is unstable)."""
    j_full, C_full = score(Cs)
    n_full = Cs.nstates
    red = [{"order": n_full, "J_model": j_full}]
    chosen = (Cs, C_full)
    if order is None:
        for n in orders:
            if n >= n_full:
                break
            try:
                Cs_r = lti.balred(Cs, n)
            except Exception as exc:  # slycot refuses some orders (unstable part too big)
                red.append({"order": n, "error": str(exc)[:80]})
                continue
            j, C = score(Cs_r)
            red.append({"order": n, "J_model": j})
            if j <= j_full * (1.0 + REDUCTION_TOL):
                chosen = (Cs_r, C)
                break
    elif order:
        Cs_r = lti.balred(Cs, order)
        j, C = score(Cs_r)
        red.append({"order": order, "J_model": j})
        if not np.isfinite(j):
            raise InputError(f"--order: {order} states lose closed-loop stability; take more")
        chosen = (Cs_r, C)
    return chosen[0], chosen[1], red


def synthesize_per_axis(prob, method: str = "loopshape", order: int | None = None,
                        iterations: int = 3, gamma_factor: float = loopshape.GAMMA_FACTOR,
                        d_order: int = 2, log: Callable[[str], None] | None = None) -> Synthesis:
    """C_RP for a ``diagonal`` model set, axis by axis (module docstring): the same ``method``
    on each single-axis problem, assembled block-diagonal (states roll, pitch, yaw). ``order``:
    states of each axis's shaped controller after reduction (None: automatic, 0: none)."""
    say = log or (lambda _m: None)
    if method not in METHODS:
        raise ValueError(method)
    t0 = time.perf_counter()
    axes = [problem.axis_problem(prob, i) for i in range(3)]
    full, info = [], []
    for i, pa in enumerate(axes):
        name = AXIS_NAMES[i]
        Ps = skewmu.shaped_plant_w(pa)
        Cs, g, g0 = loopshape.central(Ps, factor=gamma_factor)
        say(f"{name}: shaped plant {Ps.nstates} states; Glover-McFarlane gamma_opt {g0:.4f}, "
            f"central controller at {g:.4f}")
        entry = {"axis": name, "gamma_opt_loopshape": g0, "gamma_loopshape": g}
        if method == "skewmu":
            r = skewmu.dk_iteration(pa, Cs, iterations=iterations, d_order=d_order,
                                    log=lambda m, n=name: say(f"{n}:{m}"))
            Cs = r.Cs
            entry["dk_iterations"] = r.history
        entry["shaped_controller_order_full"] = Cs.nstates
        full.append(Cs)
        info.append(entry)
    secs = {"synthesis_s": time.perf_counter() - t0}
    t2 = time.perf_counter()
    fgrid = prob.band_grid(200)
    C_full = [shaped_to_rate(pa, Cs) for pa, Cs in zip(axes, full, strict=True)]
    parts = []
    for i, pa in enumerate(axes):
        def score(Cs_r, i=i, pa=pa):
            C = shaped_to_rate(pa, Cs_r)
            others = [C if j == i else C_full[j] for j in range(3)]
            ok = cr.loop_stable(pa.P_hat, C)[0] and \
                cr.loop_stable(prob.P_true, lti.append(*others))[0]
            j = cr.criterion(pa, pa.P_hat, C, fgrid)["J"] if ok else float("inf")
            return j, C

        Cs_r, C, red = _reduce(score, full[i], AXIS_REDUCTION_ORDERS, order)
        info[i].update({"shaped_controller_order": Cs_r.nstates,
                        "rate_controller_order": C.nstates, "reduction": red})
        say(f"{AXIS_NAMES[i]}: shaped controller {full[i].nstates} -> {Cs_r.nstates} states "
            f"(rate controller {C.nstates}); J(P^_ii, C_ii) {red[0]['J_model']:.4f} -> "
            f"{next(r['J_model'] for r in reversed(red) if 'J_model' in r):.4f}")
        parts.append(C)
    secs["reduction_s"] = time.perf_counter() - t2
    C = lti.append(*parts)                       # block-diagonal: roll, pitch, yaw states
    secs["total_s"] = time.perf_counter() - t0
    return Synthesis(method, C, sum(x.nstates for x in full), C.nstates,
                     max(e["gamma_opt_loopshape"] for e in info),
                     max(e["gamma_loopshape"] for e in info), seconds=secs,
                     structure="per-axis", axes=info)


def axis_states(sys_: StateSpace) -> list[int] | None:
    """States per axis (roll, pitch, yaw) of a rate-controller design ([omega^d, omega] ->
    tau) that is block-diagonal by axis in that order with exact zeros, else None."""
    if not lti.is_block_diagonal_by_axis(sys_, DESIGN_INPUT_AXES, DESIGN_OUTPUT_AXES):
        return None
    return [len(b) for b in lti.axis_blocks(sys_, DESIGN_INPUT_AXES, DESIGN_OUTPUT_AXES)]


def design_extra(prob, syn: Synthesis, figures: dict, cexp: dict) -> dict:
    """Everything stored besides A, B, C, D, dt, airframe."""
    def clean(d):
        if isinstance(d, dict):
            return {k: clean(v) for k, v in d.items()}
        if isinstance(d, list | tuple):
            return [clean(v) for v in d]
        if isinstance(d, bool | str) or d is None:
            return d
        if isinstance(d, int | np.integer):
            return int(d)
        return float(d) if np.isfinite(d) else str(float(d))

    per_axis = syn.structure == "per-axis"
    out = {
        "description": f"paper 001 robust rate controller C_RP ({syn.method}"
                       f"{', designed per axis' if per_axis else ''}) for "
                       f"{prob.airframe}: tau = C(z) (omega^d - omega), B = [B_C, -B_C], "
                       "D = [D_C, -D_C]; made by `quad synth-rate`",
        "method": syn.method,
    }
    if per_axis:
        out["structure"] = "per-axis"
        out["structure_note"] = ("block-diagonal by axis, exact zeros between axes: states "
                                 "[roll (axis_states[0]), pitch, yaw]; B columns [omega^d "
                                 "roll, pitch, yaw, omega roll, pitch, yaw], C rows tau roll, "
                                 "pitch, yaw")
        out["axis_states"] = [int(e["rate_controller_order"]) for e in syn.axes]
    synth = {"gamma_opt_loopshape": syn.gamma_opt, "gamma_loopshape": syn.gamma,
             "shaped_controller_order_full": syn.Cs_full_order,
             "rate_controller_order": syn.order}
    if per_axis:
        synth["axes"] = syn.axes
    else:
        synth.update({"reduction": syn.reduction, "dk_iterations": syn.dk})
    synth["seconds"] = syn.seconds
    out.update({"synthesis": clean(synth), "table1": clean({"C_RP": figures, "C_exp": cexp}),
                "fingerprint": make_fingerprint(prob)})
    return out


def save(path, prob, syn: Synthesis, figures: dict, cexp: dict):
    sys_ = two_dof(syn.C)
    if syn.structure == "per-axis":
        # -B_C turns the zeros between axes into -0.0: written as 0.0 (the same number)
        sys_ = StateSpace(*(x + 0.0 for x in (sys_.A, sys_.B, sys_.C, sys_.D)), sys_.dt)
        if axis_states(sys_) is None:
            raise InputError("per-axis design: the assembled controller is not block-diagonal "
                             "by axis (a bug)")
    return save_design(path, sys_, prob.airframe, design_extra(prob, syn, figures, cexp))


def load(path, prob=None) -> tuple[StateSpace, dict]:
    """(C 1-DOF, file contents) of a stored design; with ``prob``, refused unless it was made
    for that airframe, sample time and model set."""
    sys_, data = load_design(path)
    if data.get("structure") == "per-axis" and axis_states(sys_) != data.get("axis_states"):
        raise InputError(f"design {path}: structure per-axis, but its A, B, C, D are not "
                         f"block-diagonal by axis with axis_states {data.get('axis_states')} "
                         "(exact zeros between axes)")
    if prob is not None:
        check_made_for(data, sys_, prob.airframe, prob.dt, f"design {path}")
        check_model(data.get("fingerprint") or {}, prob, f"design {path}")
    return one_dof(sys_), data
