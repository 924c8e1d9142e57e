"""No command run with its default flags from the repository root changes a tracked file.

Known values (docs/design.md, "Studies" and "Layout"; issue 28, "What must hold"): ``study``
writes under ``./marsbrake-results/`` by default, ``montecarlo`` and ``tune`` under ``./runs/``;
both are in ``.gitignore``, so ``git status --porcelain`` of a clean clone stays empty after
every command (before the fix, ``study gains --quick`` rewrote ``results/tables/gains.md`` and
``study paper --quick`` ``results/data/paper.json``). The commands run in-process (``main``) with
the clone as the working directory; the installed package is this checkout, so its tracked files
are checked too (size and modification time, before and after).
"""

import shutil
import subprocess
from pathlib import Path

import pytest

import marsbrake
from marsbrake.studies.cli import main

ROOT = Path(__file__).resolve().parents[1]
KNOWN = {
    "ignored outputs": ("/marsbrake-results/", "/runs/"),  # .gitignore
    "porcelain": "",
}
QUICK = [  # each command's cheap form, with its default outputs
    ["--version"],
    ["gains"],
    ["simulate"],
    ["optimal"],
    ["montecarlo", "--n", "4", "--no-progress"],
    ["study", "gains", "--quick"],
    ["study", "paper", "--quick"],
]
SLOW = [
    ["model"],
    ["compare", "--grid", "quick"],
    ["study", "all", "--quick"],
]

pytestmark = pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                                reason="needs git and a git checkout")


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                          check=True).stdout


def _tracked_stats(root: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for name in _git(root, "ls-files", "-z").split("\0"):
        p = root / name
        if name and p.is_file():
            st = p.stat()
            out[name] = (st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture
def clean_clone(tmp_path, monkeypatch):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    ignore = (clone / ".gitignore").read_text().splitlines()
    for entry in KNOWN["ignored outputs"]:
        assert entry in ignore, entry
    assert _git(clone, "status", "--porcelain") == KNOWN["porcelain"]
    monkeypatch.chdir(clone)
    return clone


def _run_all(commands: list[list[str]], clone: Path) -> None:
    installed = Path(marsbrake.__file__).resolve().parents[1]
    before = _tracked_stats(installed) if (installed / ".git").exists() else None
    for argv in commands:
        assert main(argv) in (0, 1), argv  # 1: a check failed, its outputs complete
        status = _git(clone, "status", "--porcelain")
        assert status == KNOWN["porcelain"], f"marsbrake {' '.join(argv)} changed:\n{status}"
    assert (clone / "marsbrake-results").is_dir()  # the studies wrote where they should
    if before is not None:
        after = _tracked_stats(installed)
        changed = sorted(k for k in before if after.get(k) != before[k])
        assert not changed, f"tracked files of the installed package changed: {changed}"


def test_quick_commands_leave_a_clean_clone_clean(clean_clone):
    _run_all(QUICK, clean_clone)


@pytest.mark.slow
def test_slower_commands_leave_a_clean_clone_clean(clean_clone):
    _run_all(SLOW, clean_clone)
