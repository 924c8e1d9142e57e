"""The case library: every well-posed case converges, inside its certified bracket, to its fuel.

The cases, their expected fuel, tolerance and source are in ``case_library.py``; the figures
below are the checks' own.
"""

import math

import numpy as np
import pytest
from case_library import MEDITCH, bang_bang_1d, case_library, meditch_closed_form, thrust_arc
from scipy.integrate import solve_ivp

from marsbrake.tuning.convex import solve_convex
from marsbrake.tuning.ipopt_3dof import Ipopt3Dof, analytic_guess, solve_3dof

EXPECTED = {
    # "every case converges in well under 100 iterations at 100 and 200 nodes"
    "max_iterations": 100,
    # Meditch (1964) normalised landing, published final mass m_f = 0.3953 with T in [0, T_max]:
    # the closed form (free fall, then full thrust) gives m_f = 0.395354 (the published figure to
    # its four digits, truncated)
    "meditch_mf": (0.3953, 1e-4),
    # the 0.60469 is the fuel with T_min = 1 % of T_max: the closed form with a 1 %-thrust
    # arc before the full-thrust arc gives 0.604686 (0.007 % above the T_min = 0 fuel 0.604646)
    "meditch_1pc_fuel": (0.60469, 5e-6),
    # the same landing in physical units, 604.7 kg, tf 34.7 s
    "physical_fuel_kg": (604.7, 0.05), "physical_tf_s": (34.7, 0.05),
    # independent check of the closed form: solve_ivp of its two arcs lands at h = 0, v = 0
    "closed_form_landing_m": 1e-6,
    # re-solve from another state without a rebuild: same fuel as a fresh build
    "resolve_fuel_rel": 1e-6,
}

CASES = {c.name: c for c in case_library()}
FEASIBLE = [n for n, c in CASES.items() if c.fuel_kg is not None]
INFEASIBLE = [n for n, c in CASES.items() if c.fuel_kg is None]


@pytest.fixture(scope="module")
def solved100():
    cache = {}

    def get(name):
        if name not in cache:
            pr = CASES[name].problem
            conv = solve_convex(pr, 100)
            ref = solve_3dof(pr, 100, convex=conv)
            cache[name] = (conv.at_final_time(ref.tf_s), ref)
        return cache[name]

    return get


@pytest.mark.parametrize("name", FEASIBLE)
def test_case_converges_within_bracket(solved100, name):
    case = CASES[name]
    conv, ref = solved100(name)
    assert conv.ok, conv.reason
    assert ref.ok, (ref.status, ref.initial_guess)
    assert ref.iterations < EXPECTED["max_iterations"], ref.initial_guess
    assert conv.lower_fuel_kg <= ref.fuel_kg <= conv.upper_fuel_kg
    assert abs(ref.fuel_kg - case.fuel_kg) <= case.tol_kg, (ref.fuel_kg, case.source)
    if case.tf_s is not None:
        assert abs(ref.tf_s - case.tf_s) <= max(0.01 * case.tf_s, 0.05)


@pytest.mark.parametrize("name", INFEASIBLE)
def test_infeasible_case_says_why(name):
    sol = solve_convex(CASES[name].problem, 60)
    assert sol.status == "infeasible"
    assert CASES[name].reason in sol.reason
    assert math.isnan(sol.fuel_kg)


@pytest.mark.parametrize("name", ["mars-pinpoint", "lunar-pinpoint", "meditch-tmin0",
                                  "meditch-physical"])
def test_200_nodes_converge_from_the_analytic_guess(name):
    """The issue's failures: glide slope at 150-200 nodes, normalised units, the narrow window."""
    pr = CASES[name].problem
    ref = solve_3dof(pr, 200, guess="analytic")
    assert ref.ok, ref.status
    assert ref.iterations < EXPECTED["max_iterations"]
    assert abs(ref.fuel_kg - CASES[name].fuel_kg) <= CASES[name].tol_kg


