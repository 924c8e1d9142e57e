"""``marsbrake study``: every study in its quick form, bad input, a failing cell (.partial)."""

import csv
import dataclasses
import json
import os
import types

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from marsbrake.gnc.gains import GainSet, load_gains  # noqa: E402
from marsbrake.studies import cmd_study, study_gains, study_montecarlo  # noqa: E402
from marsbrake.studies.cli import main  # noqa: E402
from marsbrake.studies.study_kit import StudyOutputs  # noqa: E402

# the paper's numbers the paper table must quote (sec. 3.2.2, Fig. 10; sec. 3.3, Figs. 13-17)
PAPER = {1.33, 2.65, 127.0, 15.0, 1.65, 10.0, 500.0, 87.0}
QUICK_N = {"montecarlo": 40, "faults": 20, "sensitivity": 200, "gains": 10}


def study(name, out, *extra):
    return main(["study", name, "--quick", "--out", str(out), "--workers", "1", *extra])


def read_csv(path):
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_paper(tmp_path):
    assert study("paper", tmp_path) == 0
    rows = read_csv(tmp_path / "tables" / "paper.csv")
    assert PAPER <= {float(r["paper"]) for r in rows if r["paper"] != "yes"}
    for r in rows:
        if r["quantity"].startswith(("Fig. 10: speed gained", "Fig. 10: deflection",
                                     "paper-worst", "paper-withdrawal: distance")):
            if "landed" in r["quantity"]:
                continue
            assert float(r["ours"]) > 0, r  # our figure beside the paper's
            assert float(r["ours - paper"]) == pytest.approx(float(r["ours"])
                                                             - float(r["paper"]))
            assert "sec." in r["paper source"]
    for stem in ("paper-fig10", "paper-fig13-16", "paper-fig17"):
        assert (tmp_path / "figures" / f"{stem}.png").stat().st_size > 10_000
    data = json.loads((tmp_path / "data" / "paper.json").read_text())
    assert data["reports"]["paper-worst"]["success"]


def test_montecarlo(tmp_path):
    assert study("montecarlo", tmp_path) == 0
    rows = read_csv(tmp_path / "tables" / "montecarlo.csv")
    data = json.loads((tmp_path / "data" / "montecarlo.json").read_text())
    assert [r["gain set"] for r in rows] == list(data["sets"]) and "paper" in data["sets"]
    for r in rows:
        s = data["sets"][r["gain set"]]
        assert s["n_cases"] == QUICK_N["montecarlo"]
        assert r["landed"] == f"{s['n_success']}/{QUICK_N['montecarlo']}"
        assert s["n_success"] + sum(s["failures"].values()) == s["n_cases"]
        assert 0 < float(r["90 % lower bound"]) <= s["success_rate"]
        assert float(r["fuel mean [kg]"]) <= float(r["fuel p99 [kg]"])
        assert (tmp_path / "figures" / f"montecarlo-{r['gain set']}.png").is_file()


def test_faults(tmp_path):
    assert study("faults", tmp_path) == 0
    rows = read_csv(tmp_path / "tables" / "faults.csv")
    from marsbrake.sim.campaign.faults import FAULT_NAMES

    assert [r["fault class"] for r in rows if r["gain set"] == "paper"] == ["none",
                                                                            *FAULT_NAMES]
    assert all(r["landed"].endswith(f"/{QUICK_N['faults']}") for r in rows)
    assert (tmp_path / "figures" / "faults.png").is_file()


def test_sensitivity(tmp_path):
    assert study("sensitivity", tmp_path) == 0
    data = json.loads((tmp_path / "data" / "sensitivity.json").read_text())
    assert data["n"] == QUICK_N["sensitivity"] and "correlation ratio" in data["method"]
    values = [v for out in data["indices"].values() for v in out.values() if v is not None]
    assert values and all(0.0 <= v <= 1.0 for v in values)
    # the separation descent speed decides the fuel (the braking lasts as long as it takes)
    fuel = data["indices"]["fuel_kg"]
    assert max(fuel, key=lambda k: fuel[k] or 0) == "vertical_speed_m_s"
    md = (tmp_path / "tables" / "sensitivity.md").read_text()
    assert "Method: first-order index" in md
    assert (tmp_path / "figures" / "sensitivity.png").is_file()


