"""marsbrake compare, optimal --from and the fuel study, driven in-process through the CLI."""

import json
import math

import numpy as np
import pytest

from marsbrake.gnc.gains import PAPER_GAINS, gains_dir
from marsbrake.studies.cli import main
from marsbrake.studies.study_fuel import run as run_study
from marsbrake.studies.study_kit import gain_sets

PAPER = ["--gains", str(gains_dir() / PAPER_GAINS)]
"""compare flies every committed set by default; these tests fly the paper set alone."""

EXPECTED = {
    "exit_ok": 0, "exit_bad_input": 2, "exit_no_solution": 3,
    # the quick grid: the four corners of the envelope (tuning/data/compare_grids.toml)
    "quick_states": 4,
    # measured with this code (paper gains, ESKF): ratios 1.398 (30 m/s, no drift), 1.361,
    # 1.247, 1.233 (65 m/s, 25 m/s drift); an earlier ad-hoc script gave 1.23-1.36 over 16
    # states. The band only guards against a broken comparison, not against a tuned loop.
    "ratio_band": (1.05, 1.8),
    # 65 m/s at 15 m: braking needs 65^2 / (2 (16000/1500 - 3.711)) > 259 m (the convex
    # problem's own reason)
    "infeasible_height_m": 15.0,
    "row_keys": {"gains", "vr0_m_s", "vn0_m_s", "h0_m", "heuristic_fuel_kg", "warmup_fuel_kg",
                 "optimal_fuel_kg", "bound_fuel_kg", "ratio", "heuristic_landed",
                 "fuel_by_mode_kg", "heuristic_time_s", "optimal_time_s", "gravity_loss_kg",
                 "status", "reason"},
    "modes": {"9", "10", "11"},
}
ONE_STATE = """name = "one"
fixed_height.height_m = [{h}]
fixed_height.vertical_m_s = [{v}]
fixed_height.drift_m_s = [0.0]
"""


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    d = tmp_path_factory.mktemp("quick")
    out, png = d / "q.json", d / "q.png"
    assert main(["compare", "--grid", "quick", *PAPER, "--json", str(out), "--plot", str(png)]) == 0
    return d, json.loads(out.read_text())


def test_quick_rows_bracket_the_heuristic(quick):
    _, doc = quick
    rows = doc["rows"]
    assert len(rows) == EXPECTED["quick_states"] and doc["complete"]
    lo, hi = EXPECTED["ratio_band"]
    for r in rows:
        assert EXPECTED["row_keys"] <= set(r)
        assert EXPECTED["modes"] <= set(r["fuel_by_mode_kg"])
        assert r["status"] == "optimal" and r["heuristic_landed"]
        assert r["bound_fuel_kg"] <= r["optimal_fuel_kg"] <= r["heuristic_fuel_kg"]
        assert r["ratio"] == pytest.approx(r["heuristic_fuel_kg"] / r["optimal_fuel_kg"])
        assert lo < r["ratio"] < hi
        # the fuel by mode adds up to the fuel from separation
        assert sum(r["fuel_by_mode_kg"].values()) == pytest.approx(r["heuristic_fuel_kg"])
        assert r["optimal_time_s"] < r["heuristic_time_s"]
    s = doc["summary"]["paper"]
    assert s["min_ratio"] <= s["median_ratio"] <= s["max_ratio"]
    assert s["n_solved"] == EXPECTED["quick_states"]
    # the per-grid median, recomputed from the rows (issue 12's baseline is the parachute grid)
    grids = {r["grid"] for r in doc["rows"]}
    assert s["median_ratio_by_grid"] == {g: pytest.approx(float(np.median(
        [r["ratio"] for r in doc["rows"] if r["grid"] == g]))) for g in grids}


def test_quick_figures(quick):
    d, _ = quick
    assert (d / "q.png").stat().st_size > 5000
    assert (d / "q_phases.png").stat().st_size > 5000


def test_rerun_gives_the_same_rows(quick, tmp_path):
    out = tmp_path / "again.json"
    assert main(["compare", "--grid", "quick", *PAPER, "--json", str(out)]) == 0
    assert json.loads(out.read_text())["rows"] == quick[1]["rows"]


def test_infeasible_row_kept_and_good_result_not_replaced(tmp_path):
    grid = tmp_path / "g.toml"
    grid.write_text(ONE_STATE.format(h=EXPECTED["infeasible_height_m"], v=65.0))
    out = tmp_path / "r.json"
    out.write_text("good earlier result\n")
    assert main(["compare", "--grid", str(grid), *PAPER, "--json", str(out)]) == EXPECTED[
        "exit_no_solution"]
    assert out.read_text() == "good earlier result\n"
    (row,) = json.loads((tmp_path / "r.partial.json").read_text())["rows"]
    assert row["status"] == "infeasible" and "altitude" in row["reason"]
    assert row["optimal_fuel_kg"] is None and row["ratio"] is None


