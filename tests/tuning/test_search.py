"""Gain search machinery: search space, objective penalties, optimisers on a toy objective."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marsbrake import tomlio
from marsbrake.gnc.gains import GainSet, load_gains
from marsbrake.sim.outcome import CaseOutcome, TouchdownLimits
from marsbrake.tomlio import ConfigError
from marsbrake.tuning.objective import EXCESSES, case_excess, evaluate_outcomes, huber
from marsbrake.tuning.optimizers import History, SearchSettings, run_search
from marsbrake.tuning.search_space import search_space, select, tunable_dimensions

EXPECTED = {
    # the groups and what they hold
    # A_pr, h_k, t_max (below, above Vn_min, drift floor), the intense-braking lead, the ip = 9
    # speed rate, V_cpc, dV0, T, the final segment's catch-up, drift slowdown (factor, free
    # speed), contact funnel (time constant, floor) and trim share (share, least A); S_vr, S_int x 3
    "vertical": 17 + 2 * 3,
    "horizontal": 4,                # kvn, its integral, F_max, F_max of the withdrawal
    "attitude": 6 * 3 + 1,          # Sn, T, S per axis (2) and segment (3); the trim schedule
    "lte": 3,
    # closed forms of the toy objective: sum (u - c)^2, minimum 0 at c
    "toy_centre": (0.3, 0.7, 0.55),
    "toy_tolerance": 2e-3,
    # huber(e) = e^2 / (2 delta) below delta = 0.05, e - delta / 2 above
    "huber": {0.0: 0.0, 0.02: 0.004, 0.05: 0.025, 0.5: 0.475},
}


def test_groups_hold_what_the_issue_lists():
    for group in ("vertical", "horizontal", "attitude", "lte"):
        assert len(select(group)) == EXPECTED[group], group
    assert {d.name for d in select("all")} == {d.name for d in tunable_dimensions()}
    assert select("segment10.s_vr_deg_per_m_s")[0].name == "segment10.s_vr_rad_per_m_s"
    with pytest.raises(ConfigError, match="--params"):
        select("vertical,nope")


def test_bounds_lie_within_the_plausible_ranges_and_hold_the_paper_set():
    paper = load_gains()
    space = search_space(paper, "all")
    fields = {f"{t.name}.{f.name}": f for t in dataclasses.fields(GainSet)
              if dataclasses.is_dataclass(getattr(paper, t.name))
              for f in dataclasses.fields(getattr(paper, t.name))}
    for d, v in zip(space.dims, space.values(paper)):
        assert d.lo < d.hi and (d.lo > 0 or not d.log), d.name
        lo, hi = fields[d.name].metadata.get("range", (-1e7, 1e7))
        assert lo <= d.lo and d.hi <= hi, d.name
        assert d.lo <= v <= d.hi, d.name
    u = space.to_unit(paper)
    back = space.from_unit(u)
    assert np.allclose(space.values(back), space.values(paper), rtol=1e-12)
    # the corners of the cube load from their own file (every bound is a legal gain)
    for corner in (np.zeros(space.size), np.ones(space.size)):
        g = space.from_unit(corner)
        assert tomlio.from_dict(GainSet, tomlio.loads_table(tomlio.dumps(g))) is not None


def test_huber_numbers():
    for e, p in EXPECTED["huber"].items():
        assert huber(np.array([e]))[0] == pytest.approx(p, abs=1e-15)


def test_excess_and_penalty_are_finite_and_named():
    lim = TouchdownLimits()
    ok = CaseOutcome(0, True, "", vertical_speed_m_s=2.0, horizontal_speed_m_s=1.0,
                     tilt_deg=1.0, fuel_kg=80.0, fuel_fraction=0.05, withdrawal_m=120.0,
                     max_tilt_deg=20.0, withdrawal_judged=True)
    hard = dataclasses.replace(ok, case_id=1, success=False, vertical_speed_m_s=3.6,
                               max_tilt_deg=30.0)
    lost = CaseOutcome.failed(2, "non-finite: state")
    assert case_excess(ok, lim).tolist() == [0.0] * len(EXCESSES)
    e = dict(zip(EXCESSES, case_excess(hard, lim)))
    # 3.6 m/s against 0.8 x 3 m/s (MARGIN 0.2); 30 deg against 25 deg (not tightened)
    assert e["vertical_speed"] == pytest.approx(3.6 / 2.4 - 1)
    assert e["max_tilt"] == pytest.approx(0.2)
    # --margin 0.1: 3.6 against 0.9 x 3 m/s; 2.6 m/s is outside 2.4 but inside 2.7
    assert case_excess(hard, lim, margin=0.1)[0] == pytest.approx(3.6 / 2.7 - 1)
    near = dataclasses.replace(ok, vertical_speed_m_s=2.6)
    assert case_excess(near, lim)[0] == pytest.approx(2.6 / 2.4 - 1)
    assert case_excess(near, lim, margin=0.1)[0] == 0.0
    assert dict(zip(EXCESSES, case_excess(lost, lim)))["flight"] == 1.0
    ev = evaluate_outcomes([ok, hard, lost], lim, fuel_fallback_kg=105.0)
    assert math.isfinite(ev.objective)
    assert ev.fuel_mean_kg == pytest.approx((80 + 80 + 105) / 3)
    # penalty: 1e4 kg x mean of (huber(1/2) + huber(0.2) | 0 | huber(1) = 0.975)
    assert ev.penalty_kg == pytest.approx(1e4 * ((1 / 2 - 0.025) + 0.175 + 0.975) / 3)
    assert ev.worst_excess["flight"] == 1.0 and ev.n_success == 1


@dataclasses.dataclass(frozen=True)
class _Toy:
    objective: float

    def columns(self):
        return {"objective": self.objective}


def _toy(points):
    c = np.array(EXPECTED["toy_centre"])
    return [_Toy(float(np.sum((np.asarray(p) - c) ** 2))) for p in points]


@pytest.mark.parametrize("optimizer,budget", [("cma", 300), ("de", 400)])
def test_optimizer_finds_the_toy_minimum(optimizer, budget, tmp_path):
    settings = SearchSettings(optimizer, budget, seed=3)
    hist = History(tmp_path / "h.csv", {"toy": 1}, 3)
    res = run_search(_toy, [0.9, 0.1, 0.1], settings, hist, progress=False)
    assert res.n_evaluations <= budget
    assert np.allclose(res.best_u, EXPECTED["toy_centre"], atol=EXPECTED["toy_tolerance"])
    assert len(hist.rows) == res.n_evaluations


@pytest.mark.parametrize("optimizer", ["cma", "de"])
def test_interrupted_search_resumes_to_the_same_result(optimizer, tmp_path):
    settings = SearchSettings(optimizer, 120, seed=11)
    path = tmp_path / "h.csv"
    full = run_search(_toy, [0.9, 0.1, 0.1], settings, History(path, {"t": 1}, 3),
                      progress=False)
    lines = path.read_text().splitlines()
    cut = tmp_path / "cut.csv"  # killed after 47 rows, the 48th half-written
    cut.write_text("\n".join(lines[:2 + 47]) + "\n" + lines[2 + 47][:9])
    calls = []

    def counting(points):
        calls.append(len(points))
        return _toy(points)

    again = run_search(counting, [0.9, 0.1, 0.1], settings,
                       History(cut, {"t": 1}, 3, ["objective"], resume=True), progress=False)
    assert np.array_equal(again.best_u, full.best_u)
    assert again.best.objective == full.best.objective
    assert again.n_replayed == 47 and sum(calls) == full.n_evaluations - 47
    assert cut.read_text() == path.read_text()  # the same rows, byte for byte
    with pytest.raises(ConfigError, match="another search"):
        History(cut, {"t": 2}, 3, ["objective"], resume=True)
    other = SearchSettings(optimizer, 120, seed=12)
    with pytest.raises(ConfigError, match="another point"):
        run_search(_toy, [0.9, 0.1, 0.1], other,
                   History(path, {"t": 1}, 3, ["objective"], resume=True), progress=False)
