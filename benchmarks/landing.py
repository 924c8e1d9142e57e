"""Wall time of one closed-loop 6-DoF landing, recorded as ``marsbrake simulate`` flies it.

Goal: <= 0.25 s. Then the same ``paper-worst`` landing not recorded, as a campaign case flies it
(its inputs loaded once): the least and the median of 150.

Run: .venv/bin/python benchmarks/landing.py   (median of several landings)
"""

import statistics
import time

from marsbrake.dynamics import Plant, load_vehicle
from marsbrake.dynamics.sensors import load_sensors
from marsbrake.gnc.gains import load_gains
from marsbrake.gnc.navigation import NavigationConfig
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
    sc, inputs = load_scenario("paper-worst"), (load_gains(), plant.vehicle, load_sensors(),
                                                NavigationConfig.default())
    fly(sc, *inputs, plant=plant, record=False)
    walls = []
    for _ in range(150):
        t0 = time.perf_counter()
        fly(sc, *inputs, plant=plant, record=False)
        walls.append(time.perf_counter() - t0)
    print(f"paper-worst  not recorded (a campaign case's path): least of 150 "
          f"{min(walls) * 1e3:.2f} ms, median {statistics.median(walls) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
