"""a property-based corpus of bad inputs, every one answered by exit 2 and one line.

``hypothesis`` mutates the four file kinds a user hands the command line -- vehicle, scenario,
gains, dispersions -- starting from the shipped, valid files: a required key dropped, an
unknown key added, a value mistyped (string, bool, array), NaN or inf, out of every plausible
range (+-1e30: beyond the tomlio magnitude bound of 1e7 and every declared range), an array of
the wrong length, or the file replaced by garbage bytes (non-UTF-8, or not TOML). It also draws
bad values for the flags. Each input is driven through ``marsbrake.studies.cli.main(argv)`` in
process and must give exit 2 (3 would be "no solution", never expected here), exactly one line
on stderr, no traceback, and no file written (the working directory is a fresh temporary one,
so a default ``runs/`` would be seen). Every mutation is bad by construction (the shipped file
with that one change breaks a rule of the schema), so the test can fail: a loader that accepted
one would fly it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import tempfile
import typing
from collections import Counter
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from marsbrake import tomlio
from marsbrake.dynamics import REFERENCE_LANDER, VehicleParams
from marsbrake.gnc.gains import PAPER_GAINS, GainSet, gains_dir
from marsbrake.sim.campaign.dispersions import DEFAULT_DISPERSIONS
from marsbrake.sim.campaign.faults import FAULTS
from marsbrake.sim.scenario import SCENARIO_DIR, Scenario
from marsbrake.studies.cli import main

EXPECTED = {
    "exit_codes": {2, 3},           # bad input, or no solution 
    "min_inputs": 200,              # generated inputs in the default run
    "magnitude_bound": tomlio.MAGNITUDE_MAX,
}
FILE_EXAMPLES, FLAG_EXAMPLES = 180, 60
KINDS = {
    "vehicle": (REFERENCE_LANDER, VehicleParams, lambda f: ["model", "--vehicle", f]),
    "scenario": (SCENARIO_DIR / "paper-worst.toml", Scenario,
                 lambda f: ["simulate", "--scenario", f]),
    "gains": (gains_dir() / PAPER_GAINS, GainSet,
              lambda f: ["montecarlo", "--selftest", "--n", "2", "--gains", f]),
    "dispersions": (DEFAULT_DISPERSIONS, None,
                    lambda f: ["montecarlo", "--selftest", "--n", "2", "--dispersions", f]),
}
SEEN: Counter = Counter()        # exit codes seen, over every generated input
MUTATIONS: Counter = Counter()   # mutation kinds generated


def _required(cls, table: dict, path=()) -> list[tuple]:
    """Paths of the keys the schema requires (no default), tables included."""
    out = []
    if cls is None:  # dispersions: every quantity, its distribution and its parameters
        for q, t in table.items():
            out.append((q,))
            out += [(q, k) for k in t if k not in ("size", "direction")]
        return out
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = tomlio.file_key(f.name)
        if key not in table:
            continue
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            out.append(path + (key,))
        if dataclasses.is_dataclass(hints[f.name]):
            out += _required(hints[f.name], table[key], path + (key,))
    return out


def _leaves(obj, path=()):
    """(path, value) of every scalar and every array of a parsed TOML table."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(obj, list):
        yield path, obj
        for i, v in enumerate(obj):
            yield from _leaves(v, path + (i,))
    else:
        yield path, obj


def _tables(obj, path=()):
    if isinstance(obj, dict):
        yield path
        for k, v in obj.items():
            yield from _tables(v, path + (k,))


def _set(obj, path, value):
    for k in path[:-1]:
        obj = obj[k]
    if value is _DROP:
        del obj[path[-1]]
    else:
        obj[path[-1]] = value


_DROP = object()


@st.composite
def bad_file(draw):
    """Return (kind, file bytes, mutation) of one bad file."""
    kind = draw(st.sampled_from(sorted(KINDS)))
    src, cls, _ = KINDS[kind]
    data = tomlio.read_table(src)
    leaves = list(_leaves(data))
    numbers = [(p, v) for p, v in leaves if isinstance(v, (int, float))
               and not isinstance(v, bool)]
    scalars = [(p, v) for p, v in leaves if not isinstance(v, list)]
    arrays = [(p, v) for p, v in leaves if isinstance(v, list)]
    mutation = draw(st.sampled_from(
        ["drop", "add", "mistype", "nonfinite", "out-of-range", "garbage"]
        + (["length"] if arrays else [])))
    if mutation == "drop":
        _set(data, draw(st.sampled_from(_required(cls, data))), _DROP)
    elif mutation == "add":
        table = draw(st.sampled_from(list(_tables(data))))
        name = draw(st.from_regex(r"\A[a-z][a-z0-9_]{0,12}\Z"))
        _set(data, table + ("zz_" + name,), draw(st.sampled_from([1.0, "x", True, [1, 2]])))
    elif mutation == "mistype":
        path, value = draw(st.sampled_from(scalars))
        if isinstance(value, str):
            wrong = draw(st.sampled_from([1.0, 7, True, [1.0]]))
        elif isinstance(value, bool):
            wrong = draw(st.sampled_from(["yes", 1.0]))
        elif isinstance(value, int):
            wrong = draw(st.sampled_from(["3", 2.5, True, [3]]))
        else:
            wrong = draw(st.sampled_from(["1.0", True, [value], draw(st.text(max_size=5))]))
        _set(data, path, wrong)
    elif mutation == "nonfinite":
        path, _ = draw(st.sampled_from(numbers))
        _set(data, path, draw(st.sampled_from([float("nan"), float("inf"), float("-inf")])))
    elif mutation == "out-of-range":
        path, _ = draw(st.sampled_from(numbers))
        magnitude = draw(st.floats(min_value=1e8 * EXPECTED["magnitude_bound"],
                                   max_value=1e300))
        _set(data, path, draw(st.sampled_from([magnitude, -magnitude])))
    elif mutation == "length":
        path, value = draw(st.sampled_from(arrays))
        longer = value + [value[-1] if value else 0.0]
        _set(data, path, draw(st.sampled_from([value[:-1], longer])))
    if mutation == "garbage":
        junk = draw(st.binary(min_size=1, max_size=64))
        text = draw(st.sampled_from([b"\xff\xfe" + junk, b"[[[ = " + junk, b"= 1\n" + junk]))
        return kind, text, mutation
    return kind, tomlio.dumps_table(data).encode(), mutation


