"""A full disk ends every command with one line and blocks no rerun (issue 28, item 11).

Each command runs in-process (``marsbrake.studies.cli.main``) with its output on a real
64 KiB tmpfs filled to the last byte: it must exit 1 with one line on stderr,
``marsbrake CMD: error: PATH: no space left on device``, no traceback, and leave no file on the
disk (the writers are atomic, ``marsbrake.tomlio.atomic_write_text``; a tune history's header
comes with its first row). The same command on the disk made good again (filler removed, grown
to 16 MiB) then works. A disk that fills in the middle of the work leaves what resumes: a
campaign's run directory resumes to the digest of an uninterrupted run, a tune history with
rows resumes, and a file that holds no row (empty, a header alone) is no history.

The tmpfs needs ``mount`` (root, or a user namespace that allows it); where mounting is not
permitted those tests are skipped, saying so. The history tests at the end need no mount.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from marsbrake import tomlio  # noqa: E402
from marsbrake.sim.campaign.requirements import load_requirements  # noqa: E402
from marsbrake.studies.cli import describe_os_error, main  # noqa: E402
from marsbrake.tuning.optimizers import History  # noqa: E402

EXPECTED = {
    "exit_failed": 1, "exit_ok": 0, "exit_bad_input": 2,
    "disk": "size=64k", "good_disk": "size=16m",
    "line": "marsbrake {cmd}: error: {path}: no space left on device",
    # 0.5 at 90 % confidence: 4/4 cases show 0.1 ** (1/4) = 0.562 >= 0.5 (tests/tuning)
    "lenient": (0.5, 4),
    # a 200-case campaign outgrows 40 KiB (rows ~420 B, the summary ~12 KiB twice while it
    # is replaced): the disk fills in the middle of the run
    "cut_campaign": {"n": 200, "free_kib": 40},
    # a history's header takes ~3.4 KiB (the search's identity: the base set's canonical text),
    # a row ~160 B: 8 KiB hold the header and some 29 rows, not 40
    "cut_tune": {"budget": 40, "free_kib": 8},
}


class Disk:
    """A mounted tmpfs: filled (but ``free_kib``), then made good again."""

    def __init__(self, root: Path):
        self.root = root
        self.filler = root / ".filler"

    def fill(self, free_kib: int = 0) -> None:
        """Fill the disk to the last byte, or leave ``free_kib`` KiB free."""
        with self.filler.open("wb", buffering=0) as fh:
            if free_kib:
                st = os.statvfs(self.root)
                fh.write(b"\0" * (st.f_blocks * st.f_frsize - free_kib * 1024))
                return
            try:
                while fh.write(b"\0" * 4096):
                    pass
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
        assert os.statvfs(self.root).f_bavail == 0

    def make_good(self) -> None:
        """Remove the filler and grow the disk."""
        self.filler.unlink()
        _mount("-o", f"remount,{EXPECTED['good_disk']}", str(self.root))

    def files(self) -> list[str]:
        """The regular files on the disk but the filler, relative to its root."""
        return sorted(str(p.relative_to(self.root)) for p in self.root.rglob("*")
                      if p.is_file() and p != self.filler)


def _mount(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["mount", *args], capture_output=True, text=True, timeout=30)


@pytest.fixture
def disk(tmp_path):
    root = tmp_path / "disk"
    root.mkdir()
    if not sys.platform.startswith("linux") or shutil.which("mount") is None:
        pytest.skip("a full disk needs a Linux tmpfs and the mount command")
    proc = _mount("-t", "tmpfs", "-o", EXPECTED["disk"], "tmpfs", str(root))
    if proc.returncode != 0:
        why = " ".join(proc.stderr.split()) or f"mount exit {proc.returncode}"
        pytest.skip(f"mounting a 64 KiB tmpfs is not permitted here ({why}); the full-disk "
                    "tests need it")
    try:
        yield Disk(root)
    finally:
        subprocess.run(["umount", "-l", str(root)], capture_output=True, timeout=30)


@pytest.fixture
def lenient(tmp_path):
    """The shipped requirements with every class at 0.5 on 4 cases (a quick gate)."""
    probability, cases = EXPECTED["lenient"]
    table = load_requirements().table
    table = {**table, "classes": {name: {"probability": probability, "confidence": 0.9,
                                         "cases": cases} for name in table["classes"]}}
    path = tmp_path / "requirements.toml"
    path.write_text(tomlio.dumps_table(table))
    return path


# command, its arguments ({d}: the disk, {r}: lenient requirements), the path the error names
# (the first output the command writes), and the outputs a rerun on a good disk writes
COMMANDS = {
    "montecarlo-out": ("montecarlo", ["--n", "20", "--workers", "2", "--out", "{d}/r"],
                       "{d}/r/cases.csv", ["r/cases.csv", "r/summary.json", "r/timing.csv"]),
    "montecarlo-json": ("montecarlo", ["--n", "20", "--workers", "2", "--json", "{d}/x.json"],
                        "{d}/x.json", ["x.json"]),
    "simulate": ("simulate", ["--telemetry", "{d}/t.csv", "--json", "{d}/s.json"],
                 "{d}/s.json", ["s.json", "t.csv"]),
    "verify": ("verify", ["paper", "--requirements", "{r}", "--faults", "none", "--n", "30",
                          "--workers", "2", "--json", "{d}/v.json"], "{d}/v.json", ["v.json"]),
    "tune": ("tune", ["--params", "vertical.t_max_s", "--budget", "2", "--cases", "2",
                      "--workers", "1", "--requirements", "{r}", "--out", "g/x.toml",
                      "--history", "{d}/h.csv", "--no-progress"], "{d}/h.csv", ["h.csv"]),
    "study": ("study", ["gains", "--quick", "--workers", "2", "--out", "{d}/s"],
              "{d}/s/tables/gains.md", ["s/data/gains.json", "s/tables/gains.csv",
                                        "s/tables/gains.md"]),
    "optimal": ("optimal", ["--json", "{d}/o.json"], "{d}/o.json", ["o.json"]),
    "compare": ("compare", ["--grid", "quick", "--gains", "paper", "--json", "{d}/c.json"],
                "{d}/c.json", ["c.json"]),
}


def _run(capsys, argv: list[str]) -> tuple[int, list[str], str]:
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    return code, err.strip().splitlines(), out


SLOW = ("tune", "study", "compare")  # 10-17 s each: behind the slow marker (the suite's budget)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
                                  for n in COMMANDS])
def test_a_full_disk_ends_the_command_in_one_line_and_a_rerun_works(name, disk, lenient,
                                                                     tmp_path, monkeypatch,
                                                                     capsys):
    monkeypatch.chdir(tmp_path)
    cmd, args, path, outputs = COMMANDS[name]
    argv = [cmd, *(a.format(d=disk.root, r=lenient) for a in args)]
    disk.fill()
    code, err, _ = _run(capsys, argv)
    assert code == EXPECTED["exit_failed"], err
    line = EXPECTED["line"].format(cmd=cmd, path=path.format(d=disk.root))
    assert err[-1] == line
    assert [e for e in err if "error" in e.lower()] == [line]  # earlier lines: progress only
    assert not any("Traceback" in e for e in err)
    assert disk.files() == []  # no half file, no temporary file, no empty history
    disk.make_good()
    code, err, _ = _run(capsys, argv)
    # tune's export gate judges holdout cases that move with the code digest: exported or not,
    # the search ran to its end on the history the full disk left
    assert code == EXPECTED["exit_ok"] or (cmd == "tune" and code == EXPECTED["exit_failed"]), err
    assert disk.files() == outputs


def _digest(out: str) -> str:
    return re.search(r"outcome sha256 (\w+)", out).group(1)


def test_a_campaign_cut_short_by_a_full_disk_resumes_to_the_uninterrupted_digest(
        disk, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    n, free = EXPECTED["cut_campaign"]["n"], EXPECTED["cut_campaign"]["free_kib"]
    run = disk.root / "r"
    argv = ["montecarlo", "--n", str(n), "--workers", "2", "--no-progress"]
    disk.fill(free)
    code, err, _ = _run(capsys, [*argv, "--out", str(run)])
    assert code == EXPECTED["exit_failed"] and len(err) == 1, err
    assert re.fullmatch(rf"marsbrake montecarlo: error: {run}/(cases\.csv|timing\.csv|"
                        r"summary\.json): no space left on device", err[0]), err[0]
    assert (run / "summary.json").exists()  # the run started: it is resumed, not replaced
    disk.make_good()
    code, err, _ = _run(capsys, [*argv, "--out", str(run)])
    assert code == EXPECTED["exit_bad_input"] and f"--resume {run}" in err[0]
    code, err, out = _run(capsys, [argv[0], *argv[3:], "--resume", str(run)])
    assert code == EXPECTED["exit_ok"], err
    resumed = _digest(out)
    code, _, out = _run(capsys, [*argv, "--out", str(tmp_path / "whole")])
    assert code == EXPECTED["exit_ok"] and resumed == _digest(out)
    assert not [p for p in run.iterdir() if p.suffix == ".tmp"]


@pytest.mark.slow
def test_a_tune_cut_short_by_a_full_disk_resumes_from_its_history(disk, lenient, tmp_path,
                                                                    monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    budget, free = EXPECTED["cut_tune"]["budget"], EXPECTED["cut_tune"]["free_kib"]
    hist = disk.root / "h.csv"
    argv = ["tune", "--params", "vertical.t_max_s,vertical.a_pr_m_s2", "--budget", str(budget),
            "--cases", "2", "--workers", "1", "--requirements", str(lenient),
            "--out", "g/x.toml", "--history", str(hist), "--no-progress"]
    disk.fill(free)
    code, err, _ = _run(capsys, argv)
    assert (code, err) == (EXPECTED["exit_failed"], [EXPECTED["line"].format(cmd="tune",
                                                                             path=hist)])
    whole = hist.read_text().split("\n")[:-1]  # what follows the last newline was cut short
    n_rows = len(whole) - 2
    assert whole[0].startswith("# marsbrake tune history ") and 1 <= n_rows < budget
    disk.make_good()
    code, err, _ = _run(capsys, argv)  # a history with rows is kept: resume it
    assert code == EXPECTED["exit_bad_input"] and "already holds a history" in err[0]
    code, err, out = _run(capsys, ["tune", "--resume", str(hist), "--out", "g/x.toml",
                                   "--no-progress"])
    assert code in (EXPECTED["exit_ok"], EXPECTED["exit_failed"]), err
    assert f"search: {budget} candidates ({n_rows} from the history)" in out
    assert len(hist.read_text().splitlines()) == 2 + budget


# --- no mount needed
META = {"search": 1}


@pytest.mark.parametrize("text", [
    "", "# marsbrake tune history {\"search\": 1}\n",
    "# marsbrake tune history {\"search\": 1}\nindex,phase,u0\n",
    "# marsbrake tune history {\"search\": 1}\nindex,phase,u0\n0,"],
    ids=["empty", "identity-line", "header", "header-and-a-cut-row"])
def test_a_file_without_a_whole_row_is_no_history(tmp_path, text):
    path = tmp_path / "h.csv"
    path.write_text(text)
    History(path, META, 1)  # a new search over it: not refused


@pytest.mark.parametrize("text", [
    "# marsbrake tune history {\"search\": 1}\nindex,phase,u0\n0,0,0.5\n",
    "a file of someone else\n"], ids=["a-row", "another-file"])
def test_a_history_with_a_row_or_another_file_is_kept(tmp_path, text):
    path = tmp_path / "h.csv"
    path.write_text(text)
    with pytest.raises(tomlio.ConfigError, match="already holds a history"):
        History(path, META, 1)
    assert path.read_text() == text


def test_resuming_an_empty_history_says_so_in_one_line(tmp_path, capsys):
    path = tmp_path / "h.csv"
    path.write_text("")
    code, err, _ = _run(capsys, ["tune", "--resume", str(path), "--out", str(tmp_path / "x.toml")])
    assert code == EXPECTED["exit_bad_input"]
    assert err == [f"marsbrake tune: error: {path}: is empty: no candidate was recorded; start "
                   "the search again without --resume"]


def test_an_os_error_is_one_line_naming_its_path(tmp_path):
    exc = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    with pytest.raises(OSError) as info, tomlio.writing(tmp_path / "out.csv"):
        raise exc
    assert describe_os_error(info.value) == f"{tmp_path / 'out.csv'}: no space left on device"
    assert describe_os_error(OSError("odd\nerror")) == "odd error"
