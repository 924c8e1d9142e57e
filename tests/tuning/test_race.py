"""Tuning to a certified risk: failures as a constraint, successive halving, ``tune --race``.

Expected values and where they come from:

* allowed failures, ``floor(n (1 - p))`` (tuning/objective.py, ``allowed_failures``), with the
  shipped probabilities (sim/data/requirements.toml: clean 0.9995, each fault class 0.99):
  600 clean -> floor(0.3) = 0, 2,400 -> floor(1.2) = 1, 10,000 -> floor(5.0) = 5; a fault class
  alone, 201 -> floor(2.01) = 2, 2,000 -> floor(20.0) = 20; two fault classes flown together
  share 1 - 0.98 = 0.02, 402 -> floor(8.04) = 8. The search of docs/tuning.md's last rows
  (600 cases, ``--fault-share 0.67 --fault-mix each``, chamber-weak and imu-saturation) flies
  600 - round(0.67 x 600) = 198 clean cases and 201 of each fault class.
* ranking (tuning/objective.py): a feasible objective is the mean fuel plus the margin
  penalty, at most SHAPING_CAP_KG = 5e5 kg; an infeasible one is INFEASIBLE_KG = 1e7 kg plus
  FAILURE_KG = 1e6 kg per failure over the allowance plus that.
* successive halving (tuning/race.py): a rung keeps ceil(k / 2) of its k entrants, of those
  feasible on its cases, best first; the last rung's best kept entrant wins.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import pytest
from test_verify import lenient_requirements

from marsbrake import tomlio
from marsbrake.gnc.gains import load_gains
from marsbrake.sim.campaign.config import N_MAX
from marsbrake.sim.campaign.requirements import load_requirements
from marsbrake.sim.campaign.seeds import SEED_MAX
from marsbrake.sim.outcome import TouchdownLimits, make_outcome
from marsbrake.studies.cli import main
from marsbrake.tuning.objective import (
    FAILURE_KG,
    INFEASIBLE_KG,
    SHAPING_CAP_KG,
    allowed_failures,
    case_classes,
    evaluate_outcomes,
    failure_allowance,
)
from marsbrake.tuning.race import parse_sizes, run_race, rung_seed, select_candidates

EXPECTED = {
    "allowed": {(600, 0.9995): 0, (2400, 0.9995): 1, (10_000, 0.9995): 5, (201, 0.99): 2,
                (2000, 0.99): 20},
    "search_600_each": {"clean": 0, "chamber-weak": 2, "imu-saturation": 2},
    "search_600_counts": {"clean": 198, "chamber-weak": 201, "imu-saturation": 201},
    "together_402": 8,
    "infeasible_kg": 1.0e7, "failure_kg": 1.0e6, "shaping_cap_kg": 5.0e5,
    "exit_ok": 0, "exit_fails": 1, "exit_bad_input": 2,
}
LIMITS = TouchdownLimits()
TINY = ["--params", "vertical.a_pr_m_s2,vertical.t_max_s", "--budget", "12", "--cases", "60",
        "--workers", "2"]


def test_allowed_failures_follow_the_requirements_in_closed_form():
    req = load_requirements()
    for (n, p), k in EXPECTED["allowed"].items():
        assert allowed_failures(n, p) == k, (n, p)
    assert req.classes["clean"].probability == 0.9995
    assert req.classes["chamber-weak"].probability == 0.99
    classes = case_classes(600, 600 - round(0.67 * 600), ("chamber-weak", "imu-saturation"),
                           each=True)
    counts = {c: classes.count(c) for c in set(classes)}
    assert counts == EXPECTED["search_600_counts"]
    assert failure_allowance(req, classes) == EXPECTED["search_600_each"]
    together = case_classes(402, 0, ("chamber-weak", "imu-saturation"), each=False)
    assert failure_allowance(req, together) == {"chamber-weak+imu-saturation":
                                                EXPECTED["together_402"]}


def _case(case_id: int, fuel_kg: float, vz: float = 2.0, max_tilt: float = 10.0):
    return make_outcome(case_id, LIMITS, vertical_speed_m_s=vz, horizontal_speed_m_s=0.5,
                        tilt_deg=2.0, fuel_kg=fuel_kg, fuel_fraction=fuel_kg / 2000.0,
                        withdrawal_m=150.0, max_tilt_deg=max_tilt,
                        max_chamber_thrust_difference_N=0.0, withdrawal_judged=True)


def test_a_feasible_candidate_with_more_fuel_ranks_above_an_infeasible_one():
    req = load_requirements()
    n = 600  # clean: 0 failures allowed
    heavy = [_case(j, 90.0) for j in range(n)]
    light = [_case(j, 50.0, vz=3.5 if j == 7 else 2.0) for j in range(n)]  # one hard landing
    lighter = [_case(j, 45.0, vz=3.5 if j in (7, 8) else 2.0) for j in range(n)]
    # a feasible candidate that tilts to 180 deg in flight on every case: a huge margin penalty
    tilted = [_case(j, 95.0, max_tilt=180.0) for j in range(n)]
    ev = {k: evaluate_outcomes(v, LIMITS, 105.0, requirements=req)
          for k, v in (("heavy", heavy), ("light", light), ("lighter", lighter),
                       ("tilted", tilted))}
    assert ev["heavy"].feasible and ev["heavy"].n_failures == 0
    assert ev["heavy"].objective == pytest.approx(90.0)  # fuel, no penalty within 0.8 x limits
    assert not ev["light"].feasible and ev["light"].excess_failures == 1
    assert ev["lighter"].excess_failures == 2
    assert ev["heavy"].objective < ev["light"].objective < ev["lighter"].objective
    assert ev["light"].objective == pytest.approx(
        EXPECTED["infeasible_kg"] + EXPECTED["failure_kg"] + 50.0 + ev["light"].penalty_kg)
    assert ev["tilted"].feasible and ev["tilted"].objective < ev["light"].objective
    assert (INFEASIBLE_KG, FAILURE_KG, SHAPING_CAP_KG) == (
        EXPECTED["infeasible_kg"], EXPECTED["failure_kg"], EXPECTED["shaping_cap_kg"])
    cols = ev["light"].columns()
    assert (cols["n_failures"], cols["failures_allowed"], cols["feasible"]) == (1.0, 0.0, 0.0)
    # on 2,400 cases one failure is allowed (floor(1.2)): the same hard landing is feasible
    more = light + [_case(j, 50.0) for j in range(n, 2400)]
    assert evaluate_outcomes(more, LIMITS, 105.0, requirements=req).feasible


@dataclasses.dataclass(frozen=True)
class _Score:
    objective: float
    feasible: bool
    fuel_mean_kg: float = 60.0

    @property
    def failures(self) -> dict[str, int]:
        return {"clean": 0 if self.feasible else 3}

    @property
    def allowed(self) -> dict[str, int]:
        return {"clean": 1}


def test_successive_halving_keeps_the_best_feasible_half():
    paper = load_gains()
    sets = {i: dataclasses.replace(paper, name=f"c{i}") for i in (10, 11, 12, 13, 14, 15, 16, 17)}
    # rung 1 (100 cases): objective = the index; 11 infeasible -> keeps 10, 12, 13, 14 (4 of 8)
    # rung 2 (400 cases): the order turns over; 10 infeasible -> keeps 14, 13 (2 of 4)
    table = {100: {i: (float(i), i != 11) for i in sets},
             400: {10: (1.0, False), 12: (30.0, True), 13: (20.0, True), 14: (10.0, True)}}
    calls = []

    def evaluate(gain_sets, n, seed):
        calls.append((n, seed, [g.name for g in gain_sets]))
        return [_Score(*table[n][int(g.name[1:])]) for g in gain_sets]

    race = run_race(sets, (100, 400), 2043, evaluate)
    assert [r.kept for r in race.rungs] == [(10, 12, 13, 14), (14, 13)]
    assert race.winner == 14
    assert [c[0] for c in calls] == [100, 400]
    seeds = [c[1] for c in calls]
    assert seeds == [rung_seed(2043, 0), rung_seed(2043, 1)]
    assert len({2043, *seeds}) == 3 and all(0 <= s <= SEED_MAX for s in seeds)
    assert calls[1][2] == ["c10", "c12", "c13", "c14"]
    assert [e.index for e in race.rungs[1].entries] == [10, 14, 13, 12]  # by objective
    # nobody feasible on the second rung: no winner
    table[400] = {i: (1.0, False) for i in (10, 12, 13, 14)}
    assert run_race(sets, (100, 400), 2043, evaluate).winner is None
    # no candidate at all
    assert run_race({}, (100, 400), 2043, evaluate).winner is None


def test_candidates_are_the_best_distinct_feasible_rows():
    rows = [{"objective": o, "feasible": f, "u0": u} for o, f, u in (
        (5.0, 1.0, 0.1), (1.0, 0.0, 0.2), (3.0, 1.0, 0.3), (3.0, 1.0, 0.3), (2.0, 1.0, 0.4),
        (4.0, 1.0, 0.5))]
    assert select_candidates(rows, 1, k=3) == [4, 2, 5]  # 1 infeasible, 3 repeats 2


@pytest.mark.parametrize("value, rule", [
    ("120,60", "strictly increasing"), ("60,60", "strictly increasing"),
    ("30,120", "at least the search's 60 cases"),
    (f"60,{N_MAX + 1}", f"at most the campaign maximum {N_MAX}"),
    ("60,lots", "comma-separated case counts")])
def test_bad_race_sizes_exit_2_naming_the_option_before_any_flight(tmp_path, capsys,
                                                                   monkeypatch, value, rule):
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    assert main(["tune", *TINY, "--race", value, "--out", "g/x.toml"]) == \
        EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--race" in err[0] and rule in err[0], err
    assert time.perf_counter() - t0 < 5.0
    assert not (tmp_path / "g").exists() and not (tmp_path / "runs").exists()


def test_race_with_resume_exits_2(tmp_path, capsys):
    assert main(["tune", "--resume", str(tmp_path / "h.csv"), "--race", "60,120",
                 "--out", str(tmp_path / "x.toml")]) == EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--race" in err[0] and "--resume" in err[0], err


def test_parse_sizes_reads_the_rungs():
    assert parse_sizes("240, 960", 60) == (240, 960)
    assert parse_sizes("60", 60) == (60,)


def _history(path: Path) -> tuple[dict, list[dict[str, float]]]:
    lines = path.read_text().splitlines()
    meta = json.loads(lines[0].split("history ", 1)[1])
    head = lines[1].split(",")
    return meta, [dict(zip(head, map(float, r.split(",")))) for r in lines[2:]]


SMALL = ["--params", "vertical.a_pr_m_s2,vertical.t_max_s", "--budget", "4", "--cases", "4",
         "--workers", "1"]


@pytest.mark.parametrize("argv, race, n_rows", [
    # 4 candidates (the base set and 3 of the polish: CMA-ES needs 6) x 4 cases, then 4 x 4
    # and 2 x 8 cases: a few seconds
    (SMALL, (4, 8), 4),
    pytest.param(TINY, (60, 120), 12, marks=pytest.mark.slow)])  # about 30 s on 2 shared cores
def test_tiny_tune_races_and_exports_the_winner_or_refuses(tmp_path, capsys, monkeypatch, argv,
                                                           race, n_rows):
    monkeypatch.chdir(tmp_path)
    req = lenient_requirements(tmp_path, 0.5, 4)  # n / 2 of n allowed; 4/4 show 0.562 >= 0.5
    code = main(["tune", *argv, "--race", ",".join(map(str, race)), "--requirements", str(req),
                 "--out", "g/t.toml", "--no-progress"])
    out = capsys.readouterr().out
    meta, rows = _history(tmp_path / "runs" / "tune" / "t-history.csv")
    cases = int(argv[argv.index("--cases") + 1])
    assert meta["race"] == list(race) and len(rows) == n_rows
    for r in rows:
        assert r["failures_allowed"] == cases // 2
        assert r["feasible"] == float(r["n_failures"] <= cases // 2)
        assert (r["objective"] >= INFEASIBLE_KG) == (r["feasible"] == 0.0)
    assert (f"race rung 1: {race[0]} cases" in out
            and f"race rung 2: {race[1]} cases" in out), out
    entrants = select_candidates(rows, 2)
    assert entrants and f"({', '.join(map(str, entrants))})" in out
    assert code in (EXPECTED["exit_ok"], EXPECTED["exit_fails"]), out
    if code == EXPECTED["exit_fails"]:
        assert "not exported" in out and not (tmp_path / "g" / "t.toml").exists()
        return
    text = (tmp_path / "g" / "t.toml").read_text()
    header = "\n".join(line[2:] for line in text.splitlines() if line.startswith("# "))
    search = json.loads(header.split("search:\n", 1)[1].split("\ntuning bounds", 1)[0])
    result = search["race_result"]
    assert search["race"] == list(race) and result["candidates"] == entrants
    assert [r["cases"] for r in result["rungs"]] == list(race)
    assert [r["seed"] for r in result["rungs"]] == [rung_seed(meta["seed"], k) for k in (0, 1)]
    first = result["rungs"][0]
    assert sorted(e["index"] for e in first["entries"]) == sorted(entrants)
    assert len(first["kept"]) == -(-len(entrants) // 2)  # ceil(k / 2), all feasible here
    assert all(e["failures_allowed"] == race[0] // 2 for e in first["entries"])
    assert result["winner"] == search["race_winner"] == result["rungs"][1]["kept"][0]
    assert f"race winner: candidate {result['winner']}" in out
    assert load_gains(tmp_path / "g" / "t.toml") == load_gains(
        tmp_path / "runs" / "tune" / "t-best.toml")


def test_tune_with_no_feasible_candidate_exports_nothing(tmp_path, capsys, monkeypatch):
    # limits no landing meets (0.5 m/s down at contact): every case fails, 1 of 2 is allowed
    # (floor(2 x 0.5)), no candidate is feasible, the race has no entrant, nothing is verified
    # or exported
    monkeypatch.chdir(tmp_path)
    path = lenient_requirements(tmp_path, 0.5, 4)
    table = tomlio.read_table(path)
    table["limits"]["vertical_speed_max_m_s"] = 0.5
    path.write_text(tomlio.dumps_table(table))
    code = main(["tune", "--params", "vertical.t_max_s", "--budget", "2", "--cases", "2",
                 "--workers", "1", "--race", "2,4", "--requirements", str(path),
                 "--out", "g/n.toml", "--no-progress"])
    out = capsys.readouterr().out
    assert code == EXPECTED["exit_fails"], out
    assert "race: no candidate survived (none feasible)" in out
    assert "not exported: no candidate stayed feasible" in out
    assert not (tmp_path / "g" / "n.toml").exists()
    _, rows = _history(tmp_path / "runs" / "tune" / "n-history.csv")
    assert rows and all(r["feasible"] == 0.0 and r["n_failures"] == 2.0
                        and r["failures_allowed"] == 1.0 and r["excess_failures"] == 1.0
                        for r in rows)
    assert all(INFEASIBLE_KG + FAILURE_KG < r["objective"] < INFEASIBLE_KG + 2 * FAILURE_KG
               for r in rows)
