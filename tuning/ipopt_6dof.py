"""IPOPT fuel-optimal reference on the 6-DoF rigid-body model of :mod:`dynamics`.

Transcription: multiple shooting on ``nodes`` intervals (free final time), ``substeps`` RK4 steps
(:func:`dynamics.rk4_step_function`) per interval of :func:`drives_as_states`, the equations of
:func:`dynamics.rigid_body_6dof` with the nominal dispersion parameters in the scenario's world
(:func:`sim.world.world_parameters`: the lander's drag and wind when its ``[world]`` switches them
on), in which the TCD, TCC1 and TCC2 shaft angles are integrators of their rates. Controls,
held over each interval: the three drive rates within the drives' true rate limit
(``drive_rate_max_rad_s``, 60 deg/s) and the eight LTE levels within [0, 1]; the engine is on.

The drive lag is not a constraint of the optimiser: the plant's drive, ``dDel/dt =
clip((cmd - Del) / tau, -rate_max, rate_max)``, follows any rate within the limit exactly when
it is commanded ``cmd = Del + tau dDel/dt`` (continuously); :func:`tuning.resimulate.resimulate`
replays the solution through :class:`dynamics.Plant` with the commands that give, step by step,
the optimiser's angles (:func:`tuning.resimulate.drive_command`). The thrust keeps its
first-order lag (``thrust_lag_s``) behind the TCD characteristic, a state of the model.

Initial state: the scenario's position, velocity and the wet mass; upright (``Q_LB_UPRIGHT``),
at rest; TCC at zero; TCD free within its range with the thrust at its characteristic (the engine
runs at separation, paper sec. 3.2). Path: tilt <= ``max_tilt``, ``h >= 0``, ``m >= m_dry``,
optional glide slope, speed and withdrawal as in 3-DoF; touchdown as in 3-DoF plus the tilt
<= ``touchdown_tilt_max``. Every constraint of the 3-DoF problem holds, so its fuel is >= the
3-DoF optimum; the difference is what the drives' rate limit (a thrust rate of
``rate_max * tcd_slope``, 6 kN/s on the reference lander), the thrust lag and the attitude
dynamics cost. The initial guess is the 3-DoF solution (thrust direction -> attitude, thrust ->
TCD angle).
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from marsbrake.dynamics import (
    Q_LB_UPRIGHT,
    layout,
    rigid_body_6dof,
    rk4_step_function,
    tilted_attitude,
)
from marsbrake.dynamics.frames import quat_multiply
from marsbrake.sim.world import World, world_parameters
from marsbrake.tomlio import ConfigError

from .ipopt_3dof import IPOPT_OPTIONS, ReferenceSolution, failed_reference, solve_3dof
from .path_constraints import add_translational_constraints
from .problem import DescentProblem, characteristic_scales, tf_bounds

CONTROL_NAMES_6DOF = ("tcd_rate_rad_s", "tcc1_rate_rad_s", "tcc2_rate_rad_s",
                      *(f"lte{j + 1}" for j in range(8)))
DRIVES = slice(layout.TCD, layout.TCD + 3)


def reference_world(world: World) -> World:
    """Return the world of the optimal reference: the scenario's without the air.

    The optimum is certified by the convex 3-DoF bracket (:mod:`tuning.convex`), a vacuum
    problem; the lander's drag would make the 6-DoF optimum no longer its relaxation's upper
    side. Its size: on paper-worst's separation state the 6-DoF optimum with the drag and the
    wind was 48.769 kg, the vacuum 3-DoF one 48.781 kg (0.02 %, inside the drives' own gap), so
    leaving the air out of the yardstick costs the heuristic's ratio about that much.
    """
    return dataclasses.replace(world, aerodynamics=False, wind=False, gusts=False)



N_LANDER = layout.THRUST + 1
"""[-] the lander's states (the first of the layout; the canopy's follow them)."""


def drives_as_states(vehicle, p_fixed: np.ndarray | None = None) -> ca.Function:
    """Build ``f(x[18], v[11], p[NP]) -> xdot[18]``: the rigid body with the drive rates as inputs.

    ``v = (dDel_tcd, dDel_tcc1, dDel_tcc2, lte1..8)``; the drive-angle derivatives of
    :func:`dynamics.rigid_body_6dof` are replaced by the given rates (the engine on), every other
    equation is the model's. With ``p_fixed`` (an (NP,) vector) the model is built on those
    numbers (the ``p`` input is then ignored): constant folding shrinks the NLP's derivatives.
    """
    f = rigid_body_6dof(vehicle)
    x, v, p = ca.SX.sym("x", N_LANDER), ca.SX.sym("u", 11), ca.SX.sym("p", layout.NP)
    # a free flight after separation: no riser (its canopy states do not act on the lander and
    # are left out), no ground contact (numeric zeros, so the load terms fold away)
    x_full = ca.vertcat(x, ca.DM.zeros(layout.NX - N_LANDER))
    u = ca.vertcat(x[layout.TCD], x[layout.TCC1], x[layout.TCC2], 1.0, v[3:11],
                   ca.DM.zeros(layout.NU - 12))
    if p_fixed is None:
        p_model = ca.vertcat(p[:layout.GROUND_CONTACT], 0.0, p[layout.GROUND_CONTACT + 1:])
    else:
        p_model = np.array(p_fixed, dtype=float)
        p_model[layout.GROUND_CONTACT] = 0.0
        p_model = ca.DM(p_model)
    xd = f(x_full, u, p_model)[0]
    out = ca.vertcat(xd[0:layout.TCD], v[0:3], xd[layout.THRUST])
    return ca.Function("rigid_body_drive_rates", [x, v, p], [out], ["x", "u", "p"], ["xdot"])


def full_input(controls: np.ndarray, states: np.ndarray | None = None) -> np.ndarray:
    """(N, 12) plant inputs of (N, 11) optimiser controls, the engine on.

    The drive commands are the angles at the start of each interval plus ``lag * rate`` (the
    continuous command law; :func:`tuning.resimulate.resimulate` refines it per plant step).
    """
    u = np.zeros((len(controls), layout.NU))
    u[:, layout.LTE] = controls[:, 3:11]
    u[:, layout.ENGINE_ON] = 1.0
    if states is not None:
        u[:, 0:3] = states[:-1, DRIVES] + 0.05 * controls[:, 0:3]
    return u


class Ipopt6Dof:
    """The 6-DoF NLP on ``nodes`` intervals, built once, solved per guess.

    ``expand`` (SX expansion of the whole NLP) and ``jit`` (C code of the NLP functions, gcc
    -O1) trade build time for solve time: on ``paper-worst`` (40 nodes, 4 substeps, shared
    2-core machine) the default builds in 0.4 s and solves in 1.3-2.6 s, most of it in the
    exact Hessian; ``jit=True`` builds in 237 s and solves in 1.1-1.3 s; ``expand=True`` builds
    in 14 s and solves no faster.
    """

    def __init__(self, problem: DescentProblem, nodes: int = 40, substeps: int = 4,
                 expand: bool = False, jit: bool = False):
        vp = problem.vehicle.params
        if vp is None:
            raise ConfigError("vehicle", "the 6-DoF model needs a marsbrake rigid-body vehicle "
                              "file ([mass], [engine], [lte], [mars] tables)")
        self.problem, self.nodes, self.substeps = problem, nodes, substeps
        sc, eng = problem.scenario, vp.engine
        n, nx, nu = nodes, N_LANDER, 11
        p_world = world_parameters(layout.NOMINAL_P.copy(), reference_world(sc.world),
                                   sc.v0_m_s[:2])
        step = rk4_step_function(drives_as_states(vp, p_world), substeps)
        lo, hi = tf_bounds(problem)
        sk = characteristic_scales(problem)
        L, V = sk["length_m"], sk["speed_m_s"]
        xs = np.ones(nx)
        xs[layout.R_L], xs[layout.V_L], xs[layout.W_B] = L, V, 0.5
        xs[layout.MASS], xs[layout.TCD] = problem.m0_kg, eng.tcd_angle_max_rad
        xs[layout.TCC1] = xs[layout.TCC2] = eng.tcc_angle_max_rad
        xs[layout.THRUST] = eng.thrust_max_N
        rate = eng.drive_rate_max_rad_s
        us = np.array([rate] * 3 + [1.0] * 8)
        self.xs, self.us, self.ts = xs, us, sk["time_s"]
        nX = nx * (n + 1)
        w = ca.MX.sym("w", 1 + nX + nu * n)
        tf = w[0] * self.ts
        X = ca.reshape(w[1:1 + nX], nx, n + 1) * ca.repmat(ca.DM(xs), 1, n + 1)
        U = ca.reshape(w[1 + nX:], nu, n) * ca.repmat(ca.DM(us), 1, n)
        dt = tf / n
        p = ca.DM(p_world)
        g, lbg, ubg = [], [], []

        def add(expr, lb, ub):
            g.append(expr)
            lbg.extend([lb] * expr.numel())
            ubg.extend([ub] * expr.numel())

        Xn = step.map(n)(X[:, :n], U, ca.repmat(p, 1, n), ca.repmat(dt, 1, n))
        add(ca.vec((Xn - X[:, 1:]) / ca.repmat(ca.DM(xs), 1, n)), 0.0, 0.0)
        reg = ca.sumsqr(X[layout.W_B, :n]) * dt + 1e-2 * ca.sumsqr(U[0:3, :] / rate) * dt
        if sc.max_tilt_rad < math.pi:
            q = X[layout.Q_LB, 1:]
            add(ca.vec(2 * (q[1, :] * q[3, :] - q[0, :] * q[2, :])
                       - math.cos(sc.max_tilt_rad) * ca.sum1(q * q)), 0.0, ca.inf)
        qf = X[layout.Q_LB, n]
        add(2 * (qf[1] * qf[3] - qf[0] * qf[2]) - math.cos(sc.touchdown_tilt_max_rad)
            * ca.sumsqr(qf), 0.0, ca.inf)
        char0 = eng.thrust_min_N + eng.tcd_slope_N_per_rad * (X[layout.TCD, 0]
                                                               - eng.tcd_angle_min_rad)
        add((X[layout.THRUST, 0] - char0) / eng.thrust_max_N, 0.0, 0.0)
        add_translational_constraints(add, problem, X, n, L)
        vh_max, vz_min, vz_max = problem.vf_bounds_m_s
        xl = np.tile(np.full(nx, -np.inf), (n + 1, 1))
        xu = np.tile(np.full(nx, np.inf), (n + 1, 1))
        xl[:, 2], xl[:, layout.MASS] = 0.0, vp.mass.dry_mass_kg
        xu[:, layout.MASS] = problem.m0_kg
        xl[:, layout.TCD], xu[:, layout.TCD] = eng.tcd_angle_min_rad, eng.tcd_angle_max_rad
        for i in (layout.TCC1, layout.TCC2):
            xl[:, i], xu[:, i] = -eng.tcc_angle_max_rad, eng.tcc_angle_max_rad
        xl[:, layout.THRUST], xu[:, layout.THRUST] = 0.0, 1.2 * eng.thrust_max_N
        x0 = np.zeros(nx)
        x0[layout.R_L], x0[layout.V_L] = sc.r0_m, sc.v0_m_s
        x0[layout.Q_LB], x0[layout.MASS] = Q_LB_UPRIGHT, problem.m0_kg
        fixed0 = [*range(0, 14), layout.TCC1, layout.TCC2]
        xl[0, fixed0] = xu[0, fixed0] = x0[fixed0]
        xl[n, 2] = xu[n, 2] = 0.0
        xl[n, 5], xu[n, 5] = vz_min, vz_max
        if vh_max == 0:
            xl[n, 3:5] = xu[n, 3:5] = 0.0
        if sc.pinpoint:
            xl[n, 0:2] = xu[n, 0:2] = sc.target_xy_m
        ul = np.array([-rate] * 3 + [0.0] * 8)
        uu = np.array([rate] * 3 + [1.0] * 8)
        lbx = np.concatenate([[lo / self.ts], (xl / xs).ravel(), np.tile(ul / us, n)])
        ubx = np.concatenate([[hi / self.ts], (xu / xs).ravel(), np.tile(uu / us, n)])
        self.bounds = {"lbx": lbx, "ubx": ubx, "lbg": np.array(lbg), "ubg": np.array(ubg)}
        f = -X[layout.MASS, n] / problem.m0_kg + 1e-5 * reg
        nlp = {"x": w, "f": f, "g": ca.vertcat(*g)}
        opts = {**IPOPT_OPTIONS, "expand": expand}
        if jit:
            opts.update(jit=True, compiler="shell", jit_cleanup=True,
                        jit_options={"flags": ["-O1"], "verbose": False})
        self.solver = ca.nlpsol("ipopt_6dof", "ipopt", nlp, opts)

    def guess_from_3dof(self, ref: ReferenceSolution) -> np.ndarray:
        """Return the decision vector built from a 3-DoF solution on the same grid.

        Thrust direction -> attitude, thrust magnitude -> TCD angle and thrust state, body rates
        by differences of the attitudes.
        """
        n, vp = self.nodes, self.problem.vehicle.params
        eng = vp.engine
        t_nodes = np.linspace(0.0, 1.0, n + 1)
        t_ref = ref.t / ref.tf_s
        states = np.column_stack([np.interp(t_nodes, t_ref, c) for c in ref.states.T])
        tm = (t_ref[:-1] + t_ref[1:]) / 2
        thrust = np.column_stack([np.interp(t_nodes, tm, ref.controls[:, i]) for i in range(3)])
        X = np.zeros((n + 1, N_LANDER))
        X[:, 0:6], X[:, layout.MASS] = states[:, 0:6], states[:, 6]
        for k in range(n + 1):
            T = thrust[k]
            tilt = math.acos(min(T[2] / np.linalg.norm(T), 1.0))
            X[k, layout.Q_LB] = tilted_attitude(tilt, math.atan2(T[1], T[0])) if k else \
                Q_LB_UPRIGHT
            X[k, layout.TCD] = eng.tcd_angle_for_thrust(float(np.linalg.norm(T)))
            X[k, layout.THRUST] = eng.thrust_min_N + eng.tcd_slope_N_per_rad * (
                X[k, layout.TCD] - eng.tcd_angle_min_rad)
        dt = ref.tf_s / n
        for k in range(n):
            q, qn = X[k, layout.Q_LB], X[k + 1, layout.Q_LB]
            qc = np.array([q[0], -q[1], -q[2], -q[3]])
            dq = np.array(quat_multiply(qc, qn))
            X[k, layout.W_B] = 2.0 * dq[1:] * np.sign(dq[0]) / dt
        rate = eng.drive_rate_max_rad_s
        U = np.zeros((n, 11))
        for k in range(n):  # TCD rates within the limit, the angles integrated from them
            U[k, 0] = np.clip((X[k + 1, layout.TCD] - X[k, layout.TCD]) / dt, -rate, rate)
            X[k + 1, layout.TCD] = X[k, layout.TCD] + U[k, 0] * dt
        return np.concatenate([[ref.tf_s / self.ts], (X / self.xs).ravel(),
                               (U / self.us).ravel()])

    def solve(self, w0: np.ndarray, guess: str = "3dof") -> ReferenceSolution:
        """Run IPOPT from the decision vector ``w0``; failure returns IPOPT's status."""
        n, nx = self.nodes, N_LANDER
        t0 = time.perf_counter()
        sol = self.solver(x0=w0, **self.bounds)
        wall = time.perf_counter() - t0
        st = self.solver.stats()
        iters, status = int(st.get("iter_count", -1)), st.get("return_status", "unknown")
        solve_time = float(st.get("t_wall_total", wall))
        if not st["success"]:
            return failed_reference("6dof", status, status, solve_time, iters, guess)
        w = np.asarray(sol["x"]).ravel()
        tf = float(w[0] * self.ts)
        X = np.zeros((n + 1, layout.NX))  # the canopy entries stay zero: it has gone
        X[:, :nx] = w[1:1 + nx * (n + 1)].reshape(n + 1, nx) * self.xs
        U = w[1 + nx * (n + 1):].reshape(n, -1) * self.us
        return ReferenceSolution(
            "optimal", "6dof", float(self.problem.m0_kg - X[-1, layout.MASS]), tf,
            np.linspace(0.0, tf, n + 1), X, U, solve_time, iters, status, guess,
            state_names=layout.STATE_NAMES, control_names=CONTROL_NAMES_6DOF,
            extra={"substeps": self.substeps},
        )


def solve_6dof(problem: DescentProblem, nodes: int = 40, substeps: int = 4,
               reference_3dof: ReferenceSolution | None = None) -> ReferenceSolution:
    """Fuel-optimal 6-DoF reference, started from the 3-DoF solution on the same grid.

    Parameters
    ----------
    problem
        Vehicle (a marsbrake rigid-body vehicle) and scenario.
    nodes
        Number of multiple-shooting intervals.
    substeps
        RK4 steps per interval (the thrust lag is 0.1 s: keep ``tf / nodes / substeps`` below
        about 0.2 s for RK4 stability).
    reference_3dof
        The 3-DoF solution to start from (solved here when None).

    Returns
    -------
    ReferenceSolution
        With ``extra["reference_3dof"]`` the 3-DoF solution used as the guess.
    """
    ref = reference_3dof or solve_3dof(problem, nodes)
    if not ref.ok:
        return ref
    nlp = Ipopt6Dof(problem, nodes, substeps)
    out = nlp.solve(nlp.guess_from_3dof(ref))
    if out.ok:
        out.extra["reference_3dof"] = ref
    return out
