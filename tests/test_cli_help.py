"""The console script: --help lists the subcommands."""

import subprocess
import sys

from marsbrake.studies.cli import COMMANDS


def test_help_lists_subcommands():
    out = subprocess.run([sys.executable, "-m", "marsbrake.studies.cli", "--help"], capture_output=True,
                         text=True, check=True).stdout
    for name in COMMANDS:
        assert name in out


def test_usage_error_is_one_line_under_python_m(tmp_path):
    """``python -m studies.cli`` runs cli.py as __main__: its errors must still be caught."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "summary.json").write_text("{}")
    out = subprocess.run([sys.executable, "-m", "marsbrake.studies.cli", "montecarlo", "--selftest",
                          "--n", "2", "--out", str(run_dir)], capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
