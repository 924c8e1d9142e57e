"""Campaign runner: seeds, back ends, streaming, resume after a kill, dead workers, the CLI."""

import dataclasses
import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from campaign_case_functions import dying_case, raising_case

from marsbrake.sim.campaign import (
    CampaignConfig,
    campaign_backend,
    case_generators,
    case_seed,
    load_case,
    run_campaign,
)
from marsbrake.sim.campaign.selftest import selftest_case
from marsbrake.sim.campaign.statistics import outcome_sha256
from marsbrake.studies.cli import main

HERE = Path(__file__).parent
REPO = HERE.parents[1]
EXPECTED = {
    # numpy: SeedSequence(s).spawn(n)[i] has spawn_key (i,), so both give the same stream
    "spawn_equivalence": True,
    # equal digests for --workers 1, --workers 2 and a Dask LocalCluster
    "n_cases": 48,
}
CONFIG = CampaignConfig(n=EXPECTED["n_cases"], seed=2024, faults=("all",), chunk_size=5,
                        case_model="selftest")


@pytest.fixture(scope="module")
def reference():
    """The digest and CSV rows of CONFIG computed in this process, one case after the other."""
    outcomes = [selftest_case(CONFIG, i) for i in range(CONFIG.n)]
    return outcome_sha256(outcomes), outcomes


def test_case_seed_is_the_spawned_child():
    children = np.random.SeedSequence(99).spawn(10)
    for i in (0, 3, 9):
        a = np.random.default_rng(case_seed(99, i)).random(5)
        b = np.random.default_rng(children[i]).random(5)
        assert np.array_equal(a, b) == EXPECTED["spawn_equivalence"]
    g1, g2 = case_generators(99, 3), case_generators(99, 4)
    assert g1.dispersions.random() != g2.dispersions.random()


def test_reference_is_not_trivial(reference):
    _, outcomes = reference
    assert len({o.vertical_speed_m_s for o in outcomes}) == CONFIG.n
    assert 0 < sum(o.success for o in outcomes) < CONFIG.n  # faults "all": some fail


@pytest.mark.parametrize("workers,chunk", [(1, 5), (2, 7)])
def test_digest_does_not_depend_on_workers_or_chunks(reference, workers, chunk, tmp_path):
    config = dataclasses.replace(CONFIG, chunk_size=chunk)
    res = run_campaign(config, selftest_case, workers=workers, run_dir=tmp_path / "run",
                       progress=False)
    assert res.statistics.outcome_sha256 == reference[0]
    assert [o.case_id for o in res.outcomes] == list(range(CONFIG.n))
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["complete"] and summary["n_done"] == CONFIG.n
    assert summary["statistics"]["outcome_sha256"] == reference[0]


def test_digest_on_a_dask_local_cluster(reference):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        res = run_campaign(CONFIG, selftest_case, scheduler=cluster.scheduler_address,
                           progress=False)
    assert res.statistics.outcome_sha256 == reference[0]


def test_one_backend_flies_campaign_after_campaign_as_fresh_pools_do(reference, tmp_path):
    # the reference digest, and a campaign of another seed on a pool of its own
    other = dataclasses.replace(CONFIG, n=10, seed=7)
    alone = run_campaign(other, selftest_case, workers=2, progress=False).statistics
    marker = tmp_path / "died"
    with campaign_backend(2) as backend:
        first = run_campaign(CONFIG, selftest_case, progress=False, backend=backend)
        # a worker that dies breaks the shared pool; it is rebuilt and stays the caller's
        dying = functools.partial(dying_case, die_id=4, marker=str(marker))
        second = run_campaign(other, dying, progress=False, backend=backend)
        third = run_campaign(other, selftest_case, progress=False, backend=backend)
        assert backend.executor.submit(int, "3").result() == 3  # still open
    assert marker.exists() and second.n_worker_failures >= 1
    assert first.statistics.outcome_sha256 == reference[0]
    assert second.statistics.outcome_sha256 == third.statistics.outcome_sha256 \
        == alone.outcome_sha256


def test_a_raising_case_is_recorded_as_failed(reference):
    fn = functools.partial(raising_case, raise_ids=(3, 17))
    res = run_campaign(CONFIG, fn, workers=2, progress=False)
    assert len(res.outcomes) == CONFIG.n
    bad = {o.case_id: o for o in res.outcomes if o.cause_category == "exception"}
    assert sorted(bad) == [3, 17]
    assert bad[3].cause == "exception: ValueError: case 3 raised on purpose"
    assert res.statistics.failures["exception"] == 2
    others = [o for o in res.outcomes if o.case_id not in bad]
    assert outcome_sha256(others) == outcome_sha256(
        [o for o in reference[1] if o.case_id not in bad])


def test_a_dead_worker_loses_only_its_chunk(reference, tmp_path):
    marker = tmp_path / "died"
    fn = functools.partial(dying_case, die_id=13, marker=str(marker))
    res = run_campaign(CONFIG, fn, workers=2, run_dir=tmp_path / "run", progress=False)
    assert marker.exists()  # the worker did die
    assert res.n_worker_failures >= 1
    assert res.statistics.outcome_sha256 == reference[0]


