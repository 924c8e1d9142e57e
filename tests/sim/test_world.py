"""The world's switches: the scenario's ``[world]`` table, the campaign's world, bad input.

docs/design.md, "The world": each effect is switchable per scenario and on by default; a
scenario, vehicle or dispersion file that breaks a rule exits 2 with one line naming the key.
The physics of each term is tested against its closed form in
``tests/dynamics/test_aerodynamics.py``.
"""

import argparse
import dataclasses
import tomllib

import numpy as np
import pytest

from marsbrake import tomlio
from marsbrake.dynamics import layout, load_vehicle
from marsbrake.dynamics.terrain import Terrain
from marsbrake.sim.campaign import CampaignConfig
from marsbrake.sim.campaign.case import case_inputs
from marsbrake.sim.campaign.dispersions import DEFAULT_DISPERSIONS, load_dispersions
from marsbrake.sim.flight import flight_parameters, fly
from marsbrake.sim.scenario import SCENARIO_DIR, builtin_scenarios, load_scenario
from marsbrake.sim.world import EFFECTS, VACUUM, World, parse_world
from marsbrake.studies import cmd_montecarlo
from marsbrake.studies.cli import main

EXPECTED = {
    "exit_bad_input": 2,
    # sim/data/dispersions.toml: the world's entries (each sourced there)
    "surface_density_scale": (0.8, 1.2),
    "scale_height_scale": (0.9, 1.1),
    "wind_layer_height_m": (100.0, 500.0),
    "wind_roughness_m": (0.001, 0.03),
    # the rough terrain's (Golombek & Rapp 1997's rock abundance; the swells: assumptions)
    "terrain_rock_abundance": (0.03, 0.10),
    "terrain_undulation_amplitude_m": (0.0, 0.3),
    "terrain_undulation_wavelength_m": (20.0, 80.0),
    # the reference lander's footprint radius: its feet 1.5 m from X_b
    "footprint_radius_m": 1.5,
}


def scenario_variant(tmp_path, world):
    data = tomllib.loads((SCENARIO_DIR / "paper-worst.toml").read_text())
    data["world"] = world
    path = tmp_path / "sc.toml"
    path.write_text(tomlio.dumps_table(data))
    return str(path)


def test_every_builtin_scenario_flies_the_default_world():
    """Every effect on by default; the published benchmark (Acikmese & Ploen 2007) flies its own
    vacuum, every effect off in its file."""
    for name in builtin_scenarios():
        expected = VACUUM if name.startswith(("acikmese2007", "vehicle-acikmese")) else World()
        assert load_scenario(name).world == expected, name
    assert all(getattr(World(), name) for name in EFFECTS)
    assert World().label == "all" and VACUUM.label == "vacuum"
    assert World.alone("gusts") == World.only("aerodynamics", "wind", "gusts")


