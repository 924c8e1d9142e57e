"""Rough terrain: the case's plane, seeded undulations and a field of rocks (``[world] terrain``).

The ground of a rough site is, in the landing frame L (Z_l up),

    G(x, y) = gx x + gy y + U(x, y),   U = sum_j a_j sin(k_j . (x, y) + phi_j),  j = 0, 1, 2

the case's plane (:mod:`dynamics.terrain`) plus three swells of wavelengths ``lambda / 2^j`` and
amplitudes ``A 2^-j / 1.75`` (so ``|U| <= A``; the longer swells the higher, an assumption), at
seeded azimuths and phases; and on it the rocks.

Rocks follow the size-frequency model of Golombek & Rapp (1997), "Size-frequency distributions
of rocks on Mars and Earth analog sites: implications for future landed missions", J. Geophys.
Res. 102(E2), 4117-4129 (the model used to certify the Viking, Pathfinder, MER and Phoenix landing
sites; Golombek et al. 2003, J. Geophys. Res. 108(E12), 8086): the cumulative fractional area
covered by rocks of diameter D or larger is

    F_k(D) = k exp(-q(k) D),   q(k) = 1.79 + 0.152 / k   [1/m]

with k the rock abundance, the fraction of the area all rocks cover. The number of rocks per
square metre with diameters in dD is then ``-dF/dD / (pi D^2 / 4)``; the field keeps the rocks
of diameters within [D_min, D_max] (smaller ones are below what a foot pad or a beam feels,
larger ones are outside a certified ellipse: the data file's values). A rock is a hemisphere of
radius D / 2 whose centre sits on the ground G: its height is half its diameter, Golombek & Rapp's
height-diameter ratios at the Viking sites rounded to the hemisphere's 0.5 (a simplification),
and a ray meets it in closed form.

The field is infinite and deterministic: the plane is cut in square cells, and the rocks of a
cell (a Poisson number of them, each placed uniformly in the cell, its diameter drawn from the
model by rejection from a ``1 / D^2`` proposal) are a hash of the cell's indices and the case's
seed. No landing point is guessed, and a query needs only the cells near it. The hash is 32-bit
integer arithmetic masked after every product, the same in numba (which wraps int64) and in plain
Python, so a compiled flight equals its uncompiled reading to the bit.

:func:`surface` gives the height and gradient of the ground with its rocks (the feet's),
:mod:`dynamics.terrain_queries` the first hit of a ray (the DVDM's) and the feet's planes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.special import exp1

from marsbrake.tomlio import ConfigError

N_SWELLS = 3
"""[-] sinusoidal swells of the undulation."""
SWELL_SLOPE_MAX = 0.25
"""[-] the largest slope the undulation may reach, ``sum_j 2 pi a_j / lambda_j``: it keeps a
DVDM beam within its 45 deg lock (closing rate >= 0.71 on the plane) crossing the ground once,
so that its first hit is unique and found by a safeguarded Newton iteration."""
ROCK_SLOPE_MAX = math.tan(math.radians(60.0))
"""[-] the steepest tangent plane a foot meets on a rock. A hemisphere's wall is vertical at its
rim; a foot pad of finite size rides the rim as a ramp rather than meeting a wall, and the plane
is held over a control cycle of the foot's motion, so it is clamped at 60 deg, the largest slope
of the legs' planar ground (:class:`dynamics.terrain.Terrain`)."""
ROCKS_PER_CELL_MEAN = 8.0
"""[-] the cells are sized so that they hold at most this many rocks on average (a cell holds at
most :data:`ROCKS_PER_CELL_CAP`: a Poisson(8) draw exceeds 64 with a chance below 1e-30)."""
ROCKS_PER_CELL_CAP = 64
ROCK_TRIES = 64
"""[-] proposals per rock diameter. Of the two exact proposals (:func:`rock`) the terrain takes
the one that accepts more; that is at least 0.43 of them for abundances of 0.001 - 0.4 and sizes
of 0.05 - 5 m, so the cap is reached with a chance below 1e-15 (then the last proposal is
kept)."""

# the packed terrain (pack_terrain): switch, seed, rock model, cells, swells (a, kx, ky, phase)
T_ON, T_SEED, T_DENSITY, T_Q, T_D_MIN, T_D_MAX, T_CELL, T_SWELL_SLOPE = range(8)
T_PROPOSAL, T_EXP_SPAN = 8, 9  # 0: 1 / D^2 proposal, 1: exponential; 1 - exp(-q (D_max - D_min))
T_RELIEF = 10  # [m] the highest the ground and its rocks rise above the plane: A + D_max / 2
T_SWELLS = 11
T_SIZE = T_SWELLS + 4 * N_SWELLS
_M32 = 0xFFFFFFFF