def test_a_case_that_always_kills_its_worker_is_recorded(reference):
    config = dataclasses.replace(CONFIG, n=12, chunk_size=4)
    res = run_campaign(config, functools.partial(dying_case, die_id=5), workers=2,
                       progress=False)
    assert len(res.outcomes) == 12
    dead = [o for o in res.outcomes if not o.success and o.cause.startswith("exception: worker")]
    assert [o.case_id for o in dead] == [5]
    assert outcome_sha256([o for o in res.outcomes if o.case_id != 5]) == outcome_sha256(
        [o for o in reference[1][:12] if o.case_id != 5])


KILL_SCRIPT = """
import functools, sys
sys.path[:0] = [{here!r}, {repo!r}]
from campaign_case_functions import slow_case
from marsbrake.sim.campaign import CampaignConfig, run_campaign
config = CampaignConfig.from_dict({config!r})
run_campaign(config, functools.partial(slow_case, delay_s=0.05), workers=2,
             run_dir={run_dir!r}, progress=False)
"""


def _rows(path):
    return path.read_text().count("\n") - 1 if path.exists() else 0


def test_kill_half_way_then_resume_gives_the_same_cases_csv(tmp_path):
    config = dataclasses.replace(CONFIG, n=64, chunk_size=4)
    full = run_campaign(config, selftest_case, workers=2, run_dir=tmp_path / "full",
                        progress=False)
    killed = tmp_path / "killed"
    script = KILL_SCRIPT.format(here=str(HERE), repo=str(REPO), config=config.to_dict(),
                                run_dir=str(killed))
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(script)],
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while _rows(killed / "cases.csv") < 16 and time.monotonic() < deadline:
            assert proc.poll() is None, "the campaign ended before it could be killed"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its workers, mid-flight
        proc.wait()
    n_before = _rows(killed / "cases.csv")
    assert 16 <= n_before < 64
    assert not json.loads((killed / "summary.json").read_text())["complete"]
    res = run_campaign(config, selftest_case, workers=2, run_dir=killed, resume=True,
                       progress=False)
    assert res.n_resumed + res.n_run == 64 and res.n_resumed >= 16  # nothing lost or repeated
    assert (killed / "cases.csv").read_bytes() == (tmp_path / "full" / "cases.csv").read_bytes()
    assert res.statistics.outcome_sha256 == full.statistics.outcome_sha256


def test_a_half_written_last_line_is_dropped_and_rerun(tmp_path):
    config = dataclasses.replace(CONFIG, n=20, chunk_size=4)
    full = run_campaign(config, selftest_case, workers=1, run_dir=tmp_path / "full",
                        progress=False)
    torn = tmp_path / "torn"
    shutil.copytree(tmp_path / "full", torn)
    lines = (torn / "cases.csv").read_text().splitlines(keepends=True)
    # header + 9 complete rows + 40 % of the 10th row, as a kill inside write() leaves it
    (torn / "cases.csv").write_text("".join(lines[:10]) + lines[10][: len(lines[10]) * 2 // 5])
    res = run_campaign(config, selftest_case, workers=1, run_dir=torn, resume=True,
                       progress=False)
    assert (res.n_resumed, res.n_run) == (9, 11)
    assert (torn / "cases.csv").read_bytes() == (tmp_path / "full" / "cases.csv").read_bytes()
    assert res.statistics.outcome_sha256 == full.statistics.outcome_sha256


def test_cli_end_to_end_resume_and_replay(tmp_path, capsys):
    run_dir, out = tmp_path / "run", tmp_path / "mc.json"
    argv = ["montecarlo", "--selftest", "--faults", "chamber-weak,touch-chatter", "--n", "24",
            "--seed", "5", "--workers", "2", "--out", str(run_dir), "--json", str(out),
            "--plot", str(tmp_path / "mc.png"), "--no-progress"]
    assert main(argv) == 0
    report = json.loads(out.read_text())
    for key in ("n_cases", "n_success", "success_rate", "success_lower_bound_90",
                "percentiles", "failures", "wall_time_s", "cases_per_s", "outcome_sha256"):
        assert key in report, key
    assert report["n_cases"] == 24
    for q in ("vertical_speed_m_s", "horizontal_speed_m_s", "tilt_deg", "fuel_kg",
              "withdrawal_m"):
        assert set(report["percentiles"][q]) == {"50", "99", "99.73"}
    assert (tmp_path / "mc.png").stat().st_size > 10_000
    config = CampaignConfig(n=24, seed=5, faults=("chamber-weak", "touch-chatter"),
                            case_model="selftest")
    ref = [selftest_case(config, i) for i in range(24)]
    assert report["outcome_sha256"] == outcome_sha256(ref)
    # the same directory again is refused; resuming a complete campaign runs nothing
    capsys.readouterr()
    assert main(argv) == 2 and "--resume" in capsys.readouterr().err
    assert main(["montecarlo", "--resume", str(run_dir), "--json", str(out),
                 "--no-progress"]) == 0
    again = json.loads(out.read_text())
    assert again["n_run"] == 0 and again["outcome_sha256"] == report["outcome_sha256"]
    # a worst case, re-flown alone from the run directory
    worst = report["worst_cases"][0]
    replay = load_case(run_dir, worst["case_id"])
    assert replay.case_id == worst["case_id"] and replay.config.seed == 5
    assert replay.fly(selftest_case).to_row() == replay.recorded.to_row()
