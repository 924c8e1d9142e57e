"""Comma-separated options (``--faults``, ``--params``), checked item by item before any work.

Every item of a list must be a name the option knows; an empty value, an empty item (``a,,b``,
a trailing comma) or an item given twice is a mistake, not a shorter list: exit 2, one line
naming the option, the item and the rule (docs/design.md, "Conventions"). ``--faults none``
is how a list of no faults is written; ``--params`` has no empty form (its default is ``all``).
"""

from __future__ import annotations

from marsbrake.sim.campaign.faults import FAULT_NAMES, parse_faults
from marsbrake.studies.errors import UsageError
from marsbrake.tomlio import ConfigError

FAULT_WORDS = ("all", "none")
"""The words ``--faults`` takes beside the fault names."""


def option_items(option: str, text: str, empty_hint: str = "") -> tuple[str, ...]:
    """Return the stripped items of a comma-separated option value, each one checked.

    Parameters
    ----------
    option
        The option's name, as the error names it (``--faults``).
    text
        Its value.
    empty_hint
        What to write instead of an empty value, appended to that error.

    Returns
    -------
    tuple of str
        The items, in the order given.

    Raises
    ------
    UsageError
        An empty value, an empty item or an item given twice.
    """
    items = tuple(t.strip() for t in text.split(","))
    if not any(items):
        raise UsageError(f"{option}: must name at least one item, got {text!r}{empty_hint}")
    for i, item in enumerate(items, 1):
        if not item:
            raise UsageError(f"{option}: item {i} of {text!r} is empty (a comma too many)")
        if item in items[: i - 1]:
            raise UsageError(f"{option}: item {i} {item!r} is given twice")
    return items


def faults_option(option: str, text: str | None) -> tuple[str, ...]:
    """Return the fault names of a ``--faults`` value in canonical order (None: no faults).

    Raises
    ------
    UsageError
        Beside :func:`option_items`' rules, an item that is neither a fault nor ``all`` or
        ``none``, named with the known ones.
    """
    if text is None:
        return ()
    items = option_items(option, text, " (no faults: --faults none)")
    known = FAULT_NAMES + FAULT_WORDS
    for item in items:
        if item not in known:
            raise UsageError(f"{option}: unknown fault {item!r} (known: {', '.join(known)})")
    return parse_faults(",".join(items))


def params_option(option: str, text: str) -> str:
    """Return a ``--params`` value with every item checked: a group, ``all`` or a tunable gain.

    Raises
    ------
    UsageError
        Beside :func:`option_items`' rules, an item that names no group or tunable gain.
    """
    from marsbrake.tuning.search_space import select

    items = option_items(option, text, " (every gain: --params all, the default)")
    for item in items:
        try:
            select(item)
        except ConfigError as exc:
            raise UsageError(f"{option}: {exc.rule}") from None
    return ",".join(items)
