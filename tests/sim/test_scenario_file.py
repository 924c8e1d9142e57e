"""Scenario files: built-ins load; bad input exits 2 with one line naming the key.

docs/design.md, "One scenario": one schema for simulate, montecarlo and optimal; vectors
[x, y, up], up positive.
"""

import json
import tomllib

import pytest

from marsbrake import tomlio
from marsbrake.sim.scenario import SCENARIO_DIR, load_scenario
from marsbrake.studies.cli import main

EXPECTED = {  # paper sec. 3.3: the worst case at casing separation
    "paper-worst": {"vertical_speed_m_s": 33.0, "horizontal_speed_m_s": 20.0},
    "paper-withdrawal": {"vertical_speed_m_s": 33.0, "horizontal_speed_m_s": 1.0},
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_builtin_scenarios(name):
    sc = load_scenario(name)
    for key, value in EXPECTED[name].items():
        assert getattr(sc, key) == value


def variant(tmp_path, **changes):
    data = tomllib.loads((SCENARIO_DIR / "paper-worst.toml").read_text())
    data.update(changes)
    path = tmp_path / "sc.toml"
    path.write_text(tomlio.dumps_table(data))
    return str(path)


@pytest.mark.parametrize("changes, key, rule", [
    ({"r0_m": [0.0, 0.0, float("nan")]}, "r0_m", "finite"),
    ({"r0_m": [0.0, 0.0, 0.0]}, "r0_m[2]", "> 0"),
    ({"v0_m_s": [20.0, 0.0, 5.0]}, "v0_m_s[2]", "<= -1"),  # climbing under the parachute
    ({"height_m": 800.0}, "height_m", "unknown key"),  # the old scalar keys are gone
    ({"vertical_speed_m_s": 33.0}, "vertical_speed_m_s", "unknown key"),
    ({"tilt_deg": 95.0}, "tilt_deg", "< 90"),
    ({"drift_m_s": 3.0}, "drift_m_s", "unknown key"),
])
def test_bad_scenario_exits_2(tmp_path, capsys, changes, key, rule):
    assert main(["simulate", "--scenario", variant(tmp_path, **changes)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and rule in err


def test_unknown_builtin_name_exits_2(capsys):
    assert main(["simulate", "--scenario", "paper-best"]) == 2
    assert "unknown scenario" in capsys.readouterr().err


def test_simulate_writes_json_telemetry_and_plot(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["simulate", "--scenario", "paper-withdrawal", "--json", str(out),
                 "--telemetry", str(tmp_path / "t.csv"), "--plot", str(tmp_path / "f.png")]) == 0
    report = json.loads(out.read_text())
    for key in ("success", "fuel_kg", "fuel_fraction", "withdrawal_m", "max_tilt_deg",
                "max_chamber_thrust_difference_N", "wall_time_s"):
        assert key in report
    assert set(report["touchdown"]) == {"vertical_speed_m_s", "horizontal_speed_m_s", "tilt_deg"}
    # the flight to rest, the withdrawal judgement, the navigation at contact, the separation
    assert report["withdrawal_judged"] is True and report["at_rest"] is True
    assert 0.0 <= report["engine_stop_s"] <= 0.05 and report["resting_tilt_deg"] < 7.0
    assert set(report["navigation_error_at_contact"]) == {"velocity_m_s", "height_m",
                                                          "attitude_deg"}
    assert set(report["separation"]) == {"r_m", "v_m_s", "mass_kg", "t_s"}
    assert report["warmup_fuel_kg"] + report["fuel_from_separation_kg"] == pytest.approx(
        report["fuel_kg"], rel=1e-12)
    assert report["success"] is True
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["t_s", "ip", "h_nav_m", "Vr_nav_m_s", "Vx_nav_m_s", "Vy_nav_m_s"]
    assert (tmp_path / "f.png").stat().st_size > 10000
    assert "LANDED" in capsys.readouterr().out