def rock_q_per_m(abundance: float) -> float:
    """[1/m] Golombek & Rapp's (1997) exponent ``q(k) = 1.79 + 0.152 / k``."""
    return 1.79 + 0.152 / abundance


def rock_density_per_m2(abundance: float, d_min_m: float, d_max_m: float) -> float:
    """[1/m^2] rocks with diameters in [d_min_m, d_max_m]: ``int -dF_k/dD / (pi D^2 / 4) dD``.

    ``-dF_k/dD = k q exp(-q D)``, so the number is ``4 k q / pi`` times
    :func:`rock_density_per_m2_of_q`'s integral.
    """
    if abundance <= 0.0:
        return 0.0
    q = rock_q_per_m(abundance)
    return 4.0 * abundance * q / math.pi * rock_density_per_m2_of_q(q, d_min_m, d_max_m)


def rock_density_per_m2_of_q(q: float, d_min_m: float, d_max_m: float) -> float:
    """[1/m] ``int exp(-q D) / D^2 dD`` over [d_min_m, d_max_m], in closed form.

    With ``int exp(-q D) / D^2 dD = -exp(-q D) / D + q E1(q D)`` (E1 the exponential integral,
    ``d E1(q D) / dD = -exp(-q D) / D``).
    """

    def antiderivative(d: float) -> float:
        return -math.exp(-q * d) / d + q * float(exp1(q * d))

    return antiderivative(d_max_m) - antiderivative(d_min_m)


def _acceptances(q: float, d_min_m: float, d_max_m: float) -> tuple[float, float]:
    """[-] the acceptance rates of :func:`rock`'s two proposals (1 / D^2, exponential).

    Both are ``Z`` over the proposal's normaliser, ``Z = int exp(-q (D - D_min)) / D^2 dD`` (the
    closed form of :func:`rock_density_per_m2`). Beyond ``q D_min = 50`` the diameters crowd
    at ``D_min`` within ``1 / q``: the exponential proposal accepts nearly all (returned alone).
    """
    if q * d_min_m > 50.0:
        return 0.0, 1.0
    z = (rock_density_per_m2_of_q(q, d_min_m, d_max_m) * math.exp(q * d_min_m))
    return (z / (1.0 / d_min_m - 1.0 / d_max_m),
            z * d_min_m ** 2 * q / -math.expm1(-q * (d_max_m - d_min_m)))


def swell_amplitudes_m(amplitude_m: float) -> tuple[float, ...]:
    """[m] the swells' amplitudes ``A 2^-j / 1.75``, summing to ``amplitude_m``."""
    w = [0.5 ** j for j in range(N_SWELLS)]
    return tuple(amplitude_m * wj / sum(w) for wj in w)


