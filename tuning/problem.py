"""Powered-descent problems: a generic vehicle, a scenario, and their TOML files.

Declare, then discretise: :func:`load_problem` returns a :class:`DescentProblem` (vehicle +
scenario, SI inside); the solvers (:mod:`tuning.convex`, :mod:`tuning.ipopt_3dof`,
:mod:`tuning.ipopt_6dof`) take it with the transcription (``nodes``) as a separate argument.
The scenario is the one schema of :mod:`sim.scenario` (``simulate`` reads the same files); a
scenario that starts under the parachute is solved from the separation state the flight loop
reaches (:mod:`tuning.separation`). Keys and units: ``docs/optimal.md``.

Frames: the landing frame L of :mod:`dynamics` (X_l, Y_l horizontal, Z_l up), vectors as
``(x, y, up)``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from marsbrake import tomlio
from marsbrake.dynamics import G0_M_S2, VehicleParams, load_vehicle
from marsbrake.sim.scenario import (
    V_CPC_M_S,
    Scenario,
    load_scenario,
    scenario_path,
)
from marsbrake.tomlio import ConfigError, nonnegative, positive, unit_interval

V_CPC_DEFAULT_M_S = V_CPC_M_S
"""[m/s] default touchdown vertical speed (down): V_cpc of the paper's gain set (sec. 3.2.3)."""



# ------------------------------------------------------------------------------------- vehicle
@dataclass(frozen=True)
class TotalThrust:
    """Thrust bounds given as the total of the engine along the thrust axis."""

    thrust_min_N: float = nonnegative()
    thrust_max_N: float = positive()


@dataclass(frozen=True)
class EngineCluster:
    """Engine cluster: ``count`` engines of ``thrust_N``, throttled and canted.

    Throttle within [throttle_min, throttle_max], cant ``cant_rad`` from the thrust axis
    (Açıkmeşe & Ploen 2007: 6 x 3100 N, 0.3-0.8, 27°).
    """

    count: int = positive()
    thrust_N: float = positive()
    throttle_min: float = unit_interval()
    throttle_max: float = unit_interval()
    cant_rad: float = nonnegative(0.0)


@dataclass(frozen=True)
class VehicleFile:
    """A generic powered-descent vehicle file (one of ``[thrust]`` or ``[engines]``)."""

    name: str
    wet_mass_kg: float = positive()
    dry_mass_kg: float = positive()
    isp_s: float = positive()
    gravity_m_s2: float = positive()
    thrust: TotalThrust | None = None
    engines: EngineCluster | None = None


@dataclass(frozen=True)
class DescentVehicle:
    """What the optimisers need of a vehicle, SI.

    ``thrust_*_N`` is the net thrust along the thrust axis and ``exhaust_velocity_m_s`` the
    effective exhaust velocity with respect to that net thrust (``Isp g0 cos(cant)``), so that
    ``dm/dt = -|T| / exhaust_velocity_m_s``. ``thrust_min_N`` may be zero (an engine that
    throttles to zero: free-fall arcs are then allowed).
    """

    name: str
    wet_mass_kg: float
    dry_mass_kg: float
    thrust_min_N: float
    thrust_max_N: float
    exhaust_velocity_m_s: float
    gravity_m_s2: float
    params: VehicleParams | None = field(default=None, repr=False, compare=False)
    """The marsbrake rigid-body parameters when built from them (needed by the 6-DoF model)."""

    def __post_init__(self) -> None:
        for key in ("wet_mass_kg", "dry_mass_kg", "thrust_min_N", "thrust_max_N",
                    "exhaust_velocity_m_s", "gravity_m_s2"):
            v = getattr(self, key)
            if not math.isfinite(v):
                raise ConfigError(key, "must be finite")
            if v < 0 or (v == 0 and key != "thrust_min_N"):
                rule = ">= 0" if key == "thrust_min_N" else "> 0"
                raise ConfigError(key, f"must be {rule}, got {v}")
        if self.dry_mass_kg >= self.wet_mass_kg:
            raise ConfigError("dry_mass_kg", "must be < wet_mass_kg")
        if self.thrust_min_N > self.thrust_max_N:
            raise ConfigError("thrust_min_N", "must be <= thrust_max_N")

    @classmethod
    def from_params(cls, vehicle: VehicleParams) -> DescentVehicle:
        """Build from the marsbrake rigid-body parameters (braking engine only)."""
        return cls(
            name=vehicle.name,
            wet_mass_kg=vehicle.mass.wet_mass_kg,
            dry_mass_kg=vehicle.mass.dry_mass_kg,
            thrust_min_N=vehicle.engine.thrust_min_N,
            thrust_max_N=vehicle.engine.thrust_max_N,
            exhaust_velocity_m_s=vehicle.exhaust_velocity_m_s,
            gravity_m_s2=vehicle.mars.gravity_m_s2,
            params=vehicle,
        )

    @classmethod
    def from_file(cls, f: VehicleFile) -> DescentVehicle:
        """Build from a generic vehicle file; the thrust from ``[thrust]`` or ``[engines]``."""
        if (f.thrust is None) == (f.engines is None):
            raise ConfigError("thrust", "give exactly one of the tables [thrust] or [engines]")
        ve = f.isp_s * G0_M_S2
        if f.thrust is not None:
            tmin, tmax = f.thrust.thrust_min_N, f.thrust.thrust_max_N
        else:
            e = f.engines
            if e.throttle_min > e.throttle_max:
                raise ConfigError("engines.throttle_min", "must be <= engines.throttle_max")
            if e.throttle_max <= 0:
                raise ConfigError("engines.throttle_max", "must be > 0")
            if e.cant_rad >= math.pi / 2:
                raise ConfigError("engines.cant_deg", "must be < 90")
            c = math.cos(e.cant_rad)
            tmin = e.count * e.thrust_N * e.throttle_min * c
            tmax = e.count * e.thrust_N * e.throttle_max * c
            ve *= c
        return cls(f.name, f.wet_mass_kg, f.dry_mass_kg, tmin, tmax, ve, f.gravity_m_s2)


