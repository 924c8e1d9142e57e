"""The convex bracket of the 3-DoF fuel-optimal landing (cvxpy + Clarabel).

Lossless convexification (Açıkmeşe & Ploen 2007, Blackmore, Açıkmeşe & Scharf 2010): with
``u = T/m``, ``σ ≥ |u|``, ``z = ln m``, the thrust set ``ρ1 ≤ |T| ≤ ρ2`` becomes
``ρ1 e^{-z} ≤ σ ≤ ρ2 e^{-z}``, ``|u| ≤ σ``, pointing ``u_z ≥ σ cos θ_max``, ``dz/dt = -α σ``.
The bounds are functions of ``z`` that are convex, so they are written twice, on
``z ∈ [z_lo(t), z_hi(t)]`` (``z_lo = ln(m0 - α ρ2 t)``, ``z_hi = ln(m0 - α ρ1 t)``, the
lightest and heaviest possible mass):

* **relaxed** (``kind="lower"``), on the transcription of the IPOPT problem (thrust held over
  each interval): ``u_k`` is the interval mean of ``T/m``, so that the velocity step
  ``dt u_k`` and the mass step ``z_{k+1} = z_k - α dt σ_k`` (Tsiolkovsky) are exact; the mean
  is ``φ(z_k) = -ln(1 - |T| α dt e^{-z_k}) / (α dt)``, convex in ``z_k``: ``σ ≥`` its tangent
  at ``z_lo`` for ``ρ1`` (below the curve everywhere) and ``σ ≤`` its chord on ``[z_lo, z_hi]``
  for ``ρ2`` (above the curve there); the position step allows the displacement error of a
  mean thrust (a ball of radius ``b dt (1 + b dt) / (6 (1 - b dt)) σ dt²/2``). Every landing of
  the held-thrust problem is feasible here: its optimum is a lower bound of the fuel.
* **conservative** (``kind="upper"``), first-order hold of ``u``: ``σ ≥ ρ1 e^{-z_lo}(1 - δ +
  δ²/2)`` with ``δ = z - z_lo ≥ 0`` (above ``ρ1 e^{-z}``) and ``σ ≤`` the tangent of
  ``ρ2 e^{-z}`` at ``z_lo`` (below it). Every solution is a landing that meets the exact
  thrust bounds at the nodes: an upper bound.
* **elastic** (``kind="elastic"``): the relaxed problem with every state constraint (height,
  glide slope, speed, touchdown, propellant, withdrawal) softened by a slack whose sum is
  minimised: zero exactly when the relaxed problem is feasible at that final time, continuous in
  the final time otherwise (it guides the search of :mod:`tuning.tfsearch` to a narrow window).

For a fixed final time each program is solved to global optimality; :func:`solve_convex` searches
the final time (:mod:`tuning.tfsearch`). The initial state, the time step and the bounds of the
thrust are cvxpy Parameters (DPP): a re-solve skips the compilation. The rate limits (tilt rate,
thrust rate) are not convex and are left out, so that with them set both bounds only bracket the
problem without them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import cvxpy as cp
import numpy as np

from .problem import DescentProblem, tf_bounds

_CLARABEL_BASE = {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8, "max_iter": 200,
                  "static_regularization_constant": 1e-8}
CLARABEL_DEFAULT = dict(_CLARABEL_BASE)
"""Clarabel's default settings, passed explicitly: cvxpy keeps the settings of the last solve
of a problem, every solve therefore names all it changes."""
CLARABEL_TIGHT = {**_CLARABEL_BASE, "tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10,
                  "tol_feas": 1e-10, "max_iter": 400}
"""For every solve of the bracket: at the defaults a 200-node landing of ``acikmese2007`` was
reported optimal 0.07 kg above its optimum (0.02 %), noise that misleads the golden section, and
the bracket must hold to better than 0.01 %."""
CLARABEL_RETRY = {**CLARABEL_TIGHT, "static_regularization_constant": 1e-7, "max_iter": 800}
"""For a solve that ended ``optimal_inaccurate``."""


@dataclass(frozen=True)
class ConvexSolution:
    """The convex bracket; on failure the arrays are empty and the fuels are NaN.

    The trajectory is that of the conservative problem (a feasible landing), or of the relaxed
    one when the conservative problem has no solution (``upper_fuel_kg`` NaN).
    """

    status: str
    """``"optimal"``, ``"infeasible"`` or the cvxpy status of the failed solve."""
    fuel_kg: float
    """[kg] fuel of the trajectory held here (the upper bound when there is one)."""
    tf_s: float
    t: np.ndarray
    """[s] (N+1,) node times."""
    r_L_m: np.ndarray
    """[m] (N+1, 3) position."""
    v_L_m_s: np.ndarray
    """[m/s] (N+1, 3) velocity."""
    mass_kg: np.ndarray
    """[kg] (N+1,) mass exp(z)."""
    thrust_L_N: np.ndarray
    """[N] (N+1, 3) thrust vector u m (first-order hold between nodes)."""
    solve_time_s: float
    """[s] wall time of the whole tf search."""
    n_solves: int
    reason: str = ""
    """Why there is no solution (empty when optimal)."""
    lower_fuel_kg: float = math.nan
    """[kg] optimum of the relaxed problem over the final time: a lower bound."""
    upper_fuel_kg: float = math.nan
    """[kg] fuel of the conservative problem's landing: an upper bound."""
    tf_window_s: tuple[float, float] = (math.nan, math.nan)
    """[s] feasible final times of the relaxed problem found by the search."""
    bracket: object = field(default=None, repr=False, compare=False)
    """The compiled programs (:class:`tuning.tfsearch.ConvexBracket`), for :meth:`at_final_time`."""

    def at_final_time(self, tf_s: float) -> ConvexSolution:
        """Return the bracket with the relaxed problem also solved at ``tf_s``.

        The relaxed optimum is a minimum over the final time, searched to a tolerance; where the
        fuel has a kink in ``tf`` (a bang-bang switch on a node) the search can end a hair
        above it. Solved at the final time of an IPOPT solution, the relaxation is below that
        solution's fuel by construction; ``lower_fuel_kg`` becomes the least of the two.
        """
        if not self.ok or self.bracket is None or not math.isfinite(tf_s):
            return self
        value = self.bracket.solve("lower", float(tf_s))
        return replace(self, lower_fuel_kg=min(self.lower_fuel_kg, value),
                       n_solves=self.n_solves + 1)

    @property
    def ok(self) -> bool:
        """True when optimal."""
        return self.status == "optimal"


