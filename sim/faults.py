"""The flight loop's name for :mod:`marsbrake.sim.campaign.faults` (fault draws of one landing).

``sim/closed_loop.py`` and ``sim/fast_loop.py`` import :class:`FaultDraw` from here; the module
itself lives in the campaign subpackage. Importing it loads nothing else of the campaign.
"""

from marsbrake.sim.campaign.faults import FAULT_NAMES, FAULTS, FaultDraw, draw_faults, parse_faults

__all__ = ["FAULTS", "FAULT_NAMES", "FaultDraw", "draw_faults", "parse_faults"]
