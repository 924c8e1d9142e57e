import pytest

from marsbrake.tuning.convex import solve_convex
from marsbrake.tuning.ipopt_3dof import solve_3dof
from marsbrake.tuning.problem import load_problem


@pytest.fixture(scope="session")
def solved():
    """(problem, convex, ipopt 3-DoF) per built-in scenario, solved once per session."""
    cache = {}

    def get(name, nodes=100):
        if (name, nodes) not in cache:
            pr = load_problem(name)
            conv = solve_convex(pr, nodes)
            ref = solve_3dof(pr, nodes, convex=conv)
            cache[name, nodes] = (pr, conv.at_final_time(ref.tf_s), ref)
        return cache[name, nodes]

    return get
