"""Bad list options and a bad ``optimal --from`` state: exit 2, one line, before any work.

Known values: bad input exits 2 with one line naming the option and the rule, nothing written
(docs/design.md, "Conventions"; ``studies/cli.py``); the fault names are
``sim.campaign.faults.FAULT_NAMES``; the plausible ranges of a scenario's start state are the
field metadata of ``sim/scenario.py`` (``r0_m``, ``v0_m_s``), read here rather than copied, and
``Scenario.__post_init__``'s mass rule, [1, 1e6] kg. A ``simulate --json`` separation state
(``r_m``, ``v_m_s``, ``mass_kg``, ``t_s``) is what ``optimal --from FILE`` reads
(``studies/optimal_start.py``).
"""

import dataclasses
import json

import pytest

from marsbrake.sim.campaign.faults import FAULT_NAMES
from marsbrake.sim.scenario import Scenario
from marsbrake.studies.cli import main
from marsbrake.studies.option_lists import faults_option, params_option

RANGES = {f.name: f.metadata["range"] for f in dataclasses.fields(Scenario)
          if f.name in ("r0_m", "v0_m_s")}
KNOWN = {
    "exit_bad_input": 2,
    "r0_m range": RANGES["r0_m"],  # sim/scenario.py: +-100 km
    "v0_m_s range": RANGES["v0_m_s"],  # sim/scenario.py: +-500 m/s
    "mass range": "[1, 1e6] kg",  # Scenario.__post_init__
    "paper-worst separation": {"r_m": [128.0, 0.0, 591.1], "v_m_s": [20.1, 0.0, -29.9],
                               "mass_kg": 1498.1, "t_s": 6.4},  # simulate --json, rounded
}
BAD_LISTS = {  # value -> words of the rule the error must give
    "": "at least one item",
    " , ": "at least one item",
    "lte-stuck,,chamber-weak": "item 2 of 'lte-stuck,,chamber-weak' is empty",
    "lte-stuck,": "item 2 of 'lte-stuck,' is empty",
    "lte-stuck,lte-stuck": "item 2 'lte-stuck' is given twice",
    "all,bogus": "unknown fault 'bogus'",
}


def _one_line(capsys, *words: str) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    return err


@pytest.mark.parametrize("value", sorted(BAD_LISTS))
def test_a_bad_faults_list_exits_2_in_every_command(value, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runs = {
        "montecarlo": ["montecarlo", "--selftest", "--n", "4", "--out", "run", "--no-progress"],
        "verify": ["verify", "paper", "--n", "30", "--no-progress"],
        "tune": ["tune", "--params", "vertical.t_max_s", "--budget", "2", "--cases", "2",
                 "--out", "t.toml", "--no-progress"],
    }
    for name, argv in runs.items():
        assert main(argv + ["--faults", value]) == KNOWN["exit_bad_input"], name
        _one_line(capsys, f"marsbrake {name}: error: --faults", BAD_LISTS[value])
    assert list(tmp_path.iterdir()) == []  # nothing written, no run, no history


@pytest.mark.parametrize("value, rule", [
    ("", "at least one item"),
    ("vertical,", "item 2 of 'vertical,' is empty"),
    ("vertical,,lte", "item 2 of 'vertical,,lte' is empty"),
    ("lte,lte", "item 2 'lte' is given twice"),
    ("vertical,nope", "unknown group or tunable gain 'nope'"),
])
def test_a_bad_params_list_exits_2_before_the_search(value, rule, tmp_path, capsys,
                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "--params", value, "--budget", "2", "--cases", "2", "--out",
                 "t.toml", "--no-progress"]) == KNOWN["exit_bad_input"]
    _one_line(capsys, "marsbrake tune: error: --params", rule)
    assert list(tmp_path.iterdir()) == []


def test_good_lists_keep_their_meaning():
    assert faults_option("--faults", None) == ()
    assert faults_option("--faults", "none") == ()
    assert faults_option("--faults", " all ") == FAULT_NAMES
    assert faults_option("--faults", "chamber-weak, lte-stuck") == ("lte-stuck", "chamber-weak")
    assert params_option("--params", "vertical, lte") == "vertical,lte"


def _state_file(tmp_path, key, index, value):
    doc = {"separation": json.loads(json.dumps(KNOWN["paper-worst separation"])),
           "withdrawal_judged": False}
    if index is None:
        doc["separation"][key] = value
    else:
        doc["separation"][key][index] = value
    path = tmp_path / "from.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("key, index, value, named, rule", [
    ("v_m_s", 0, 1e30, "separation.v_m_s[0]", "v0_m_s range"),
    ("v_m_s", 2, KNOWN["v0_m_s range"][0] - 1.0, "separation.v_m_s[2]", "v0_m_s range"),
    ("v_m_s", 1, KNOWN["v0_m_s range"][1] + 1.0, "separation.v_m_s[1]", "v0_m_s range"),
    ("r_m", 2, KNOWN["r0_m range"][1] * 2, "separation.r_m[2]", "r0_m range"),
    ("r_m", 0, KNOWN["r0_m range"][0] * 2, "separation.r_m[0]", "r0_m range"),
    ("mass_kg", None, 5e6, "separation.mass_kg", "mass range"),
    ("mass_kg", None, 0.5, "separation.mass_kg", "mass range"),
])
def test_an_optimal_from_state_outside_a_scenarios_ranges_exits_2(tmp_path, capsys, key, index,
                                                                   value, named, rule):
    src = _state_file(tmp_path, key, index, value)
    out = tmp_path / "o.json"
    assert main(["optimal", "--from", str(src), "--json", str(out)]) == KNOWN["exit_bad_input"]
    bounds = KNOWN[rule]
    text = bounds if isinstance(bounds, str) else f"[{bounds[0]:g}, {bounds[1]:g}]"
    _one_line(capsys, f"marsbrake optimal: error: --from {src}: {named}: must be within",
              text)
    assert not out.exists()
