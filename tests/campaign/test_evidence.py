"""Evidence pinned to the code and to a holdout nobody chooses (docs/design.md, "Evidence").

The holdout stream is disjoint from every search seed by construction; its slice is a function
of the gain set and the code; the code digest covers every module a case imports (the layout
that the kernel freezes included); a run made by other code is refused on resume and replay,
and one made by this code resumes to the same digest.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import marsbrake
from marsbrake import tomlio
from marsbrake.gnc.gains import load_gains
from marsbrake.sim import code_digest as cd
from marsbrake.sim.campaign import CampaignConfig, run_campaign
from marsbrake.sim.campaign.run import load_case
from marsbrake.sim.campaign.seeds import (
    HOLDOUT,
    HOLDOUT_ENTROPY,
    SEARCH,
    SEED_MAX,
    case_seed,
    holdout_slice,
)
from marsbrake.studies.cli import main
from marsbrake.tomlio import ConfigError

EXPECTED = {"exit_bad_input": 2, "exit_ok": 0}
SUBPACKAGES = ("dynamics", "gnc", "sim", "tuning", "studies", "gains")


def test_the_holdout_stream_lies_outside_every_search_seed():
    assert HOLDOUT_ENTROPY > 2**128 > SEED_MAX
    # the same numbers as seed and slice draw other cases: the entropies differ by construction
    for k in (0, 1, 7, 2026, SEED_MAX):
        search = np.random.default_rng(case_seed(k, 3, SEARCH)).random(4)
        holdout = np.random.default_rng(case_seed(k, 3, HOLDOUT)).random(4)
        assert not np.array_equal(search, holdout)
    assert case_seed(5, 2, HOLDOUT).entropy == HOLDOUT_ENTROPY
    assert case_seed(5, 2, HOLDOUT).spawn_key == (5, 2)
    with pytest.raises(ConfigError, match="stream"):
        CampaignConfig(n=1, seed=0, stream="peek")


def test_the_slice_follows_from_the_gain_set_and_the_code():
    paper = load_gains()
    other = paper.with_values(**{"vertical.v_cpc_m_s": 1.9})
    text, text_other = tomlio.canonical(paper), tomlio.canonical(other)
    assert holdout_slice(text, "0.3.0:aa") == holdout_slice(text, "0.3.0:aa")
    slices = {holdout_slice(text, "0.3.0:aa"), holdout_slice(text_other, "0.3.0:aa"),
              holdout_slice(text, "0.3.0:ab")}
    assert len(slices) == 3 and all(0 <= s <= SEED_MAX for s in slices)


def test_the_code_digest_covers_every_module_a_case_imports():
    names = [n for n, _ in cd.module_closure(cd.CASE_ROOTS)]
    for module in ("marsbrake.gnc.guidance", "marsbrake.gnc.eskf", "marsbrake.dynamics.layout",
                   "marsbrake.dynamics.plant", "marsbrake.sim.flight_kernel",
                   "marsbrake.sim.campaign.dispersions", "marsbrake.sim.outcome"):
        assert module in names
    assert "marsbrake" not in names and "marsbrake.sim.campaign.run" not in names
    kernel = [n for n, _ in cd.module_closure(cd.KERNEL_ROOTS)]
    # the numba cache guard covers the layout whose constants fly_arrays freezes (issue 24)
    assert "marsbrake.dynamics.layout" in kernel and "marsbrake.gnc.onboard" in kernel
    assert cd.code_digest() == f"{marsbrake.__version__}:{cd.source_digest()}"


def test_the_version_moves_with_the_flight_software():
    # a change to any module a case imports must come with a new version and its digest:
    # record it with `python -m marsbrake.sim.code_digest` (the printed "source sha256")
    assert marsbrake.FLIGHT_SOURCE_SHA256 == cd.source_digest(), (
        f"the flight software changed since version {marsbrake.__version__}: move "
        "marsbrake.__version__ and set FLIGHT_SOURCE_SHA256 to the new source digest")


def _package_copy(tmp: Path, edit: tuple[str, str] | None = None) -> Path:
    """A copy of the installed package under ``tmp/pkg``, ``edit`` = (file, line appended)."""
    root = tmp / "pkg" / "marsbrake"
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(Path(marsbrake.__file__).parent, root, ignore=ignore)
    for sub in SUBPACKAGES:
        src = Path(importlib.import_module(f"marsbrake.{sub}").__path__[0])
        shutil.rmtree(root / sub, ignore_errors=True)
        shutil.copytree(src, root / sub, ignore=ignore)
    if edit is not None:
        path = root / edit[0]
        path.write_text(path.read_text() + edit[1] + "\n")
    return tmp / "pkg"


def _run_in_copy(pkg: Path, argv: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(pkg)}
    code = ("import sys, marsbrake; assert marsbrake.__file__.startswith(sys.argv[1]); "
            "from marsbrake.studies.cli import main; sys.exit(main(sys.argv[2:]))")
    return subprocess.run([sys.executable, "-c", code, str(pkg), *argv], env=env, cwd=pkg,
                          capture_output=True, text=True, timeout=120)


def test_a_run_made_by_other_code_is_never_resumed_or_replayed(tmp_path):
    config = CampaignConfig(n=6, seed=4, case_model="selftest")
    run_dir = tmp_path / "run"
    first = run_campaign(config, workers=1, run_dir=run_dir, progress=False)
    # the same code resumes it to the same digest, and replays its cases
    again = run_campaign(config, workers=1, run_dir=run_dir, resume=True, progress=False)
    assert again.statistics.outcome_sha256 == first.statistics.outcome_sha256
    assert again.n_run == 0
    assert load_case(run_dir, 2).recorded.to_row() == first.outcomes[2].to_row()
    # one line more in gnc/guidance.py is other code: resume and replay exit 2, both digests
    pkg = _package_copy(tmp_path, ("gnc/guidance.py", "# one line more"))
    for argv in (["montecarlo", "--resume", str(run_dir)],
                 ["simulate", "--replay", str(run_dir), "2"]):
        proc = _run_in_copy(pkg, argv)
        assert proc.returncode == EXPECTED["exit_bad_input"], proc.stderr
        err = proc.stderr.strip().splitlines()
        assert len(err) == 1 and "made by other code" in err[0], err
        assert cd.code_digest() in err[0] and "Traceback" not in proc.stderr
    # an unchanged copy is the same code: the digest is of the sources, not of their paths
    same = _package_copy(tmp_path / "same")
    proc = _run_in_copy(same, ["montecarlo", "--resume", str(run_dir), "--no-progress"])
    assert "made by other code" not in proc.stderr


def test_a_summary_edited_after_the_run_is_not_replayed(tmp_path):
    config = CampaignConfig(n=3, seed=4, case_model="selftest")
    run_dir = tmp_path / "run"
    run_campaign(config, workers=1, run_dir=run_dir, progress=False)
    summary = run_dir / "summary.json"
    text = summary.read_text()
    summary.write_text(text.replace('"seed": 4', '"seed": 5', 1))
    with pytest.raises(ConfigError, match="no longer hashes"):
        load_case(run_dir, 1)
    assert main(["simulate", "--replay", str(run_dir), "1"]) == EXPECTED["exit_bad_input"]


def test_campaign_identity_covers_the_stream_and_the_code(monkeypatch):
    search = CampaignConfig(n=3, seed=9, case_model="selftest")
    holdout = dataclasses.replace(search, stream=HOLDOUT)
    assert search.hash != holdout.hash
    before = CampaignConfig(n=3, seed=9, case_model="selftest").hash
    monkeypatch.setattr("marsbrake.sim.campaign.config.code_digest", lambda: "9.9.9:other")
    assert CampaignConfig(n=3, seed=9, case_model="selftest").hash != before