class ConvexLanding:
    """One discretised SOCP on ``nodes`` intervals, compiled once, re-solved for new data.

    Parameters
    ----------
    problem
        Vehicle and scenario; its structure (which constraints exist) is fixed here.
    nodes
        Number of time intervals N (N + 1 nodes).
    kind
        ``"upper"`` (conservative), ``"lower"`` (relaxed) or ``"elastic"`` (see the module).
    """

    def __init__(self, problem: DescentProblem, nodes: int = 100, kind: str = "upper"):
        if kind not in ("upper", "lower", "elastic"):
            raise ValueError(f"kind: must be 'upper', 'lower' or 'elastic', got {kind!r}")
        self.problem, self.nodes, self.kind = problem, nodes, kind
        veh, sc = problem.vehicle, problem.scenario
        n = nodes
        self.rho1, self.rho2, self.alpha = veh.thrust_min_N, veh.thrust_max_N, problem.alpha_s_m
        g = problem.gravity_L
        p = self.par = {
            "r0": cp.Parameter(3), "v0": cp.Parameter(3), "lnm0": cp.Parameter(),
            "dt": cp.Parameter(nonneg=True), "dt2": cp.Parameter(nonneg=True),
            "zlo": cp.Parameter(n + 1), "zhi": cp.Parameter(n + 1),
            "a1": cp.Parameter(n + 1, nonneg=True), "a1c": cp.Parameter(n + 1),
            "c": cp.Parameter(n + 1, nonneg=True), "cz0": cp.Parameter(n + 1),
            "b2": cp.Parameter(n + 1, nonneg=True), "b2c": cp.Parameter(n + 1),
            "lnmdry": cp.Parameter(), "wdir": cp.Parameter(2), "wr0": cp.Parameter(),
            "q": cp.Parameter(n, nonneg=True),
        }
        r, v = cp.Variable((3, n + 1)), cp.Variable((3, n + 1))
        u, z, s = cp.Variable((3, n + 1)), cp.Variable(n + 1), cp.Variable(n + 1)
        self.var = {"r": r, "v": v, "u": u, "z": z, "s": s}
        dt, dt2 = p["dt"], p["dt2"]
        soft = kind == "elastic"
        slacks = []

        def slack(shape=()):
            e = cp.Variable(shape, nonneg=True)
            slacks.append(cp.sum(e))
            return e

        G = np.tile(g, (n, 1)).T
        cons = [r[:, 0] == p["r0"], v[:, 0] == p["v0"], z[0] == p["lnm0"]]
        if kind == "upper":  # first-order hold of u = T/m
            cons += [
                v[:, 1:] == v[:, :-1] + dt / 2 * (u[:, :-1] + u[:, 1:]) + dt * G,
                r[:, 1:] == r[:, :-1] + dt * v[:, :-1] + dt2 * G / 2
                + dt2 * (u[:, :-1] / 3 + u[:, 1:] / 6),
                z[1:] == z[:-1] - self.alpha * dt / 2 * (s[:-1] + s[1:]),
            ]
        else:  # the interval mean of T/m under a thrust held over the interval (module doc)
            e = cp.Variable((3, n))
            cons += [
                v[:, 1:] == v[:, :-1] + dt * u[:, :-1] + dt * G,
                r[:, 1:] == r[:, :-1] + dt * v[:, :-1] + dt2 / 2 * (u[:, :-1] + G) + e,
                cp.norm(e, 2, axis=0) <= cp.multiply(p["q"], s[:-1]),
                z[1:] == z[:-1] - self.alpha * dt * s[:-1],
            ]
        cons += [
            cp.norm(u, 2, axis=0) <= s,
            p["a1c"] - cp.multiply(p["a1"], z) + cp.square(cp.multiply(p["c"], z) - p["cz0"])
            <= s,
            s <= p["b2c"] - cp.multiply(p["b2"], z),
            z >= p["zlo"], z <= p["zhi"],
        ]
        if sc.max_tilt_rad < math.pi:
            cons.append(u[2, :] >= math.cos(sc.max_tilt_rad) * s)
        L = max(sc.r0_m[2], 1e-9)
        V = max(float(np.linalg.norm(sc.v0_m_s)), math.sqrt(veh.gravity_m_s2 * L))
        if soft:
            eh = slack(n + 1)
            cons += [r[2, :] >= -L * eh, cp.abs(r[2, n]) <= L * slack(),
                     z[n] >= p["lnmdry"] - slack()]
        else:
            cons += [r[2, :] >= 0, r[2, n] == 0, z[n] >= p["lnmdry"]]
        vh_max, vz_min, vz_max = problem.vf_bounds_m_s
        ev = V * slack(2) if soft else np.zeros(2)
        cons += [v[2, n] >= vz_min - ev[0], v[2, n] <= vz_max + ev[1]]
        if vh_max == 0:
            cons += [cp.norm(v[:2, n]) <= V * slack()] if soft else [v[:2, n] == 0]
        else:
            cons += [cp.norm(v[:2, n]) <= vh_max + (V * slack() if soft else 0)]
        target = np.asarray(sc.target_xy_m)
        if sc.pinpoint:
            if soft:
                cons.append(cp.norm(r[:2, n] - target) <= L * slack())
            else:
                cons.append(r[:2, n] == target)
        if sc.glide_slope_rad > 0:
            ones = np.ones((1, n))
            apex = target[:, None] @ ones if sc.pinpoint else r[:2, n:] @ ones
            dist = cp.norm(r[:2, :n] - apex, 2, axis=0)
            eg = L * slack(n) if soft else 0
            cons.append(math.tan(sc.glide_slope_rad) * dist <= r[2, :n] + eg)
        if sc.speed_max_m_s > 0:
            es = V * slack(n + 1) if soft else 0
            cons.append(cp.norm(v, 2, axis=0) <= sc.speed_max_m_s + es)
        if sc.withdrawal_min_m > 0:
            ew = L * slack() if soft else 0
            cons.append(p["wdir"] @ r[:2, n] - p["wr0"] + ew >= sc.withdrawal_min_m)
        objective = cp.Minimize(sum(slacks)) if soft else cp.Maximize(z[n])
        self.cp_problem = cp.Problem(objective, cons)
        self.set_initial_state(sc.r0_m, sc.v0_m_s, problem.m0_kg)

    def set_initial_state(self, r0_m, v0_m_s, m0_kg: float) -> None:
        """Set the initial state parameters (no recompilation)."""
        p = self.par
        p["r0"].value = np.asarray(r0_m, dtype=float)
        p["v0"].value = np.asarray(v0_m_s, dtype=float)
        p["lnm0"].value = math.log(m0_kg)
        self.m0 = float(m0_kg)
        p["lnmdry"].value = math.log(self.problem.vehicle.dry_mass_kg)
        sc = self.problem.scenario
        if sc.withdrawal_azimuth_rad is None:
            vh = np.asarray(v0_m_s[:2], dtype=float)
            nrm = np.linalg.norm(vh)
            p["wdir"].value = vh / nrm if nrm > 0 else np.array([1.0, 0.0])
        else:
            p["wdir"].value = self.problem.withdrawal_direction
        p["wr0"].value = float(p["wdir"].value @ p["r0"].value[:2])

    def _set_time(self, tf: float, fuel_limit: bool = True) -> None:
        p, n = self.par, self.nodes
        dt = tf / n
        p["dt"].value, p["dt2"].value = dt, dt * dt
        t = np.linspace(0.0, tf, n + 1)
        mdry = self.problem.vehicle.dry_mass_kg if fuel_limit else 1e-3 * self.m0
        mlo = np.maximum(self.m0 - self.alpha * self.rho2 * t, mdry)
        mhi = np.maximum(self.m0 - self.alpha * self.rho1 * t, mdry)
        zlo, zhi = np.log(mlo), np.log(mhi)
        elo = 1.0 / mlo
        p["zlo"].value, p["zhi"].value = zlo, zhi
        p["lnmdry"].value = math.log(mdry)
        p["q"].value = np.zeros(n)
        if self.kind == "upper":
            # lower thrust bound: the quadratic Taylor expansion at zlo, >= rho1 e^-z for
            # z >= zlo; upper: the tangent at zlo, <= rho2 e^-z
            p["a1"].value = self.rho1 * elo
            p["a1c"].value = self.rho1 * elo * (1.0 + zlo)
            quad = np.sqrt(self.rho1 * elo / 2.0)
            p["c"].value, p["cz0"].value = quad, quad * zlo
            p["b2"].value = self.rho2 * elo
            p["b2c"].value = self.rho2 * elo * (1.0 + zlo)
            return
        # held thrust T over an interval from mass m = e^z: the mean of |T|/m is
        # phi(z) = -ln(1 - |T| a dt e^-z) / (a dt), convex and decreasing in z; its tangent at
        # zlo is below phi (lower thrust bound), its chord on [zlo, zhi] above (upper)
        adt = self.alpha * dt

        def phi(rho, zz):
            return -np.log1p(-np.minimum(rho * adt * np.exp(-zz), 1.0 - 1e-12)) / adt

        def dphi(rho, zz):
            e = rho * np.exp(-zz)
            return -e / (1.0 - np.minimum(e * adt, 1.0 - 1e-12))

        p["a1"].value = -dphi(self.rho1, zlo)
        p["a1c"].value = phi(self.rho1, zlo) + p["a1"].value * zlo
        p["c"].value, p["cz0"].value = np.zeros(n + 1), np.zeros(n + 1)
        width = zhi - zlo
        safe = np.where(width > 1e-12, width, 1.0)
        slope = np.where(width > 1e-12, (phi(self.rho2, zlo) - phi(self.rho2, zhi)) / safe,
                         -dphi(self.rho2, zlo))
        p["b2"].value = slope
        p["b2c"].value = phi(self.rho2, zlo) + slope * zlo
        # position: the thrust's displacement over an interval is (1 - delta) mean(T/m) dt^2/2
        # with 0 <= delta <= b dt (1 + b dt) / (6 (1 - b dt)), b = |T| / (v_e m) the relative
        # mass flow (series of int (dt - s) / (1 - b s) ds); the relaxed problem allows any
        # displacement error within that ball
        bdt = np.minimum(self.rho2 * adt / mlo[:-1], 0.5)
        p["q"].value = bdt * (1.0 + bdt) / (6.0 * (1.0 - bdt)) * dt * dt / 2.0

    def expand_upper_at(self, z: np.ndarray) -> None:
        """Conservative problem: put the tangent of ``ρ2 e^{-z}`` at ``z`` (after a solve).

        Any tangent lies below the convex curve, so the problem stays conservative; at the
        previous solution's ``z`` it is exact there, and that solution stays feasible: the fuel
        of the re-solve is no higher (sequential convex refinement of the upper bound).
        """
        if self.kind != "upper":
            raise ValueError("only the conservative problem is re-expanded")
        e = self.rho2 * np.exp(-np.asarray(z, dtype=float))
        self.par["b2"].value, self.par["b2c"].value = e, e * (1.0 + z)

    def resolve(self, tight: bool = True) -> tuple[str, float]:
        """Solve again with the current parameters (after :meth:`expand_upper_at`)."""
        status = self._run(CLARABEL_TIGHT if tight else CLARABEL_DEFAULT)
        if status != cp.OPTIMAL:
            return status, math.nan
        return status, self.m0 - math.exp(float(self.var["z"].value[-1]))

    def solve_fixed_tf(self, tf: float, fuel_limit: bool = True, tight: bool = False
                       ) -> tuple[str, float]:
        """Solve for a fixed final time (``tight``: with :data:`CLARABEL_TIGHT`).

        A solve that ends neither optimal nor infeasible at Clarabel's default tolerances is
        repeated with the tight ones.

        Returns
        -------
        tuple
            (cvxpy status, value): the fuel [kg] (the slack sum for ``kind="elastic"``), NaN
            unless optimal.
        """
        self._set_time(tf, fuel_limit)
        status = self._run(CLARABEL_TIGHT if tight else CLARABEL_DEFAULT)
        if status not in (cp.OPTIMAL, cp.INFEASIBLE) and not tight:
            status = self._run(CLARABEL_TIGHT)
        if status == cp.OPTIMAL_INACCURATE:
            status = self._run(CLARABEL_RETRY)
        if status != cp.OPTIMAL:
            return status, math.nan
        if self.kind == "elastic":
            return status, float(self.cp_problem.value)
        return status, self.m0 - math.exp(float(self.var["z"].value[-1]))

    def _run(self, options: dict) -> str:
        try:
            with warnings.catch_warnings():  # "optimal_inaccurate" is handled by the caller
                warnings.simplefilter("ignore", UserWarning)
                self.cp_problem.solve(solver=cp.CLARABEL, **options)
        except cp.error.SolverError as exc:
            return f"solver_error: {exc}"
        return self.cp_problem.status

    def tf_bracket(self) -> tuple[float, float]:
        """[s] (shortest, longest) possible final time, see :func:`tuning.problem.tf_bounds`."""
        return tf_bounds(self.problem, self.par["v0"].value, self.m0)

    def trajectory(self, tf: float) -> dict[str, np.ndarray]:
        """Return the current values as arrays (after an optimal solve at ``tf``)."""
        v = self.var
        m = np.exp(v["z"].value)
        return {"t": np.linspace(0.0, tf, self.nodes + 1), "r_L_m": v["r"].value.T.copy(),
                "v_L_m_s": v["v"].value.T.copy(), "mass_kg": m,
                "thrust_L_N": (v["u"].value * m).T.copy()}


def solve_convex(problem: DescentProblem, nodes: int = 100, landing: ConvexLanding | None = None,
                 **options) -> ConvexSolution:
    """Convex bracket of the minimum-fuel landing with a search on the final time.

    Parameters
    ----------
    problem
        Vehicle and scenario.
    nodes
        Number of time intervals of the grid.
    landing
        A compiled conservative :class:`ConvexLanding` to reuse (its initial state is used for
        the relaxed problems too).
    **options
        Passed to :func:`tuning.tfsearch.search_tf` (``scan``, ``tf_rel_tol``).

    Returns
    -------
    ConvexSolution
        ``status`` ``"optimal"`` with ``lower_fuel_kg <= upper_fuel_kg``, or ``"infeasible"``
        with ``reason`` (no final time in :func:`tuning.problem.tf_bounds` is feasible).
    """
    from .tfsearch import ConvexBracket, search_tf

    if landing is None:
        bracket = ConvexBracket(problem, nodes)
    else:
        bracket = ConvexBracket(problem, landing.nodes, upper=landing)
        bracket.set_initial_state(landing.par["r0"].value, landing.par["v0"].value, landing.m0)
    return search_tf(bracket, **options)
