"""Wall time of one closed-loop 6-DoF landing, recorded as ``marsbrake simulate`` flies it.

Goal: <= 0.25 s.

Run: .venv/bin/python benchmarks/landing.py   (median of several landings)
"""

import statistics
import time

from marsbrake.dynamics import Plant, load_vehicle
from marsbrake.sim.flight import fly
from marsbrake.sim.scenario import load_scenario


def main():
    plant = Plant(load_vehicle())
    for name in ("paper-worst", "nominal"):
        sc = load_scenario(name)
        fly(sc, plant=plant)  # compile / warm caches
        walls, flight = [], 0.0
        for _ in range(5):
            t0 = time.perf_counter()
            r = fly(sc, plant=plant)
            walls.append(time.perf_counter() - t0)
            flight = r.report.flight_time_s - min(r.report.mode_times_s.values())
        med = statistics.median(walls)
        print(f"{name:12} simulated {flight:5.1f} s (from start, 10 ms cycle): median wall "
              f"{med:.3f} s, {flight / med:.0f}x real time, {len(r.telemetry)} cycles")


if __name__ == "__main__":
    main()