@dataclass(frozen=True)
class RoughTerrain:
    """The rough terrain of one case (its plane is the scenario's ground slope).

    Defaults: the middles of the dispersions file's entries (``sim/data/dispersions.toml``, each
    sourced there), seed 0 -- what a single landing flies when its world has ``terrain``.
    """

    rock_abundance: float = 0.065
    """[-] k, the fraction of the area covered by rocks (Golombek & Rapp 1997); 0: no rocks."""
    rock_diameter_min_m: float = 0.1
    """[m] the smallest rock of the field."""
    rock_diameter_max_m: float = 1.0
    """[m] the largest rock of the field; at most the lander's footprint radius."""
    undulation_amplitude_m: float = 0.15
    """[m] A, the largest height of the swells above or below the plane."""
    undulation_wavelength_m: float = 50.0
    """[m] lambda, the longest swell's wavelength."""
    seed: int = 0
    """[-] the rock field's hash seed, within [0, 2**32)."""
    undulation_azimuths_rad: tuple[float, float, float] = (0.0, 2.0943951023931953,
                                                           4.1887902047863905)
    """[rad] each swell's crest-normal direction, from X_l towards Y_l."""
    undulation_phases_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """[rad] each swell's phase at the origin."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.rock_abundance <= 0.4:
            raise ConfigError("terrain_rock_abundance", "must be within [0, 0.4] (Golombek & "
                              f"Rapp's model spans 0.05 - 0.4), got {self.rock_abundance}")
        if not 0.0 < self.rock_diameter_min_m < self.rock_diameter_max_m:
            raise ConfigError("terrain_rock_diameter_min_m", "must be positive and below "
                              "terrain_rock_diameter_max_m")
        if not self.undulation_amplitude_m >= 0.0:
            raise ConfigError("terrain_undulation_amplitude_m", "must be >= 0")
        if not self.undulation_wavelength_m > 0.0:
            raise ConfigError("terrain_undulation_wavelength_m", "must be positive")
        if self.swell_slope > SWELL_SLOPE_MAX:
            raise ConfigError("terrain_undulation_amplitude_m", swell_slope_rule(
                self.undulation_amplitude_m, self.undulation_wavelength_m))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not (
                0 <= self.seed <= _M32):
            raise ConfigError("terrain.seed", "must be an integer within [0, 2**32)")

    @property
    def swell_slope(self) -> float:
        """[-] the undulation's largest slope, ``sum_j 2 pi a_j / lambda_j``."""
        return swell_slope(self.undulation_amplitude_m, self.undulation_wavelength_m)

    @classmethod
    def draw(cls, sample: dict, rng: np.random.Generator) -> RoughTerrain:
        """Return the terrain of a dispersion ``sample`` with its seed drawn from ``rng``.

        ``rng``: the case's own terrain generator (:func:`sim.campaign.seeds.case_generators`):
        the seed of the rock field, then the swells' azimuths and phases.
        """
        seed = int(rng.integers(0, _M32 + 1))
        azimuths = tuple(map(float, rng.uniform(0.0, 2.0 * math.pi, N_SWELLS)))
        phases = tuple(map(float, rng.uniform(0.0, 2.0 * math.pi, N_SWELLS)))
        return cls(float(sample["terrain_rock_abundance"]),
                   float(sample["terrain_rock_diameter_min_m"]),
                   float(sample["terrain_rock_diameter_max_m"]),
                   float(sample["terrain_undulation_amplitude_m"]),
                   float(sample["terrain_undulation_wavelength_m"]), seed, azimuths, phases)


def swell_slope(amplitude_m: float, wavelength_m: float) -> float:
    """[-] the undulation's largest slope for the amplitude and the longest wavelength."""
    return sum(2.0 * math.pi * a * 2 ** j / wavelength_m
               for j, a in enumerate(swell_amplitudes_m(amplitude_m)))


def swell_slope_rule(amplitude_m: float, wavelength_m: float) -> str:
    """Return the rule an undulation too steep breaks, for its ConfigError."""
    return (f"the undulation's largest slope 3 * 2 pi A / (1.75 lambda) = "
            f"{swell_slope(amplitude_m, wavelength_m):.3g} (A = {amplitude_m:g} m, lambda = "
            f"{wavelength_m:g} m) must be at most {SWELL_SLOPE_MAX} (a DVDM beam must cross the "
            "ground once)")


def check_terrain_draws(d_min_m: float, d_max_m: float, amplitude_m: float, wavelength_m: float,
                        keys: tuple[str, str]) -> None:
    """Refuse a dispersed terrain whose extremes break a rule, naming ``keys`` (size, swells).

    The largest ``d_min_m`` drawn must stay below the smallest ``d_max_m``; the swells' slope at
    the largest amplitude and the shortest wavelength within :data:`SWELL_SLOPE_MAX`.
    """
    if d_min_m >= d_max_m:
        raise ConfigError(keys[0], "the smallest rock diameter must stay below "
                          "terrain_rock_diameter_max_m in every draw")
    if swell_slope(amplitude_m, wavelength_m) > SWELL_SLOPE_MAX:
        raise ConfigError(keys[1], swell_slope_rule(amplitude_m, wavelength_m))


def footprint_radius_m(foot_positions_B_m) -> float:
    """[m] the largest distance of a foot from the thrust axis X_b: the lander's footprint."""
    feet = np.asarray(foot_positions_B_m, dtype=float)
    return float(np.hypot(feet[:, 1], feet[:, 2]).max())


def check_rocks_fit(d_max_m: float, foot_positions_B_m, key: str) -> None:
    """Refuse rocks larger than the lander, naming ``key``.

    The model has feet and no body: a rock wider than the footprint radius (1.5 m for the
    reference lander) reaches under the lander to where its body, not its feet, would meet it.
    """
    radius = footprint_radius_m(foot_positions_B_m)
    if d_max_m > radius:
        raise ConfigError(key, f"rocks larger than the lander: the largest rock diameter "
                          f"{d_max_m:g} m must be at most the legs' footprint radius {radius:g} m "
                          "(the model has feet and no body)")


