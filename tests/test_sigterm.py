"""SIGTERM stops a command as Ctrl-C does, and takes its process pool with it.

Here the process is the point, so ``marsbrake tune`` runs as a subprocess. Expected
(``studies/cli.py``, ``studies/cmd_tune.py``): exit code 4 (interrupted), one line naming
``--resume``, no gain file, and none of the pool's worker processes left once the command has
exited (Python's default for SIGTERM ends the main process alone; its workers went on flying
their queued cases).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXPECTED = {"exit_interrupted": 4, "resume_hint": "--resume"}

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigterm_stops_tune_and_its_workers(tmp_path):
    history = tmp_path / "h.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "marsbrake.studies.cli", "tune", "--budget", "200", "--cases",
         "10", "--workers", "2", "--no-progress", "--history", str(history), "--out",
         str(tmp_path / "g.toml")],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if history.exists() and len(history.read_text().splitlines()) > 2:
                break  # a population was scored: the pool's workers are up
            time.sleep(0.2)
        workers = _children(proc.pid)
        assert proc.poll() is None and workers, "the search did not start its pool"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == EXPECTED["exit_interrupted"], err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and EXPECTED["resume_hint"] in lines[0]
    assert not (tmp_path / "g.toml").exists()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.2)
    assert not [p for p in workers if _alive(p)], "worker processes outlived the command"
