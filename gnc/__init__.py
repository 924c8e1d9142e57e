"""The onboard software (no CasADi): navigation, guidance, control, telemetry.

Written once as numba-compilable Python over float arrays (:mod:`gnc.jit`); it imports neither
``dynamics`` nor ``sim`` nor CasADi: it is the flight software and must stay portable
(docs/design.md; enforced by ``tests/test_import_direction.py``).
"""
