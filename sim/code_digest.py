"""The digest of the code that flies a landing: part of every campaign's identity.

A campaign is identified by what it flew (docs/design.md, "Evidence"): the canonical text of its
configuration *and* the code that flew it. :func:`code_digest` hashes the package version and
the source of every module a campaign case imports, found by reading the import statements of
the case functions' modules and following them through the package (:func:`module_closure`):
the flight software (``gnc``), the plant and the sensor models, the flight loop, the case
function, the dispersions and faults, the judgement. A change to any of them gives another
digest, so a run directory made by other code is never resumed or mixed, and a verification
knows whether a file's recorded evidence was made by the code that runs now. The same closure of
the compiled kernel keeps numba's cache true (:mod:`sim.jit_cache`), so a constant that
``fly_arrays`` freezes at compile time (``dynamics/layout.py``) cannot fly a stale kernel.

The public API module ``marsbrake/__init__.py`` is left out: it decides no outcome and records
the digest of each version (:data:`marsbrake.FLIGHT_SOURCE_SHA256`), which it cannot contain.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
from pathlib import Path

import marsbrake

CASE_ROOTS = ("marsbrake.sim.campaign.case", "marsbrake.sim.campaign.selftest")
"""The case functions of a campaign (``closed-loop`` and ``selftest``)."""
KERNEL_ROOTS = ("marsbrake.sim.flight_kernel",)
"""The compiled flight loop."""
_PACKAGE = "marsbrake"


def _spec_file(name: str) -> Path | None:
    """Source file of module ``name`` of the package, None when it is no module of ours."""
    if name != _PACKAGE and not name.startswith(_PACKAGE + "."):
        return None
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _imports(name: str, path: Path) -> set[str]:
    """Return the modules of the package that the source of ``name`` imports, and parents."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = name.split(".")
                base = parts[: len(parts) - node.level + (1 if is_package else 0)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            out.add(module)
            out.update(f"{module}.{alias.name}" for alias in node.names)  # submodules
    parents = {".".join(m.split(".")[:k]) for m in out for k in range(1, m.count(".") + 1)}
    return {m for m in out | parents if _spec_file(m) is not None}


@functools.cache
def module_closure(roots: tuple[str, ...]) -> tuple[tuple[str, Path], ...]:
    """Every module of the package that ``roots`` import, directly or not, with its file.

    Sorted by name; the package's own ``__init__`` (the public API) is left out.
    """
    seen: dict[str, Path] = {}
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _spec_file(name)
        if path is None:
            raise ValueError(f"{name}: not a module of {_PACKAGE}")
        seen[name] = path
        todo.extend(_imports(name, path) - seen.keys())
    seen.pop(_PACKAGE, None)
    return tuple(sorted(seen.items()))


def source_digest(roots: tuple[str, ...] = CASE_ROOTS) -> str:
    """SHA-256 of the names and sources of :func:`module_closure` ``(roots)``."""
    h = hashlib.sha256()
    for name, path in module_closure(roots):
        h.update(f"{name}\n".encode())
        h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


@functools.cache
def code_digest() -> str:
    """Digest of the code a campaign flies: the package version and the cases' sources.

    ``"VERSION:SHA256"``; computed once a process (the sources do not change under it).
    """
    return f"{marsbrake.__version__}:{source_digest(CASE_ROOTS)}"


def main() -> None:
    """Print the version, the source digest and the modules it covers."""
    print(f"version {marsbrake.__version__}")
    print(f"source sha256 {source_digest(CASE_ROOTS)}")
    print(f"recorded {marsbrake.FLIGHT_SOURCE_SHA256}")
    for name, _ in module_closure(CASE_ROOTS):
        print(f"  {name}")


if __name__ == "__main__":
    main()
