"""Re-simulation: replay an optimal control profile open-loop through the numeric models.

3-DoF: the thrust profile (held over each interval) integrated through the point-mass model
:func:`dynamics.point_mass_3dof` (evaluated numerically) with ``scipy.integrate.solve_ivp``
(RK45, tight tolerances), an integrator independent of the optimiser's RK4. 6-DoF: the actuator
commands replayed through :class:`dynamics.Plant` (``Plant.step``, the numba twin with the drive
clips) with finer RK4 steps than the optimiser's. Dymos' ``simulate=True`` check.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from marsbrake.dynamics import Plant, layout, point_mass_3dof
from scipy.integrate import solve_ivp

from .ipopt_3dof import ReferenceSolution
from .ipopt_6dof import full_input
from .problem import DescentProblem


@dataclass(frozen=True)
class ResimulationReport:
    """Touchdown state of the replay against the optimiser's."""

    r_final_m: np.ndarray
    v_final_m_s: np.ndarray
    mass_final_kg: float
    position_error_m: float
    velocity_error_m_s: float
    states: np.ndarray
    """(N+1, nx) replayed states at the optimiser's nodes."""


def resimulate(problem: DescentProblem, ref: ReferenceSolution, refine: int = 4
               ) -> ResimulationReport:
    """Replay ``ref`` open-loop; ``refine`` plant steps per optimiser RK4 step (6-DoF)."""
    if not ref.ok:
        raise ValueError(f"cannot re-simulate a failed solve (status {ref.status})")
    dt = ref.tf_s / ref.nodes
    if ref.model == "3dof":
        veh = problem.vehicle
        shim = SimpleNamespace(mars=SimpleNamespace(gravity_m_s2=veh.gravity_m_s2),
                               exhaust_velocity_m_s=veh.exhaust_velocity_m_s)
        f = point_mass_3dof(shim)
        x = ref.states[0].copy()
        out = [x]
        for k in range(ref.nodes):
            u = ref.controls[k]
            sol = solve_ivp(lambda _t, y, u=u: np.asarray(f(y, u)).ravel(), (0.0, dt), x,
                            rtol=1e-10, atol=1e-8)
            x = sol.y[:, -1]
            out.append(x)
        states = np.array(out)
        rs, vs, ms = slice(0, 3), slice(3, 6), 6
    else:
        plant = Plant(problem.vehicle.params)
        sub = int(ref.extra.get("substeps", 1)) * refine
        x = ref.states[0].copy()
        out = [x]
        for u in full_input(ref.controls):
            x = plant.step(x, u, layout.NOMINAL_P, dt, sub)[0]
            out.append(x)
        states = np.array(out)
        rs, vs, ms = layout.R_L, layout.V_L, layout.MASS
    xf, xo = states[-1], ref.states[-1]
    return ResimulationReport(
        xf[rs].copy(), xf[vs].copy(), float(xf[ms]),
        float(np.linalg.norm(xf[rs] - xo[rs])), float(np.linalg.norm(xf[vs] - xo[vs])), states,
    )
