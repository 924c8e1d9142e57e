"""Plant steps per second, 1 case and 10,000 cases, compiled twin and CasADi.

Free flight (riser detached, feet above the ground: the load terms cost one check per step), then
the twin with the riser attached (under the parachute) and with four feet on the ground.

Run: .venv/bin/python benchmarks/plant.py   (prints medians of several repeats)
"""

import statistics
import time

import numpy as np

from marsbrake.dynamics import Plant, initial_state, layout, load_vehicle


def steps_per_s(plant, n, steps, repeats=5, dt=0.005, case="free"):
    v = plant.vehicle
    x = np.tile(initial_state(v, thrust_N=8000.0, w_B_rad_s=(0.1, 0.05, -0.02)), (n, 1))
    u = np.zeros((n, layout.NU))
    u[:, layout.TCD_CMD] = 0.5
    u[:, layout.ENGINE_ON] = 1.0
    u[:, layout.LTE] = 0.5
    p = layout.nominal_parameters(n)
    if case == "riser":  # hanging on the canopy, descending at 40 m/s
        u[:, layout.ENGINE_ON] = 0.0
        u[:, layout.RISER_ATTACHED] = 1.0
        p[:, layout.PARACHUTE_DRAG_KG_PER_M] = 1550 * v.mars.gravity_m_s2 / 40.0**2
    elif case == "contact":  # standing on four feet, engine off
        x = np.tile(initial_state(v, r_L_m=(0, 0, 1.18), v_L_m_s=(0, 0, 0)), (n, 1))
        u[:] = 0.0
        p = layout.with_ground(p)
    plant.step(x, u, p, dt)  # compile / warm
    rates = []
    for _ in range(repeats):
        xs = x
        t0 = time.perf_counter()
        for _ in range(steps):
            xs = plant.step(xs, u, p, dt)
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def main():
    v = load_vehicle()
    rows = []
    plan = (("numba", [(1, 20000), (10000, 20)]), ("casadi", [(1, 2000), (10000, 2)]))
    for backend, cases in plan:
        plant = Plant(v, backend)
        for n, steps in cases:
            r = steps_per_s(plant, n, steps, repeats=5 if n == 1 else 3)
            rows.append((backend, n, r, r * n))
    print(f"{'backend':8} {'cases':>7} {'steps/s':>12} {'case-steps/s':>14}")
    for b, n, r, cs in rows:
        print(f"{b:8} {n:7d} {r:12.1f} {cs:14.3e}")
    nb = {n: cs for b, n, _, cs in rows if b == "numba"}
    ca = {n: cs for b, n, _, cs in rows if b == "casadi"}
    for n in (1, 10000):
        print(f"twin / casadi speed-up at n={n}: {nb[n] / ca[n]:.1f}x")
    landing = 40.0 / 0.005
    print(f"a 40 s landing at 5 ms is {landing:.0f} plant steps: {landing / rows[0][2]:.3f} s "
          "of plant time (numba, n=1)")
    plant = Plant(v, "numba")
    for case in ("riser", "contact"):
        for n, steps in ((1, 20000), (10000, 20)):
            r = steps_per_s(plant, n, steps, repeats=5 if n == 1 else 3, case=case)
            print(f"numba, {case:7}: n={n:5d} {r:12.1f} steps/s {r * n:14.3e} case-steps/s")


if __name__ == "__main__":
    main()