@pytest.mark.parametrize("world, key, rule", [
    ({"aerodynamics": True, "turbulence": True}, "world.turbulence", "unknown key"),
    ({"wind": False}, "world.gusts", "needs world.wind"),
    ({"latency": "yes"}, "world.latency", "true or false"),
    ({"aerodynamics": False, "gusts": False}, "world.wind", "needs world.aerodynamics"),
    ({"aerodynamics": 1}, "world.aerodynamics", "true or false"),
    ({"mass_properties": "on"}, "world.mass_properties", "true or false"),
])
def test_bad_world_table_exits_2(tmp_path, capsys, world, key, rule):
    assert main(["simulate", "--scenario", scenario_variant(tmp_path, world)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and rule in err, err


def test_world_table_sets_the_plant_parameters(tmp_path):
    sc = load_scenario(scenario_variant(tmp_path, {"gusts": False, "latency": False}))
    assert sc.world == World(gusts=False, latency=False)  # the keys not named stay on
    vehicle = load_vehicle()
    terrain = Terrain(0.0, 0.0)
    p = flight_parameters(layout.NOMINAL_P, sc, vehicle, 1500.0, terrain)[0]
    assert p[layout.AERO_ON] == 1.0
    assert tuple(p[layout.LANDER_WIND_L]) == sc.v0_m_s[:2]  # the canopy's wind aloft
    assert tuple(p[layout.WIND_L]) == (*sc.v0_m_s[:2], 0.0)
    off = flight_parameters(layout.NOMINAL_P, dataclasses.replace(sc, world=VACUUM), vehicle,
                            1500.0, terrain)[0]
    assert off[layout.AERO_ON] == 0.0 and np.all(off[layout.LANDER_WIND_L] == 0.0)
    assert off[layout.MASS_PROPERTIES_ON] == 0.0


@pytest.mark.parametrize("mass_kg, factor", [(1500.0, 1.0), (1545.0, 1395.0 / 1350.0)])
def test_the_mass_properties_switch_sets_the_flights_dry_mass(mass_kg, factor):
    """On: ``p[MASS_PROPERTIES_ON]`` is the flight's dry mass (its start less the vehicle's
    150 kg of propellant) over the file's 1350 kg; off: 0, the mass properties of separation."""
    vehicle, terrain = load_vehicle(), Terrain(0.0, 0.0)
    sc = dataclasses.replace(load_scenario("paper-worst"), world=World.only("mass_properties"))
    p = flight_parameters(layout.NOMINAL_P, sc, vehicle, mass_kg, terrain)[0]
    assert p[layout.MASS_PROPERTIES_ON] == pytest.approx(factor, rel=1e-15)
    assert World.only("mass_properties").label == "mass_properties"


def _dispersion_variant(tmp_path, table, key, value):
    data = tomlio.read_table(DEFAULT_DISPERSIONS)
    data[table][key] = value
    path = tmp_path / "d.toml"
    path.write_text(tomlio.dumps_table(data))
    return str(path)


@pytest.mark.parametrize("table, key, value", [
    ("surface_density_scale", "low", 0.1),
    ("scale_height_scale", "high", 3.0),
    ("wind_roughness_m", "high", 1.0),
    ("wind_layer_height_m", "low", -5.0),
])
def test_bad_world_dispersion_exits_2(tmp_path, capsys, table, key, value):
    path = _dispersion_variant(tmp_path, table, key, value)
    assert main(["montecarlo", "--selftest", "--n", "4", "--dispersions", path]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{table}.{key}" in err
    assert "plausible range" in err


def test_world_dispersions_are_drawn_and_reach_the_plant():
    d = load_dispersions()
    rng = np.random.default_rng(7)
    draws = [d.sample(rng) for _ in range(400)]
    for name in ("surface_density_scale", "scale_height_scale", "wind_layer_height_m",
                 "wind_roughness_m"):
        values = np.array([s[name] for s in draws])
        lo, hi = EXPECTED[name]
        assert lo <= values.min() and values.max() <= hi and values.std() > 0, name
    config = CampaignConfig(n=2, seed=3, world=World.only("aerodynamics", "wind"))
    scenario, kwargs, _ = case_inputs(config, 1)
    assert scenario.world == config.world
    p = kwargs["p"]
    sample = config.dispersions.sample(config.generators(1).dispersions)
    assert p[layout.DENSITY_SCALE] == sample["surface_density_scale"]
    assert p[layout.WIND_LAYER_M] == sample["wind_layer_height_m"]
    assert p[layout.ROUGHNESS_M] == sample["wind_roughness_m"]


def test_the_world_is_part_of_a_campaigns_identity():
    default = CampaignConfig(n=2, seed=3)
    assert default.world == World()
    some = CampaignConfig(n=2, seed=3, world=World.only("aerodynamics"))
    assert default.hash != some.hash
    assert CampaignConfig.from_dict(some.to_dict()) == some
    assert CampaignConfig.from_dict(default.to_dict()).world == World()


def test_the_world_changes_the_landing():
    """From separation at 640 m: the drag slows the descent before the engine starts, so the
    world-on landing differs from the vacuum one."""
    sc = load_scenario("paper-worst").with_state(height_m=640.0, start_mode=8)
    vacuum = fly(dataclasses.replace(sc, world=VACUUM), record=False)
    world = fly(dataclasses.replace(sc, world=World.only("aerodynamics", "wind")),
                record=False)
    assert world.report.fuel_kg != vacuum.report.fuel_kg
    assert not np.array_equal(world.x_final, vacuum.x_final)


@pytest.mark.parametrize("world, rule", [("turbulence", "unknown effect 'turbulence'"),
                                         ("wind", "needs world.aerodynamics"),
                                         ("aerodynamics,gusts", "needs world.wind"),
                                         ("all,none", "unknown effect 'all'")])
def test_a_bad_world_option_exits_2(tmp_path, capsys, monkeypatch, world, rule):
    monkeypatch.chdir(tmp_path)
    assert main(["montecarlo", "--selftest", "--n", "2", "--world", world]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--world" in err and rule in err, err
    assert not any(tmp_path.iterdir())  # refused before any work


def test_the_world_option_reaches_the_campaign():
    parser = argparse.ArgumentParser()
    cmd_montecarlo.add_arguments(parser)
    config = cmd_montecarlo.build_config(parser.parse_args(
        ["--n", "2", "--world", "aerodynamics, wind"]))
    assert config.world == World.only("aerodynamics", "wind")
    assert cmd_montecarlo.build_config(parser.parse_args(["--n", "2"])).world == World()
    assert parse_world("all") == World() and parse_world("none") == VACUUM


@pytest.mark.parametrize("table, key, value, named, rule", [
    ("terrain_rock_abundance", "low", -0.01, "terrain_rock_abundance.low", "plausible range"),
    ("terrain_rock_diameter_max_m", "value", 0.1, "terrain_rock_diameter_min_m.value",
     "must stay below terrain_rock_diameter_max_m"),
    ("terrain_undulation_amplitude_m", "high", 1.5, "terrain_undulation_amplitude_m.high",
     "must be at most 0.25"),
])
def test_bad_terrain_dispersion_exits_2(tmp_path, capsys, table, key, value, named, rule):
    path = _dispersion_variant(tmp_path, table, key, value)
    assert main(["montecarlo", "--selftest", "--n", "4", "--dispersions", path]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and rule in err, err


def test_rocks_larger_than_the_lander_exit_2_before_any_flight(tmp_path, capsys, monkeypatch):
    path = _dispersion_variant(tmp_path, "terrain_rock_diameter_max_m", "value", 1.6)
    monkeypatch.chdir(tmp_path)
    assert main(["montecarlo", "--n", "2", "--world", "terrain", "--dispersions", path,
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "terrain_rock_diameter_max_m.value" in err and "larger than the lander" in err
    assert f"footprint radius {EXPECTED['footprint_radius_m']:g} m" in err
    assert not (tmp_path / "run").exists()  # refused before any work
    # the same rocks fit a campaign that flies without the terrain
    assert CampaignConfig(n=2, seed=1, dispersions=load_dispersions(path),
                          world=World(terrain=False)).world == World(terrain=False)


def test_a_normal_rock_size_is_judged_at_the_clip_of_its_range(tmp_path, capsys):
    """A normal draw beyond 3 sigma is clipped to the quantity's range (0.1-5 m), not to
    mean +- 3 sigma: 1.0 +- 0.1 m can draw a 5 m rock, past the footprint, so it is refused
    (and the smallest rock, 5 cm, stays below the clip's lower end, 0.1 m)."""
    data = tomlio.read_table(DEFAULT_DISPERSIONS)
    data["terrain_rock_diameter_min_m"]["value"] = 0.05
    data["terrain_rock_diameter_max_m"] = {"distribution": "normal", "mean": 1.0, "sigma3": 0.1}
    path = tmp_path / "d.toml"
    path.write_text(tomlio.dumps_table(data))
    assert main(["montecarlo", "--n", "2", "--world", "terrain", "--dispersions", str(path),
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "terrain_rock_diameter_max_m.sigma3" in err and "larger than the lander" in err
    assert not (tmp_path / "run").exists()


def test_terrain_dispersions_are_drawn_and_reach_the_case():
    d = load_dispersions()
    rng = np.random.default_rng(7)
    draws = [d.sample(rng) for _ in range(400)]
    for name in ("terrain_rock_abundance", "terrain_undulation_amplitude_m",
                 "terrain_undulation_wavelength_m"):
        values = np.array([s[name] for s in draws])
        lo, hi = EXPECTED[name]
        assert lo <= values.min() and values.max() <= hi and values.std() > 0, name
    off = CampaignConfig(n=2, seed=3, world=World(terrain=False))
    on = CampaignConfig(n=2, seed=3, world=World.only("terrain"))
    assert case_inputs(off, 1)[1]["rough"] is None
    rough = case_inputs(on, 1)[1]["rough"]
    sample = on.dispersions.sample(on.generators(1).dispersions)
    assert rough.rock_abundance == sample["terrain_rock_abundance"]
    assert rough.undulation_wavelength_m == sample["terrain_undulation_wavelength_m"]
    # the terrain's seed is the case's own: another case, another field; the same case, the same
    assert case_inputs(on, 2)[1]["rough"].seed != rough.seed
    assert case_inputs(on, 1)[1]["rough"] == rough
    # and the other generators are what they were without it
    assert np.array_equal(case_inputs(off, 1)[1]["p"], case_inputs(on, 1)[1]["p"])
