"""marsbrake compare, optimal --from and the fuel study, driven in-process through the CLI."""

import csv
import json
import math
import struct

import numpy as np
import pytest

from marsbrake.dynamics import load_vehicle
from marsbrake.gnc.gains import PAPER_GAINS, gains_dir, load_gains
from marsbrake.studies.cli import main
from marsbrake.studies.study_fuel import run as run_study
from marsbrake.studies.study_kit import gain_sets
from marsbrake.tuning import compare, separation
from marsbrake.tuning.compare_grid import load_grid
from marsbrake.tuning.compare_plots import MODE_COLOURS
from marsbrake.tuning.problem import DescentVehicle
from marsbrake.tuning.reference import NoSolution

PAPER = ["--gains", str(gains_dir() / PAPER_GAINS)]
"""compare flies every committed set by default; these tests fly the paper set alone."""

EXPECTED = {
    "exit_ok": 0, "exit_bad_input": 2, "exit_no_solution": 3,
    # the quick grid: the four corners of the envelope (tuning/data/compare_grids.toml)
    "quick_states": 4,
    # a row's ratio is its own heuristic's braking fuel to contact over its own optimal fuel
    # (tuning/compare.py; ratio_to_rest its fuel to rest over the same), the
    # median that of its rows' ratios, the gravity loss m0 g (t_heuristic - t_optimal) / v_e:
    # recomputed to the last bits of a division
    "recompute_rel": 1e-12,
    # the optimum lies in its convex bracket (tuning/convex.py: the lossless relaxation's lower
    # bound and the feasible upper bound of the same row; measured 2e-3 and 6e-3 kg away), and
    # above the rocket equation's bound for the least velocity change that lands the point mass
    # from its separation state: with E = |v|^2 / 2 + g z and z >= 0, |v| <= sqrt(2 E) and
    # dE/dt >= -|a_T| |v| give dv >= sqrt(|v0|^2 + 2 g h0) - V_cpc (h0 above the point mass's
    # ground, touching at V_cpc), so m_fuel >= m0 (1 - exp(-dv / v_e)) (Tsiolkovsky); gravity
    # losses keep the optimum 25-30 % above it (45.6 kg against 33.1 kg at 30 m/s)
    # the figures: matplotlib draws figsize x dpi pixels (tuning/compare_plots.py, 110 dpi):
    # the heat map 5.2 x 4.2 in per gain set and grid part, the phases max(6, 0.75 n + 2) x 4.2
    # in per set; the heat map's cells are viridis((ratio - min) / (max - min)), the bars the
    # modes' colours and the optimum's #8172b2
    "dpi": 110,
    "optimum_colour": "#8172b2",
    "colour_tol": 1.5 / 255,  # the PNG's 8-bit channels
    # a heat-map cell (a quarter of its panel) shows its colour in ~33000 pixels; the colour bar
    # beside it shows each colour in ~30 (a wrong cell colour is found there alone)
    "cell_pixels": 5000,
    # the four states' bars of the least mode checked (ip 11, 10 kg of 64) cover ~6000 pixels
    "bar_pixels": 2000,
    # 65 m/s at 15 m: braking needs 65^2 / (2 (16000/1500 - 3.711)) > 259 m (the convex
    # problem's own reason)
    "infeasible_height_m": 15.0,
    "row_keys": {"gains", "vr0_m_s", "vn0_m_s", "h0_m", "heuristic_fuel_to_rest_kg",
                 "heuristic_braking_fuel_to_contact_kg", "heuristic_lte_fuel_to_contact_kg",
                 "warmup_fuel_kg", "optimal_fuel_kg", "bound_fuel_kg", "ratio", "ratio_to_rest",
                 "heuristic_landed",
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


def check_row(r):
    """Every assertion a solved row of ``compare`` must meet (see EXPECTED)."""
    rel = EXPECTED["recompute_rel"]
    assert EXPECTED["row_keys"] <= set(r)
    assert EXPECTED["modes"] <= set(r["fuel_by_mode_kg"])
    assert r["status"] == "optimal" and r["heuristic_landed"]
    assert r["ratio"] == pytest.approx(
        r["heuristic_braking_fuel_to_contact_kg"] / r["optimal_fuel_kg"], rel=rel)
    assert r["ratio_to_rest"] == pytest.approx(
        r["heuristic_fuel_to_rest_kg"] / r["optimal_fuel_kg"], rel=rel)
    # what the flight burns after contact and the LTE's share come on top of the braking fuel
    assert (r["heuristic_braking_fuel_to_contact_kg"] + r["heuristic_lte_fuel_to_contact_kg"]
            < r["heuristic_fuel_to_rest_kg"])
    assert r["bound_fuel_kg"] <= r["optimal_fuel_kg"] <= r["upper_fuel_kg"]
    assert r["optimal_fuel_kg"] < r["heuristic_braking_fuel_to_contact_kg"]
    dv = DescentVehicle.from_params(load_vehicle())
    h0 = r["h0_m"] - compare.contact_height_m(load_vehicle())
    v_cpc = load_gains(r["gains"]).vertical.v_cpc_m_s
    dv_min = math.sqrt(r["vr0_m_s"] ** 2 + r["vn0_m_s"] ** 2 + 2 * dv.gravity_m_s2 * h0) - v_cpc
    tsiolkovsky = r["separation_mass_kg"] * -math.expm1(-dv_min / dv.exhaust_velocity_m_s)
    assert r["optimal_fuel_kg"] >= tsiolkovsky
    # the fuel by mode adds up to the fuel from separation to rest; the gravity loss is its formula
    assert sum(r["fuel_by_mode_kg"].values()) == pytest.approx(r["heuristic_fuel_to_rest_kg"],
                                                               rel=rel)
    assert r["gravity_loss_kg"] == pytest.approx(
        r["separation_mass_kg"] * dv.gravity_m_s2 * (r["heuristic_time_s"] - r["optimal_time_s"])
        / dv.exhaust_velocity_m_s, rel=rel)
    assert r["optimal_time_s"] < r["heuristic_time_s"]


def check_summary(rows, summary):
    """The per-set summary is its rows' (median over all and per grid, min, max, counts)."""
    rel = EXPECTED["recompute_rel"]
    for name, s in summary.items():
        ratios = [r["ratio"] for r in rows if r["gains"] == name]
        assert s["n"] == s["n_solved"] == len(ratios)
        assert s["median_ratio"] == pytest.approx(float(np.median(ratios)), rel=rel)
        assert (s["min_ratio"], s["max_ratio"]) == (min(ratios), max(ratios))
        grids = {r["grid"] for r in rows}
        assert s["median_ratio_by_grid"] == {g: pytest.approx(float(np.median(
            [r["ratio"] for r in rows if r["gains"] == name and r["grid"] == g])), rel=rel)
            for g in grids}


def test_quick_rows_bracket_the_heuristic(quick):
    _, doc = quick
    rows = doc["rows"]
    assert len(rows) == EXPECTED["quick_states"] and doc["complete"]
    for r in rows:
        check_row(r)
    check_summary(rows, doc["summary"])


def test_optimum_starts_from_the_heuristics_own_separation_state(monkeypatch):
    """compare flies the heuristic once and poses the optimum from that flight's report: the
    reference problem it builds (captured where it would be solved) starts, to the bit, at the
    flight's true separation position (the centre of mass lowered to the point mass's ground by
    the contact height), velocity and mass, and the row's heuristic numbers are that flight's."""
    reports, problems = [], []
    fly = compare.fly

    def fly_once(*args, **kwargs):
        landing = fly(*args, **kwargs)
        reports.append(landing.report)
        return landing

    def capture(problem, **kwargs):  # the problem compare would solve; no solve needed here
        problems.append(problem)
        raise NoSolution("captured", "the test looks at the problem only")

    monkeypatch.setattr(compare, "fly", fly_once)
    monkeypatch.setattr(separation, "fly", fly_once)  # a second flight there would count too
    monkeypatch.setattr(compare, "optimal", capture)
    state = load_grid("quick").states()[-1]  # 65 m/s down, 25 m/s drift
    row = compare.run_task(compare.Task("paper", load_gains("paper"), state))
    assert len(reports) == 1 and len(problems) == 1  # one flight, one problem
    (r,), (problem,) = reports, problems
    assert row["status"] == "captured"

    def bits(values):
        return np.asarray(values, dtype=np.float64).tobytes()

    x, y, z = r.separation_r_L_m
    sc = problem.scenario
    assert sc.start_mode == 8
    assert bits(sc.r0_m) == bits((x, y, z - compare.contact_height_m(load_vehicle())))
    assert bits(sc.v0_m_s) == bits(r.separation_v_L_m_s)
    assert bits(sc.mass_kg) == bits(r.separation_mass_kg)
    assert bits(problem.vehicle.wet_mass_kg) == bits(DescentVehicle.from_params(
        load_vehicle()).wet_mass_kg)
    v = r.separation_v_L_m_s
    assert (row["h0_m"], row["vr0_m_s"], row["vn0_m_s"]) == (z, -v[2], math.hypot(v[0], v[1]))
    assert (row["separation_mass_kg"], row["heuristic_fuel_to_rest_kg"]) == (
        r.separation_mass_kg, r.fuel_from_separation_kg)


def png_size(path):
    """(width, height) from the PNG header (IHDR)."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def colour_pixels(image, rgb):
    """The number of pixels of ``image`` (imread: H x W x 3|4 in 0..1) of the colour ``rgb``."""
    return int(np.sum(np.all(np.abs(image[..., :3] - np.asarray(rgb)[:3]) <= EXPECTED[
        "colour_tol"], axis=-1)))


def check_figures(rows, ratio_png, phases_png):
    """The heat map and the phases figure of ``rows``: pixel sizes, not blank, their colours."""
    import matplotlib
    import matplotlib.image

    names = list(dict.fromkeys(r["gains"] for r in rows))
    n_grids = len({r["grid"] for r in rows})
    n_max = max(sum(r["gains"] == n for r in rows) for n in names)
    dpi = EXPECTED["dpi"]
    assert png_size(ratio_png) == (round(5.2 * len(names) * dpi), round(4.2 * n_grids * dpi))
    assert png_size(phases_png) == (round(max(6.0, 0.75 * n_max + 2.0) * dpi),
                                    round(4.2 * len(names) * dpi))
    heat, phases = matplotlib.image.imread(ratio_png), matplotlib.image.imread(phases_png)
    for image in (heat, phases):
        assert image[..., :3].std() > 0.1  # not blank
    ratios = [r["ratio"] for r in rows]
    lo, hi = min(ratios), max(ratios)
    viridis = matplotlib.colormaps["viridis"]
    for r in rows:  # every cell on the rows' own colour scale: a cell's worth of its colour
        colour = viridis((r["ratio"] - lo) / (hi - lo))
        assert colour_pixels(heat, colour) >= EXPECTED["cell_pixels"], r["ratio"]
    for colour in [*(MODE_COLOURS[m] for m in EXPECTED["modes"]), EXPECTED["optimum_colour"]]:
        assert colour_pixels(phases, matplotlib.colors.to_rgb(colour)) >= EXPECTED[
            "bar_pixels"], colour


def test_quick_figures(quick):
    d, doc = quick
    check_figures(doc["rows"], d / "q.png", d / "q_phases.png")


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
    """The study's table is its JSON's rows, to the digit, with the medians of those rows."""
    assert run_study(tmp_path, quick=True, workers=1) == 0
    doc = json.loads((tmp_path / "data/fuel_compare.json").read_text())
    rows = doc["rows"]
    assert doc["complete"] and [r["gains"] for r in rows] == [
        name for name, _ in gain_sets() for _ in range(EXPECTED["quick_states"])]
    for r in rows:
        check_row(r)
    check_summary(rows, doc["summary"])
    with (tmp_path / "tables/fuel_ratio.csv").open(newline="") as fh:
        table = list(csv.DictReader(fh))
    # per committed set its states, its median row and one per grid (quick: one)
    assert len(table) == len(gain_sets()) * (EXPECTED["quick_states"] + 2)
    states = [t for t in table if not t["grid"].startswith("median")]
    assert len(states) == len(rows)
    for t, r in zip(states, rows):
        assert (t["gains"], t["grid"]) == (r["gains"], r["grid"])
        for key in ("vr0_m_s", "h0_m", "heuristic_fuel_to_rest_kg",
                    "heuristic_braking_fuel_to_contact_kg", "optimal_fuel_kg", "bound_fuel_kg",
                    "ratio", "ratio_to_rest"):
            assert float(t[key]) == r[key], key  # the full-precision number of the JSON row
        for ip in compare.MODES:
            assert float(t[f"fuel_ip{ip}_kg"]) == r["fuel_by_mode_kg"][str(ip)]
    for name, _ in gain_sets():
        ratios = [r["ratio"] for r in rows if r["gains"] == name]
        medians = {t["grid"]: float(t["ratio"]) for t in table
                   if t["gains"] == name and t["grid"].startswith("median")}
        assert medians == {"median over the states": pytest.approx(
            float(np.median(ratios)), rel=EXPECTED["recompute_rel"]),
            "median over the parachute states": pytest.approx(
            float(np.median(ratios)), rel=EXPECTED["recompute_rel"])}
    md = (tmp_path / "tables/fuel_ratio.md").read_text()
    for r in rows:  # the Markdown row of each state shows its ratio and fuels
        assert any(f"| {r['ratio']:.4g} |" in line and f"| {r['optimal_fuel_kg']:.2f} |" in line
                   for line in md.splitlines() if line.startswith(f"| {r['gains']} |")), r
    check_figures(rows, tmp_path / "figures/fuel_ratio.png", tmp_path / "figures/fuel_phases.png")
