"""Optimisation: fuel-optimal reference trajectories and their certified convex bracket.

* :mod:`tuning.reference` - the entry point, ``optimal(problem)`` (``marsbrake.optimal``);
* :mod:`tuning.problem` - generic powered-descent vehicle and scenario (TOML), the problem;
* :mod:`tuning.convex` - lossless convexification (cvxpy + Clarabel): the relaxed (lower bound)
  and conservative (upper bound) programs;
* :mod:`tuning.tfsearch` - the search on the final time (feasible window, then fuel);
* :mod:`tuning.ipopt_3dof`, :mod:`tuning.ipopt_6dof` - IPOPT references on the models of
  :mod:`dynamics`;
* :mod:`tuning.resimulate` - open-loop replay through the numeric models;
* :mod:`tuning.search_space`, :mod:`tuning.objective`, :mod:`tuning.optimizers`,
  :mod:`tuning.race`, :mod:`tuning.export` - the gain search (bounds from the GainSet fields, a
  campaign objective on common random numbers with failure as a constraint, CMA-ES /
  differential evolution / polish, the race of the best feasible candidates on fresh cases,
  export);
* :mod:`tuning.verification` - verification against the requirements file, on the holdout;
* :mod:`tuning.plotting` - figures.
"""

from .convex import ConvexLanding, ConvexSolution, solve_convex
from .export import export
from .ipopt_3dof import Ipopt3Dof, ReferenceSolution, analytic_guess, convex_guess, solve_3dof
from .ipopt_6dof import Ipopt6Dof, solve_6dof
from .objective import CampaignObjective, Evaluation
from .optimizers import SearchResult, SearchSettings, run_search
from .problem import (
    V_CPC_DEFAULT_M_S,
    DescentProblem,
    DescentVehicle,
    Scenario,
    load_problem,
    make_problem,
)
from .reference import NoSolution, optimal
from .resimulate import ResimulationReport, resimulate
from .search_space import SearchSpace, search_space
from .tfsearch import ConvexBracket, search_tf
from .verification import Verification, verify

__all__ = [
    "CampaignObjective", "Evaluation", "SearchResult", "SearchSettings", "SearchSpace",
    "Verification", "export", "run_search", "search_space", "verify",
    "V_CPC_DEFAULT_M_S", "ConvexBracket", "ConvexLanding", "ConvexSolution", "DescentProblem",
    "DescentVehicle", "Ipopt3Dof", "Ipopt6Dof", "NoSolution", "ReferenceSolution",
    "ResimulationReport", "Scenario", "analytic_guess", "convex_guess", "load_problem",
    "make_problem", "optimal", "resimulate", "search_tf", "solve_3dof", "solve_6dof",
    "solve_convex",
]