def test_gains_one_column_per_set(tmp_path, monkeypatch):
    paper = load_gains()
    other = dataclasses.replace(paper.with_values(**{"vertical.v_cpc_m_s": 1.8}), name="other")
    monkeypatch.setattr(study_gains, "gain_sets", lambda: [("paper", paper), ("other", other)])
    monkeypatch.setattr(study_gains, "N_QUICK", QUICK_N["gains"])
    assert study("gains", tmp_path) == 0
    with (tmp_path / "tables" / "gains.csv").open(newline="") as fh:
        table = list(csv.reader(fh))
    assert table[0] == ["gain field", "paper", "other"]
    keys = {r[0]: r[1:] for r in table[1:]}
    for f in dataclasses.fields(GainSet):
        sub = getattr(paper, f.name)
        if dataclasses.is_dataclass(sub):
            for g in dataclasses.fields(sub):
                assert any(k.startswith(f"{f.name}.{g.name.split('_')[0]}") for k in keys), g
    assert keys["vertical.v_cpc_m_s"] == ["2.0", "1.8"]
    n = QUICK_N["gains"]
    assert keys["clean: landed"] == [f"{n}/{n}"] * 2
    # quick: the requirements relaxed to what n cases can show, (1 - 0.9) ** (1 / n) at 90 %
    assert keys["clean: required"] == [f">= {0.1 ** (1 / n) * (1 - 1e-12):g} at 90 %"] * 2
    assert [float(b) for b in keys["clean: lower bound"]] == pytest.approx([0.1 ** (1 / n)] * 2,
                                                                          rel=1e-3)
    assert keys["clean: holds"] == ["yes"] * 2
    assert keys["verification"][0].startswith("holdout slice ")
    assert keys["verification"][0] != keys["verification"][1]  # each set its own slice
    assert "chamber-weak: lower bound" in keys


def test_tuning(tmp_path):
    assert study("tuning", tmp_path) == 0
    history = (tmp_path / "data" / "tuning-history.csv").read_text().splitlines()
    assert history[0].startswith("# marsbrake tune history ") and len(history) == 2 + 8
    assert load_gains(tmp_path / "data" / "tuning-gains.toml").name == "tuning-study"
    assert (tmp_path / "figures" / "tuning-convergence.png").is_file()
    assert not (tmp_path / "gains").exists()


def test_unknown_study_and_bad_out(tmp_path, capsys):
    assert main(["study", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown study 'nope'" in err[0]
    (tmp_path / "file").write_text("x")
    assert main(["study", "paper", "--out", str(tmp_path / "file")]) == 2
    assert main(["study", "paper", "--out", str(tmp_path), "--workers", "0"]) == 2
    assert not (tmp_path / "tables").exists()  # nothing was written


def test_fuel_absent_is_skipped_by_all(tmp_path, monkeypatch, capsys):
    """``study all`` skips a registered study whose module is not installed, runs the rest,
    prints one line per study and returns the worst exit code."""
    def fake(code):
        return types.SimpleNamespace(run=lambda out, quick, workers: code)

    modules = {"a": fake(0), "b": fake(1), "c": fake(3)}
    real = cmd_study.load_study
    monkeypatch.setattr(cmd_study, "STUDIES", {**{k: f"x.{k}" for k in modules},
                                               "fuel": "marsbrake.studies.study_no_such"})
    monkeypatch.setattr(cmd_study, "load_study",
                        lambda name: modules.get(name) or real(name))
    assert main(["study", "all", "--quick", "--out", str(tmp_path)]) == 3
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in out] == ["a", "b", "c", "fuel"]
    assert "skipped" in out[-1] and "exit 3" in out[2]
    assert main(["study", "fuel", "--out", str(tmp_path)]) == 2


def test_failing_cell_writes_partial_and_keeps_the_good_file(tmp_path, monkeypatch):
    assert study("montecarlo", tmp_path) == 0
    good = (tmp_path / "tables" / "montecarlo.md").read_text()

    def broken(config, **kw):
        raise RuntimeError("campaign lost")

    monkeypatch.setattr(study_montecarlo, "run_campaign", broken)
    assert study("montecarlo", tmp_path) == 1
    assert (tmp_path / "tables" / "montecarlo.md").read_text() == good
    partial = (tmp_path / "tables" / "montecarlo.partial.md").read_text()
    assert "failed: RuntimeError: campaign lost" in partial
    data = json.loads((tmp_path / "data" / "montecarlo.partial.json").read_text())
    assert "campaign lost" in data["failed_cells"]["paper"]


def test_no_solution_cell_exits_3(tmp_path):
    from marsbrake.studies.study_kit import NoSolution

    out = StudyOutputs(tmp_path, "demo")
    with out.cell("grid point 3"):
        raise NoSolution("IPOPT: Infeasible_Problem_Detected")
    out.table("demo", ["cell"], [["grid point 3"]])
    assert out.finish() == 3
    assert (tmp_path / "tables" / "demo.partial.csv").is_file()
    assert not (tmp_path / "tables" / "demo.csv").exists()
