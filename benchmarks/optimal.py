"""Benchmark of the fuel-optimal solvers (not a timed test).

Median over several solves of: the cold 3-DoF IPOPT solve at 100 nodes (NLP build + IPOPT from
the analytic guess, and IPOPT alone), IPOPT from the convex guess, the convex re-solve at a fixed
tf with a new initial state (compiled problem, DPP), the full convex tf search, and the 6-DoF
solve (from the 3-DoF guess). Goals on a 2-core machine: 0.5 s, 50 ms, 10 s.

Run: ``.venv/bin/python benchmarks/optimal.py [--repeats N] [--scenario NAME]``
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from marsbrake.tuning.convex import ConvexLanding, solve_convex
from marsbrake.tuning.ipopt_3dof import Ipopt3Dof, analytic_guess, convex_guess, solve_3dof
from marsbrake.tuning.ipopt_6dof import Ipopt6Dof
from marsbrake.tuning.problem import load_problem


def median_time(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="paper-worst")
    ap.add_argument("--six-repeats", type=int, default=3)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    pr = load_problem(args.scenario)
    n = 100
    rows = []

    def cold():
        nlp = Ipopt3Dof(pr, n)
        return nlp.solve(analytic_guess(pr, n))

    t, ref = median_time(cold, args.repeats)
    rows.append(("3-DoF IPOPT cold (build + solve, analytic guess)", t, 0.5, ref.iterations))
    nlp = Ipopt3Dof(pr, n)
    g_an = analytic_guess(pr, n)
    t, ref = median_time(lambda: nlp.solve(g_an), args.repeats)
    rows.append(("3-DoF IPOPT solve only, analytic guess", t, 0.5, ref.iterations))
    conv = solve_convex(pr, n)
    g_cv = convex_guess(pr, conv, n)
    t, ref_w = median_time(lambda: nlp.solve(g_cv), args.repeats)
    rows.append(("3-DoF IPOPT solve only, convex guess", t, 0.5, ref_w.iterations))
    landing = ConvexLanding(pr, n)
    r0 = list(pr.scenario.r0_m)

    def resolve():
        r0[2] += 1.0  # a new initial state each time: parameters only, no recompilation
        landing.set_initial_state(r0, pr.scenario.v0_m_s, pr.m0_kg)
        return landing.solve_fixed_tf(conv.tf_s)

    resolve()
    t, _ = median_time(resolve, max(args.repeats, 10))
    rows.append(("convex re-solve, fixed tf, new initial state", t, 0.05, ""))
    landing.set_initial_state(pr.scenario.r0_m, pr.scenario.v0_m_s, pr.m0_kg)
    t, c = median_time(lambda: solve_convex(pr, n, landing=landing), args.repeats)
    rows.append((f"convex tf search ({c.n_solves} SOCP solves)", t, None, ""))
    r3 = solve_3dof(pr, 40, convex=None)
    nlp6 = Ipopt6Dof(pr, 40)
    w0 = nlp6.guess_from_3dof(r3)
    t, r6 = median_time(lambda: nlp6.solve(w0), args.six_repeats)
    rows.append(("6-DoF IPOPT solve (40 nodes x 10 RK4, 3-DoF guess)", t, 10.0, r6.iterations))
    print(f"scenario {args.scenario}; fuel: convex {conv.fuel_kg:.3f} kg, IPOPT 3-DoF "
          f"{ref.fuel_kg:.3f} kg ({100 * (ref.fuel_kg - conv.fuel_kg) / conv.fuel_kg:+.3f} %), "
          f"6-DoF {r6.fuel_kg:.3f} kg ({r6.status})")
    print(f"{'case':<58} {'median':>10} {'goal':>8} {'iter':>5}")
    for name, t, goal, it in rows:
        gs = f"{goal:g} s" if goal else "-"
        flag = "" if goal is None or t <= goal else "  (over goal)"
        print(f"{name:<58} {t:>9.3f}s {gs:>8} {it!s:>5}{flag}")


if __name__ == "__main__":
    main()
