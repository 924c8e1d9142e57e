"""IPOPT fuel-optimal reference on the 3-DoF point-mass model of :mod:`dynamics` (CasADi, MUMPS).

Transcription: multiple shooting on ``nodes`` intervals of equal length ``tf / nodes`` (free
final time), one RK4 step (:func:`dynamics.rk4_step_function`) per interval of
:func:`dynamics.point_mass_3dof` with the thrust magnitude Γ as a control
(:func:`point_mass_with_magnitude`), thrust held constant over each interval. Constraints:
``T_min² ≤ |T|² ≤ Γ²``, ``Γ ≤ T_max``; tilt of T from the vertical ``≤ max_tilt``; optional tilt
rate (angle between successive thrust directions ``≤ W_max dt``) and thrust-magnitude rate;
``h ≥ 0``, ``m ≥ m_dry``; optional glide-slope cone, speed limit and withdrawal (along the same
direction as :mod:`tuning.convex`); touchdown at ``h = 0`` within the touchdown velocity bounds.
Every constraint is smooth (:mod:`tuning.path_constraints`); variables are scaled by the physics
of the problem (:func:`tuning.problem.characteristic_scales`).

The initial guess is part of the solver: the conservative convex solution (default) or an
analytic constant-jerk profile (:func:`analytic_guess`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import casadi as ca
import numpy as np

from marsbrake.dynamics import point_mass_3dof, rk4_step_function

from .convex import ConvexSolution
from .path_constraints import add_pointing_constraint, add_translational_constraints
from .problem import DescentProblem, characteristic_scales, tf_bounds

STATE_NAMES_3DOF = ("x_L_m", "y_L_m", "z_L_m", "vx_L_m_s", "vy_L_m_s", "vz_L_m_s", "mass_kg")
CONTROL_NAMES_3DOF = ("Tx_L_N", "Ty_L_N", "Tz_L_N")

ZERO_THRUST_EPS = 1e-6
"""Smoothing of ``|T| <= Γ`` at zero thrust, ``sqrt(|T|² + ε²) - ε <= Γ`` (scaled by the hover
thrust): it admits ``|T| <= Γ sqrt(1 + 2ε/Γ)``, 1e-6 of the hover thrust at most near hover."""

IPOPT_OPTIONS = {
    "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
    "ipopt.linear_solver": "mumps", "ipopt.tol": 1e-8, "ipopt.max_iter": 1000,
    "error_on_fail": False,  # success is checked on stats() below, never assumed
}


@dataclass(frozen=True)
class ReferenceSolution:
    """A fuel-optimal reference, or the failure of one (then arrays are empty, fuel is NaN)."""

    status: str
    """``"optimal"`` when IPOPT converged, else IPOPT's return status (or ``"infeasible"``)."""
    model: str
    """``"3dof"`` or ``"6dof"``."""
    fuel_kg: float
    tf_s: float
    t: np.ndarray
    """[s] (N+1,) node times."""
    states: np.ndarray
    """(N+1, nx) state at the nodes (names in ``state_names``)."""
    controls: np.ndarray
    """(N, nu) control held over each interval (names in ``control_names``)."""
    solve_time_s: float
    """[s] IPOPT wall time (``stats()['t_wall_total']``)."""
    iterations: int
    ipopt_status: str
    initial_guess: str
    state_names: tuple[str, ...] = STATE_NAMES_3DOF
    control_names: tuple[str, ...] = CONTROL_NAMES_3DOF
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the solver converged."""
        return self.status == "optimal"

    @property
    def nodes(self) -> int:
        """Number of intervals."""
        return len(self.controls)

    def plot(self, ax=None):
        """Draw the trajectory (height against horizontal distance) on ``ax``.

        A new figure when ``ax`` is None; returns the axis (see
        :func:`tuning.plotting.plot_trajectory`).
        """
        from .plotting import plot_trajectory

        return plot_trajectory(self, ax)


def failed_reference(model: str, status: str, ipopt_status: str, solve_time_s: float,
                     iterations: int, guess: str) -> ReferenceSolution:
    """Return a :class:`ReferenceSolution` that carries no trajectory."""
    e = np.empty((0, 0))
    return ReferenceSolution(status, model, math.nan, math.nan, np.empty(0), e, e, solve_time_s,
                             iterations, ipopt_status, guess)


@dataclass(frozen=True)
class Guess:
    """An initial guess on the IPOPT grid: tf, (N+1, 7) states, (N, 3) thrust."""

    tf_s: float
    states: np.ndarray
    controls: np.ndarray
    source: str


def _clip_thrust(problem: DescentProblem, thrust: np.ndarray) -> np.ndarray:
    veh, sc = problem.vehicle, problem.scenario
    out = thrust.copy()
    for k, tk in enumerate(out):
        n = np.linalg.norm(tk)
        d = tk / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
        tilt = math.acos(min(max(d[2], -1.0), 1.0))
        if tilt > sc.max_tilt_rad:
            h = math.hypot(d[0], d[1])
            d = np.array([d[0] / h * math.sin(sc.max_tilt_rad), d[1] / h * math.sin(
                sc.max_tilt_rad), math.cos(sc.max_tilt_rad)])
        out[k] = d * min(max(n, veh.thrust_min_N), veh.thrust_max_N)
    return out


def analytic_guess(problem: DescentProblem, nodes: int) -> Guess:
    """Cubic (constant-jerk) profile from the initial to the touchdown state.

    ``tf`` from a constant vertical deceleration (``2 h0 / (|vz0| + |vzf|)``, within
    :func:`tuning.problem.tf_bounds`); position and velocity a cubic Hermite curve; thrust
    ``m (a - g)`` clipped to the bounds; mass integrated from it (Tsiolkovsky).
    """
    sc, veh = problem.scenario, problem.vehicle
    r0, v0 = np.asarray(sc.r0_m), np.asarray(sc.v0_m_s)
    vf = np.asarray(problem.vf_nominal_m_s)
    lo, hi = tf_bounds(problem)
    tf = min(max(2.0 * r0[2] / (abs(v0[2]) + abs(vf[2])), 1.2 * lo), 0.8 * hi)
    rf = np.append(np.asarray(sc.target_xy_m) if sc.pinpoint else r0[:2] + (v0[:2] + vf[:2]) / 2
                   * tf, 0.0)
    s = np.linspace(0.0, 1.0, nodes + 1)[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, \
        s**3 - s**2
    r = h00 * r0 + h10 * tf * v0 + h01 * rf + h11 * tf * vf
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    v = (d00 * r0 + d10 * tf * v0 + d01 * rf + d11 * tf * vf) / tf
    sm = (s[:-1] + s[1:]) / 2
    a = ((12 * sm - 6) * r0 + (6 * sm - 4) * tf * v0 + (6 - 12 * sm) * rf
         + (6 * sm - 2) * tf * vf) / tf**2
    m = np.empty(nodes + 1)
    m[0] = problem.m0_kg
    thrust = np.empty((nodes, 3))
    dt = tf / nodes
    for k in range(nodes):
        thrust[k] = _clip_thrust(problem, (m[k] * (a[k] - problem.gravity_L))[None])[0]
        m[k + 1] = max(m[k] - np.linalg.norm(thrust[k]) * problem.alpha_s_m * dt,
                       veh.dry_mass_kg)
    return Guess(tf, np.column_stack([r, v, m]), thrust, "analytic")


def convex_guess(problem: DescentProblem, conv: ConvexSolution, nodes: int) -> Guess:
    """Interpolate the convex solution on the IPOPT grid (thrust: interval means)."""
    s_c = conv.t / conv.tf_s
    s = np.linspace(0.0, 1.0, nodes + 1)
    states = np.column_stack(
        [np.interp(s, s_c, col) for col in np.column_stack([conv.r_L_m, conv.v_L_m_s,
                                                             conv.mass_kg]).T])
    sm = (s[:-1] + s[1:]) / 2
    thrust = np.column_stack([np.interp(sm, s_c, conv.thrust_L_N[:, i]) for i in range(3)])
    return Guess(conv.tf_s, states, _clip_thrust(problem, thrust), "convex")


def point_mass_with_magnitude(veh) -> ca.Function:
    """Build ``f(x[7], w[4]) -> xdot[7]``, the point mass with a thrust-magnitude control.

    :func:`dynamics.point_mass_3dof` with the mass flow of the thrust-magnitude variable
    ``Γ = w[3]`` (``dm/dt = -Γ / v_e``) in place of ``-|T| / v_e``.

    ``|T|`` is not differentiable at zero thrust (a throttle-to-zero engine); with ``|T|² <= Γ²``
    the fuel-optimal ``Γ`` equals ``|T|`` and every expression stays smooth.
    """
    shim = SimpleNamespace(mars=SimpleNamespace(gravity_m_s2=veh.gravity_m_s2),
                           exhaust_velocity_m_s=veh.exhaust_velocity_m_s)
    f = point_mass_3dof(shim)
    x, w = ca.SX.sym("x", 7), ca.SX.sym("u", 4)
    xd = f(x, w[0:3])
    return ca.Function("point_mass_3dof_gamma", [x, w],
                       [ca.vertcat(xd[0:6], -w[3] / veh.exhaust_velocity_m_s)], ["x", "u"],
                       ["xdot"])


class Ipopt3Dof:
    """The 3-DoF NLP on ``nodes`` intervals, built once (``casadi.nlpsol``), solved per state.

    Controls per interval: the thrust vector and its magnitude Γ
    (:func:`point_mass_with_magnitude`);
    ``T_min² <= |T|² <= Γ²``, ``Γ <= T_max``. Scaled by the physics of the problem
    (:func:`tuning.problem.characteristic_scales`: distance, free-fall speed and time, hover
    thrust), IPOPT's gradient-based scaling doing the rest. The initial state enters through the
    variable bounds and the parameter ``p = (r0, v0, m0)``, so that :meth:`solve` from another
    initial state costs one IPOPT run, no rebuild.
    """

    def __init__(self, problem: DescentProblem, nodes: int = 100):
        self.problem, self.nodes = problem, nodes
        veh, sc = problem.vehicle, problem.scenario
        n = nodes
        step = rk4_step_function(point_mass_with_magnitude(veh), 1)
        sk = characteristic_scales(problem)
        L, V = sk["length_m"], sk["speed_m_s"]
        self.scales = sk
        self.xs = np.array([L, L, L, V, V, V, sk["mass_kg"]])
        self.us, self.ts = sk["thrust_N"], sk["time_s"]
        nX = 7 * (n + 1)
        self._nX = nX
        w = ca.SX.sym("w", 1 + nX + 4 * n)
        par = ca.SX.sym("p", 7)
        tf = w[0] * self.ts
        X = ca.reshape(w[1:1 + nX], 7, n + 1) * ca.repmat(ca.DM(self.xs), 1, n + 1)
        W = ca.reshape(w[1 + nX:], 4, n) * self.us
        U, G = W[0:3, :], W[3, :]
        dt = tf / n
        g, lbg, ubg = [], [], []

        def add(expr, lb, ub):
            g.append(expr)
            lbg.extend([lb] * expr.numel())
            ubg.extend([ub] * expr.numel())

        for k in range(n):
            add((step(X[:, k], W[:, k], dt) - X[:, k + 1]) / self.xs, 0.0, 0.0)
            uk, gk = U[:, k] / self.us, G[k] / self.us
            n2 = ca.sumsqr(uk)
            if veh.thrust_min_N > 0:
                add(n2 - gk**2, -ca.inf, 0.0)
                add(n2, (veh.thrust_min_N / self.us) ** 2, ca.inf)
            else:  # |T|² <= Γ² is degenerate at T = Γ = 0 (zero gradient): its smooth twin
                add(ca.sqrt(n2 + ZERO_THRUST_EPS**2) - ZERO_THRUST_EPS - gk, -ca.inf, 0.0)
            add_pointing_constraint(add, uk, gk, sc.max_tilt_rad)
        if sc.tilt_rate_max_rad_s > 0:
            for k in range(n - 1):
                dot = ca.dot(U[:, k], U[:, k + 1]) / self.us**2
                add(dot - ca.cos(sc.tilt_rate_max_rad_s * dt) * G[k] * G[k + 1] / self.us**2,
                    0.0, ca.inf)
        if sc.thrust_rate_max_N_s > 0:
            for k in range(n - 1):
                add(G[k + 1] - G[k] - sc.thrust_rate_max_N_s * dt, -ca.inf, 0.0)
                add(G[k + 1] - G[k] + sc.thrust_rate_max_N_s * dt, 0.0, ca.inf)
        add_translational_constraints(add, problem, X, n, L, r0=par[0:3])
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        nlp = {"x": w, "p": par, "f": -X[6, n] / sk["mass_kg"], "g": ca.vertcat(*g)}
        self.solver = ca.nlpsol("ipopt_3dof", "ipopt", nlp, IPOPT_OPTIONS)
        self.bounds = self.bounds_for(sc.r0_m, sc.v0_m_s, problem.m0_kg)

    def bounds_for(self, r0_m, v0_m_s, m0_kg: float) -> dict[str, np.ndarray]:
        """Variable and constraint bounds and parameter of an initial state."""
        problem, n = self.problem, self.nodes
        veh, sc = problem.vehicle, problem.scenario
        lo, hi = tf_bounds(problem, v0_m_s, m0_kg)
        nw = 1 + 7 * (n + 1) + 4 * n
        lbx, ubx = np.full(nw, -np.inf), np.full(nw, np.inf)
        lbx[0], ubx[0] = lo / self.ts, hi / self.ts
        xl = np.tile([-np.inf, -np.inf, 0.0, -np.inf, -np.inf, -np.inf, veh.dry_mass_kg],
                     (n + 1, 1))
        xu = np.tile([np.inf, np.inf, np.inf, np.inf, np.inf, np.inf, m0_kg], (n + 1, 1))
        xl[0] = xu[0] = np.concatenate([r0_m, v0_m_s, [m0_kg]])
        vh_max, vz_min, vz_max = problem.vf_bounds_m_s
        xl[n, 2] = xu[n, 2] = 0.0
        xl[n, 5], xu[n, 5] = vz_min, vz_max
        if vh_max == 0:
            xl[n, 3:5] = xu[n, 3:5] = 0.0
        if sc.pinpoint:
            xl[n, 0:2] = xu[n, 0:2] = np.asarray(sc.target_xy_m)
        lbx[1:1 + 7 * (n + 1)] = (xl / self.xs).ravel()
        ubx[1:1 + 7 * (n + 1)] = (xu / self.xs).ravel()
        umax = veh.thrust_max_N / self.us
        wl = np.tile([-umax, -umax, -umax, veh.thrust_min_N / self.us], n)
        wu = np.tile([umax, umax, umax, umax], n)
        lbx[1 + 7 * (n + 1):], ubx[1 + 7 * (n + 1):] = wl, wu
        par = np.concatenate([r0_m, v0_m_s, [m0_kg]]).astype(float)
        return {"lbx": lbx, "ubx": ubx, "lbg": self._lbg, "ubg": self._ubg, "p": par}

    def pack(self, guess: Guess) -> np.ndarray:
        """Decision vector of a guess."""
        return np.concatenate([[guess.tf_s / self.ts], (guess.states / self.xs).ravel(),
                               (self._with_magnitude(guess.controls) / self.us).ravel()])

    def _with_magnitude(self, thrust: np.ndarray) -> np.ndarray:
        veh = self.problem.vehicle
        mag = np.clip(np.linalg.norm(thrust, axis=1), veh.thrust_min_N, veh.thrust_max_N)
        return np.column_stack([thrust, mag])

    def solve(self, guess: Guess, r0_m=None, v0_m_s=None, m0_kg: float | None = None
              ) -> ReferenceSolution:
        """Run IPOPT from ``guess``; a non-converged run returns IPOPT's status, no trajectory.

        ``r0_m``, ``v0_m_s``, ``m0_kg`` give another initial state than the problem's (the
        guess should start there); the transcription is not rebuilt.
        """
        n, sc = self.nodes, self.problem.scenario
        if r0_m is None and v0_m_s is None and m0_kg is None:
            bounds = self.bounds
        else:
            bounds = self.bounds_for(sc.r0_m if r0_m is None else r0_m,
                                     sc.v0_m_s if v0_m_s is None else v0_m_s,
                                     self.problem.m0_kg if m0_kg is None else m0_kg)
        t0 = time.perf_counter()
        sol = self.solver(x0=self.pack(guess), **bounds)
        wall = time.perf_counter() - t0
        st = self.solver.stats()
        iters = int(st.get("iter_count", -1))
        status = st.get("return_status", "unknown")
        solve_time = float(st.get("t_wall_total", wall))
        if not st["success"]:
            return failed_reference("3dof", status, status, solve_time, iters, guess.source)
        w = np.asarray(sol["x"]).ravel()
        tf = float(w[0] * self.ts)
        X = w[1:1 + 7 * (n + 1)].reshape(n + 1, 7) * self.xs
        Wv = w[1 + 7 * (n + 1):].reshape(n, 4) * self.us
        U = Wv[:, 0:3]
        return ReferenceSolution("optimal", "3dof", float(X[0, 6] - X[-1, 6]), tf,
                                 np.linspace(0.0, tf, n + 1), X, U, solve_time, iters, status,
                                 guess.source, extra={"thrust_magnitude_N": Wv[:, 3].copy()})


def solve_3dof(problem: DescentProblem, nodes: int = 100, guess: str = "convex",
               convex: ConvexSolution | None = None, nlp: Ipopt3Dof | None = None
               ) -> ReferenceSolution:
    """Fuel-optimal 3-DoF reference.

    Parameters
    ----------
    problem
        Vehicle and scenario.
    nodes
        Number of multiple-shooting intervals.
    guess
        ``"convex"`` (start from the convex solution, solved here unless ``convex`` is given) or
        ``"analytic"`` (:func:`analytic_guess`).
    convex
        A convex solution to start from.
    nlp
        A built transcription of ``problem`` on ``nodes`` to reuse.

    Returns
    -------
    ReferenceSolution
        ``status == "optimal"`` only if IPOPT converged; ``"infeasible"`` if the convex bound
        proved the problem infeasible (IPOPT is then not run). When IPOPT does not converge
        from the convex guess it is run once more from the analytic one (``initial_guess``
        says so); the status is IPOPT's own when neither converges.
    """
    if guess == "convex":
        if convex is None:
            from .convex import solve_convex

            convex = solve_convex(problem, nodes)
        if not convex.ok:
            return failed_reference("3dof", convex.status, "not run", 0.0, 0, "convex")
        g = convex_guess(problem, convex, nodes)
    elif guess == "analytic":
        g = analytic_guess(problem, nodes)
    else:
        raise ValueError(f"guess: must be 'convex' or 'analytic', got {guess!r}")
    nlp = nlp or Ipopt3Dof(problem, nodes)
    sc = problem.scenario
    start = {"r0_m": sc.r0_m, "v0_m_s": sc.v0_m_s, "m0_kg": problem.m0_kg}  # nlp may be shared
    ref = nlp.solve(g, **start)
    if ref.ok or guess != "convex":
        return ref
    retry = nlp.solve(analytic_guess(problem, nodes), **start)
    return replace(retry, initial_guess=f"analytic (from the convex guess: {ref.ipopt_status} "
                   f"after {ref.iterations} iterations)",
                   iterations=retry.iterations + ref.iterations,
                   solve_time_s=retry.solve_time_s + ref.solve_time_s)