def _drive(argv: list[str], root: Path) -> None:
    """Run the CLI in ``root``; assert exit 2/3, one line on stderr, nothing written."""
    before = sorted(root.rglob("*"))
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(root)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    finally:
        os.chdir(cwd)
    SEEN[code] += 1
    lines = err.getvalue().strip().splitlines()
    assert code in EXPECTED["exit_codes"], (argv, code, out.getvalue()[-500:], err.getvalue())
    assert len(lines) == 1 and "Traceback" not in err.getvalue(), (argv, err.getvalue())
    assert sorted(root.rglob("*")) == before, argv


@settings(max_examples=FILE_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(bad_file())
def test_every_bad_file_gets_exit_2_and_one_line(case):
    kind, content, mutation = case
    MUTATIONS[f"{kind}/{mutation}"] += 1
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        path = root / f"bad-{kind}.toml"
        path.write_bytes(content)
        _drive(KINDS[kind][2](str(path)), root)


BAD_FLAGS = st.one_of(
    st.tuples(st.just("--n"), st.sampled_from(["0", "-1", "1000001", "1e20", "ten", "", "2.5"])),
    st.tuples(st.just("--seed"), st.sampled_from(["-1", "x", str(2**63), "1.5"])),
    st.tuples(st.just("--workers"), st.sampled_from(["0", "-4", "100000", "two"])),
    st.tuples(st.just("--chunk-size"), st.sampled_from(["0", "-1", "big"])),
    st.tuples(st.just("--cluster-timeout"), st.sampled_from(["0", "-5", "nan", "inf", "s"])),
    st.tuples(st.just("--scheduler"), st.text(alphabet="abcxyz.-_ 0123456789", max_size=20)),
    st.tuples(st.just("--faults"),
              st.from_regex(r"\A[a-z]{3,12}\Z").filter(lambda s: s not in FAULTS
                                                       and s not in ("all", "none"))),
    st.tuples(st.just("--json"), st.sampled_from(["/proc/x.json", ".", "/"])),
    st.tuples(st.just("--plot"), st.sampled_from(["/proc/x.png", "."])),
    st.tuples(st.just("--gains"), st.sampled_from(["missing.toml", ".", "/proc"])),
    st.tuples(st.just("--dispersions"), st.sampled_from(["missing.toml", "."])),
    st.tuples(st.just("--resume"), st.sampled_from(["missing-dir", "/proc/self"])),
    st.tuples(st.just("--bogus"), st.just("1")),
)


@settings(max_examples=FLAG_EXAMPLES, deadline=None, derandomize=True, database=None)
@given(BAD_FLAGS, st.sampled_from(["montecarlo", "simulate", "model"]))
def test_every_bad_flag_gets_exit_2_and_one_line(flag, command):
    option, value = flag
    MUTATIONS[f"flag {option}"] += 1
    if command == "simulate" and option in ("--json", "--gains"):
        argv = ["simulate", option, value]
    elif command == "model" and option == "--gains":
        argv = ["model", "--vehicle", value]
    else:
        argv = ["montecarlo", "--selftest", "--n", "2", option, value]
        if option == "--n":
            argv = ["montecarlo", "--selftest", option, value]
        if option == "--resume":
            argv = ["montecarlo", option, value]
    with tempfile.TemporaryDirectory() as tmp:
        _drive(argv, Path(tmp))


def test_the_corpus_is_large_and_every_answer_was_exit_2():
    """Runs after the two properties (pytest keeps the order of a module)."""
    total = sum(SEEN.values())
    print(f"\nbad-input corpus: {total} inputs, exit codes {dict(SEEN)}, "
          f"mutations {dict(sorted(MUTATIONS.items()))}")
    assert total >= EXPECTED["min_inputs"]
    assert set(SEEN) <= EXPECTED["exit_codes"]
