"""The final-time search of the convex bracket: feasible window first, then fuel.

For a fixed final time the convex programs of :mod:`tuning.convex` are solved exactly; the fuel
as a function of ``tf`` is not convex, and its feasible set can be a narrow window (the 1-D
landing of ``tests/tuning/cases.py`` is feasible for 1.415-1.675 of its time units only). The
search, within the hard range of :func:`tuning.problem.tf_bounds` (no landing lies outside):

1. a log-spaced scan of the relaxed problem's feasibility; when no point is feasible, the
   elastic problem (the relaxed one with softened state constraints, the slack minimised) is
   minimised over ``tf``: its optimum is zero exactly on the feasible window and continuous
   outside, so that it leads to a window narrower than the scan's spacing;
2. around the best point of the scan, bisection on feasibility for the ends of the window
   ``[ta, tb]`` where a neighbour is infeasible (feasibility is taken to be an interval in
   ``tf``);
3. golden-section search of the relaxed fuel on ``[ta, tb]`` (unimodal in ``tf`` for this
   problem class, Blackmore et al. 2010, sec. V), then one parabolic step through the three best
   points: the least value is the **lower bound** (also solved at the IPOPT final time,
   :meth:`tuning.convex.ConvexSolution.at_final_time`, where the fuel has a kink in ``tf``);
4. the conservative problem at that final time (golden section on its own fuel when it is
   infeasible there): its landing is the **upper bound** and the IPOPT initial guess.

"Infeasible" is returned only when no final time is feasible, with the reason.
"""

from __future__ import annotations

import math
import time

import cvxpy as cp
import numpy as np

from .convex import ConvexLanding, ConvexSolution
from .problem import DescentProblem

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
ELASTIC_ZERO = 1e-7
"""Slack sum (scaled) below which the elastic problem counts as feasible."""


class ConvexBracket:
    """The conservative, relaxed and (built on demand) elastic programs of one problem."""

    def __init__(self, problem: DescentProblem, nodes: int = 100,
                 upper: ConvexLanding | None = None):
        self.problem, self.nodes = problem, nodes
        self.upper = upper or ConvexLanding(problem, nodes, "upper")
        self.lower = ConvexLanding(problem, nodes, "lower")
        self._elastic: ConvexLanding | None = None
        self.m0 = self.upper.m0
        self.n_solves = 0

    @property
    def elastic(self) -> ConvexLanding:
        """The elastic program (compiled on first use)."""
        if self._elastic is None:
            self._elastic = ConvexLanding(self.problem, self.nodes, "elastic")
            self._elastic.set_initial_state(self.lower.par["r0"].value,
                                            self.lower.par["v0"].value, self.m0)
        return self._elastic

    def set_initial_state(self, r0_m, v0_m_s, m0_kg: float) -> None:
        """Set the initial state of every program (parameters only)."""
        for landing in (self.upper, self.lower, self._elastic):
            if landing is not None:
                landing.set_initial_state(r0_m, v0_m_s, m0_kg)
        self.m0 = float(m0_kg)

    def solve(self, which: str, tf: float) -> float:
        """Fuel [kg] (or slack) of ``which`` at ``tf``; inf when not optimal.

        At the tight tolerances of :data:`tuning.convex.CLARABEL_TIGHT`: at Clarabel's defaults
        the fuel is noisy by 0.02 % against ``tf`` and misleads the golden section.
        """
        self.n_solves += 1
        landing = {"upper": self.upper, "lower": self.lower}.get(which) or self.elastic
        status, value = landing.solve_fixed_tf(tf, tight=True)
        return value if status == cp.OPTIMAL else math.inf


def _golden(f, a: float, b: float, tol: float, stop=None) -> None:
    """Golden-section search of ``f`` on [a, b] (the values are kept by ``f`` itself).

    ``stop(value)`` ends the search early when true.
    """
    c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    while b - a > tol:
        if stop is not None and (stop(fc) or stop(fd)):
            return
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - _GOLDEN * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + _GOLDEN * (b - a)
            fd = f(d)


def _bisect(feasible, bad: float, good: float, tol: float) -> float:
    """Return the feasible end of the window between an infeasible ``bad`` and a feasible ``good``.

    To ``tol`` or to 1 % of the initial bracket, whichever is wider.
    """
    tol = max(tol, 0.01 * abs(good - bad))
    while abs(good - bad) > tol:
        mid = 0.5 * (bad + good)
        if feasible(mid):
            good = mid
        else:
            bad = mid
    return good


