"""verify, export and tune on real campaigns: committed gain sets verify, files round-trip,
bad input exits 2 before any flight, an interrupted tune writes no gain file and resumes."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from marsbrake import tomlio
from marsbrake.gnc.gains import gains_dir, load_gains
from marsbrake.sim.campaign import CampaignConfig
from marsbrake.sim.campaign.case import fly_case
from marsbrake.studies.cli import main
from marsbrake.tuning.export import export, snap
from marsbrake.tuning.objective import _population_case
from marsbrake.tuning.search_space import search_space

EXPECTED = {
    # Clopper-Pearson, k = n: (1 - 0.9) ** (1 / n); 200/200 gives 0.98855, 852/852 0.9973
    "quick_n": 200, "quick_confidence": 0.98, "cp_200": 0.1 ** (1 / 200),
    "exit_ok": 0, "exit_bad_input": 2, "exit_interrupted": 4,
}
GAIN_FILES = sorted(gains_dir().glob("*.toml"))


@pytest.mark.parametrize("path", GAIN_FILES, ids=lambda p: p.name)
def test_every_committed_gain_set_verifies_quick(path, tmp_path):
    out = tmp_path / "v.json"
    code = main(["verify", str(path), "--n", str(EXPECTED["quick_n"]), "--confidence",
                 str(EXPECTED["quick_confidence"]), "--json", str(out), "--no-progress"])
    data = json.loads(out.read_text())
    assert code == EXPECTED["exit_ok"], data["problems"]
    clean = data["campaigns"][0]
    assert clean["n_success"] == clean["n_cases"] == EXPECTED["quick_n"]
    assert clean["lower_bound_90"] == pytest.approx(EXPECTED["cp_200"], rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("path", GAIN_FILES, ids=lambda p: p.name)
def test_every_committed_gain_set_verifies_full(path):
    assert main(["verify", str(path), "--n", "2000", "--no-progress"]) == EXPECTED["exit_ok"]


def test_export_round_trips_through_load(tmp_path):
    paper = load_gains()
    space = search_space(paper, "all")
    rng = np.random.default_rng(5)
    odd = space.from_unit(rng.random(space.size), name="odd")  # radians that print badly
    path = tmp_path / "odd.toml"
    written = export(odd, path, "header line\nsecond line")
    loaded = load_gains(path)
    assert loaded == written and tomlio.canonical(loaded) == tomlio.canonical(written)
    assert np.allclose(space.values(written), space.values(odd), rtol=1e-14)
    assert snap(loaded) == loaded
    text = path.read_text()
    export(loaded, tmp_path / "again.toml", "header line\nsecond line")
    assert (tmp_path / "again.toml").read_text() == text
    assert text.startswith("# header line\n# second line\n")


def _bad_files(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    text = (gains_dir() / "paper.toml").read_text()
    cases = {
        "unknown": (text.replace("[lte]\n", "[lte]\nbogus_s = 1.0\n"), "lte.bogus_s"),
        "missing": (text.replace("t_max_s = 12.0", ""), "vertical.t_max_s"),
        "nan": (text.replace("h_k_m = 10.0", "h_k_m = nan"), "vertical.h_k_m"),
        "range": (text.replace("s_vr_deg_per_m_s = 12.0", "s_vr_deg_per_m_s = 1e5", 1),
                  "segment9.s_vr_deg_per_m_s"),
    }
    out = {}
    for name, (body, key) in cases.items():
        p = tmp_path / f"{name}.toml"
        p.write_text(body)
        out[name] = (p, key)
    return out


def test_bad_gain_files_exit_2_naming_the_key_before_any_flight(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name, (path, key) in _bad_files(tmp_path).items():
        for argv in (["verify", str(path), "--json", "v.json"],
                     ["tune", "--gains", str(path), "--out", "g/x.toml"],
                     ["tune", "--start", str(path), "--out", "g/x.toml"]):
            t0 = time.perf_counter()
            assert main(argv) == EXPECTED["exit_bad_input"], (name, argv)
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and key in err[0] and "Traceback" not in err[0], (name, err)
            assert time.perf_counter() - t0 < 5.0  # nothing flew
        assert not (tmp_path / "v.json").exists() and not (tmp_path / "g").exists()
        assert not (tmp_path / "runs").exists()


def test_fault_share_needs_faults_and_a_share(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for extra, rule in ((["--fault-share", "0.5"], "needs --faults"),
                        (["--faults", "chamber-weak", "--fault-share", "1.5"], "within [0, 1]"),
                        (["--faults", "chamber-weak", "--fault-share", "nan"], "within [0, 1]")):
        assert main(["tune", *extra, "--out", "g/x.toml"]) == EXPECTED["exit_bad_input"]
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--fault-share" in err[0] and rule in err[0], err
    assert not (tmp_path / "g").exists() and not (tmp_path / "runs").exists()


def test_mixed_search_flies_its_first_cases_clean():
    # fault_share 0.5 of 4 cases: cases 0, 1 clean, 2, 3 with the fault; the same case drawn
    # alone with and without the fault is the second computation
    paper = load_gains()
    faulty = CampaignConfig(n=4, seed=11, faults=("chamber-weak",), gains=paper)
    clean = dataclasses.replace(faulty, faults=())
    for j, config in ((1, clean), (2, faulty)):
        mixed = _population_case((paper,), 4, 2, False, faulty, j)
        alone = fly_case(config, j)
        assert (mixed.fuel_kg, mixed.vertical_speed_m_s) == (alone.fuel_kg,
                                                              alone.vertical_speed_m_s)
    assert fly_case(faulty, 1).fuel_kg != fly_case(clean, 1).fuel_kg  # the fault shows


def test_each_fault_in_turn_flies_one_fault_a_case():
    # two faults, fault_share 1 of 4 cases, mixed "each": cases 0, 2 fly imu-saturation alone,
    # 1, 3 lte-stuck alone (the canonical order of parse_faults); the case drawn with that one
    # fault alone is the second computation
    paper = load_gains()
    both = CampaignConfig(n=4, seed=11, faults=("imu-saturation", "lte-stuck"), gains=paper)
    for j, fault in ((0, "imu-saturation"), (1, "lte-stuck"), (2, "imu-saturation")):
        mixed = _population_case((paper,), 4, 0, True, both, j)
        alone = fly_case(dataclasses.replace(both, faults=(fault,)), j)
        assert mixed.faults == alone.faults and fault in mixed.faults
        assert mixed.to_row() == alone.to_row()
    assert fly_case(both, 0).faults.count(";") == 1  # together: both faults in one case


@pytest.mark.parametrize("option, values, rule", [
    ("--margin", ("0.7", "-0.1", "nan"), "within [0, 0.5]"),
    ("--sigma", ("0", "0.6", "-0.1", "nan"), "within (0, 0.5]")])
def test_margin_and_sigma_are_shares_within_half(tmp_path, capsys, monkeypatch, option, values,
                                                 rule):
    monkeypatch.chdir(tmp_path)
    for value in values:
        assert main(["tune", option, value, "--out", "g/x.toml"]) == EXPECTED["exit_bad_input"]
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and option in err[0] and rule in err[0], err
    assert not (tmp_path / "g").exists() and not (tmp_path / "runs").exists()


def test_fault_mix_needs_faults(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "--fault-mix", "each", "--out", "g/x.toml"]) == EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fault-mix needs --faults" in err[0], err
    assert not (tmp_path / "g").exists() and not (tmp_path / "runs").exists()


def test_warm_start_searches_from_the_start_set(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    paper = load_gains()
    start = dataclasses.replace(paper, name="warm", vertical=dataclasses.replace(
        paper.vertical, t_max_s=9.0, h_k_m=7.0))
    export(start, tmp_path / "warm.toml", "a start set")
    assert main(["tune", "--params", "vertical.t_max_s", "--budget", "2", "--cases", "2",
                 "--workers", "1", "--start", "warm.toml", "--verify-n", "1",
                 "--verify-fault-n", "0", "--out", "g/w.toml", "--no-progress"]) in (0, 1)
    rows = [r for r in (tmp_path / "runs" / "tune" / "w-history.csv").read_text().splitlines()
            if not r.startswith("#")]
    head, first = rows[0].split(","), rows[1].split(",")
    assert float(first[head.index("gain.vertical.t_max_s")]) == 9.0  # candidate 0: the start
    best = load_gains(tmp_path / "runs" / "tune" / "w-best.toml")
    assert best.vertical.h_k_m == 7.0  # a gain not searched is the start set's


def _interruptible() -> None:
    """In the child before exec: SIGINT as a shell leaves it (default action, not blocked).

    A child inherits an ignored SIGINT, and a non-interactive shell starts its background jobs
    with SIGINT ignored (POSIX): a test run started that way (``nohup ... &``) saw the tune run
    to its end through the Ctrl-C, exit 0.
    """
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _tune(tmp: Path, *extra: str) -> subprocess.Popen:
    argv = [sys.executable, "-m", "marsbrake.studies.cli", "tune", *extra, "--no-progress"]
    return subprocess.Popen(argv, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_interruptible)


TINY = ["--params", "vertical.a_pr_m_s2,vertical.t_max_s", "--budget", "12", "--cases", "60",
        "--workers", "2"]


def test_interrupted_tune_writes_no_gain_file_and_resumes(tmp_path):
    hist = tmp_path / "runs" / "tune" / "t-history.csv"
    proc = _tune(tmp_path, *TINY, "--verify-n", "4", "--verify-fault-n", "0", "--out", "g/t.toml")
    t_end = time.time() + 120
    while time.time() < t_end and proc.poll() is None:
        if hist.exists() and len(hist.read_text().splitlines()) >= 2 + 1:
            break
        time.sleep(0.05)
    # the base set's row is written alone; the first CMA-ES population (6 x 60 cases, ~2 s on 2
    # workers) is in flight: the search is still running here, several populations from its end
    assert proc.poll() is None, "the search ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == EXPECTED["exit_interrupted"], err
    assert len(err.strip().splitlines()) == 1 and "--resume" in err
    assert not (tmp_path / "g").exists() or not any((tmp_path / "g").iterdir())
    rows_before = hist.read_text().splitlines()
    assert 2 + 1 <= len(rows_before) < 2 + 12
    # a recorded candidate outside its bounds is bad input, named, before any flight
    bad = tmp_path / "bad.csv"
    head, cols = rows_before[0], rows_before[1].split(",")
    row = rows_before[2].split(",")
    row[cols.index("gain.vertical.t_max_s")] = "99.0"
    bad.write_text("\n".join([head, rows_before[1], ",".join(row)]) + "\n")
    assert main(["tune", "--resume", str(bad), "--out", str(tmp_path / "g" / "b.toml")]) == 2
    # resumed: the recorded rows are replayed, not flown again, and the search completes
    proc = _tune(tmp_path, "--resume", str(hist), "--verify-n", "4", "--verify-fault-n", "0",
                 "--out", "g/t.toml", "--workers", "2")
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == EXPECTED["exit_ok"], out + err
    n_rec = len(rows_before) - 2
    assert f"({n_rec} from the history)" in out, out
    rows_after = hist.read_text().splitlines()
    assert len(rows_after) == 2 + 12 and rows_after[:2 + n_rec] == rows_before
    assert not list(tmp_path.rglob("*.tmp"))
    # exported: the verified set, its evidence in the header, loadable, and it verifies again
    exported = tmp_path / "g" / "t.toml"
    text = exported.read_text()
    assert "verified clean: 4/4 within the limits" in text and '"optimizer": "cma"' in text
    assert "base set paper, same cases clean: 4/4" in text and '"cma":' in text
    assert load_gains(exported) == load_gains(tmp_path / "runs" / "tune" / "t-best.toml")
    assert main(["verify", str(exported), "--n", "4", "--seed", "3", "--confidence", "0.5",
                 "--no-progress"]) == EXPECTED["exit_ok"]


@pytest.mark.slow
def test_resumed_tune_gives_the_uninterrupted_result(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    args = [*TINY, "--verify-n", "4", "--verify-fault-n", "0", "--out", "g/t.toml"]
    assert _tune(a, *args).wait(timeout=600) in (0, 1)
    hist = a / "runs" / "tune" / "t-history.csv"
    cut = b / "h.csv"
    lines = hist.read_text().splitlines()
    cut.write_text("\n".join(lines[:2 + 5]) + "\n")
    assert _tune(b, "--resume", str(cut), "--verify-n", "4", "--verify-fault-n", "0",
                 "--out", "g/t.toml").wait(timeout=600) in (0, 1)
    assert cut.read_text() == hist.read_text()
    def body(p):
        return [x for x in p.read_text().splitlines() if not x.startswith("#")]

    assert body(b / "runs" / "tune" / "t-best.toml") == body(a / "runs" / "tune" / "t-best.toml")

