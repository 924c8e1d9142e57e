"""The world a landing flies in: one switch per physical effect of the plant.

docs/design.md, "The world": each effect is a term of the one model (the CasADi equations and
their numba twin), switched per scenario by its ``[world]`` table, so that a study can show what
each one costs by flying with it and without it::

    [world]
    aerodynamics = true   # the lander's own drag after separation (dynamics/plant_aero.py)
    wind = true           # the mean wind with its surface-layer shear, on that drag
    gusts = true          # continuous gusts on that wind (Dryden, low altitude)
    latency = true        # the computer's delays, sensors to software to actuators
    sensor_geometry = true  # the IMU's lever arm and misalignment, the DVDM's antennas
    mass_properties = true  # the centre of mass and inertia follow the propellant left
    terrain = true        # rough ground: swells and rocks that the beams and the feet meet

All are on by default: the default world is the one a campaign an EDL team would sign off flies
in, and every committed result is flown in it; a table or a call names the effects it switches
off (``World(gusts=False)``), :meth:`World.only` the effects it keeps (``World.only()`` is the
paper's vacuum after separation, :data:`VACUUM`). The switches become plant parameters here
(:func:`world_parameters`); the values the effects use --
the vehicle file's ``[aerodynamics]`` and ``[mars]`` tables, the case's density factors and wind
profile, its rock abundance and swells -- come from the vehicle file and the dispersions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marsbrake.dynamics import layout
from marsbrake.tomlio import ConfigError

EFFECTS = ("aerodynamics", "wind", "gusts", "latency", "sensor_geometry", "mass_properties",
           "terrain")
"""The switches of :class:`World`, in the order of its fields."""

NEEDS = {"wind": ("aerodynamics",), "gusts": ("aerodynamics", "wind")}
"""The effects each effect needs on: the wind acts through the lander's drag, the gusts' intensity
is the mean wind's."""
NEEDS_WHY = {"wind": "acts through the lander's aerodynamics",
             "gusts": "their intensity is the mean wind's"}


@dataclass(frozen=True)
class World:
    """Which physical effects of the plant a landing flies with (all on: the default world)."""

    aerodynamics: bool = True
    """The lander's own drag after separation (under the parachute too: it is the lander's, not
    the canopy's), in the exponential atmosphere of the vehicle file."""
    wind: bool = True
    """The mean wind on the lander's aerodynamics: the canopy's wind (the scenario's drift) at and
    above the top of the surface layer, logarithmic shear below it (the case's layer height and
    roughness). Needs ``aerodynamics``: the wind acts on the lander through its drag alone."""
    gusts: bool = True
    """Continuous gusts on the mean wind, from separation to rest and under the parachute too
    (:mod:`dynamics.gusts`: the Dryden model's low-altitude intensities and scale lengths for the
    case's wind at 20 ft). Needs ``wind``: their intensity is the mean wind's."""
    latency: bool = True
    """The onboard computer's delays (the sensor file's ``[latency]``, whole cycles): its data
    arrive that many cycles after they were measured, its commands act that many after they were
    computed (``sim.flight_kernel``)."""
    sensor_geometry: bool = True
    """The sensors where the sensor file mounts them: the IMU's lever arm from the centre of
    mass and its axes' misalignment, each DVDM beam from its antenna (``sim.flight_kernel``); the
    software is not told."""
    mass_properties: bool = True
    """The centre of mass and the inertia as functions of the propellant left in the vehicle
    file's ``[tanks]`` (:mod:`dynamics.mass_properties`), in the plant and for the sensors'
    arms; the software is not told (the paper's control laws use no inertia)."""
    terrain: bool = True
    """Rough ground (:mod:`dynamics.rough_terrain`): the case's plane with seeded swells and a
    field of rocks of Golombek & Rapp's (1997) size-frequency model, both drawn per case. Each
    DVDM beam ranges to its first hit on them, each foot meets the tangent plane of the ground
    under it and each touch sensor reads its height above it (``sim.flight_kernel``); the
    software still takes the ground for a plane."""

    def __post_init__(self) -> None:
        for name in EFFECTS:
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"world.{name}", "must be true or false")
        for name, needs in NEEDS.items():
            for need in needs:
                if getattr(self, name) and not getattr(self, need):
                    raise ConfigError(f"world.{name}", f"{NEEDS_WHY[name]}: needs world.{need} "
                                      f"= true (or set world.{name} = false)")

    @classmethod
    def only(cls, *names: str) -> "World":
        """Return the world with the effects ``names`` on and every other off."""
        return cls(**{name: name in names for name in EFFECTS})

    @classmethod
    def alone(cls, name: str) -> "World":
        """Return the world with the effect ``name`` on, with those it needs, and no other."""
        return cls.only(*NEEDS.get(name, ()), name)

    @property
    def label(self) -> str:
        """Short name of the effects on (``vacuum`` when none, ``all`` when all), for tables."""
        on = [name for name in EFFECTS if getattr(self, name)]
        return "all" if len(on) == len(EFFECTS) else "+".join(on) or "vacuum"


VACUUM = World.only()
"""The paper's model: no effect of :class:`World` (the vacuum after separation, a computer that
acts in the cycle it reads, the sensors at the centre of mass)."""


def parse_world(text: str, key: str = "--world") -> World:
    """Return the world a ``--world`` value names.

    ``all`` (every effect, the default world), ``none`` (:data:`VACUUM`) or a comma-separated
    list of the effects on.

    Raises
    ------
    ConfigError
        An unknown effect, or an effect without the one it needs, naming ``key``.
    """
    if text.strip() in ("", "all"):
        return World()
    if text.strip() == "none":
        return VACUUM
    names = [name.strip() for name in text.split(",") if name.strip()]
    for name in names:
        if name not in EFFECTS:
            raise ConfigError(key, f"unknown effect {name!r} (allowed: all, none or "
                              f"{', '.join(EFFECTS)})")
    try:
        return World.only(*names)
    except ConfigError as exc:
        raise ConfigError(key, exc.rule) from None


def world_parameters(p: np.ndarray, world: World, wind_L_m_s,
                     dry_mass_factor: float = 1.0) -> np.ndarray:
    """Set the world's switches in the plant parameters ``p`` (..., NP), in place; returns ``p``.

    Parameters
    ----------
    p
        Plant parameters; their density factors and wind profile (layer top, roughness) are the
        case's and are kept.
    world
        The switches.
    wind_L_m_s
        [m/s] (x, y) the wind at and above the top of the surface layer: the canopy's wind.
    dry_mass_factor
        [-] the flight's dry mass (its separation mass less the vehicle's propellant) over the
        vehicle file's: what ``p[MASS_PROPERTIES_ON]`` holds when the mass properties change.
    """
    p[..., layout.AERO_ON] = 1.0 if world.aerodynamics else 0.0
    p[..., layout.LANDER_WIND_L] = tuple(wind_L_m_s[:2]) if world.wind else (0.0, 0.0)
    p[..., layout.MASS_PROPERTIES_ON] = dry_mass_factor if world.mass_properties else 0.0
    return p
