"""``marsbrake study`` writes the record only on purpose (issue 28, item 2).

``study`` writes to ``./marsbrake-results/`` unless given ``--out`` (the committed
``results/`` takes ``--out results``); every data JSON records ``"quick": true|false``; a
``--quick`` run refuses, before any flight, to replace the data JSON of a full-size run (exit 2,
one line naming the file; a file without the key, as every committed one before this change,
counts as full-size). Expected values: ``studies/cmd_study.py``, ``studies/study_kit.py``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import types
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from marsbrake.studies import cmd_study, study_kit  # noqa: E402
from marsbrake.studies.cli import main  # noqa: E402

REPO = Path(__file__).parents[2]
EXPECTED = {
    "default_out": "marsbrake-results",
    "exit_bad_input": 2,
    "quick_key": "quick",
    # the committed data JSON of the gains study, written by a full-size run (no "quick" key)
    "committed_gains_json": REPO / "results" / "data" / "gains.json",
}


def files_under(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.mark.skipif(shutil.which("git") is None or not (REPO / ".git").exists(),
                    reason="needs git and the repository")
def test_a_quick_study_from_a_clean_clone_changes_nothing_tracked(tmp_path, monkeypatch):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    # the clone is the last commit; this tree's .gitignore (which ignores the default output
    # folder) stands in for the clone's own until it is committed
    (clone / ".git" / "info" / "exclude").write_text((REPO / ".gitignore").read_text())
    monkeypatch.chdir(clone)
    assert main(["study", "gains", "--quick", "--workers", "2"]) == 0
    status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, check=True,
                            capture_output=True, text=True).stdout
    assert status == ""
    data = json.loads((clone / EXPECTED["default_out"] / "data" / "gains.json").read_text())
    assert data[EXPECTED["quick_key"]] is True
    assert list(data)[0] == EXPECTED["quick_key"]  # the first key, seen at a glance


@pytest.mark.parametrize("full_size", ["committed", "quick false"])
def test_quick_refuses_to_replace_a_full_size_data_json(tmp_path, capsys, full_size):
    target = tmp_path / "data" / "gains.json"
    target.parent.mkdir()
    if full_size == "committed":
        shutil.copyfile(EXPECTED["committed_gains_json"], target)
    else:
        target.write_text('{\n "quick": false,\n "fields": {}\n}\n')
    before = files_under(tmp_path)
    capsys.readouterr()
    code = main(["study", "gains", "--quick", "--out", str(tmp_path), "--workers", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXPECTED["exit_bad_input"]
    assert err == [f"marsbrake study: error: --quick: {target} holds a full-size run, which a "
                   "quick run does not replace (choose another --out)"]
    assert files_under(tmp_path) == before  # byte-identical, and nothing else written


def test_quick_refuses_for_study_all_before_any_study(tmp_path, capsys):
    target = tmp_path / "data" / "fuel_compare.json"  # the fuel study's data JSON
    target.parent.mkdir()
    target.write_text('{"grid": "full"}\n')
    assert main(["study", "all", "--quick", "--out", str(tmp_path)]) == EXPECTED["exit_bad_input"]
    assert str(target) in capsys.readouterr().err
    assert files_under(tmp_path) == {"data/fuel_compare.json": b'{"grid": "full"}\n'}


def test_a_quick_data_json_may_be_replaced_by_a_quick_run(tmp_path):
    target = tmp_path / "data" / "gains.json"
    target.parent.mkdir()
    target.write_text('{"quick": true}\n')
    args = types.SimpleNamespace(name="gains", quick=True, out=str(tmp_path), workers=1)
    names, out, workers = cmd_study._check(args)
    assert (names, out, workers) == (["gains"], tmp_path, 1)
    # and a full-size run replaces anything
    target.write_text('{"quick": false}\n')
    assert cmd_study._check(types.SimpleNamespace(name="gains", quick=False, out=str(tmp_path),
                                                  workers=1))[0] == ["gains"]


def test_the_default_out_is_not_the_record():
    assert cmd_study.DEFAULT_OUT == Path(EXPECTED["default_out"])
    parser = cmd_study.argparse.ArgumentParser()
    cmd_study.add_arguments(parser)
    assert parser.parse_args(["gains"]).out == EXPECTED["default_out"]


def test_study_outputs_record_the_form_and_a_foreign_json_is_stamped(tmp_path):
    with study_kit.study_form(True):
        out = study_kit.StudyOutputs(tmp_path, "x")
    out.data("x", {"a": 1})
    assert out.finish() == 0
    assert json.loads((tmp_path / "data" / "x.json").read_text()) == {"quick": True, "a": 1}
    assert study_kit.StudyOutputs(tmp_path, "y").quick is None  # outside a study_form
    assert study_kit.StudyOutputs(tmp_path, "y", quick=False).quick is False
    foreign = tmp_path / "data" / "fuel_compare.json"
    foreign.write_text('{"grid": "quick", "rows": []}\n')
    assert study_kit.stamp_quick(foreign, True)
    assert json.loads(foreign.read_text()) == {"quick": True, "grid": "quick", "rows": []}
    assert study_kit.is_quick_data(foreign)
    assert not study_kit.stamp_quick(foreign, False)  # recorded once, by the run that wrote it
    assert not study_kit.is_quick_data(EXPECTED["committed_gains_json"])
