"""The note before the flight loop's first compile (issue 28, "Saying what it is doing").

Known values: an empty ``NUMBA_CACHE_DIR`` holds no compiled kernel, so the loop compiles and the
note prints; once a landing has flown, numba's cache of the sources' ``__pycache__`` holds it
(``numba.njit(cache=True)``, docs/design.md "One flight software"), so a new process prints
nothing; ``NUMBA_DISABLE_JIT=1`` compiles nothing. A bad input is one line (docs/design.md,
"Conventions"), the note included.
"""

import os
import subprocess
import sys

import marsbrake as mb
from marsbrake.studies import compile_note
from marsbrake.studies.cli import main

KNOWN = {
    "note": "marsbrake: compiling the flight software (about a minute, once per code version)...",
    "bad input lines": 1,
}
PROBE = ("from marsbrake.studies.compile_note import flight_kernel_cached, note_first_compile\n"
         "print(flight_kernel_cached(), note_first_compile())\n")


def _probe(**env: str) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in os.environ.items()
               if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    return subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          env={**environ, **env}, timeout=120)


def test_an_empty_cache_gives_the_note_and_the_real_one_does_not(tmp_path):
    mb.fly(mb.load_scenario("paper-worst"))  # the real cache holds the kernel after this
    cold = _probe(NUMBA_CACHE_DIR=str(tmp_path))
    assert cold.returncode == 0, cold.stderr
    assert cold.stdout.split() == ["False", "True"]
    assert cold.stderr.strip() == KNOWN["note"]
    warm = _probe()
    assert warm.returncode == 0, warm.stderr
    assert warm.stdout.split() == ["True", "False"]
    assert warm.stderr == ""


def test_without_jit_nothing_compiles(tmp_path):
    out = _probe(NUMBA_CACHE_DIR=str(tmp_path), NUMBA_DISABLE_JIT="1")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False"] and out.stderr == ""


def test_simulate_prints_the_note_first_on_a_cold_cache(monkeypatch, capsys):
    monkeypatch.setattr(compile_note, "flight_kernel_cached", lambda: False)
    assert main(["simulate"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines()[0] == KNOWN["note"]


def test_a_bad_input_is_one_line_even_on_a_cold_cache(monkeypatch, capsys):
    monkeypatch.setattr(compile_note, "flight_kernel_cached", lambda: False)
    assert main(["simulate", "--scenario", "no-such-scenario"]) == 2
    assert main(["montecarlo", "--n", "0"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 * KNOWN["bad input lines"], err
    assert KNOWN["note"] not in err
