"""The package entry point for fuel-optimal references: ``marsbrake.optimal(problem)``.

:func:`optimal` solves the convex bracket (:mod:`tuning.convex`, :mod:`tuning.tfsearch`) and the
IPOPT reference on it, and returns the :class:`~tuning.ipopt_3dof.ReferenceSolution` with the
bracket in ``extra["bound"]``; it raises :class:`NoSolution` rather than return a landing that
is infeasible or that IPOPT did not converge to. The IPOPT transcription is built once per
(model, nodes, vehicle, scenario without its initial state) and kept: a new initial state is one
IPOPT run (:meth:`tuning.ipopt_3dof.Ipopt3Dof.solve`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .convex import solve_convex
from .ipopt_3dof import Ipopt3Dof, ReferenceSolution, analytic_guess, solve_3dof
from .problem import DescentProblem, load_problem

DEFAULT_NODES = {"3dof": 100, "6dof": 40}


class NoSolution(RuntimeError):
    """No reference: the problem is infeasible, or IPOPT did not converge.

    ``status`` is ``"infeasible"`` (with the ``reason``) or IPOPT's return status.
    """

    def __init__(self, status: str, reason: str):
        self.status, self.reason = status, reason
        super().__init__(f"{status}: {reason}")


def _structure(problem: DescentProblem) -> tuple:
    """Return the problem without its initial state: the key of a built transcription."""
    sc = dataclasses.replace(problem.scenario, r0_m=(0.0, 0.0, 1.0), v0_m_s=(0.0, 0.0, 0.0),
                             glide_slope_rad=0.0, speed_max_m_s=0.0, withdrawal_min_m=0.0)
    wdir = tuple(problem.withdrawal_direction) if problem.scenario.withdrawal_min_m > 0 else ()
    sc = (sc, problem.scenario.glide_slope_rad, problem.scenario.speed_max_m_s,
          problem.scenario.withdrawal_min_m, wdir)
    return problem.vehicle, sc


_BUILT: dict[tuple, Ipopt3Dof] = {}


def transcription(problem: DescentProblem, nodes: int) -> Ipopt3Dof:
    """Return the 3-DoF transcription of ``problem``'s structure on ``nodes`` (built once).

    Its scales are those of the first problem it was built for.
    """
    key = (_structure(problem), nodes)
    if key not in _BUILT:
        if len(_BUILT) >= 16:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = Ipopt3Dof(problem, nodes)
    return _BUILT[key]


def optimal(problem: DescentProblem | str | Path, *, model: str = "3dof",
            nodes: int | None = None, bracket: bool = True, reuse: bool = True
            ) -> ReferenceSolution:
    """Fuel-optimal reference landing with its certified convex bracket.

    Parameters
    ----------
    problem
        A :class:`~tuning.problem.DescentProblem`, or a built-in scenario name or TOML path (as
        :func:`tuning.problem.load_problem` takes).
    model
        ``"3dof"`` (point mass) or ``"6dof"`` (rigid body with the drives, from the 3-DoF).
    nodes
        Time intervals (default 100 for 3-DoF, 40 for 6-DoF).
    bracket
        Solve the convex bracket first (its conservative landing is the IPOPT guess). False
        (3-DoF only): IPOPT alone from the analytic guess on the built transcription, the cost
        of one solve (~0.05 s on ``paper-worst``: a grid of initial states), no ``bound``; a
        failure is then IPOPT's status, never "infeasible".
    reuse
        Solve on the transcription built for this problem's structure (:func:`transcription`,
        scaled for the first problem it was built for). False: build one for this problem
        alone, so that the result does not depend on what was solved before in the process
        (``marsbrake compare`` gives the same digits for any order and number of workers).

    Returns
    -------
    ReferenceSolution
        Converged; ``extra["bound"]`` holds ``lower_fuel_kg``, ``upper_fuel_kg`` (the convex
        bracket of the 3-DoF fuel) and ``tf_s``.

    Raises
    ------
    NoSolution
        Infeasible (with the reason) or not converged (with IPOPT's status).
    tomlio.ConfigError
        Bad scenario or vehicle file.
    """
    if not isinstance(problem, DescentProblem):
        problem = load_problem(problem)
    if model not in DEFAULT_NODES:
        raise ValueError(f"model: must be '3dof' or '6dof', got {model!r}")
    nodes = nodes or DEFAULT_NODES[model]
    if nodes < 2:
        raise ValueError(f"nodes: must be >= 2, got {nodes}")
    if not bracket and model == "3dof":
        nlp = transcription(problem, nodes) if reuse else Ipopt3Dof(problem, nodes)
        sc = problem.scenario
        ref = nlp.solve(analytic_guess(problem, nodes), r0_m=sc.r0_m, v0_m_s=sc.v0_m_s,
                        m0_kg=problem.m0_kg)
        if not ref.ok:
            raise NoSolution(ref.status, f"IPOPT did not converge ({ref.iterations} iterations)")
        return ref
    n3 = nodes if model == "3dof" else max(nodes, 100)
    conv = solve_convex(problem, n3)
    if not conv.ok:
        raise NoSolution(conv.status, conv.reason)
    if model == "3dof":
        ref = solve_3dof(problem, nodes, convex=conv,
                         nlp=transcription(problem, nodes) if reuse else None)
        conv = conv.at_final_time(ref.tf_s)
    else:
        from .ipopt_6dof import solve_6dof

        ref = solve_6dof(problem, nodes)
    if not ref.ok:
        raise NoSolution(ref.status, f"IPOPT did not converge ({ref.iterations} iterations, "
                         f"guess {ref.initial_guess})")
    ref.extra["bound"] = {"lower_fuel_kg": conv.lower_fuel_kg,
                          "upper_fuel_kg": conv.upper_fuel_kg, "tf_s": conv.tf_s}
    return ref