def pack_terrain(terrain: RoughTerrain | None) -> np.ndarray:
    """(T_SIZE,) the terrain the flight loop reads; None: zeros, the switch off."""
    tp = np.zeros(T_SIZE)
    if terrain is None:
        return tp
    k, d_min, d_max = terrain.rock_abundance, terrain.rock_diameter_min_m, \
        terrain.rock_diameter_max_m
    density = rock_density_per_m2(k, d_min, d_max)
    cell = d_max if density * d_max ** 2 <= ROCKS_PER_CELL_MEAN else math.sqrt(
        ROCKS_PER_CELL_MEAN / density)
    q = rock_q_per_m(k) if k > 0 else 0.0
    proposal = 0.0
    if k > 0:
        by_inverse_square, by_exponential = _acceptances(q, d_min, d_max)
        proposal = 1.0 if by_exponential > by_inverse_square else 0.0
    relief = terrain.undulation_amplitude_m + (0.5 * d_max if density > 0.0 else 0.0)
    tp[:T_SWELLS] = (1.0, float(terrain.seed), density, q, d_min, d_max, cell,
                     terrain.swell_slope, proposal, -math.expm1(-q * (d_max - d_min)), relief)
    for j, a in enumerate(swell_amplitudes_m(terrain.undulation_amplitude_m)):
        wavenumber = 2.0 * math.pi * 2 ** j / terrain.undulation_wavelength_m
        az = terrain.undulation_azimuths_rad[j]
        tp[T_SWELLS + 4 * j:T_SWELLS + 4 * j + 4] = (
            a, wavenumber * math.cos(az), wavenumber * math.sin(az),
            terrain.undulation_phases_rad[j])
    return tp


@numba.njit(cache=True, error_model="numpy", inline="always")
def _mix32(h):
    """Return the 32-bit finaliser of MurmurHash3 of ``h`` (masked after each product).

    Numba's int64 products wrap, Python's do not; the low 32 bits, which the mask keeps, are
    the same in both.
    """
    h = h ^ (h >> 16)
    h = (h * 0x85EBCA6B) & _M32
    h = h ^ (h >> 13)
    h = (h * 0xC2B2AE35) & _M32
    return h ^ (h >> 16)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _uniform(h, n):
    """Return the ``n``-th uniform in (0, 1) of the stream of hash ``h``."""
    return (_mix32(h ^ _mix32((n * 0x9E3779B1 + 0x7F4A7C15) & _M32)) + 0.5) / 4294967296.0


@numba.njit(cache=True, error_model="numpy")
def cell_hash(tp, ix, iy):
    """Return the hash of cell ``(ix, iy)`` of the case's seed."""
    h = _mix32((int(tp[T_SEED]) ^ 0x6A09E667) & _M32)
    h = _mix32(h ^ (ix & _M32))
    return _mix32(h ^ ((iy * 0x2545F491) & _M32))


@numba.njit(cache=True, error_model="numpy")
def cell_count(tp, h):
    """Return the number of rocks of the cell of hash ``h``: Poisson(density cell^2), inverted."""
    mu = tp[T_DENSITY] * tp[T_CELL] * tp[T_CELL]
    if mu <= 0.0:
        return 0
    u = _uniform(h, 0)
    term = math.exp(-mu)
    cum = term
    n = 0
    while u > cum and n < ROCKS_PER_CELL_CAP:
        n += 1
        term *= mu / n
        cum += term
    return n


@numba.njit(cache=True, error_model="numpy", inline="always")
def rock_centre(tp, h, ix, iy, j):
    """Return rock ``j`` of cell ``(ix, iy)`` (hash ``h``)'s centre ``(cx_m, cy_m)``.

    Two uniforms of the cell's stream: cheap, so that a query tests a rock's centre against the
    largest radius before it draws the radius (:func:`rock_radius`).
    """
    cell = tp[T_CELL]
    n = 1 + j * (2 + 2 * ROCK_TRIES)
    return (ix + _uniform(h, n)) * cell, (iy + _uniform(h, n + 1)) * cell