def _find_feasible(br: ConvexBracket, grid: np.ndarray, f_lower, rel_tol: float
                   ) -> float | None:
    """Return a feasible final time found by minimising the elastic slack over ``tf``, or None."""
    slack: dict[float, float] = {}

    def phi(tf: float) -> float:
        if tf not in slack:
            slack[tf] = br.solve("elastic", tf)
        return slack[tf]

    values = [phi(float(t)) for t in grid]
    i = int(np.argmin(values))
    a, b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, len(grid) - 1)])
    _golden(phi, a, b, rel_tol * a, stop=lambda v: v <= ELASTIC_ZERO)
    for tf in sorted(slack, key=slack.get)[:3]:
        if math.isfinite(f_lower(tf)):
            return tf
    return None


def search_tf(br: ConvexBracket, scan: int = 12, tf_rel_tol: float = 2e-3, refine: int = 0
              ) -> ConvexSolution:
    """Bracket the minimum fuel over the final time (steps in the module docstring).

    Parameters
    ----------
    br
        The compiled programs, their initial state set.
    scan
        Points of the log-spaced feasibility scan.
    tf_rel_tol
        Tolerance of the bisections and of the golden section, relative to the best time.
    refine
        Re-expansions of the conservative problem at its own solution (each one no worse). Off
        by default: the refined upper bound can pass below the IPOPT optimum, which lives on
        another transcription (held thrust): 51.2499 kg against IPOPT's 51.2518 kg on
        ``paper-worst``.

    Returns
    -------
    ConvexSolution
        With ``lower_fuel_kg``, ``upper_fuel_kg`` and the trajectory of the upper bound.
    """
    start = time.perf_counter()
    br.n_solves = 0
    t_lo, t_hi = br.upper.tf_bracket()
    lower: dict[float, float] = {}

    def f_lower(tf: float) -> float:
        if tf not in lower:
            lower[tf] = br.solve("lower", tf)
        return lower[tf]

    grid = np.geomspace(t_lo, t_hi, scan)
    values = np.array([f_lower(float(t)) for t in grid])
    if not np.isfinite(values).any() and _find_feasible(br, grid, f_lower, tf_rel_tol) is None:
        reason = infeasibility_reason(br.problem, br.lower, t_lo, t_hi)
        return _failure("infeasible", reason, time.perf_counter() - start, br.n_solves)
    feasible = sorted(t for t in lower if math.isfinite(lower[t]))
    t_best = min(feasible, key=lower.get)
    tol = tf_rel_tol * t_best
    pts = sorted(lower)
    i = pts.index(t_best)
    a, b = (pts[i - 1] if i > 0 else t_best), (pts[i + 1] if i + 1 < len(pts) else t_best)
    ta = a if math.isfinite(lower[a]) else _bisect(lambda t: math.isfinite(f_lower(t)), a,
                                                   t_best, tol)
    tb = b if math.isfinite(lower[b]) else _bisect(lambda t: math.isfinite(f_lower(t)), b,
                                                   t_best, tol)
    _golden(f_lower, ta, tb, tol)
    _parabolic_step(lower, f_lower, ta, tb)
    best = min((t for t in lower if math.isfinite(lower[t])), key=lower.get)
    upper: dict[float, float] = {}

    def f_upper(tf: float) -> float:
        if tf not in upper:
            upper[tf] = br.solve("upper", tf)
        return upper[tf]

    if not math.isfinite(f_upper(best)):
        _golden(f_upper, ta, tb, 10 * tol)
    t_up = min(upper, key=upper.get)
    if math.isfinite(upper[t_up]):
        br.upper.solve_fixed_tf(t_up, tight=True)
        fuel, status = upper[t_up], cp.OPTIMAL
        for _ in range(refine):  # re-expand the conservative bound at its own solution
            br.upper.expand_upper_at(br.upper.var["z"].value.copy())
            status, f = br.upper.resolve()
            br.n_solves += 1
            if status != cp.OPTIMAL or f > fuel - 1e-9 * br.m0:
                break
            fuel = f
        if status != cp.OPTIMAL:
            br.upper.solve_fixed_tf(t_up, tight=True)
            br.n_solves += 1
        traj, tf = br.upper.trajectory(t_up), t_up
    else:
        br.lower.solve_fixed_tf(best, tight=True)
        traj, fuel, tf = br.lower.trajectory(best), lower[best], best
    br.n_solves += 1
    return ConvexSolution(
        "optimal", fuel, tf, traj["t"], traj["r_L_m"], traj["v_L_m_s"], traj["mass_kg"],
        traj["thrust_L_N"], time.perf_counter() - start, br.n_solves,
        lower_fuel_kg=lower[best], upper_fuel_kg=fuel if math.isfinite(upper[t_up]) else math.nan,
        tf_window_s=(min(t for t in lower if math.isfinite(lower[t])),
                     max(t for t in lower if math.isfinite(lower[t]))), bracket=br,
    )


