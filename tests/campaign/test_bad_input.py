"""every bad input gets one clear line and exit 2, and nothing runs or is written.

One test per row of the issue's table (and its small things), driven in-process through
``marsbrake.studies.cli.main``; the current directory is a fresh temporary one, so that a
default run directory (``runs/``) would be seen.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import shutil
import stat
from pathlib import Path

import pytest

from marsbrake import tomlio
from marsbrake.dynamics import REFERENCE_LANDER, load_vehicle
from marsbrake.gnc.gains import PAPER_GAINS, gains_dir, load_gains
from marsbrake.sim.campaign import CampaignConfig, run_campaign
from marsbrake.sim.campaign.dispersions import DEFAULT_DISPERSIONS, load_dispersions
from marsbrake.sim.campaign.executors import LocalBackend, run_chunks
from marsbrake.sim.campaign.selftest import selftest_case
from marsbrake.sim.campaign.statistics import outcome_sha256
from marsbrake.sim.outcome import TouchdownLimits, judge, make_outcome
from marsbrake.studies.cli import main

EXPECTED = {
    # the table: the input and the key (or option) its one line must name
    "exit_bad_input": 2,
    # the upward "landings": -44.6 and -64.6 m/s, judged by magnitude they are hard,
    # and a flight that moves up at "contact" never descended
    "upward_speeds_m_s": (-44.6, -64.6),
    "upward_cause": "no-descent",
    # docs/design.md touchdown limit: 3 m/s; 2.2 m/s down is within it (paper-worst, README table)
    "soft_m_s": 2.2,
    # umask 022 -> files 0644 (POSIX open(2): mode & ~umask)
    "mode_under_umask_022": 0o644,
    "n_max": 1_000_000,
}
PAPER = gains_dir() / PAPER_GAINS


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def files_under(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def bad(capsys, argv, key, root=None, code=EXPECTED["exit_bad_input"]):
    """Run the CLI; assert the exit code, one line naming ``key``, and nothing written."""
    root = Path.cwd() if root is None else root
    before = files_under(root)
    capsys.readouterr()
    assert main(argv) == code
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert len(lines) == 1, out.err
    assert "Traceback" not in out.err and key in lines[0], lines
    assert files_under(root) == before
    return lines[0]


def toml_edit(src: Path, dst: Path, table: str | None, key: str, value: str) -> Path:
    """Copy a TOML file with ``key`` of ``[table]`` set to the literal ``value``."""
    data = tomlio.read_table(src)
    where = data if table is None else data[table]
    where[key] = "__VALUE__"
    dst.write_text(tomlio.dumps_table(data).replace('"__VALUE__"', value))
    return dst


# --- row 1: a NaN gain, a vehicle file given as gains: exit 2 before any case flies
def test_nan_gain_is_refused_before_any_case(capsys, tmp_path):
    g = toml_edit(PAPER, tmp_path / "g.toml", "segment9", "sn", "nan")
    bad(capsys, ["montecarlo", "--selftest", "--n", "4", "--gains", str(g)], "segment9.sn")


def test_a_vehicle_file_given_as_gains_is_refused(capsys):
    bad(capsys, ["montecarlo", "--n", "4", "--gains", str(REFERENCE_LANDER)], "unknown key")


# --- row 2: a huge n is bounded, the to-do list is streamed
@pytest.mark.parametrize("n", ["1e20", str(10**20), "0", "-3"])
def test_huge_or_nonpositive_n_is_refused(capsys, n):
    bad(capsys, ["montecarlo", "--selftest", "--n", n], "--n")


def test_the_todo_list_is_streamed():
    config = CampaignConfig(n=10**6, seed=1, chunk_size=2, case_model="selftest")
    pulled, ran = [0], []

    def ids():
        for cid in itertools.count():
            pulled[0] += 1
            yield cid

    backend = LocalBackend(1)
    try:
        todo = itertools.islice(ids(), 12)
        run_chunks(backend, selftest_case, config, todo,
                   lambda outs: ran.append((len(ran), pulled[0])))
    finally:
        backend.close()
    # never more than the chunks in flight (2 per worker) plus one chunk ahead were pulled
    assert all(p <= 2 * (i + 1) + 2 * 2 * 1 + 2 for i, p in ran), ran
    assert pulled[0] == 12


# --- row 3: sign rules on dispersion ranges; the touchdown check judges the magnitude
def test_a_dispersion_that_can_make_the_descent_upward_is_refused(capsys, tmp_path):
    text = DEFAULT_DISPERSIONS.read_text().replace("low = 30.0\nhigh = 65.0",
                                                   "low = -10.0\nhigh = 65.0")
    (tmp_path / "d.toml").write_text(text)
    line = bad(capsys, ["montecarlo", "--selftest", "--n", "4", "--dispersions",
                        str(tmp_path / "d.toml")], "vertical_speed_m_s.low")
    assert "[1, 200]" in line


@pytest.mark.parametrize("v", EXPECTED["upward_speeds_m_s"])
def test_an_upward_contact_is_a_failure_with_its_cause(v):
    checks = judge(TouchdownLimits(), v, 0.5, 1.0, 0.01, 100.0)
    assert not checks.pass_vertical_speed and checks.cause == EXPECTED["upward_cause"]
    o = make_outcome(0, TouchdownLimits(), vertical_speed_m_s=v, horizontal_speed_m_s=0.5,
                     tilt_deg=1.0, fuel_kg=1.0, fuel_fraction=0.01, withdrawal_m=100.0,
                     max_tilt_deg=1.0, max_chamber_thrust_difference_N=0.0)
    assert not o.success and o.cause == EXPECTED["upward_cause"]
    assert judge(TouchdownLimits(), EXPECTED["soft_m_s"], 0.5, 1.0, 0.01, 100.0).cause == ""


# --- row 4: physical plausibility ranges for every key
def _disp_sigma(tmp_path, name, sigma3):
    text = DEFAULT_DISPERSIONS.read_text()
    head = f"[{name}]"
    i = text.index(head)
    j = text.index("sigma3 = ", i)
    k = text.index("\n", j)
    (tmp_path / "d.toml").write_text(text[:j] + f"sigma3 = {sigma3}" + text[k:])
    return tmp_path / "d.toml"


def test_mass_scale_3sigma_10_is_refused(capsys, tmp_path):
    bad(capsys, ["montecarlo", "--selftest", "--n", "4", "--dispersions",
                 str(_disp_sigma(tmp_path, "mass_scale", 10.0))], "mass_scale")


def test_gain_sn_1e30_is_refused(capsys, tmp_path):
    g = toml_edit(PAPER, tmp_path / "g.toml", "segment10", "sn", "1e30")
    bad(capsys, ["montecarlo", "--selftest", "--n", "4", "--gains", str(g)], "segment10.sn")
    bad(capsys, ["simulate", "--gains", str(g)], "segment10.sn")


SCENARIO = Path(__file__).parents[2] / "sim" / "data" / "scenarios" / "paper-worst.toml"


@pytest.mark.parametrize("key,value", [
    ("height_m", "1e30"), ("vertical_speed_m_s", "1e30"), ("horizontal_speed_m_s", "1e30"),
    ("cm_offset_B_m", "[0.0, 1000.0, 0.0]"), ("body_rate_B_deg_s", "[1e30, 0.0, 0.0]"),
    ("vertical_speed_m_s", "-40.0"),
])
def test_implausible_scenario_values_are_refused(capsys, tmp_path, key, value):
    s = toml_edit(SCENARIO, tmp_path / "s.toml", None, key, value)
    bad(capsys, ["simulate", "--scenario", str(s)], key)


@pytest.mark.parametrize("table,key,value,named", [
    ("mass", "inertia_xx_kg_m2", "1e30", "mass.inertia_xx_kg_m2"),
    ("mass", "inertia_xx_kg_m2", "2000.0", "triangle inequality"),
    ("mars", "gravity_m_s2", "1e-300", "mars.gravity_m_s2"),
    ("engine", "thrust_min_N", "16000.0", "engine.thrust_min_N"),
])
def test_implausible_vehicles_are_refused(capsys, tmp_path, table, key, value, named):
    v = toml_edit(REFERENCE_LANDER, tmp_path / "v.toml", table, key, value)
    bad(capsys, ["model", "--vehicle", str(v)], named)
    bad(capsys, ["montecarlo", "--selftest", "--n", "2", "--vehicle", str(v)], named)


# --- row 5: directories, non-UTF-8 files, unwritable outputs, garbage scheduler
def test_a_directory_given_as_gains_is_named_a_directory(capsys, tmp_path):
    line = bad(capsys, ["montecarlo", "--selftest", "--gains", str(tmp_path)], "--gains")
    assert "directory" in line and "not found" not in line


def test_a_non_utf8_file(capsys, tmp_path):
    (tmp_path / "g.toml").write_bytes(b"name = \"\xff\xfe\"\n")
    bad(capsys, ["simulate", "--gains", str(tmp_path / "g.toml")], "UTF-8")


@pytest.mark.parametrize("argv,key", [
    (["montecarlo", "--selftest", "--n", "2", "--json", "/proc/x.json"], "--json"),
    (["montecarlo", "--selftest", "--n", "2", "--plot", "/proc/x.png"], "--plot"),
    (["montecarlo", "--selftest", "--n", "2", "--json", "."], "--json"),
    (["montecarlo", "--selftest", "--n", "2", "--out", "/proc/run"], "--out"),
    (["simulate", "--telemetry", "/proc/t.csv"], "--telemetry"),
    (["simulate", "--json", "/proc/t.json"], "--json"),
    (["montecarlo", "--selftest", "--n", "2", "--scheduler", "garbage"], "--scheduler"),
    (["montecarlo", "--selftest", "--n", "2", "--chunk-size", "0"], "--chunk-size"),
    (["montecarlo", "--selftest", "--n", "2", "--workers", "0"], "--workers"),
    (["montecarlo", "--n", "abc"], "--n"),
    (["optimal", "--nodes", "0"], "--nodes"),
])
def test_bad_flags_are_refused_before_the_work(capsys, argv, key):
    bad(capsys, argv, key)


def test_an_unknown_dispersion_quantity_lists_the_file_names(capsys, tmp_path):
    (tmp_path / "d.toml").write_text(DEFAULT_DISPERSIONS.read_text() + "\n[foo_deg]\n"
                                     "distribution = \"constant\"\nvalue = 1.0\n")
    line = bad(capsys, ["montecarlo", "--selftest", "--dispersions", str(tmp_path / "d.toml")],
               "foo_deg")
    assert "ground_slope_deg" in line and "ground_slope_rad" not in line


# --- row 7: --workers beyond the cases and cores is capped, with a note
def test_workers_are_capped_with_a_note(capsys):
    assert main(["montecarlo", "--selftest", "--n", "3", "--workers", "1000", "--out", "r",
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "capped at" in out and "3 cases" in out


# --- row 8: resume takes only its own rows
@pytest.fixture
def full_run(tmp_path):
    config = CampaignConfig(n=20, seed=5, chunk_size=4, case_model="selftest")
    res = run_campaign(config, selftest_case, workers=1, run_dir=tmp_path / "full",
                       progress=False)
    return config, res


def test_resume_refuses_the_rows_of_another_seed(tmp_path, full_run):
    config, full = full_run
    other = dataclasses.replace(config, seed=6)
    run_campaign(other, selftest_case, workers=1, run_dir=tmp_path / "other", progress=False)
    mixed = tmp_path / "mixed"
    shutil.copytree(tmp_path / "full", mixed)
    own = (mixed / "cases.csv").read_text().splitlines(keepends=True)
    foreign = (tmp_path / "other" / "cases.csv").read_text().splitlines(keepends=True)
    (mixed / "cases.csv").write_text("".join(own[:6] + foreign[6:]))
    res = run_campaign(config, selftest_case, workers=1, run_dir=mixed, resume=True,
                       progress=False)
    assert (res.n_resumed, res.n_dropped) == (5, 15)
    assert res.statistics.outcome_sha256 == full.statistics.outcome_sha256
    assert (mixed / "cases.csv").read_bytes() == (tmp_path / "full" / "cases.csv").read_bytes()


def test_resume_refuses_a_row_cut_inside_a_field(tmp_path, full_run):
    config, full = full_run
    cut = tmp_path / "cut"
    shutil.copytree(tmp_path / "full", cut)
    lines = (cut / "cases.csv").read_text().splitlines(keepends=True)
    row = lines[4]
    i = row.index(".") + 3  # inside a float of case 3, the line still ends in a newline
    lines[4] = row[:i] + "\n"
    extra = lines[7].replace("\n", "").split(",")  # a case id beyond n, check value of row 6
    extra[0] = "999"
    (cut / "cases.csv").write_text("".join(lines) + ",".join(extra) + "\n")
    res = run_campaign(config, selftest_case, workers=1, run_dir=cut, resume=True,
                       progress=False)
    assert (res.n_resumed, res.n_dropped) == (19, 2)
    assert res.statistics.outcome_sha256 == full.statistics.outcome_sha256


# --- row 9: the same campaign twice in the default run directory
def test_the_same_campaign_twice_reports_the_stored_result(capsys, tmp_path):
    argv = ["montecarlo", "--selftest", "--n", "6", "--seed", "5", "--no-progress"]
    assert main(argv + ["--workers", "1", "--json", "a.json"]) == 0
    assert main(argv + ["--workers", "2", "--json", "b.json"]) == 0
    assert "its result again" in capsys.readouterr().out
    a, b = (json.loads(Path(f).read_text()) for f in ("a.json", "b.json"))
    assert a["outcome_sha256"] == b["outcome_sha256"] and a["config_hash"] == b["config_hash"]
    # another campaign with the same seed and n gets its own, time-stamped directory
    assert main(argv + ["--faults", "lte-stuck"]) == 0
    dirs = sorted(p.name for p in (tmp_path / "runs" / "montecarlo").iterdir())
    assert len(dirs) == 2 and dirs[0] == "seed5-n6" and dirs[1].startswith("seed5-n6-")


# --- identity by content
def test_identity_is_content_not_path(tmp_path):
    g1 = tmp_path / "a.toml"
    shutil.copy(PAPER, g1)
    g2 = tmp_path / "sub" / "b.toml"
    g2.parent.mkdir()
    g2.write_text("# the same gains, other comments\n" + PAPER.read_text())
    c1 = CampaignConfig(n=3, seed=1, gains=load_gains(g1), case_model="selftest")
    c2 = CampaignConfig(n=3, seed=1, gains=load_gains(g2), case_model="selftest")
    assert c1.hash == c2.hash
    # a file rewritten in place is another campaign, and flies differently in this process
    v = tmp_path / "v.toml"
    shutil.copy(REFERENCE_LANDER, v)
    before = CampaignConfig(n=3, seed=1, vehicle=load_vehicle(v), case_model="selftest")
    toml_edit(REFERENCE_LANDER, v, "engine", "thrust_max_N", "12000.0")
    after = CampaignConfig(n=3, seed=1, vehicle=load_vehicle(v), case_model="selftest")
    assert before.hash != after.hash
    assert selftest_case(before, 0).to_row() != selftest_case(after, 0).to_row()
    assert outcome_sha256([selftest_case(before, i) for i in range(3)]) != outcome_sha256(
        [selftest_case(after, i) for i in range(3)])


def test_the_plant_cache_is_keyed_by_content(tmp_path):
    from marsbrake.sim.campaign.case import plant_of

    v = load_vehicle()
    assert plant_of(v) is plant_of(load_vehicle(REFERENCE_LANDER))
    heavier = dataclasses.replace(v, mass=dataclasses.replace(v.mass, wet_mass_kg=1600.0))
    assert plant_of(heavier) is not plant_of(v)


def test_dispersion_text_round_trips_exactly():
    d = load_dispersions()
    from marsbrake.sim.campaign.dispersions import dispersions_from_text

    assert dispersions_from_text(d.canonical_text()) == d


# --- small things
def test_outputs_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        tomlio.atomic_write_text(tmp_path / "x.txt", "x\n")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "x.txt").stat().st_mode) == EXPECTED["mode_under_umask_022"]