def load_descent_vehicle(path: str | Path | None) -> DescentVehicle:
    """Load a vehicle file of either kind.

    A marsbrake rigid-body file (``[mass]``, ``[engine]`` tables, e.g.
    ``dynamics/data/reference_lander.toml``) or a generic :class:`VehicleFile`; ``None`` or
    ``"marsbrake"`` gives the reference lander.
    """
    if path is None or str(path) == "marsbrake":
        return DescentVehicle.from_params(load_vehicle())
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(str(path), "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), f"not valid TOML ({exc})") from None
    if "engine" in data and "mass" in data:
        return DescentVehicle.from_params(load_vehicle(path))
    return DescentVehicle.from_file(tomlio.from_dict(VehicleFile, data))


# ------------------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class DescentProblem:
    """A vehicle and a scenario: the continuous fuel-optimal landing problem (no grid yet)."""

    vehicle: DescentVehicle
    scenario: Scenario

    @property
    def m0_kg(self) -> float:
        """[kg] initial mass: the scenario's ``mass_kg``, else the vehicle's wet mass."""
        m = self.scenario.mass_kg
        return self.vehicle.wet_mass_kg if m is None else m

    @property
    def alpha_s_m(self) -> float:
        """[s/m] mass flow per newton, 1 / exhaust velocity."""
        return 1.0 / self.vehicle.exhaust_velocity_m_s

    @property
    def gravity_L(self) -> np.ndarray:
        """[m/s^2] gravity vector (0, 0, -g)."""
        return np.array([0.0, 0.0, -self.vehicle.gravity_m_s2])

    @property
    def vf_bounds_m_s(self) -> tuple[float, float, float]:
        """(horizontal speed max, vertical velocity min, vertical velocity max) at touchdown."""
        s = self.scenario
        v, tol = s.touchdown_vertical_speed_m_s, s.touchdown_vertical_tolerance_m_s
        return s.touchdown_horizontal_speed_max_m_s, -(v + tol), -(v - tol)

    @property
    def vf_nominal_m_s(self) -> tuple[float, float, float]:
        """[m/s] the touchdown velocity aimed at (x, y, up)."""
        return 0.0, 0.0, -self.scenario.touchdown_vertical_speed_m_s

    @property
    def withdrawal_direction(self) -> np.ndarray:
        """Unit horizontal direction along which the withdrawal is measured.

        The given azimuth (from X_l towards Y_l), else that of the initial horizontal velocity.
        """
        s = self.scenario
        if s.withdrawal_azimuth_rad is not None:
            a = s.withdrawal_azimuth_rad
            return np.array([math.cos(a), math.sin(a)])
        vh = np.asarray(s.v0_m_s[:2])
        n = np.linalg.norm(vh)
        return vh / n if n > 0 else np.array([1.0, 0.0])


def load_problem(scenario: str | Path, vehicle: str | Path | None = None, *,
                 separation: bool = True) -> DescentProblem:
    """Load a scenario and its vehicle (``vehicle`` overrides the scenario's ``vehicle`` key).

    A scenario that starts under the parachute (start mode 1 or 6) is posed from the separation
    state the flight loop reaches with the paper gains (:mod:`tuning.separation`); with
    ``separation=False`` it is returned as loaded (``optimal --from`` gives the state).

    Raises
    ------
    tomlio.ConfigError
        Unknown, missing, non-finite or physically impossible value, naming the key.
    """
    path = scenario_path(scenario)
    sc = load_scenario(path)
    if vehicle is None:
        vehicle = sc.vehicle
        if vehicle != "marsbrake":
            vehicle = path.parent / vehicle
    problem = DescentProblem(load_descent_vehicle(vehicle), sc)
    if sc.start_mode == 8 or not separation:
        return problem
    from .separation import separation_problem
    return separation_problem(problem)


def make_problem(scenario: Scenario, vehicle: DescentVehicle | VehicleParams | None = None
                 ) -> DescentProblem:
    """Pair a scenario with a vehicle object (the reference lander when None)."""
    if vehicle is None:
        vehicle = load_vehicle()
    if isinstance(vehicle, VehicleParams):
        vehicle = DescentVehicle.from_params(vehicle)
    return DescentProblem(vehicle, scenario)


def tf_bounds(problem: DescentProblem, v0_m_s=None, m0_kg: float | None = None
              ) -> tuple[float, float]:
    """[s] (shortest, longest) possible final time of a landing: no landing lies outside.

    Shortest: the velocity change ``|vf - v0|`` at the highest possible acceleration
    ``thrust_max / dry mass + g``. Longest: the vertical velocity balance
    ``vz_f - vz_0 = int T_z / m dt - g tf`` with ``int |T| / m dt <= ve ln(m0 / m_dry)``
    (Tsiolkovsky) gives ``tf <= (ve ln(m0 / m_dry) + vz_0 - vz_f) / g``; with a non-zero
    minimum thrust also ``tf <= (m0 - m_dry) ve / thrust_min`` (all propellant burnt at the
    lowest thrust).
    """
    veh = problem.vehicle
    v0 = np.asarray(problem.scenario.v0_m_s if v0_m_s is None else v0_m_s, dtype=float)
    m0 = problem.m0_kg if m0_kg is None else m0_kg
    vf = np.asarray(problem.vf_nominal_m_s)
    vz_f_min = problem.vf_bounds_m_s[1]
    dv = float(np.linalg.norm(vf - v0))
    a_max = veh.thrust_max_N / veh.dry_mass_kg + veh.gravity_m_s2
    dv_max = veh.exhaust_velocity_m_s * math.log(m0 / veh.dry_mass_kg)
    t_hi = (dv_max + v0[2] - vz_f_min) / veh.gravity_m_s2
    if veh.thrust_min_N > 0:
        t_hi = min(t_hi, (m0 - veh.dry_mass_kg) * veh.exhaust_velocity_m_s / veh.thrust_min_N)
    t_lo = dv / a_max
    return max(t_lo, 1e-3 * t_hi), max(t_hi, 2 * t_lo)


def characteristic_scales(problem: DescentProblem) -> dict[str, float]:
    """Scales of the problem from its physics, for the NLP variables.

    ``length_m`` the initial distance to the target (at least the height), ``speed_m_s`` the
    larger of the initial speed and the free-fall speed ``sqrt(2 g h0)``, ``time_s`` the
    free-fall time ``sqrt(2 h0 / g)`` (or the distance over the speed when shorter),
    ``thrust_N`` the hover thrust ``m0 g`` within the thrust bounds, ``mass_kg`` the wet mass.
    """
    sc, veh = problem.scenario, problem.vehicle
    r0 = np.asarray(sc.r0_m, dtype=float)
    dxy = r0[:2] - np.asarray(sc.target_xy_m) if sc.pinpoint else np.zeros(2)
    length = max(float(math.hypot(*dxy)), r0[2])
    g = veh.gravity_m_s2
    speed = max(float(np.linalg.norm(sc.v0_m_s)), math.sqrt(2 * g * r0[2]))
    t_ff = math.sqrt(2 * r0[2] / g)
    time_s = min(t_ff, 2 * length / speed) if speed > 0 else t_ff
    thrust = min(max(problem.m0_kg * g, veh.thrust_min_N), veh.thrust_max_N)
    return {"length_m": length, "speed_m_s": speed, "time_s": max(time_s, 1e-6),
            "thrust_N": thrust, "mass_kg": problem.m0_kg}
