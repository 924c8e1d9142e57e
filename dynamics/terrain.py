"""The ground under the lander: a plane through the origin of the landing frame L.

The landing frame has Z_l up from the surface at its origin. A sloped site is a plane through that
origin whose steepest ascent points at ``slope_azimuth_rad`` (measured in the X_l-Y_l plane from
X_l towards Y_l) and rises at ``slope_rad`` from the horizontal. The flat default is the plane
Z_l = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from marsbrake.tomlio import ConfigError


@dataclass(frozen=True)
class Terrain:
    """A planar ground through the origin of L.

    Attributes
    ----------
    slope_rad
        [rad] slope angle of the ground from the horizontal, within [0, 60 deg).
    slope_azimuth_rad
        [rad] direction of steepest ascent, from X_l towards Y_l.
    """

    slope_rad: float = 0.0
    slope_azimuth_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.slope_rad < math.radians(60.0)):
            raise ConfigError("slope_deg", "must be within [0, 60) deg")

    @property
    def gradient_L(self) -> tuple[float, float]:
        """[-] (dz/dx, dz/dy) of the ground height over the horizontal position in L."""
        t = math.tan(self.slope_rad)
        return t * math.cos(self.slope_azimuth_rad), t * math.sin(self.slope_azimuth_rad)

    @property
    def normal_L(self) -> np.ndarray:
        """[-] (3,) upward unit normal of the ground in L."""
        s, c = math.sin(self.slope_rad), math.cos(self.slope_rad)
        return np.array(
            [-s * math.cos(self.slope_azimuth_rad), -s * math.sin(self.slope_azimuth_rad), c]
        )

    def ground_z_m(self, x_L_m, y_L_m):
        """[m] Z_l of the ground below the horizontal position (x_L_m, y_L_m)."""
        gx, gy = self.gradient_L
        return gx * np.asarray(x_L_m, dtype=float) + gy * np.asarray(y_L_m, dtype=float)

    def height_m(self, r_L_m) -> np.ndarray | float:
        """[m] vertical (along Z_l) height of points above the ground.

        Parameters
        ----------
        r_L_m
            [m] (..., 3) positions in L.

        Returns
        -------
        float or numpy.ndarray
            [m] (...) heights; negative below the ground.
        """
        r = np.asarray(r_L_m, dtype=float)
        if r.shape == (3,):  # the per-cycle case: plain floats
            gx, gy = self.gradient_L
            return float(r[2] - gx * r[0] - gy * r[1])
        h = r[..., 2] - self.ground_z_m(r[..., 0], r[..., 1])
        return float(h) if h.ndim == 0 else h

    def ray_distance_m(self, origin_L_m, direction_L) -> np.ndarray | float:
        """[m] distance along unit rays to the ground plane.

        Parameters
        ----------
        origin_L_m
            [m] (..., 3) ray origins in L.
        direction_L
            [-] (..., 3) unit ray directions in L.

        Returns
        -------
        float or numpy.ndarray
            [m] (...) distances; ``inf`` where the ray points away from the plane, runs parallel
            to it, or starts below it.
        """
        o = np.asarray(origin_L_m, dtype=float)
        d = np.asarray(direction_L, dtype=float)
        n = self.normal_L
        above = o @ n
        closing = -(d @ n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where((closing > 0.0) & (above >= 0.0), above / closing, np.inf)
        return float(t) if t.ndim == 0 else t
