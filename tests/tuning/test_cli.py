"""CLI: JSON keys, infeasible (exit 3), bad input (exit 2), convex failure reasons."""

import json

import numpy as np
import pytest

from marsbrake.studies.cli import main
from marsbrake.tuning.convex import solve_convex
from marsbrake.tuning.problem import load_problem

EXPECTED = {
    "exit_ok": 0, "exit_bad_input": 2, "exit_no_solution": 3,
    # 65 m/s at 100 m: braking needs 65^2 / (2 (16000/1350 - 3.711)) = 260 m > 100 m
    "infeasible_height_m": 100.0, "infeasible_speed_m_s": 65.0,
}

SCEN = """name = "x"
r0_m = [0.0, 0.0, {h}]
v0_m_s = [0.0, 0.0, {v}]
{extra}
"""


def _write(tmp_path, h=100.0, v=-65.0, extra=""):
    p = tmp_path / "s.toml"
    p.write_text(SCEN.format(h=h, v=v, extra=extra))
    return p


def test_json_keys(tmp_path):
    out = tmp_path / "o.json"
    png = tmp_path / "o.png"
    assert main(["optimal", "--scenario", "paper-worst", "--nodes", "60", "--json", str(out),
                 "--plot", str(png)]) == EXPECTED["exit_ok"]
    d = json.loads(out.read_text())
    for k in ("status", "fuel_kg", "tf_s", "solve_time_s", "iterations"):
        assert k in d
    assert d["status"] == "optimal"
    assert set(d["bound"]) >= {"status", "fuel_kg", "solve_time_s", "lower_fuel_kg",
                               "upper_fuel_kg"}
    assert d["bound"]["lower_fuel_kg"] <= d["fuel_kg"] <= d["bound"]["upper_fuel_kg"]
    assert d["fuel_vs_bound_percent"] >= 0.0
    assert set(d["vehicle"]) >= {"wet_mass_kg", "dry_mass_kg", "thrust_min_N", "thrust_max_N",
                                 "exhaust_velocity_m_s", "gravity_m_s2", "max_tilt_deg"}
    assert set(d["scenario"]) >= {"r0_m", "v0_m_s", "vf_m_s", "withdrawal_min_m"}
    # the same file means the same start: the separation state the flight loop reaches
    assert d["scenario"]["r0_m"] == list(load_problem("paper-worst").scenario.r0_m)
    assert d["scenario"]["vf_m_s"] == [0.0, 0.0, -2.0]
    assert png.stat().st_size > 1000


def test_infeasible_exit_3(tmp_path, capsys):
    out = tmp_path / "o.json"
    p = _write(tmp_path, EXPECTED["infeasible_height_m"], -EXPECTED["infeasible_speed_m_s"])
    assert main(["optimal", "--scenario", str(p), "--json", str(out)]) == 3
    d = json.loads(out.read_text())
    assert d["status"] == "infeasible" and "altitude" in d["reason"]
    assert "infeasible" in capsys.readouterr().out


def test_too_little_fuel_reason(tmp_path):
    _write(tmp_path, 3000.0, -30.0, 'max_tilt_deg = 10.0\nvehicle = "v.toml"')
    (tmp_path / "v.toml").write_text(
        'name = "v"\nwet_mass_kg = 1500.0\ndry_mass_kg = 1490.0\nisp_s = 300.0\n'
        'gravity_m_s2 = 3.711\n[thrust]\nthrust_min_N = 4000.0\nthrust_max_N = 16000.0\n')
    pr = load_problem(tmp_path / "s.toml")
    sol = solve_convex(pr, 40)
    assert sol.status == "infeasible" and "fuel" in sol.reason


@pytest.mark.parametrize("extra, key", [
    ("speed_max_m_s = nan", "speed_max_m_s"),
    ("bogus_key = 1.0", "bogus_key"),
    ("max_tilt_deg = -5.0", "max_tilt_deg"),
    ("max_tilt_deg = 181.0", "max_tilt_deg"),
    ("glide_slope_deg = 60.0\npinpoint = true\ntarget_xy_m = [800.0, 0.0]", "glide_slope_deg"),
])
def test_bad_scenario_exit_2(tmp_path, capsys, extra, key):
    p = _write(tmp_path, 600.0, -30.0, extra)
    assert main(["optimal", "--scenario", str(p)]) == EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]


