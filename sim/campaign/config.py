"""A campaign's configuration and its identity by content.

:class:`CampaignConfig` holds the *objects* a campaign flies -- the gain set, the vehicle, the
sensor models, the navigation settings and the dispersions -- never their paths. Its identity,
:func:`config_hash`, is the
SHA-256 of their canonical text (:func:`marsbrake.tomlio.canonical`: TOML, field names, SI,
exact floats) together with n, the seed stream and seed, faults, case model, limits and the
digest of the code that flies the cases (:func:`sim.code_digest.code_digest`). The same content
read from two paths is the same campaign; a file rewritten in place is another one, and so is
the same file flown by other code (docs/design.md, "Evidence"). The run directory stores that
text (``summary.json``), so a resume or a replay flies exactly what the campaign flew, whatever
happened to the files since, or refuses when the code moved.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from marsbrake import tomlio
from marsbrake.dynamics import VehicleParams, load_vehicle
from marsbrake.dynamics.rough_terrain import check_rocks_fit, check_terrain_draws
from marsbrake.dynamics.sensors import (
    ENVELOPE_M,
    LATENCY_MAX_CYCLES,
    SensorParams,
    load_sensors,
)
from marsbrake.gnc.gains import GainSet, load_gains
from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.tomlio import ConfigError

from ..code_digest import code_digest
from ..outcome import TouchdownLimits
from ..world import World
from .dispersions import (
    RANGES,
    Dispersion,
    Dispersions,
    dispersions_from_text,
    load_dispersions,
)
from .faults import parse_faults
from .seeds import SEARCH, SEED_MAX, STREAMS, CaseGenerators, case_generators

N_MAX = 1_000_000
"""Largest campaign: its outcomes are held in memory (about 1.5 kB a case); run more cases as
several campaigns with different seeds."""
CASE_MODELS = ("closed-loop", "selftest")
"""``closed-loop``: :func:`.case.fly_case` (the paper's loop); ``selftest``:
:func:`.selftest.selftest_case` (the planar self-test model)."""


@dataclass(frozen=True)
class CampaignConfig:
    """Everything that decides a campaign's results, as objects (defaults: the shipped files).

    Attributes
    ----------
    n, seed
        Number of cases (1 .. :data:`N_MAX`) and campaign seed (0 .. 2**63 - 1): the search
        seed, or the holdout slice.
    stream
        ``"search"`` (design, tuning) or ``"holdout"`` (evidence): :mod:`.seeds`.
    faults
        Fault names (:func:`.faults.parse_faults` order).
    gains, vehicle, sensors, navigation, dispersions
        What the cases fly (``navigation``: the onboard filter and its settings).
    case_model
        One of :data:`CASE_MODELS`: a label of the case function, part of the identity (the
        function itself is passed to :func:`.run.run_campaign` as an object).
    chunk_size
        Cases per task; does not change the results and is not part of the identity.
    limits
        The touchdown limits the cases are judged against.
    world
        The physical effects the cases fly with (:class:`sim.world.World`; default every effect).
    """

    n: int
    seed: int
    faults: tuple[str, ...] = ()
    gains: GainSet = field(default_factory=load_gains)
    vehicle: VehicleParams = field(default_factory=load_vehicle)
    sensors: SensorParams = field(default_factory=load_sensors)
    navigation: NavigationConfig = field(default_factory=NavigationConfig.default)
    dispersions: Dispersions = field(default_factory=load_dispersions)
    case_model: str = "closed-loop"
    chunk_size: int = 16
    limits: TouchdownLimits = field(default_factory=TouchdownLimits)
    stream: str = SEARCH
    world: World = World()

    def __post_init__(self) -> None:
        for name, lo, hi in (("n", 1, N_MAX), ("seed", 0, SEED_MAX), ("chunk_size", 1, N_MAX)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(name, f"must be an integer, got {value!r}")
            if not lo <= value <= hi:
                raise ConfigError(name, f"must be within [{lo}, {hi}], got {value}")
        for name, cls in (("gains", GainSet), ("vehicle", VehicleParams),
                          ("sensors", SensorParams), ("navigation", NavigationConfig),
                          ("dispersions", Dispersions),
                          ("limits", TouchdownLimits), ("world", World)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(name, f"must be a {cls.__name__} object, got "
                                  f"{type(getattr(self, name)).__name__}")
        if self.stream not in STREAMS:
            raise ConfigError("stream", f"must be one of {', '.join(STREAMS)}, got "
                              f"{self.stream!r}")
        if self.case_model not in CASE_MODELS:
            raise ConfigError("case_model", f"must be one of {', '.join(CASE_MODELS)}, got "
                              f"{self.case_model!r}")
        object.__setattr__(self, "faults", parse_faults(",".join(self.faults)))
        check_dispersed_sensors(self.dispersions, self.sensors)
        self._check_terrain()

    def _check_terrain(self) -> None:
        """Refuse, before any flight, a dispersed terrain whose extremes break a rule.

        The largest smallest rock below the smallest largest one, the swells' slope capped
        (:func:`dynamics.rough_terrain.check_terrain_draws`), and, when the world flies the
        terrain, every rock under the lander's footprint.
        """
        d = {e.name: e for e in self.dispersions.entries}
        d_min, d_max = d["terrain_rock_diameter_min_m"], d["terrain_rock_diameter_max_m"]
        amp = d["terrain_undulation_amplitude_m"]
        check_terrain_draws(_support(d_min)[1], _support(d_max)[0], _support(amp)[1],
                            _support(d["terrain_undulation_wavelength_m"])[0],
                            (_high_key(d_min), _high_key(amp)))
        if self.world.terrain:
            check_rocks_fit(_support(d_max)[1], self.vehicle.legs.foot_positions_B_m,
                            _high_key(d_max))

    @cached_property
    def texts(self) -> dict[str, str]:
        """Canonical text of the gains, vehicle, sensors, navigation and dispersions (hashed)."""
        return {"gains": tomlio.canonical(self.gains), "vehicle": tomlio.canonical(self.vehicle),
                "sensors": tomlio.canonical(self.sensors),
                "navigation": tomlio.canonical(self.navigation),
                "dispersions": self.dispersions.canonical_text()}

    @cached_property
    def hash(self) -> str:
        """SHA-256 of the identity (see :func:`config_hash`)."""
        identity = {k: v for k, v in self.to_dict().items() if k != "chunk_size"}
        identity["code_digest"] = code_digest()
        return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()

    def generators(self, case_id: int) -> CaseGenerators:
        """Return the generators of case ``case_id`` (its seed stream, seed and id)."""
        return case_generators(self.seed, case_id, self.stream)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with the canonical texts (:meth:`from_dict` inverts it exactly)."""
        return {"n": self.n, "seed": self.seed, "stream": self.stream,
                "faults": list(self.faults), "case_model": self.case_model,
                "chunk_size": self.chunk_size, "limits": dataclasses.asdict(self.limits),
                "world": dataclasses.asdict(self.world),
                **{f"{k}_toml": v for k, v in self.texts.items()}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CampaignConfig:
        """Rebuild a config stored by :meth:`to_dict` (validating every text again).

        Raises
        ------
        ConfigError
            A missing entry or a text that no longer validates.
        """
        try:
            return cls(
                n=data["n"], seed=data["seed"], faults=tuple(data.get("faults", ())),
                gains=tomlio.from_canonical(GainSet, data["gains_toml"], "config.gains_toml"),
                vehicle=tomlio.from_canonical(VehicleParams, data["vehicle_toml"],
                                              "config.vehicle_toml"),
                sensors=tomlio.from_canonical(SensorParams, data["sensors_toml"],
                                              "config.sensors_toml"),
                navigation=tomlio.from_canonical(NavigationConfig, data["navigation_toml"],
                                                 "config.navigation_toml"),
                dispersions=dispersions_from_text(data["dispersions_toml"],
                                                  "config.dispersions_toml"),
                case_model=data.get("case_model", "closed-loop"),
                chunk_size=data.get("chunk_size", 16), stream=data.get("stream", SEARCH),
                limits=tomlio.from_dict(TouchdownLimits, data.get("limits", {}), "limits.",
                                        si=True),
                world=tomlio.from_dict(World, data.get("world", {}), "world.", si=True))
        except KeyError as exc:
            raise ConfigError(f"config.{exc.args[0]}", "missing in the stored campaign") from None
        except TypeError as exc:
            raise ConfigError("config", f"not a stored campaign config ({exc})") from None


def check_dispersed_sensors(dispersions: Dispersions, sensors: SensorParams) -> None:
    """Refuse dispersions whose cases could fly a latency or a mounting the sensors cannot have.

    The sensor file's ``[latency]`` plus the most extra cycles a case draws must stay within
    :data:`LATENCY_MAX_CYCLES` (one second); its IMU and DVDM antennas, moved by the largest
    mounting error any case can draw (the error's plausible range, where a draw is clipped),
    within the lander's envelope (+-:data:`ENVELOPE_M` per axis). Checked before any flight,
    whether or not the world switches them on (a campaign's files are checked whole).

    Raises
    ------
    ConfigError
        Naming the dispersion's key and the rule.
    """
    entries = {d.name: d for d in dispersions.entries}
    for name, base, field_name in (
            ("sensor_latency_extra_cycles", sensors.latency.sensor_cycles, "sensor_cycles"),
            ("actuator_latency_extra_cycles", sensors.latency.actuator_cycles,
             "actuator_cycles")):
        d = entries[name]
        most = _support(d)[1]
        if base + most > LATENCY_MAX_CYCLES:
            raise ConfigError(_high_key(d), f"the sensor file's latency.{field_name} ({base}) "
                              f"+ {most:g} must be <= {LATENCY_MAX_CYCLES} cycles (one second)")
    for name, key, rows in (
            ("imu_position_error_B_m", "imu.position_B_m", (sensors.imu.position_B_m,)),
            ("dvdm_antenna_position_error_B_m", "dvdm.antenna_positions_B_m",
             sensors.dvdm.antenna_positions_B_m)):
        reach = max(abs(v) for v in _support(entries[name]))
        if max(abs(v) for row in rows for v in row) + reach > ENVELOPE_M:
            raise ConfigError(name, f"the sensor file's {key} moved by up to {reach:g} m (the "
                              "largest error a case can draw) must stay within the lander's "
                              f"envelope, +-{ENVELOPE_M} m of the centre of mass")


def _support(d: Dispersion) -> tuple[float, float]:
    """Return the (lowest, highest) value a draw of ``d`` takes (SI).

    A normal draw beyond 3 sigma is clipped to the quantity's plausible range
    (:mod:`sim.campaign.dispersions`), so that range is its support, not mean -+ 3 sigma.
    """
    if d.distribution == "constant":
        return d.a, d.a
    return (d.a, d.b) if d.distribution in ("uniform", "integer") else RANGES[d.name]


def _high_key(d: Dispersion) -> str:
    """Return the file key of the entry of ``d`` that sets the highest value a draw takes."""
    key = {"uniform": "high", "integer": "high", "normal": "sigma3"}.get(d.distribution, "value")
    return f"{d.name}.{key}"


def config_hash(config: CampaignConfig) -> str:
    """Return the SHA-256 of what decides the results (never a path, never the chunk size).

    That is n, seed stream and seed, faults, case model, limits, world, the canonical text of the
    gains, vehicle, sensors, navigation settings and dispersions, and the code digest.
    """
    return config.hash