def _parabolic_step(cache: dict, f, ta: float, tb: float) -> float:
    """One parabolic-interpolation step through the three best points; the best time."""
    pts = sorted((t for t in cache if math.isfinite(cache[t])), key=cache.get)[:3]
    if len(pts) == 3:
        (x1, x2, x3), (y1, y2, y3) = pts, [cache[t] for t in pts]
        den = (x1 - x2) * (x1 - x3) * (x2 - x3)
        a = (x3 * (y2 - y1) + x2 * (y1 - y3) + x1 * (y3 - y2)) / den if den else 0.0
        b = (x3**2 * (y1 - y2) + x2**2 * (y3 - y1) + x1**2 * (y2 - y3)) / den if den else 0.0
        if a > 0:
            t = -b / (2 * a)
            if ta < t < tb:
                f(t)
    return min((t for t in cache if math.isfinite(cache[t])), key=cache.get)


def _failure(status: str, reason: str, wall: float, n: int) -> ConvexSolution:
    e = np.empty(0)
    return ConvexSolution(status, math.nan, math.nan, e, e, e, e, e, wall, n, reason)


def infeasibility_reason(problem: DescentProblem, landing: ConvexLanding, t_lo: float,
                         t_hi: float) -> str:
    """Explain why no final time in [t_lo, t_hi] is feasible.

    A necessary braking condition first, else the propellant (the relaxed problem with the
    dry-mass limit lifted), else the path or touchdown constraints.
    """
    veh, sc = problem.vehicle, problem.scenario
    h0, vz0 = sc.r0_m[2], sc.v0_m_s[2]
    a_up = veh.thrust_max_N / veh.dry_mass_kg - veh.gravity_m_s2
    vf = sc.touchdown_vertical_speed_m_s + sc.touchdown_vertical_tolerance_m_s
    if a_up <= 0:
        return (f"too little thrust: thrust_max_N / dry_mass_kg = {a_up + veh.gravity_m_s2:.3f} "
                f"m/s^2 <= gravity {veh.gravity_m_s2:.3f} m/s^2")
    if vz0 < -vf:
        h_brake = (vz0 ** 2 - vf ** 2) / (2.0 * a_up)
        if h_brake > h0:
            return (f"too little altitude or thrust: braking from {-vz0:.1f} m/s to {vf:.1f} m/s "
                    f"needs h >= {h_brake:.0f} m even at full thrust and dry mass, "
                    f"r0_m[2] = {h0:.0f} m")
    ve, m0 = veh.exhaust_velocity_m_s, landing.m0
    t_free = (ve * math.log(1e3) + vz0 + vf) / veh.gravity_m_s2
    if veh.thrust_min_N > 0:
        t_free = min(t_free, 0.999 * m0 * ve / veh.thrust_min_N)
    for tf in np.geomspace(t_lo, max(t_free, t_hi), 24):
        if landing.solve_fixed_tf(float(tf), fuel_limit=False)[0] == cp.OPTIMAL:
            return (f"too little fuel: the landing is possible only with more than the "
                    f"{veh.wet_mass_kg - veh.dry_mass_kg:.1f} kg of propellant "
                    f"(relaxed convex problem infeasible for every tf in "
                    f"[{t_lo:.3g}, {t_hi:.3g}] s)")
    return (f"relaxed convex problem infeasible for every tf in [{t_lo:.3g}, {t_free:.3g}] s "
            "even without the propellant limit: the path or touchdown constraints cannot be met")
