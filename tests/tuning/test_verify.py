"""verify, export and tune on real campaigns: the requirements file judges, files round-trip,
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
from marsbrake.sim.campaign.requirements import load_requirements
from marsbrake.studies.cli import main
from marsbrake.tuning.export import export, snap
from marsbrake.tuning.objective import _population_case
from marsbrake.tuning.search_space import search_space

EXPECTED = {
    # Clopper-Pearson, k = n: (1 - 0.9) ** (1 / n); 200/200 gives 0.98855
    "quick_n": 200, "cp_200": 0.1 ** (1 / 200),
    # the shipped requirements: 0.9995 at 90 % takes ln(0.1) / ln(0.9995) = 4604.4 -> 4605
    # clean cases, 0.99 at 90 % 229.1 -> 230 a fault class
    "least_clean": 4605, "least_fault": 230,
    "exit_ok": 0, "exit_fails": 1, "exit_bad_input": 2, "exit_interrupted": 4,
}
PAPER = gains_dir() / "paper.toml"


def lenient_requirements(tmp_path: Path, probability: float, cases: int) -> Path:
    """The shipped requirements with every class at ``probability`` on ``cases`` cases."""
    text = load_requirements().table
    table = {**text, "classes": {name: {"probability": probability, "confidence": 0.9,
                                        "cases": cases} for name in text["classes"]}}
    path = tmp_path / f"req-{probability}-{cases}.toml"
    path.write_text(tomlio.dumps_table(table))
    return path


def test_verify_judges_each_class_against_the_requirements_file(tmp_path, capsys):
    # 200 clean holdout cases of the paper set against a 0.988 requirement: 200/200 shows
    # (0.1) ** (1 / 200) = 0.98855 >= 0.988, so the class holds; at 0.99 it cannot (exit 1)
    out = tmp_path / "v.json"
    for probability, code in ((0.988, EXPECTED["exit_ok"]), (0.99, EXPECTED["exit_fails"])):
        req = tmp_path / f"r{probability}.toml"
        table = load_requirements().table
        table["classes"]["clean"] = {"probability": probability, "confidence": 0.9,
                                     "cases": 200 if probability < 0.989 else 230}
        req.write_text(tomlio.dumps_table(table))
        argv = ["verify", str(PAPER), "--requirements", str(req), "--faults", "none", "--n",
                str(EXPECTED["quick_n"]), "--json", str(out), "--no-progress"]
        if probability >= 0.989:  # 200 cannot show 0.99: refused before any flight
            assert main(argv) == EXPECTED["exit_bad_input"]
            err = capsys.readouterr().err
            assert "--n" in err and "at least 230" in err
            continue
        assert main(argv) == code
        data = json.loads(out.read_text())
        clean = data["campaigns"][0]
        assert clean["n_success"] == clean["n_cases"] == EXPECTED["quick_n"]
        assert clean["lower_bound"] == pytest.approx(EXPECTED["cp_200"], rel=1e-9)
        assert data["stream"] == "holdout" and data["holds"]
        printed = capsys.readouterr().out
        assert "clean: 200/200 within every limit, 0 failed" in printed
        assert "required >= 0.988 at 90 %" in printed and "paper: verified" in printed


def test_verify_refuses_campaigns_too_small_for_the_requirement(tmp_path, capsys):
    for argv, option, least in ((["--n", "4604"], "--n", EXPECTED["least_clean"]),
                                (["--fault-n", "229"], "--fault-n", EXPECTED["least_fault"])):
        t0 = time.perf_counter()
        assert main(["verify", str(PAPER), *argv]) == EXPECTED["exit_bad_input"]
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and option in err[0] and f"at least {least}" in err[0], err
        assert time.perf_counter() - t0 < 5.0  # nothing flew


@pytest.mark.parametrize("edit, key", [
    (lambda t: t["classes"]["clean"].update(bogus=1), "classes.clean.bogus"),
    (lambda t: t["classes"]["clean"].update(probability=1.0), "classes.clean.probability"),
    (lambda t: t["classes"]["clean"].update(probability=0.0), "classes.clean.probability"),
    (lambda t: t["classes"]["lte-stuck"].update(confidence=1.5), "classes.lte-stuck.confidence"),
    (lambda t: t["classes"].pop("chamber-weak"), "classes.chamber-weak"),
    (lambda t: t["classes"].update(meteor={}), "classes.meteor"),
    (lambda t: t["limits"].pop("tilt_max_deg"), "limits.tilt_max_deg"),
    (lambda t: t.update(extra={}), "extra"),
    (lambda t: t["classes"]["clean"].update(cases=100), "classes.clean.cases"),
])
def test_bad_requirements_exit_2_naming_the_key_before_any_flight(tmp_path, capsys, edit, key):
    table = load_requirements().table
    edit(table)
    path = tmp_path / "r.toml"
    path.write_text(tomlio.dumps_table(table))
    t0 = time.perf_counter()
    assert main(["verify", str(PAPER), "--requirements", str(path),
                 "--json", str(tmp_path / "v.json")]) == EXPECTED["exit_bad_input"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and "Traceback" not in err[0], err
    assert time.perf_counter() - t0 < 5.0 and not (tmp_path / "v.json").exists()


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
    req = lenient_requirements(tmp_path, 0.5, 4)
    assert main(["tune", "--params", "vertical.t_max_s", "--budget", "2", "--cases", "2",
                 "--workers", "1", "--start", "warm.toml", "--requirements", str(req),
                 "--out", "g/w.toml", "--no-progress"]) in (0, 1)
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
        "--workers", "2", "--race", "60,120"]  # the default race, 240 then 960 cases, is 40 s


def test_interrupted_tune_writes_no_gain_file_and_resumes(tmp_path):
    hist = tmp_path / "runs" / "tune" / "t-history.csv"
    req = lenient_requirements(tmp_path, 0.5, 4)  # 4/4 show 0.562 >= 0.5 at 90 %
    proc = _tune(tmp_path, *TINY, "--requirements", str(req), "--out", "g/t.toml")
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
    # resumed: the recorded rows are replayed, not flown again, and the search completes; the
    # requirements and the verification sizes come from the history, not from the options
    proc = _tune(tmp_path, "--resume", str(hist), "--out", "g/t.toml", "--workers", "2")
    out, err = proc.communicate(timeout=300)
    # the gate's verdict depends on the holdout cases, which move with the code digest: either
    # exported, or refused naming the class and by how much
    assert proc.returncode in (EXPECTED["exit_ok"], EXPECTED["exit_fails"]), out + err
    n_rec = len(rows_before) - 2
    assert f"({n_rec} from the history)" in out, out
    rows_after = hist.read_text().splitlines()
    assert len(rows_after) == 2 + 12 and rows_after[:2 + n_rec] == rows_before
    assert not list(tmp_path.rglob("*.tmp"))
    assert main(["tune", "--resume", str(hist), "--verify-n", "8",
                 "--out", "g/u.toml"]) == EXPECTED["exit_bad_input"]  # sizes are the history's
    if proc.returncode == EXPECTED["exit_fails"]:
        assert "not exported" in out and not (tmp_path / "g" / "t.toml").exists()
        fails = [line for line in out.splitlines() if line.startswith("fails: ")]
        assert fails and all("lower bound" in f or "on the same cases" in f for f in fails), out
        return
    # exported: the verified set, its evidence in the header, loadable, and it verifies again
    exported = tmp_path / "g" / "t.toml"
    text = exported.read_text()
    assert "verified clean: 4/4 within the limits" in text and '"optimizer": "cma"' in text
    assert "base set paper, same cases clean: 4/4" in text and '"cma":' in text
    assert "verification: holdout slice" in text and "code digest 0." in text
    assert load_gains(exported) == load_gains(tmp_path / "runs" / "tune" / "t-best.toml")
    assert main(["verify", str(exported), "--requirements", str(req), "--faults", "none",
                 "--no-progress"]) == EXPECTED["exit_ok"]


@pytest.mark.slow
def test_resumed_tune_gives_the_uninterrupted_result(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    req = lenient_requirements(tmp_path, 0.5, 4)
    args = [*TINY, "--requirements", str(req), "--out", "g/t.toml"]
    assert _tune(a, *args).wait(timeout=600) in (0, 1)
    hist = a / "runs" / "tune" / "t-history.csv"
    cut = b / "h.csv"
    lines = hist.read_text().splitlines()
    cut.write_text("\n".join(lines[:2 + 5]) + "\n")
    assert _tune(b, "--resume", str(cut), "--out", "g/t.toml").wait(timeout=600) in (0, 1)
    assert cut.read_text() == hist.read_text()
    def body(p):
        return [x for x in p.read_text().splitlines() if not x.startswith("#")]

    assert body(b / "runs" / "tune" / "t-best.toml") == body(a / "runs" / "tune" / "t-best.toml")

