"""What the block-diagonal Q of the AW synthesis gives up against a full Q.

    pip install cvxopt   # not a dependency of the package
    python -m quad_control.bench.aw_structure [--iters 20,30,38] [--structures block,full]

Clarabel cannot solve the full-Q problem here (its KKT system carries the dense 135 x 135 LMI
as a 9180 x 9180 block: more than 3 min and 14 GB per iteration), so the comparison uses
CVXOPT, whose Schur-complement method costs about 1 s (block) and 9 s (full) per iteration.

Problem (28) has no minimiser (gamma falls while Q grows, see ``aw/README.md``), so no solver
converges: CVXOPT's KKT system turns singular after about 38 iterations. The comparison is
therefore made *at the same iteration count*: the iterate after ``k`` iterations of the same
solver with the same settings, for each Q structure, each checked as a certificate in numpy
(the LMI's largest eigenvalue negative, Q positive definite) by
:func:`quad_control.aw.synthesis.synthesize`. CVXOPT reports a stopped run as ``unknown``,
which cvxpy treats as a failure; here that status is read as an inaccurate solution so that
the iterate can be checked. Figures, not tests.
"""

from __future__ import annotations

import argparse
import time

from quad_control.aw.augmented import build_augmented
from quad_control.aw.linearize import linearize
from quad_control.aw.synthesis import SynthesisError, synthesize
from quad_control.loop.configuration import build_config
from quad_control.loop.scenario import load_scenario


def run_case(aug, structure: str, iters: int) -> dict:
    t0 = time.perf_counter()
    try:  # synthesize takes CVXOPT's stopped iterate as inaccurate and checks it
        res = synthesize(aug, [1, 1, 1, 0], structure=structure, solver="CVXOPT",
                         gamma_scale=1.0, solver_opts={"max_iters": iters})
    except SynthesisError as exc:  # no certified iterate came back
        return {"structure": structure, "iters": iters, "gamma": None,
                "error": str(exc)[:120], "time_s": time.perf_counter() - t0}
    return {"structure": structure, "iters": iters, "gamma": res.gamma,
            "lmi_max_eig": res.check["lmi_max_eig"], "time_s": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="aw_structure_bench", description=__doc__.split("\n")[0])
    ap.add_argument("--iters", default="20,30,38", help="iteration counts (comma list)")
    ap.add_argument("--structures", default="block,full",
                    help="Q structures (see quad_control.aw.synthesis.q_blocks)")
    ap.add_argument("--scenario", default="config/experiments/paper000_step.yaml")
    a = ap.parse_args(argv)
    try:
        import cvxopt  # noqa: F401
    except ImportError:
        print("aw_structure_bench needs CVXOPT: pip install cvxopt")
        return 2

    aug = build_augmented(linearize(build_config(load_scenario(a.scenario))))
    print(f"{'structure':34s}{'iterations':>11s}{'gamma':>12s}{'LMI max eig':>13s}"
          f"{'time [s]':>10s}", flush=True)
    for k in (int(x) for x in a.iters.split(",")):
        for st in a.structures.split(","):
            r = run_case(aug, st, k)
            g = f"{r['gamma']:.4g}" if r["gamma"] is not None else "-"
            e = f"{r['lmi_max_eig']:.2e}" if "lmi_max_eig" in r else r.get("error", "")
            print(f"{st:34s}{k:11d}{g:>12s}{e:>13s}{r['time_s']:10.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
