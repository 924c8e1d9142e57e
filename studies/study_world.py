"""Study ``world``: what each physical effect of the world costs, for every gain set.

Each gain set in ``results/gains/`` flies the same dispersed holdout cases (the slice of the set
and the code that ``marsbrake verify`` flies) in the paper's vacuum (no effect of
:class:`sim.world.World`), with each effect alone (with those it needs: the wind acts through the
drag, the gusts on the wind) and in the default world, every effect together
(``marsbrake montecarlo --world ...``). Full: 2,000 cases a world; quick: 20. Writes
``tables/world.md|.csv`` (success, lower bound, tails, fuel, least separation height per world),
``figures/world.png`` and ``data/world.json``.
"""

from __future__ import annotations

from pathlib import Path

from marsbrake.sim.code_digest import code_digest
from marsbrake.sim.world import EFFECTS, VACUUM, World
from marsbrake.studies.study_campaigns import STAT_HEADERS, holdout_cells
from marsbrake.studies.study_kit import StudyOutputs

NAME = "world"
N_FULL, N_QUICK = 2000, 20
WORLDS = (VACUUM, *(World.alone(name) for name in EFFECTS), World())
"""The worlds flown: the paper's vacuum, each effect alone (with those it needs: the wind with
the aerodynamics, the gusts with both) and the default world, every effect at once."""


def run(out_dir: Path, quick: bool, workers: int) -> int:
    """Fly every world for every set; write the table, the figure, the JSON."""
    from marsbrake.studies.study_plots import faults_figure

    out = StudyOutputs(out_dir, NAME)
    n = N_QUICK if quick else N_FULL
    rows, rates, data = holdout_cells(out, n, workers, {w.label: {"world": w} for w in WORLDS})
    out.table(NAME, ["gain set", "world", *STAT_HEADERS], rows,
              title=f"The world's effects, {n} dispersed holdout cases a world",
              notes=[f"`marsbrake study world{' --quick' if quick else ''}`; every world of a "
                     "set flies the same dispersed cases, clean (no fault), on the holdout slice "
                     "of the set and the code ("
                     + ", ".join(f"{k} {v}" for k, v in data["slices"].items())
                     + f"; code {code_digest()}). `vacuum`: no effect (the paper's model); "
                     "`all`: every effect, the default world; `aerodynamics`: the lander's drag; "
                     "`wind`: the log-law mean wind on it; `gusts`: Dryden gusts on that wind; "
                     "`latency`: the computer's "
                     "delays, one cycle from the sensors and one to the actuators (the sensor "
                     "file's `[latency]`); `sensor_geometry`: the IMU's lever arm and "
                     "misalignment and the DVDM's antennas where the sensor file mounts them; "
                     "docs/design.md, \"The world\"."])
    out.figure(NAME, faults_figure(rates, n, f"the world's effects: {n} holdout cases a "
                                             "world"))
    out.data(NAME, data)
    return out.finish()
