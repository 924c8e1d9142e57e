"""One TOML loader for every config of the workbench (vehicle, scenario, gains, dispersions).

It is the only leaf package that both the plant (``dynamics``) and the flight software (``gnc``)
import: docs/design.md asks for one loader that rejects unknown keys, and the import direction
forbids either of those two packages from importing the other.

Rules
-----
* A TOML table maps to a frozen dataclass, a key to a field of the same name.
* Units are in the key names. Keys in degrees are converted at this edge, so that the dataclasses
  stay SI: the token ``deg`` of a key stands for ``rad`` in the field (``foo_deg`` fills
  ``foo_rad``, ``foo_deg_s`` fills ``foo_rad_s``, ``foo_N_per_deg`` fills ``foo_N_per_rad``).
  :func:`dump` writes the same keys back.
* Unknown key, missing key, wrong type, non-finite number and a broken sign rule (field metadata
  ``rule``: ``"positive"``, ``"nonnegative"``, ``"unit"`` for [0, 1]) raise :class:`ConfigError`
  naming the dotted key and the rule.
* Plausibility ranges: field metadata ``range = (lo, hi)``, in SI (the field's own units), is a
  physical plausibility range checked on load after the unit conversion, bounds included; the
  error names the key and the range in the file's units (degrees where the key says). Every
  number field without a declared range must still lie within ``[-MAGNITUDE_MAX, MAGNITUDE_MAX]``
  (1e7): no quantity of this workbench is larger in SI, so ``1e30`` is a typo, never a value.
  Declare ranges with ``positive(range=...)``, ``nonnegative(range=...)`` or
  :func:`bounded`; the schema docstring of each dataclass field states its range.
* Canonical text: :func:`canonical` writes a loaded dataclass as TOML in SI with the field names
  (floats as ``repr``, which round-trips exactly) and :func:`from_canonical` reads it back, so
  that identity by content (a campaign's config hash) does not depend on paths, comments, key
  order or degree rounding.
* Reading: a missing file, a directory, an unreadable or non-UTF-8 file and bad TOML are each a
  :class:`ConfigError` naming the path.
* Writing: :func:`atomic_write_text` is the one writer of whole files; a file that grows row by
  row is appended inside :func:`writing`. Either way an ``OSError`` (a full disk, a file system
  gone read-only) names the path the user asked for, which a command prints in one line.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import tomllib
import types
import typing
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

MAGNITUDE_MAX = 1e7
"""Bound on the magnitude of any number field without a declared ``range`` (SI)."""

_RULES = {
    "positive": (lambda v: v > 0, "must be > 0"),
    "nonnegative": (lambda v: v >= 0, "must be >= 0"),
    "unit": (lambda v: 0 <= v <= 1, "must be within [0, 1]"),
}


class ConfigError(ValueError):
    """A config value broke a rule; ``key`` is the dotted TOML key, ``rule`` what it broke."""

    def __init__(self, key: str, rule: str):
        self.key, self.rule = key, rule
        super().__init__(f"{key}: {rule}")


def _meta(rule: str | None, range: tuple[float, float] | None) -> dict[str, Any]:
    meta: dict[str, Any] = {}
    if rule is not None:
        meta["rule"] = rule
    if range is not None:
        lo, hi = range
        if not lo <= hi:
            raise ValueError(f"range {range}: lo must be <= hi")
        meta["range"] = (float(lo), float(hi))
    return meta


def positive(default: Any = dataclasses.MISSING, *,
             range: tuple[float, float] | None = None) -> Any:
    """Declare a dataclass field that must be > 0 (and within ``range``, SI, when given)."""
    return dataclasses.field(default=default, metadata=_meta("positive", range))


def nonnegative(default: Any = dataclasses.MISSING, *,
                range: tuple[float, float] | None = None) -> Any:
    """Declare a dataclass field that must be >= 0 (and within ``range``, SI, when given)."""
    return dataclasses.field(default=default, metadata=_meta("nonnegative", range))


def unit_interval(default: Any = dataclasses.MISSING) -> Any:
    """Declare a dataclass field that must lie within [0, 1]."""
    return dataclasses.field(default=default, metadata={"rule": "unit"})


def bounded(lo: float, hi: float, default: Any = dataclasses.MISSING) -> Any:
    """Declare a dataclass field (or every element of a tuple field) within [lo, hi], SI."""
    return dataclasses.field(default=default, metadata=_meta(None, (lo, hi)))


def file_key(field_name: str) -> str:
    """Return the TOML key of a dataclass field (degrees in the file, radians inside)."""
    return _suffix(field_name)[0]


def _suffix(field_name: str) -> tuple[str, float]:
    """Return (TOML key, factor from file units to SI) of a field.

    The token ``rad`` of a field name becomes ``deg`` in the file; the factor is pi/180 when it
    stands in the numerator (``tilt_rad``, ``rate_rad_s``, ``s_vr_rad_per_m_s``) and 180/pi after
    ``per`` (``tcc_shift_N_per_rad``).
    """
    tokens = field_name.split("_")
    if "rad" not in tokens:
        return field_name, 1.0
    i = tokens.index("rad")
    factor = 180.0 / math.pi if "per" in tokens[:i] else math.pi / 180.0
    return "_".join(tokens[:i] + ["deg"] + tokens[i + 1:]), factor


def _to_si(field_name: str, value: float) -> float:
    return value * _suffix(field_name)[1]


def _from_si(field_name: str, value: float) -> float:
    return value / _suffix(field_name)[1]


def _check_number(key: str, value: Any, rule: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(key, f"must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise ConfigError(key, "must be finite")
    if rule is not None:
        ok, text = _RULES[rule]
        if not ok(value):
            raise ConfigError(key, f"{text}, got {value}")
    return float(value)


def _check_range(key: str, name: str, si_value: float, file_value: float,
                 bounds: tuple[float, float] | None, si: bool) -> None:
    """Raise when ``si_value`` is outside ``bounds`` (SI) or beyond :data:`MAGNITUDE_MAX`."""
    if bounds is None:
        if abs(si_value) > MAGNITUDE_MAX:
            raise ConfigError(key, f"must be within [-{MAGNITUDE_MAX:g}, {MAGNITUDE_MAX:g}] "
                              f"(no plausible value is larger), got {file_value:g}")
        return
    lo, hi = bounds
    if not lo <= si_value <= hi:
        if not si:
            lo, hi = _from_si(name, lo), _from_si(name, hi)
        raise ConfigError(key, f"must be within [{lo:.6g}, {hi:.6g}] (plausible range), "
                          f"got {file_value:g}")


def _convert(key: str, ftype: Any, value: Any, rule: str | None, name: str,
             bounds: tuple[float, float] | None = None, si: bool = False) -> Any:
    origin = typing.get_origin(ftype)
    if dataclasses.is_dataclass(ftype):
        if not isinstance(value, dict):
            raise ConfigError(key, "must be a table")
        return from_dict(ftype, value, prefix=key + ".", si=si)
    if ftype is float:
        number = _check_number(key, value, rule)
        si_value = number if si else _to_si(name, number)
        _check_range(key, name, si_value, number, bounds, si)
        return si_value
    if ftype is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, "must be an integer")
        number = _check_number(key, value, rule)
        _check_range(key, name, number, number, bounds, True)
        return int(number)
    if ftype is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, "must be true or false")
        return value
    if ftype is str:
        if not isinstance(value, str):
            raise ConfigError(key, "must be a string")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise ConfigError(key, "must be an array")
        args = typing.get_args(ftype)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        elif len(args) != len(value):
            raise ConfigError(key, f"must have {len(args)} elements, got {len(value)}")
        return tuple(
            _convert(f"{key}[{i}]", a, v, rule, name, bounds, si)
            for i, (a, v) in enumerate(zip(args, value))
        )
    if origin in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(ftype) if a is not type(None)]
        return _convert(key, args[0], value, rule, name, bounds, si)
    raise TypeError(f"{key}: unsupported field type {ftype!r}")


def from_dict(cls: type[T], data: dict[str, Any], prefix: str = "", si: bool = False) -> T:
    """Build the frozen dataclass ``cls`` from a TOML table, validating every key.

    Parameters
    ----------
    cls
        A dataclass type; nested dataclass fields are read from sub-tables.
    data
        The parsed TOML table.
    prefix
        Dotted path of this table, used in error messages.
    si
        The table uses the field names and SI values (the :func:`canonical` form), not the file
        keys with degrees.

    Returns
    -------
    cls
        The validated instance, SI inside.

    Raises
    ------
    ConfigError
        Unknown, missing, non-finite, out-of-rule or out-of-range key (``__post_init__`` may
        raise it too).
    """
    if not isinstance(data, dict):
        raise ConfigError(prefix.rstrip(".") or cls.__name__, "must be a table")
    hints = typing.get_type_hints(cls)
    fields = {(f.name if si else file_key(f.name)): f for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            raise ConfigError(prefix + key, f"unknown key (allowed: {', '.join(sorted(fields))})")
    kwargs = {}
    for key, f in fields.items():
        if key not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(prefix + key, "missing key")
            continue
        rule = f.metadata.get("rule")
        kwargs[f.name] = _convert(prefix + key, hints[f.name], data[key], rule, f.name,
                                  f.metadata.get("range"), si)
    return cls(**kwargs)


def read_table(path: str | os.PathLike) -> dict[str, Any]:
    """Parse a TOML file; a missing file or a syntax error is a :class:`ConfigError`."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(str(path), "is a directory, not a TOML file")
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(str(path), "file not found") from None
    except OSError as exc:
        raise ConfigError(str(path), f"cannot be read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), f"not UTF-8 text (byte {exc.start})") from None
    return loads_table(text, str(path))


def loads_table(text: str, where: str = "<text>") -> dict[str, Any]:
    """Parse TOML text; a syntax error is a :class:`ConfigError` naming ``where``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(where, f"not valid TOML ({' '.join(str(exc).split())})") from None


def load(cls: type[T], path: str | os.PathLike) -> T:
    """Read a TOML file into the dataclass ``cls``."""
    return from_dict(cls, read_table(path))


def to_dict(obj: Any, si: bool = False) -> dict[str, Any]:
    """Return the TOML table of a dataclass instance.

    File units (degrees where the key says) by default; with ``si`` the field names and SI
    values (the :func:`canonical` form).
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        out[f.name if si else file_key(f.name)] = _plain(f.name, value, si)
    return out


def _plain(name: str, value: Any, si: bool = False) -> Any:
    if dataclasses.is_dataclass(value):
        return to_dict(value, si)
    if isinstance(value, tuple):
        return [_plain(name, v, si) for v in value]
    if isinstance(value, float):
        return value if si else _from_si(name, value)
    return value


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def dumps_table(table: dict[str, Any], header: str = "") -> str:
    """Serialise a TOML table (nested dicts of numbers, strings, arrays) to text."""

    def emit(tab: dict[str, Any], path: str, lines: list[str]) -> None:
        subs = {k: v for k, v in tab.items() if isinstance(v, dict)}
        for k, v in tab.items():
            if k not in subs:
                lines.append(f"{k} = {_toml_value(v)}")
        for k, v in subs.items():
            lines.append("")
            lines.append(f"[{path}{k}]")
            emit(v, f"{path}{k}.", lines)

    lines = [f"# {line}" for line in header.splitlines()]
    emit(table, "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def dumps(obj: Any, header: str = "") -> str:
    """Serialise a dataclass instance to TOML text (round-trips through :func:`load`)."""
    return dumps_table(to_dict(obj), header)


def canonical(obj: Any) -> str:
    """Return the canonical text of a dataclass instance: TOML, field names, SI, exact floats.

    Two instances are equal in content exactly when their canonical texts are equal; the text is
    what a campaign stores and hashes (identity by content, docs/design.md).
    """
    return dumps_table(to_dict(obj, si=True))


def from_canonical(cls: type[T], text: str, where: str = "<canonical text>") -> T:
    """Rebuild (and validate) a dataclass from its :func:`canonical` text, bit for bit."""
    return from_dict(cls, loads_table(text, where), prefix="", si=True)


@contextmanager
def writing(path: str | os.PathLike) -> Iterator[None]:
    """Make an ``OSError`` raised inside name ``path`` (its ``filename``), then let it go on.

    ``write`` and ``close`` on a full disk raise ``OSError(ENOSPC)`` without a file name, and
    a temporary file's errors name the temporary file: this names the output itself, so that
    the command line reports ``PATH: no space left on device`` in one line (``studies/cli.py``).
    """
    try:
        yield
    except OSError as exc:
        exc.filename, exc.filename2 = os.fspath(path), None
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half a file.

    Whatever stops the write (a full disk, an interrupt) leaves ``path`` as it was and no
    temporary file; an ``OSError`` names ``path`` (:func:`writing`) or the directory not made.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with writing(path):
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
        try:
            os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; outputs follow the umask
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


def _umask() -> int:
    """Return the process umask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def dump(obj: Any, path: str | os.PathLike, header: str = "") -> None:
    """Write a dataclass instance to a TOML file atomically."""
    atomic_write_text(path, dumps(obj, header))