def test_dispersed_cases(tmp_path):
    grid = tmp_path / "g.toml"
    grid.write_text(ONE_STATE.format(h=900.0, v=45.0))
    out = tmp_path / "d.json"
    assert main(["compare", "--grid", str(grid), *PAPER, "--dispersed", "2",
                 "--json", str(out)]) == 0
    (d,) = json.loads(out.read_text())["dispersed"]
    assert d["n"] == d["n_solved"] == 2
    assert 1.0 < d["ratio_mean"] <= d["ratio_p99"] <= d["ratio_max"]


@pytest.mark.parametrize("text, key", [
    ('name = "x"\nparachute.vertical_m_s = [30.0]\nparachute.drift_m_s = [0.0]\nbogus = 1\n',
     "bogus"),
    ('name = "x"\nparachute.vertical_m_s = [30.0]\nparachute.drift_m_s = [-1.0]\n',
     "parachute.drift_m_s[0]"),
    ('name = "x"\nparachute.vertical_m_s = [30.0]\n', "parachute"),
])
def test_bad_grid_file_exit_2(tmp_path, capsys, text, key):
    grid = tmp_path / "g.toml"
    grid.write_text(text)
    out = tmp_path / "o.json"
    assert main(["compare", "--grid", str(grid), *PAPER, "--json", str(out)]) == EXPECTED[
        "exit_bad_input"]
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--grid" in err and key in err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == [grid]


def test_bad_gains_path_exit_2(tmp_path, capsys):
    out = tmp_path / "o.json"
    assert main(["compare", "--grid", "quick", "--gains", str(tmp_path / "none.toml"),
                 "--json", str(out)]) == EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err
    assert "--gains" in err and "not found" in err
    assert not out.exists()


def test_bad_workers_exit_2(capsys):
    assert main(["compare", "--grid", "quick", "--workers", "0"]) == EXPECTED["exit_bad_input"]
    assert "--workers" in capsys.readouterr().err


def test_optimal_from_simulate_json_is_optimal_from_scenario(tmp_path):
    sim = tmp_path / "sim.json"
    assert main(["simulate", "--scenario", "paper-worst", "--json", str(sim)]) == 0
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["optimal", "--from", str(sim), "--nodes", "60", "--json", str(a)]) == 0
    assert main(["optimal", "--scenario", "paper-worst", "--nodes", "60", "--json", str(b)]) == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da["scenario"] == db["scenario"]
    assert da["fuel_kg"] == db["fuel_kg"] and math.isfinite(da["fuel_kg"])


@pytest.mark.parametrize("doc, key", [
    ({"withdrawal_judged": False}, "separation"),
    ({"separation": {"r_m": [0, 0, 500], "v_m_s": [0, 0, -30], "t_s": 1.0},
      "withdrawal_judged": False}, "separation.mass_kg"),
    ({"separation": {"r_m": [0, 0, float("nan")], "v_m_s": [0, 0, -30], "mass_kg": 1490.0,
                     "t_s": 1.0}, "withdrawal_judged": False}, "separation.r_m[2]"),
    ({"separation": {"r_m": [0, 0, 500], "v_m_s": [0, 0, -30], "mass_kg": 1490.0,
                     "t_s": 1.0}}, "withdrawal_judged"),
])
def test_bad_from_file_exit_2(tmp_path, capsys, doc, key):
    src = tmp_path / "s.json"
    src.write_text(json.dumps(doc))
    out = tmp_path / "o.json"
    assert main(["optimal", "--from", str(src), "--json", str(out)]) == EXPECTED[
        "exit_bad_input"]
    err = capsys.readouterr().err
    assert key in err and "--from" in err
    assert not out.exists()


def test_fuel_study_writes_its_files(tmp_path):
    assert run_study(tmp_path, quick=True, workers=1) == 0
    for rel in ("tables/fuel_ratio.md", "tables/fuel_ratio.csv", "data/fuel_compare.json",
                "figures/fuel_ratio.png", "figures/fuel_phases.png"):
        assert (tmp_path / rel).stat().st_size > 100, rel
    csv_lines = (tmp_path / "tables/fuel_ratio.csv").read_text().splitlines()
    # header, then per committed set its states, its median row and one per grid (quick: one)
    assert len(csv_lines) == 1 + len(gain_sets()) * (EXPECTED["quick_states"] + 2)
