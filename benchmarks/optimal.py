"""Benchmark of the fuel-optimal solvers, new beside a baseline revision, in one run.

The baseline's ``tuning/`` is extracted from git (``git archive``, default ``e90ac6c``: before
the smooth cones, the physical scaling and the bracket) into a temporary package and imported
beside the current one; both solve the same problems here (same TOML files). Rows:

* 3-DoF IPOPT cold (build + solve, analytic guess) and solve only (convex guess), 100 nodes;
* a re-solve from a new initial state: the current code solves through the built transcription
  (``Ipopt3Dof.solve(guess, r0_m=...)``), the baseline has to rebuild;
* the convex search (baseline: one conservative problem; current: the bracket);
* the 6-DoF solve (40 nodes, from the 3-DoF guess) and its fuel against the 3-DoF;
* the issue's cases (glide slope at 100/150/200 nodes, normalised units, the narrow window):
  status and iterations.

Run: ``.venv/bin/python benchmarks/optimal.py [--repeats N] [--baseline REV]``; with
``--case-table`` it prints the case library's table of ``docs/optimal.md`` instead.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import marsbrake.tuning as new

ROOT = Path(__file__).resolve().parents[1]

CASE_FILES = {
    # Mars pinpoint from 2.4 km (G-FOLD example data, see tests/tuning/case_library.py)
    "mars-pinpoint": ('r0_m = [450.0, -330.0, 2400.0]\nv0_m_s = [-40.0, 10.0, -10.0]\n'
                      'max_tilt_deg = 90.0\ntouchdown_vertical_speed_m_s = 0.0\npinpoint = true\n'
                      'glide_slope_deg = 30.0\nspeed_max_m_s = 90.0\n',
                      'wet_mass_kg = 2000.0\ndry_mass_kg = 1700.0\nisp_s = 203.9432\n'
                      'gravity_m_s2 = 3.7114\n[thrust]\nthrust_min_N = 4800.0\n'
                      'thrust_max_N = 19200.0\n'),
    # Meditch normalised landing as the issue posed it: the baseline needs T_min > 0, so 1e-4 of
    # T_max, dry mass 0.05: the longest flight (m0 - m_dry) v_e / T_min is 22,315 time units
    # (closed form with T_min = 0: fuel 0.604646)
    "meditch-norm": ('r0_m = [0.0, 0.0, 1.0]\nv0_m_s = [0.0, 0.0, -0.783]\nmax_tilt_deg = 90.0\n'
                     'touchdown_vertical_speed_m_s = 0.0\n',
                     'wet_mass_kg = 1.0\ndry_mass_kg = 0.05\nisp_s = 0.23953\n'
                     'gravity_m_s2 = 1.0\n[thrust]\nthrust_min_N = 0.0001\n'
                     'thrust_max_N = 1.227\n'),
    # the same with T_min = 1 % (closed form 0.604686, the quoted 0.60469)
    "meditch-1pc": ('r0_m = [0.0, 0.0, 1.0]\nv0_m_s = [0.0, 0.0, -0.783]\nmax_tilt_deg = 90.0\n'
                    'touchdown_vertical_speed_m_s = 0.0\n',
                    'wet_mass_kg = 1.0\ndry_mass_kg = 0.05\nisp_s = 0.23953\n'
                    'gravity_m_s2 = 1.0\n[thrust]\nthrust_min_N = 0.01227\nthrust_max_N = 1.227\n'),
    # in physical units: 1000 m, g 1.62, 1000 kg, T_min 1e-4 of T_max (closed form 604.65 kg)
    "meditch-physical": ('r0_m = [0.0, 0.0, 1000.0]\nv0_m_s = [0.0, 0.0, -31.51514]\n'
                         'max_tilt_deg = 90.0\ntouchdown_vertical_speed_m_s = 0.0\n',
                         'wet_mass_kg = 1000.0\ndry_mass_kg = 50.0\nisp_s = 9.640856\n'
                         'gravity_m_s2 = 1.62\n[thrust]\nthrust_min_N = 0.198774\n'
                         'thrust_max_N = 1987.74\n'),
}


def load_baseline(rev: str, tmp: Path):
    """Import ``tuning/`` of ``rev`` as the package ``tuning_baseline``; None if git fails."""
    try:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "tuning"], check=True,
                              capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"baseline {rev} unavailable: {exc}")
        return None
    import io
    import tarfile

    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(tmp, filter="data")
    (tmp / "tuning").rename(tmp / "tuning_baseline")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("tuning_baseline")


def median_time(fn, repeats: int):
    """Median wall time of ``fn()`` over ``repeats`` calls, and its last result."""
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def timings(pkg, name: str, repeats: int, current: bool) -> dict:
    """The timed rows for one package (``pkg`` is ``marsbrake.tuning`` or the baseline)."""
    ip3 = importlib.import_module(f"{pkg.__name__}.ipopt_3dof")
    cvx = importlib.import_module(f"{pkg.__name__}.convex")
    ip6 = importlib.import_module(f"{pkg.__name__}.ipopt_6dof")
    prob = importlib.import_module(f"{pkg.__name__}.problem")
    pr = prob.load_problem(name)
    n, out = 100, {}

    def cold():
        return ip3.Ipopt3Dof(pr, n).solve(ip3.analytic_guess(pr, n))

    out["cold"] = median_time(cold, repeats)
    nlp = ip3.Ipopt3Dof(pr, n)
    t, conv = median_time(lambda: cvx.solve_convex(pr, n), max(1, repeats // 2))
    out["convex"] = (t, conv)
    g = ip3.convex_guess(pr, conv, n)
    out["solve"] = median_time(lambda: nlp.solve(g), repeats)
    states = [(0.0, 0.0, 600.0 + 10.0 * k) for k in range(repeats)]
    it = iter(states * 2)
    import dataclasses

    def resolve():
        r0 = next(it)
        moved = dataclasses.replace(pr, scenario=dataclasses.replace(pr.scenario, r0_m=r0))
        guess = ip3.analytic_guess(moved, n)
        if current:
            return nlp.solve(guess, r0_m=r0)
        return ip3.Ipopt3Dof(moved, n).solve(guess)

    out["resolve"] = median_time(resolve, repeats)
    r3 = ip3.solve_3dof(pr, 40)
    out["3dof40"] = r3
    try:
        nlp6 = ip6.Ipopt6Dof(pr, 40)
    except RuntimeError:  # a baseline written for a model with fewer inputs (no riser)
        return out
    w0 = nlp6.guess_from_3dof(r3)
    t6, r6 = median_time(lambda: nlp6.solve(w0), max(1, repeats // 3))
    out["6dof"] = (t6, r6)
    return out


def case_status(pkg, tmp: Path, name: str, nodes: int) -> str:
    """``status iterations fuel`` of one case of :data:`CASE_FILES` on ``nodes``."""
    sc, veh = CASE_FILES[name]
    d = tmp / "cases"
    d.mkdir(exist_ok=True)
    (d / f"{name}-vehicle.toml").write_text(f'name = "{name}"\n{veh}')
    (d / f"{name}.toml").write_text(f'name = "{name}"\nvehicle = "{name}-vehicle.toml"\n{sc}')
    prob = importlib.import_module(f"{pkg.__name__}.problem")
    ip3 = importlib.import_module(f"{pkg.__name__}.ipopt_3dof")
    cvx = importlib.import_module(f"{pkg.__name__}.convex")
    pr = prob.load_problem(d / f"{name}.toml")
    t0 = time.perf_counter()
    conv = cvx.solve_convex(pr, nodes)
    if not conv.ok:
        return f"convex {conv.status} ({time.perf_counter() - t0:.1f} s)"
    ref = ip3.solve_3dof(pr, nodes, convex=conv)
    fuel = f"{ref.fuel_kg:.5g}" if ref.ok else "-"
    return f"{ref.status[:20]} it {ref.iterations} fuel {fuel} ({time.perf_counter() - t0:.1f} s)"


def case_table() -> None:
    """Print the Markdown table of the case library (``tests/tuning/case_library.py``)."""
    sys.path.insert(0, str(ROOT / "tests" / "tuning"))
    from case_library import case_library

    from marsbrake.tuning.convex import solve_convex
    from marsbrake.tuning.ipopt_3dof import solve_3dof

    print("| case | nodes | lower [kg] | IPOPT [kg] | upper [kg] | expected | IPOPT iterations "
          "(convex / analytic guess) | tf [s] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for c in case_library():
        for n in (100, 200):
            cv = solve_convex(c.problem, n)
            if not cv.ok:
                if n == 100:
                    print(f"| {c.name} | {n} | infeasible: {cv.reason[:60]}... | | | | | |")
                continue
            r = solve_3dof(c.problem, n, "convex", convex=cv)
            ra = solve_3dof(c.problem, n, "analytic")
            cv = cv.at_final_time(r.tf_s)
            inside = cv.lower_fuel_kg <= r.fuel_kg <= cv.upper_fuel_kg
            print(f"| {c.name} | {n} | {cv.lower_fuel_kg:.5g} | {r.fuel_kg:.6g} | "
                  f"{cv.upper_fuel_kg:.5g} | {c.fuel_kg:.6g} ± {c.tol_kg:.2g} | "
                  f"{r.iterations} / {ra.iterations} | {r.tf_s:.4g} |"
                  + ("" if inside else " OUTSIDE"), flush=True)


def main() -> None:
    """Run both, print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="paper-worst")
    ap.add_argument("--baseline", default="e90ac6c")
    ap.add_argument("--no-cases", action="store_true", help="skip the issue's cases")
    ap.add_argument("--case-table", action="store_true",
                    help="only print the case library's table (docs/optimal.md)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    if args.case_table:
        case_table()
        return
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        old = load_baseline(args.baseline, tmp)
        res = {"new": timings(new, args.scenario, args.repeats, True)}
        if old is not None:
            res["old"] = timings(old, args.scenario, args.repeats, False)
        cols = [k for k in ("old", "new") if k in res]
        print(f"scenario {args.scenario}, 100 nodes (6-DoF: 40), median of {args.repeats}")
        print(f"{'row':<52}" + "".join(f"{c:>22}" for c in cols))
        rows = [
            ("3-DoF cold: build + solve, analytic guess [s]", "cold",
             lambda v: f"{v[0]:.3f} ({v[1].iterations} it)"),
            ("3-DoF solve only, convex guess [s]", "solve",
             lambda v: f"{v[0]:.3f} ({v[1].iterations} it)"),
            ("re-solve from a new initial state [s]", "resolve",
             lambda v: f"{v[0]:.3f} ({v[1].iterations} it)"),
            ("convex search [s]", "convex", lambda v: f"{v[0]:.3f} ({v[1].n_solves} SOCP)"),
            ("convex fuel: lower / upper [kg]", "convex",
             lambda v: (f"{getattr(v[1], 'lower_fuel_kg', float('nan')):.3f} / "
                        f"{getattr(v[1], 'upper_fuel_kg', v[1].fuel_kg):.3f}")),
            ("3-DoF IPOPT fuel [kg]", "solve", lambda v: f"{v[1].fuel_kg:.3f}"),
            ("6-DoF solve [s]", "6dof", lambda v: f"{v[0]:.3f} ({v[1].iterations} it)"),
            ("6-DoF fuel [kg] (vs 3-DoF at 40 nodes)", "6dof", None),
        ]
        for label, key, fmt in rows:
            cells = []
            for c in cols:
                v = res[c].get(key)
                if v is None:
                    cells.append("n/a (older model)")
                elif fmt is None:
                    r3 = res[c]["3dof40"]
                    gap = 100 * (v[1].fuel_kg / r3.fuel_kg - 1)
                    cells.append(f"{v[1].fuel_kg:.2f} ({gap:+.2f} %)")
                else:
                    cells.append(fmt(v))
            print(f"{label:<52}" + "".join(f"{x:>22}" for x in cells))
        if args.no_cases:
            return
        pkgs = {"new": new} | ({"old": old} if old is not None else {})
        print("\nissue cases (convex guess, then IPOPT)")
        for name in CASE_FILES:
            for nodes in (100, 150, 200):
                for c in cols:
                    status = case_status(pkgs[c], tmp, name, nodes)
                    print(f"  {name:<18} {nodes:>4} {c:<4} {status}", flush=True)


if __name__ == "__main__":
    main()
