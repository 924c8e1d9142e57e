"""Cases and seeds: one ``SeedSequence(seed)`` per campaign, one child per case id.

Case ``i`` uses ``SeedSequence(seed, spawn_key=(i,))`` (what ``SeedSequence(seed).spawn(n)[i]``
gives), so a case's result depends on neither the chunking, the number of workers, nor the back
end, and a case re-flies alone (``marsbrake simulate --replay``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def case_seed(seed: int, case_id: int) -> np.random.SeedSequence:
    """Seed sequence of one case: the ``case_id``-th child of ``SeedSequence(seed)``."""
    return np.random.SeedSequence(seed, spawn_key=(case_id,))


@dataclass(frozen=True)
class CaseGenerators:
    """Independent generators of one case, so that enabling faults changes no dispersion."""

    dispersions: np.random.Generator
    faults: np.random.Generator
    noise: np.random.Generator


def case_generators(seed: int, case_id: int) -> CaseGenerators:
    """Return the dispersion, fault and sensor-noise generators of a case."""
    d, f, n = case_seed(seed, case_id).spawn(3)
    return CaseGenerators(np.random.default_rng(d), np.random.default_rng(f),
                          np.random.default_rng(n))
