"""A campaign on a loopback Dask cluster survives a lost worker and ends cleanly on a lost cluster.

The test starts a real scheduler and a real ``dask worker`` (two nanny-supervised worker
processes) on 127.0.0.1, runs a campaign of the self-test model (slowed by a sleep so that the
kill lands mid-campaign), and kills processes with SIGKILL:

* one worker process: its nanny restarts it, the scheduler reschedules its tasks, and the digest
  equals the one computed in-process, case after case;
* every worker (the ``dask worker`` process group) or the scheduler: the campaign raises
  :class:`ClusterLost` within the cluster timeout (bounded wall time), the CLI exits 4 with one
  line on stderr, and the run directory resumes *locally* to the same digest.

The library-level twins of the CLI tests are marked ``slow`` (``pytest -m slow``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from campaign_case_functions import slow_case  # noqa: E402

from marsbrake.sim.campaign import CampaignConfig, run_campaign  # noqa: E402
from marsbrake.sim.campaign.executors import ClusterLost  # noqa: E402
from marsbrake.sim.campaign.selftest import selftest_case  # noqa: E402
from marsbrake.sim.campaign.statistics import outcome_sha256  # noqa: E402
from marsbrake.studies.cli import main  # noqa: E402

HERE = Path(__file__).parent
EXPECTED = {
    # the reference digest is an independent second computation: the same cases flown one after
    # the other in this process (tests/campaign/test_campaign.py shows it equals --workers 1/2)
    "n_cases": 40,
    "timeout_s": 3.0,
    # bound on the time from the kill to ClusterLost: the timeout plus the watchdog's own
    # polling (0.5 s period, 2 s per unanswered probe) and the client's shutdown
    "give_up_within_s": 3.0 + 12.0,
    "exit_interrupted": 4,
}
CONFIG = CampaignConfig(n=EXPECTED["n_cases"], seed=77, faults=("all",), chunk_size=2,
                        case_model="selftest")
SLOW = functools.partial(slow_case, delay_s=0.15)


@pytest.fixture(scope="module")
def reference():
    return outcome_sha256([selftest_case(CONFIG, i) for i in range(CONFIG.n)])


class Cluster:
    """A scheduler and one ``dask worker`` with two nanny-supervised processes, on loopback."""

    def __init__(self, tmp: Path):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE)] + sys.path),
               "OMP_NUM_THREADS": "1"}
        sched_file = tmp / "scheduler.json"
        self.scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
            env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.workers = None
        try:
            self.address = self._address(sched_file)
            self.workers = subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                 "--nworkers", "2", "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"],
                env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL)
            with distributed.Client(self.address, timeout="20s") as client:
                client.wait_for_workers(2, timeout=60)
                self.worker_pids = list(client.run(os.getpid).values())
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _address(sched_file: Path) -> str:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                return json.loads(sched_file.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        raise TimeoutError("the scheduler did not start within 30 s")

    def close(self) -> None:
        for proc in (self.workers, self.scheduler):
            if proc is None:
                continue
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    yield c
    c.close()


def _rows(path: Path) -> int:
    return path.read_text().count("\n") - 1 if path.exists() else 0


def _kill_when(cases: Path, rows: int, kill) -> dict:
    """Call ``kill()`` once ``cases`` holds ``rows`` rows (in a thread); return its record."""
    record = {}

    def watch():
        deadline = time.monotonic() + 60
        while _rows(cases) < rows and time.monotonic() < deadline:
            time.sleep(0.02)
        record["rows_at_kill"] = _rows(cases)
        kill()
        record["t_kill"] = time.monotonic()

    threading.Thread(target=watch, daemon=True).start()
    return record


def test_losing_one_worker_process_is_survived(cluster, reference, tmp_path):
    run_dir = tmp_path / "run"
    _kill_when(run_dir / "cases.csv", 8, lambda: os.kill(cluster.worker_pids[0], signal.SIGKILL))
    res = run_campaign(CONFIG, SLOW, scheduler=cluster.address, run_dir=run_dir, progress=False,
                       cluster_timeout_s=EXPECTED["timeout_s"])
    assert res.statistics.outcome_sha256 == reference
    assert [o.case_id for o in res.outcomes] == list(range(CONFIG.n))


def _lost_then_resumed(cluster, reference, tmp_path, kill):
    run_dir = tmp_path / "run"
    killed = _kill_when(run_dir / "cases.csv", 8, kill)
    with pytest.raises(ClusterLost):
        run_campaign(CONFIG, SLOW, scheduler=cluster.address, run_dir=run_dir, progress=False,
                     cluster_timeout_s=EXPECTED["timeout_s"])
    gave_up = time.monotonic() - killed["t_kill"]
    assert gave_up < EXPECTED["give_up_within_s"], gave_up
    summary = json.loads((run_dir / "summary.json").read_text())
    assert not summary["complete"] and 8 <= _rows(run_dir / "cases.csv") < CONFIG.n
    res = run_campaign(CONFIG, selftest_case, workers=2, run_dir=run_dir, resume=True,
                       progress=False)
    assert res.n_resumed >= 8 and res.n_resumed + res.n_run == CONFIG.n
    assert res.statistics.outcome_sha256 == reference


@pytest.mark.slow  # the CLI test below covers it in the default run
def test_losing_every_worker_ends_within_the_timeout_and_resumes(cluster, reference, tmp_path):
    _lost_then_resumed(cluster, reference, tmp_path,
                       lambda: os.killpg(cluster.workers.pid, signal.SIGKILL))


@pytest.mark.slow  # the CLI test below covers it in the default run
def test_losing_the_scheduler_ends_within_the_timeout_and_resumes(cluster, reference, tmp_path):
    _lost_then_resumed(cluster, reference, tmp_path,
                       lambda: os.killpg(cluster.scheduler.pid, signal.SIGKILL))


CLI_DRIVER = """
import functools, sys
sys.path.insert(0, {here!r})
from campaign_case_functions import slow_case
from marsbrake.studies import cmd_montecarlo
from marsbrake.studies.cli import main
cmd_montecarlo.case_function = lambda model: functools.partial(slow_case, delay_s=0.15)
sys.exit(main({argv!r}))
"""


@pytest.mark.parametrize("lose", ["workers", "scheduler"])
def test_cli_exits_4_with_one_line_and_the_run_resumes(cluster, reference, tmp_path, capsys,
                                                       lose):
    """The console script in its own process: exit 4, one line on stderr, nothing else."""
    run_dir = tmp_path / "run"
    victim = cluster.workers if lose == "workers" else cluster.scheduler
    killed = _kill_when(run_dir / "cases.csv", 6, lambda: os.killpg(victim.pid, signal.SIGKILL))
    argv = ["montecarlo", "--selftest", "--faults", "all", "--n", str(CONFIG.n), "--seed", "77",
            "--chunk-size", "2", "--scheduler", cluster.address, "--cluster-timeout",
            str(EXPECTED["timeout_s"]), "--out", str(run_dir), "--no-progress"]
    proc = subprocess.run([sys.executable, "-c", CLI_DRIVER.format(here=str(HERE), argv=argv)],
                          capture_output=True, text=True, timeout=120)
    assert time.monotonic() - killed["t_kill"] < EXPECTED["give_up_within_s"]
    assert proc.returncode == EXPECTED["exit_interrupted"], proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "interrupted" in err[0] and "--resume" in err[0], proc.stderr
    assert "Traceback" not in proc.stderr
    capsys.readouterr()
    assert main(["montecarlo", "--resume", str(run_dir), "--workers", "2", "--json",
                 str(tmp_path / "r.json"), "--no-progress"]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["outcome_sha256"] == reference


def test_the_config_is_the_same_campaign_after_a_round_trip():
    again = CampaignConfig.from_dict(json.loads(json.dumps(CONFIG.to_dict())))
    assert again.hash == CONFIG.hash and again == dataclasses.replace(CONFIG)
