"""A regular install works: the wheel carries the package data and nothing generic at the top.

docs/design.md, "Layout": the folders install under one namespace, ``marsbrake``; the default
gains, scenarios, vehicle and sensors load from the installed package. The wheel is built from
this checkout, installed without dependencies into a fresh virtual environment that borrows the
test environment's third-party packages (a ``.pth`` line: nothing is downloaded but the build
backend), and ``marsbrake simulate --scenario paper-worst`` runs from another directory.
"""

import json
import shutil
import site
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

from marsbrake.sim.flight import fly
from marsbrake.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
EXPECTED = {
    # the installed copy flies paper-worst as this checkout does (an independent second run:
    # same code, same data, so the same touchdown to the bit)
    "same_as_checkout": ("vertical_speed_m_s", "horizontal_speed_m_s", "tilt_deg"),
    "top_level": {"marsbrake"},
    "data": {"marsbrake/gains/paper.toml", "marsbrake/dynamics/data/reference_lander.toml",
             "marsbrake/dynamics/data/sensors.toml", "marsbrake/sim/data/dispersions.toml",
             "marsbrake/sim/data/scenarios/paper-worst.toml",
             "marsbrake/tuning/data/compare_grids.toml"},
}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    # build from a clean copy: setuptools' in-tree build/ can carry files removed since
    src = tmp_path_factory.mktemp("src") / "marsbrake"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".venv", ".git", "build", "__pycache__", "*.egg-info", "runs", ".*_cache"))
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out),
                    str(src)], check=True, timeout=600)
    (path,) = out.glob("marsbrake-*.whl")
    return path


def test_wheel_holds_one_namespace_and_the_data(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == EXPECTED["top_level"]
    assert EXPECTED["data"] <= set(names)


def test_installed_wheel_simulates_from_another_directory(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)], check=True,
                   timeout=600)
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                              "['purelib'])"], capture_output=True, text=True, check=True)
    borrowed = "\n".join(site.getsitepackages())
    (Path(purelib.stdout.strip()) / "borrowed_dependencies.pth").write_text(borrowed + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    out = subprocess.run([str(env_dir / "bin" / "marsbrake"), "simulate", "--scenario",
                          "paper-worst", "--json", "landing.json"], cwd=work,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    report = json.loads((work / "landing.json").read_text())
    here = fly(load_scenario("paper-worst")).report.as_dict()
    for key in EXPECTED["same_as_checkout"]:
        assert report["touchdown"][key] == here["touchdown"][key], key
    where = subprocess.run([str(py), "-c", "import marsbrake.sim; print(marsbrake.sim.__file__)"],
                           cwd=work, capture_output=True, text=True, check=True)
    assert str(env_dir) in where.stdout  # the installed copy, not the checkout