def test_meditch_closed_form_figures():
    m = EXPECTED["meditch_mf"]
    assert abs(1.0 - meditch_closed_form(0.0)["fuel_kg"] - m[0]) <= m[1]
    f = EXPECTED["meditch_1pc_fuel"]
    assert abs(meditch_closed_form(0.01)["fuel_kg"] - f[0]) <= f[1]
    phys = meditch_closed_form(0.01, 1000.0, 1.62, 1000.0)
    assert abs(phys["fuel_kg"] - EXPECTED["physical_fuel_kg"][0]) <= EXPECTED["physical_fuel_kg"][1]
    assert abs(phys["tf_s"] - EXPECTED["physical_tf_s"][0]) <= EXPECTED["physical_tf_s"][1]


@pytest.mark.parametrize("tmin_frac", [0.0, 0.01])
def test_closed_form_lands_when_integrated(tmin_frac):
    """Integrate the two arcs numerically (RK45): touchdown at h = 0 with v = 0."""
    g, ve, tmax = MEDITCH["g"], MEDITCH["ve"], MEDITCH["tmax"]
    cf = bang_bang_1d(MEDITCH["h0"], MEDITCH["v0"], MEDITCH["m0"], g, ve, tmin_frac * tmax, tmax)

    def rhs(t, y):
        thrust = tmin_frac * tmax if t < cf["t1_s"] else tmax
        return [y[1], thrust / y[2] - g, -thrust / ve]

    y = [MEDITCH["h0"], MEDITCH["v0"], MEDITCH["m0"]]
    for a, b in ((0.0, cf["t1_s"]), (cf["t1_s"], cf["tf_s"])):
        y = solve_ivp(rhs, (a, b), y, rtol=1e-12, atol=1e-12).y[:, -1]
    assert abs(y[0]) < EXPECTED["closed_form_landing_m"]
    assert abs(y[1]) < EXPECTED["closed_form_landing_m"]
    assert abs(MEDITCH["m0"] - y[2] - cf["fuel_kg"]) < 1e-9
    # and the closed-form arc agrees with itself at the switch
    h1 = thrust_arc(MEDITCH["h0"], MEDITCH["v0"], 1.0, tmin_frac * tmax, ve, g, cf["t1_s"])[0]
    assert h1 > 0


def test_resolve_new_state_without_rebuild():
    """One transcription, a new initial state through its bounds and parameter."""
    pr = CASES["paper-withdrawal-650m"].problem
    nlp = Ipopt3Dof(pr, 60)
    r0, v0 = (0.0, 0.0, 700.0), (3.0, 1.0, -35.0)
    import dataclasses

    moved = dataclasses.replace(pr, scenario=dataclasses.replace(pr.scenario, r0_m=r0,
                                                                 v0_m_s=v0))
    g = analytic_guess(moved, 60)
    again = nlp.solve(g, r0_m=r0, v0_m_s=v0)
    fresh = Ipopt3Dof(moved, 60).solve(g)
    assert again.ok and fresh.ok
    assert abs(again.fuel_kg - fresh.fuel_kg) <= EXPECTED["resolve_fuel_rel"] * fresh.fuel_kg
    assert np.allclose(again.states[0, :3], r0)
    # withdrawal measured from the new initial position
    assert again.states[-1, 0] - r0[0] >= pr.scenario.withdrawal_min_m - 1e-6


def test_search_finds_a_window_narrower_than_the_scan():
    """A 3-point scan of [t_lo, t_hi] misses the 1-D landing's window (1.415-1.675 time units of
    34.7 s): the elastic problem leads to it, and the optimum is that of the full search."""
    pr = CASES["meditch-physical"].problem
    coarse = solve_convex(pr, 60, scan=3)
    full = solve_convex(pr, 60)
    assert coarse.ok and full.ok
    assert abs(coarse.lower_fuel_kg - full.lower_fuel_kg) <= 1e-3 * full.lower_fuel_kg
