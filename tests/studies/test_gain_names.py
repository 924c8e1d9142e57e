"""Gain sets by name (issue 28, item 5): ``--gains tuned``, ``mb.load_gains("tuned")``,
``marsbrake gains``.

A bare name (no path separator, no ``.toml``) is ``results/gains/NAME.toml``, the package data
``marsbrake.gains``; an unknown one is exit 2 in one line naming the option and listing the
installed sets. ``marsbrake gains`` prints each set's name, the first 16 hex digits of the
sha256 of its canonical text and the first line of its header (``studies/cmd_gains.py``).
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest

import marsbrake as mb
from marsbrake import tomlio
from marsbrake.gnc.gains import gains_dir, gains_path, is_gains_name, load_gains
from marsbrake.studies.cli import main
from marsbrake.studies.cmd_gains import gains_argument
from marsbrake.studies.errors import UsageError
from marsbrake.tomlio import ConfigError

EXPECTED = {
    "installed": ("paper", "tuned"),
    # the first line of each file's header (results/gains/*.toml)
    "headers": {
        "paper": 'marsbrake gain set "paper": what the paper (Part 2, sec. 3.2-3.3) states or '
                 "implies for the",
        "tuned": 'Four chained CMA-ES searches of 2026-12-17 (docs/tuning.md, "Measured"), on '
                 "the loop with the",
    },
    "hash_digits": 16,
    "exit_bad_input": 2,
    "listing": "installed: paper, tuned; a file needs a '/' or '.toml'",
}


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def test_load_gains_by_name_is_load_gains_of_the_file():
    assert mb.load_gains("tuned") == load_gains(gains_dir() / "tuned.toml")
    assert load_gains("paper") == load_gains() == load_gains(str(gains_dir() / "paper.toml"))
    assert load_gains("tuned").name == "tuned"


@pytest.mark.parametrize("value,bare", [("tuned", True), ("tuned.toml", False),
                                        ("./tuned", False), ("sets/tuned", False),
                                        (Path("tuned"), False), ("", False)])
def test_what_a_bare_name_is(value, bare):
    assert is_gains_name(value) is bare


def test_an_unknown_name_lists_the_installed_sets():
    with pytest.raises(ConfigError) as info:
        load_gains("tunde")
    assert str(info.value) == f"gains: no installed gain set 'tunde' ({EXPECTED['listing']})"
    assert gains_path("tuned") == gains_dir() / "tuned.toml"
    assert gains_argument("--gains", "tuned") == gains_dir() / "tuned.toml"
    with pytest.raises(UsageError, match=r"^--gains \./tuned: file not found$"):
        gains_argument("--gains", "./tuned")  # a path stays a path


@pytest.mark.parametrize("argv,option", [
    (["simulate", "--gains", "tunde"], "--gains"),
    (["montecarlo", "--selftest", "--n", "2", "--gains", "tunde"], "--gains"),
    (["compare", "--grid", "quick", "--gains", "paper", "tunde"], "--gains"),
    (["verify", "tunde"], "FILE"),
    (["tune", "--start", "tunde", "--out", "best.toml"], "--start"),
    (["tune", "--gains", "tunde", "--out", "best.toml"], "--gains"),
])
def test_an_unknown_name_is_exit_2_in_one_line(capsys, tmp_path, argv, option):
    capsys.readouterr()
    assert main(argv) == EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"marsbrake {argv[0]}: error: {option} tunde: no installed gain set "
                   f"'tunde' ({EXPECTED['listing']})"]
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_simulate_flies_the_named_set(tmp_path):
    out = tmp_path / "r.json"
    assert main(["simulate", "--gains", "tuned", "--json", str(out)]) == 0
    flown = json.loads(out.read_text())["fuel_kg"]
    scenario = mb.load_scenario("paper-worst")  # simulate's default scenario
    assert flown == mb.fly(scenario, load_gains(gains_dir() / "tuned.toml")).report.fuel_kg
    assert flown != mb.fly(scenario, load_gains()).report.fuel_kg  # not the paper set


def test_marsbrake_gains_prints_every_installed_set(capsys):
    capsys.readouterr()
    assert main(["gains"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"installed gain sets ({gains_dir()})")
    assert len(lines) == 1 + len(EXPECTED["installed"])
    for line, name in zip(lines[1:], EXPECTED["installed"], strict=True):
        digest = hashlib.sha256(tomlio.canonical(load_gains(gains_dir() / f"{name}.toml"))
                                .encode()).hexdigest()[:EXPECTED["hash_digits"]]
        assert re.split(r"\s{2}", line, maxsplit=2) == [name, digest,
                                                        EXPECTED["headers"][name]]


def test_tune_out_help_no_longer_suggests_the_package_folder(capsys):
    with pytest.raises(SystemExit):
        main(["tune", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--out FILE" in text and "results/gains/NAME.toml" not in text
    assert "only when placed in results/gains deliberately" in text
