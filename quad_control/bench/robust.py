"""Benchmark of the robust rate design (paper 001): synthesis times and the controller's cost.

``python -m quad_control.bench.robust [--airframes x500,tiltquad] [--no-dk] [--ticks N]``
(or ``quad bench --robust``) prints, per airframe with a model set:

* the Glover-McFarlane design (``quad synth-rate --method loopshape`` without the evaluation
  and file writing: shaped plant, Riccati equations, central controller, order reduction), and
  the skewed-mu D-K design (``--method skewmu``), wall-clock seconds; the true linearised plant
  (needed by the reduction's stability check, about 3 s, once per process) is built before the
  timer starts and reported on its own;
* the cost per control tick of the stored ``statespace`` controller
  (``config/rate/<airframe>_robust.yaml``) against the rate PID in
  ``StateSpaceRateController.update`` / ``RatePID.update``: median over ``--ticks`` calls of
  batches of 100 (the node calls exactly this once per tick).

Targets: loop shaping < 5 s, D-K < 3 min, the state-space tick within 50 us of the
PID's.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from quad_control.config import CONFIG_DIR


def tick_cost(make, ticks: int = 20000, batch: int = 100) -> float:
    """Median seconds per ``update`` call over batches."""
    ctrl = make()
    rng = np.random.default_rng(0)
    sp = rng.standard_normal((batch, 3)) * 0.1
    om = rng.standard_normal((batch, 3)) * 0.1
    dt = ctrl.ts
    times = []
    for _ in range(max(ticks // batch, 5)):
        t0 = time.perf_counter()
        for k in range(batch):
            ctrl.update(sp[k], om[k], dt)
        times.append((time.perf_counter() - t0) / batch)
    return float(np.median(times))


def bench_airframe(airframe: str, dk: bool = True, ticks: int = 20000) -> dict:
    from quad_control.config import load_airframe  # (when the command runs: CLI start-up time)
    from quad_control.rate import make_rate_controller  # (when the command runs: CLI start-up time)
    from quad_control.robust import design  # (when the command runs: CLI start-up time)
    from quad_control.robust.problem import load_problem  # (CLI start-up time)

    out = {"airframe": airframe}
    t0 = time.perf_counter()
    prob = load_problem(airframe)
    _ = prob.P_true
    out["setup_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = design.synthesize(prob, "loopshape")
    out["loopshape_s"] = time.perf_counter() - t0
    out["loopshape_order"] = s.order
    if dk:
        t0 = time.perf_counter()
        s = design.synthesize(prob, "skewmu")
        out["skewmu_s"] = time.perf_counter() - t0
        out["skewmu_order"] = s.order
        out["dk_iterations"] = len(s.dk)
    path = CONFIG_DIR / "rate" / f"{airframe}_robust.yaml"
    af = load_airframe(airframe)
    rp = prob.rate_params
    pid = {k[4:]: v for k, v in rp.items() if k.startswith("pid.")}
    out["pid_tick_us"] = 1e6 * tick_cost(
        lambda: make_rate_controller("pid", pid, prob.dt, airframe=af), ticks)
    if path.is_file():
        out["statespace_tick_us"] = 1e6 * tick_cost(
            lambda: make_rate_controller("statespace", {"design": str(path)}, prob.dt,
                                         airframe=af), ticks)
        from quad_control.rate.statespace import load_design  # (CLI start-up time)

        out["statespace_states"] = load_design(path)[0].nstates
    return out


def print_results(rows: list[dict]) -> None:
    print("| airframe | setup (model set + true plant) [s] | loopshape [s] (states) | "
          "skewmu D-K [s] (states, iterations) | PID tick [us] | statespace tick [us] "
          "(states) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        dk = (f"{r['skewmu_s']:.1f} ({r['skewmu_order']}, {r['dk_iterations']})"
              if "skewmu_s" in r else "-")
        ss = (f"{r['statespace_tick_us']:.1f} ({r['statespace_states']})"
              if "statespace_tick_us" in r else "-")
        print(f"| {r['airframe']} | {r['setup_s']:.1f} | {r['loopshape_s']:.2f} "
              f"({r['loopshape_order']}) | {dk} | {r['pid_tick_us']:.1f} | {ss} |")
    for r in rows:
        ok = [f"loopshape {'<' if r['loopshape_s'] < 5 else '>='} 5 s"]
        if "skewmu_s" in r:
            ok.append(f"D-K {'<' if r['skewmu_s'] < 180 else '>='} 3 min")
        if "statespace_tick_us" in r:
            d = r["statespace_tick_us"] - r["pid_tick_us"]
            ok.append(f"statespace - PID = {d:+.1f} us ({'within' if d <= 50 else 'beyond'} "
                      "50 us)")
        print(f"{r['airframe']}: " + "; ".join(ok))


def run(args: argparse.Namespace) -> int:
    from quad_sim.validation import InputError  # (when the command runs: CLI start-up time)

    rows = []
    for af in [a.strip() for a in args.airframes.split(",") if a.strip()]:
        try:
            rows.append(bench_airframe(af, dk=not args.no_dk, ticks=args.ticks))
        except InputError as exc:
            print(f"{af}: skipped ({exc})")
    print_results(rows)
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--airframes", default="x500,tiltquad")
    p.add_argument("--no-dk", action="store_true", help="skip the D-K synthesis")
    p.add_argument("--ticks", type=int, default=20000, help="update calls per controller")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m quad_control.bench.robust",
                                description=__doc__.split("\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