@numba.njit(cache=True, error_model="numpy")
def rock_radius(tp, h, j):
    """Return rock ``j`` of the cell of hash ``h``'s radius [m].

    The diameter by rejection from the model's density ``exp(-q D) / D^2`` on [D_min, D_max]:
    either ``D`` from ``1 / D^2`` (inverse CDF), kept with probability ``exp(-q (D - D_min))``,
    or ``D`` from the exponential ``q exp(-q (D - D_min))`` (inverse CDF), kept with probability
    ``(D_min / D)^2``; in both the product is the model's density (``tp[T_PROPOSAL]`` picks).
    """
    d_min, d_max, q = tp[T_D_MIN], tp[T_D_MAX], tp[T_Q]
    n = 1 + j * (2 + 2 * ROCK_TRIES)
    exponential = tp[T_PROPOSAL] != 0.0
    span = 1.0 / d_min - 1.0 / d_max
    d = d_min
    for k in range(ROCK_TRIES):
        u, v = _uniform(h, n + 2 + 2 * k), _uniform(h, n + 3 + 2 * k)
        if exponential:
            d = d_min - math.log(1.0 - u * tp[T_EXP_SPAN]) / q
            ratio = d_min / d
            if v <= ratio * ratio:
                break
        else:
            d = 1.0 / (1.0 / d_min - u * span)
            if v <= math.exp(-q * (d - d_min)):
                break
    return 0.5 * d


@numba.njit(cache=True, error_model="numpy")
def rock(tp, h, ix, iy, j):
    """Return rock ``j`` of cell ``(ix, iy)`` (hash ``h``): ``(cx_m, cy_m, radius_m)``."""
    cx, cy = rock_centre(tp, h, ix, iy, j)
    return cx, cy, rock_radius(tp, h, j)


@numba.njit(cache=True, error_model="numpy")
def ground(tp, gx, gy, x, y):
    """Return the ground without rocks at (x, y): ``(G [m], dG/dx, dG/dy)``."""
    z = gx * x + gy * y
    sx, sy = gx, gy
    for j in range(N_SWELLS):
        a, kx, ky = tp[T_SWELLS + 4 * j], tp[T_SWELLS + 4 * j + 1], tp[T_SWELLS + 4 * j + 2]
        if a == 0.0:
            continue
        arg = kx * x + ky * y + tp[T_SWELLS + 4 * j + 3]
        z += a * math.sin(arg)
        c = a * math.cos(arg)
        sx += c * kx
        sy += c * ky
    return z, sx, sy


@numba.njit(cache=True, error_model="numpy")
def surface(tp, gx, gy, x, y):
    """Return the ground with its rocks at (x, y): ``(z [m], dz/dx, dz/dy)``, its top.

    On a rock the gradient is the hemisphere's, its magnitude clamped at
    :data:`ROCK_SLOPE_MAX` (the rim).
    """
    z, sx, sy = ground(tp, gx, gy, x, y)
    if tp[T_DENSITY] <= 0.0:
        return z, sx, sy
    cell, r_max = tp[T_CELL], 0.5 * tp[T_D_MAX]
    for ix in range(int(math.floor((x - r_max) / cell)), int(math.floor((x + r_max) / cell)) + 1):
        for iy in range(int(math.floor((y - r_max) / cell)),
                        int(math.floor((y + r_max) / cell)) + 1):
            h = cell_hash(tp, ix, iy)
            for j in range(cell_count(tp, h)):
                cx, cy = rock_centre(tp, h, ix, iy, j)
                dx, dy = x - cx, y - cy
                r2 = dx * dx + dy * dy
                if r2 >= r_max * r_max:  # beyond the largest rock: the radius is not drawn
                    continue
                radius = rock_radius(tp, h, j)
                if r2 >= radius * radius:
                    continue
                s = math.sqrt(radius * radius - r2)
                top = ground(tp, gx, gy, cx, cy)[0] + s
                if top <= z:
                    continue
                z = top
                r = math.sqrt(r2)
                if r > ROCK_SLOPE_MAX * s:  # near the rim: the clamped slope
                    sx, sy = -dx * (ROCK_SLOPE_MAX / r), -dy * (ROCK_SLOPE_MAX / r)
                else:
                    sx, sy = -dx / s, -dy / s
    return z, sx, sy


@numba.njit(cache=True, error_model="numpy")
def cell_rocks(tp, ix, iy, out):
    """Write the rocks of cell ``(ix, iy)`` into ``out`` (cap, 3) as (cx, cy, r); their count."""
    h = cell_hash(tp, ix, iy)
    n = cell_count(tp, h)
    for j in range(n):
        out[j, 0], out[j, 1], out[j, 2] = rock(tp, h, ix, iy, j)
    return n
