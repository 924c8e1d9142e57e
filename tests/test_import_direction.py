"""docs/design.md: imports point one way, studies -> tuning -> sim -> (gnc, dynamics).

gnc (the flight software) never imports dynamics, sim, tuning, studies or CasADi; dynamics imports
nothing of ours but the shared TOML loader. Checked on the source (every import statement) and at
run time (importing gnc must not load casadi).
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"tomlio", "dynamics", "gnc", "sim", "tuning", "studies"}
ALLOWED = {
    "tomlio": set(),
    "dynamics": {"tomlio"},
    "gnc": {"tomlio"},
    "sim": {"tomlio", "dynamics", "gnc"},
    "tuning": {"tomlio", "dynamics", "gnc", "sim"},
    "studies": OURS,
}
FORBIDDEN_THIRD_PARTY = {"gnc": {"casadi", "cvxpy"}}


def _layer(dotted: str) -> str:
    """The layer of an absolute module name: ``marsbrake.gnc.x`` -> ``gnc``, ``numpy`` -> itself."""
    parts = dotted.split(".")
    return parts[1] if parts[0] == "marsbrake" and len(parts) > 1 else parts[0]


def imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {_layer(a.name) for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "marsbrake":  # from marsbrake import tomlio
                names |= {a.name for a in node.names}
            else:
                names.add(_layer(node.module))
    return names


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_point_one_way(package):
    where = ROOT / "marsbrake" / "tomlio.py" if package == "tomlio" else ROOT / package
    files = [where] if where.is_file() else list(where.rglob("*.py"))
    assert files, package
    for f in files:
        names = imported_top_levels(f)
        wrong = (names & OURS) - ALLOWED[package] - {package}
        wrong |= names & FORBIDDEN_THIRD_PARTY.get(package, set())
        assert not wrong, f"{f.relative_to(ROOT)} imports {sorted(wrong)}"


def test_gnc_loads_without_casadi_at_run_time():
    code = ("import sys, marsbrake.gnc.onboard; "
            "print(sorted(m for m in ('casadi', 'marsbrake.dynamics', 'marsbrake.sim')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_detector_catches_a_forbidden_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import math\nfrom marsbrake.dynamics.plant import Plant\nimport casadi as ca\n")
    assert {"dynamics", "casadi"} <= imported_top_levels(bad)