@pytest.mark.parametrize("body, key", [
    ("wet_mass_kg = -1500.0\ndry_mass_kg = 1000.0", "wet_mass_kg"),
    ("wet_mass_kg = 1500.0\ndry_mass_kg = 1600.0", "dry_mass_kg"),
])
def test_bad_vehicle_exit_2(tmp_path, capsys, body, key):
    v = tmp_path / "v.toml"
    v.write_text(f'name = "v"\n{body}\nisp_s = 300.0\ngravity_m_s2 = 3.711\n'
                 "[thrust]\nthrust_min_N = 4000.0\nthrust_max_N = 16000.0\n")
    p = _write(tmp_path, 600.0, -30.0)
    assert main(["optimal", "--scenario", str(p), "--vehicle", str(v)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]


def test_engine_cluster_thrust():
    pr = load_problem("acikmese2007")
    import math
    c = math.cos(math.radians(27.0))
    assert abs(pr.vehicle.thrust_max_N - 6 * 3100 * 0.8 * c) < 1e-6
    assert abs(pr.vehicle.thrust_min_N - 6 * 3100 * 0.3 * c) < 1e-6
    assert abs(pr.vehicle.exhaust_velocity_m_s - 225 * 9.80665 * c) < 1e-6


def test_ipopt_not_converged_exit_3_with_its_own_status(tmp_path, monkeypatch, capsys):
    """An IPOPT run that stops early is reported with IPOPT's status, never as a solution."""
    from marsbrake.tuning import ipopt_3dof

    monkeypatch.setitem(ipopt_3dof.IPOPT_OPTIONS, "ipopt.max_iter", 3)
    out = tmp_path / "o.json"
    assert main(["optimal", "--scenario", "paper-worst", "--nodes", "40", "--guess", "analytic",
                 "--json", str(out)]) == EXPECTED["exit_no_solution"]
    d = json.loads(out.read_text())
    assert d["ipopt_status"] == "Maximum_Iterations_Exceeded"
    assert d["status"] != "optimal"
    assert d["fuel_kg"] is None or d["fuel_kg"] != d["fuel_kg"]  # no fuel figure is reported
    assert "Maximum_Iterations_Exceeded" in capsys.readouterr().out


def test_throttle_to_zero_and_no_pointing_limit(tmp_path, capsys):
    """thrust_min_N = 0 and max_tilt_deg = 180 (no pointing limit) are valid input."""
    _write(tmp_path, 800.0, -40.0, 'max_tilt_deg = 180.0\nvehicle = "v.toml"')
    (tmp_path / "v.toml").write_text(
        'name = "v"\nwet_mass_kg = 1500.0\ndry_mass_kg = 1200.0\nisp_s = 300.0\n'
        'gravity_m_s2 = 3.711\n[thrust]\nthrust_min_N = 0.0\nthrust_max_N = 16000.0\n')
    out = tmp_path / "o.json"
    assert main(["optimal", "--scenario", str(tmp_path / "s.toml"), "--nodes", "50",
                 "--json", str(out)]) == EXPECTED["exit_ok"]
    d = json.loads(out.read_text())
    assert d["vehicle"]["thrust_min_N"] == 0.0 and d["vehicle"]["max_tilt_deg"] == 180.0
    assert d["bound"]["lower_fuel_kg"] <= d["fuel_kg"] <= d["bound"]["upper_fuel_kg"]
    assert "within the bracket" in capsys.readouterr().out


def test_negative_thrust_min_exit_2(tmp_path, capsys):
    _write(tmp_path, 800.0, -40.0, 'vehicle = "v.toml"')
    (tmp_path / "v.toml").write_text(
        'name = "v"\nwet_mass_kg = 1500.0\ndry_mass_kg = 1200.0\nisp_s = 300.0\n'
        'gravity_m_s2 = 3.711\n[thrust]\nthrust_min_N = -1.0\nthrust_max_N = 16000.0\n')
    assert main(["optimal", "--scenario", str(tmp_path / "s.toml")]) == EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "thrust_min_N" in err[0]


def test_package_entry_point():
    import marsbrake as mb
    from marsbrake.tuning.reference import NoSolution, transcription

    ref = mb.optimal("paper-worst", nodes=50)
    assert ref.ok and ref.extra["bound"]["lower_fuel_kg"] <= ref.fuel_kg
    assert ref.fuel_kg <= ref.extra["bound"]["upper_fuel_kg"]
    # the transcription is built once per structure: another start reuses it
    pr = load_problem("paper-worst")
    import dataclasses

    moved = dataclasses.replace(pr, scenario=dataclasses.replace(pr.scenario,
                                                                 r0_m=(0.0, 0.0, 700.0)))
    assert transcription(moved, 50) is transcription(pr, 50)
    again = mb.optimal(moved, nodes=50)
    assert np.allclose(again.states[0, :3], moved.scenario.r0_m)
    b = again.extra["bound"]
    assert b["lower_fuel_kg"] <= again.fuel_kg <= b["upper_fuel_kg"]
    fast = mb.optimal(moved, nodes=50, bracket=False)  # IPOPT alone on the built transcription
    assert abs(fast.fuel_kg - again.fuel_kg) < 1e-6 * fast.fuel_kg
    assert "bound" not in fast.extra
    import matplotlib

    matplotlib.use("Agg")
    assert ref.plot() is not None
    low = _scenario_object(EXPECTED["infeasible_height_m"], -EXPECTED["infeasible_speed_m_s"])
    with pytest.raises(NoSolution, match="altitude"):
        mb.optimal(low, nodes=40)


def _scenario_object(h, v):
    from marsbrake.tuning.problem import Scenario, make_problem

    return make_problem(Scenario("low", (0.0, 0.0, h), (0.0, 0.0, v)))
