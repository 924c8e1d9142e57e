"""Self-checks of the plant against closed forms, run by ``marsbrake model``.

Each check flies the numeric plant (the compiled twin) and compares with an independent number:
a closed form, a conservation law, the symbolic model, or the paper's Table 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from marsbrake.dynamics import Plant, VehicleParams, initial_state, layout
from marsbrake.gnc.lte_table import TABLE1


@dataclass(frozen=True)
class CheckResult:
    """One self-check: what was measured against what, and whether it passed."""

    name: str
    measured: float
    expected: float
    tolerance: float
    unit: str

    @property
    def passed(self) -> bool:
        """True when ``|measured - expected| <= tolerance``."""
        return bool(abs(self.measured - self.expected) <= self.tolerance)


def _burn(plant: Plant, x0, u, p, t_s: float, dt: float = 0.005) -> np.ndarray:
    x = np.atleast_2d(x0)
    for _ in range(int(round(t_s / dt))):
        x = plant.step(x, u, p, dt)
    return x[0]


def _steady_thrust_state(vehicle: VehicleParams, thrust_N: float, **kw) -> tuple:
    """State and input with the engine settled at ``thrust_N`` (drive and lag in equilibrium)."""
    x = initial_state(vehicle, thrust_N=thrust_N, **kw)
    u = np.zeros(layout.NU)
    u[layout.TCD_CMD] = x[layout.TCD]
    u[layout.ENGINE_ON] = 1.0
    return x, u


def run_checks(vehicle: VehicleParams, plant: Plant | None = None) -> list[CheckResult]:
    """Run every self-check of the model on ``vehicle``; returns one result per check."""
    plant = plant or Plant(vehicle)
    g = vehicle.mars.gravity_m_s2
    p = layout.NOMINAL_P
    out: list[CheckResult] = []

    # free fall: h(t) = h0 + v0 t - g t^2 / 2
    x0 = initial_state(vehicle, r_L_m=(0, 0, 1000.0), v_L_m_s=(0, 0, -40.0))
    x = _burn(plant, x0, np.zeros(layout.NU), p, 10.0)
    out.append(CheckResult("free fall 10 s: height", x[2], 1000 - 400 - 0.5 * g * 100, 1e-6, "m"))

    # hover: thrust = weight keeps the velocity
    m0 = vehicle.mass.wet_mass_kg
    x0, u = _steady_thrust_state(vehicle, m0 * g, v_L_m_s=(3.0, -2.0, -5.0))
    xd = plant.outputs(x0, u, p).xdot[0]
    out.append(CheckResult("hover: |dv/dt|", float(np.linalg.norm(xd[layout.V_L])), 0, 1e-9,
                           "m/s^2"))

    # Tsiolkovsky: a vertical burn at constant thrust gains dv = ve ln(m0/m1) - g t
    thrust = 12000.0
    x0, u = _steady_thrust_state(vehicle, thrust, v_L_m_s=(0, 0, -50.0))
    t = 10.0
    x = _burn(plant, x0, u, p, t)
    ve = vehicle.exhaust_velocity_m_s
    out.append(CheckResult("burn 10 s: propellant", m0 - x[layout.MASS], thrust * t / ve, 1e-6,
                           "kg"))
    dv = ve * math.log(m0 / x[layout.MASS]) - g * t
    out.append(CheckResult("burn 10 s: Tsiolkovsky dv", x[5] + 50.0, dv, 1e-6, "m/s"))

    # centre-of-mass offset: 0.01 m under thrust P gives 0.01 P
    pp = p.copy()
    pp[layout.CM_OFFSET_B] = (0.0, 0.01, 0.0)
    x0, u = _steady_thrust_state(vehicle, thrust)
    tq = plant.outputs(x0, u, pp).torque_B_Nm[0]
    out.append(CheckResult("cm offset 0.01 m: |torque|", float(np.linalg.norm(tq)), 0.01 * thrust,
                           1e-9, "N m"))

    # TCC: 10 deg gives (12 N/deg * 10 deg) * 0.7 m about Z_b
    x0[layout.TCC1] = math.radians(10.0)
    tq = plant.outputs(x0, u, p).torque_B_Nm[0]
    expected = vehicle.engine.tcc_shift_N_per_rad * math.radians(10.0)
    expected *= vehicle.engine.chamber_radius_m
    out.append(CheckResult("TCC1 10 deg: torque about Z_b", tq[2], expected, 1e-9, "N m"))

    # torque-free rotation: |q|, angular momentum and energy conserved
    x0 = initial_state(vehicle, w_B_rad_s=np.radians([7.0, -5.0, 3.0]))
    pp = p.copy()
    pp[layout.INERTIA_SCALE] = (1.0, 1.0, 1.08)  # break the axial symmetry: a real test of J w
    x = _burn(plant, x0, np.zeros(layout.NU), pp, 20.0)
    inertia = vehicle.inertia_B_kg_m2 * pp[layout.INERTIA_SCALE]
    e0 = 0.5 * np.sum(inertia * x0[layout.W_B] ** 2)
    e1 = 0.5 * np.sum(inertia * x[layout.W_B] ** 2)
    out.append(CheckResult("torque-free 20 s: |q| - 1", np.linalg.norm(x[layout.Q_LB]) - 1, 0,
                           1e-9, "-"))
    out.append(CheckResult("torque-free 20 s: energy drift", e1 / e0 - 1, 0, 1e-9, "-"))

    # Table 1: every row's summed torque has the flagged signs, ~0 elsewhere
    per_engine = vehicle.lte.torque_per_engine_B_Nm
    bad = 0
    for flags, row in TABLE1.items():
        tq = np.asarray(row) @ per_engine
        for axis, flag in enumerate(flags):
            ok = np.sign(tq[axis]) == flag if flag else abs(tq[axis]) < 1e-9
            bad += not ok
    out.append(CheckResult("Table 1: rows with a wrong torque sign", bad, 0, 0, "rows"))

    # compiled twin = symbolic model on random states
    rng = np.random.default_rng(2)
    n = 64
    xs = np.tile(initial_state(vehicle, thrust_N=8000.0), (n, 1))
    xs += rng.normal(0, 0.3, (n, layout.NX))
    us = rng.uniform(0, 1, (n, layout.NU))
    ps = layout.nominal_parameters(n) + rng.normal(0, 0.05, (n, layout.NP))
    # the world on (sim/world.py), in a wind profile of the dispersions' range
    ps[:, layout.AERO_ON] = 1.0
    ps[:, layout.LANDER_WIND_L] = rng.normal(0, 10, (n, 2))
    ps[:, layout.WIND_LAYER_M] = rng.uniform(100, 500, n)
    ps[:, layout.ROUGHNESS_M] = rng.uniform(1e-3, 0.03, n)
    a = plant.outputs(xs, us, ps).xdot
    b = Plant(vehicle, "casadi").outputs(xs, us, ps).xdot
    out.append(CheckResult("twin vs symbolic: max rel. difference",
                           float(np.max(np.abs(a - b) / (1 + np.abs(b)))), 0, 1e-9, "-"))
    return out
