"""Error-state Kalman filter of the onboard navigation: covariance, per-beam updates, injection.

Flight software (:mod:`gnc.jit`), over the navigation state array (:mod:`gnc.navigation_layout`).
The strapdown solution of :mod:`gnc.navigation` is the nominal state; this filter estimates its
error ``dx = truth - estimate`` over ``E_N = 10`` states (docs/navigation.md gives the derivation):

* ``dh`` [m] height above the ground, ``dv`` [m/s] (3) velocity in L,
* ``phi`` [rad] (3) attitude error in L: ``R_LB,true = (I + [phi x]) R_LB,nav``,
* ``dba`` [m/s^2] (3) accelerometer bias in body axes (the strapdown subtracts the estimate).

Propagation, every ``covariance_period_s`` from the increments the strapdown accumulated since the
last step (``dVf = int R_LB f_B dt``, ``Cint = int R_LB dt``, over ``T``)::

    Phi = I + N,   N[v, phi] = -[dVf x],   N[v, ba] = -Cint,   N[h, v] = T n',
    N[h, phi or ba] = (T / 2) n' N[v, phi or ba],             n' = (-dz/dx, -dz/dy, 1)
    P <- Phi P Phi^T + diag(q_h, q_v, q_v, q_v, q_phi, ..., q_ba, ...) T

Measurements, one beam ``d`` (unit direction in L, from the navigation attitude) per poll, each
a scalar update (no matrix inverse):

* Doppler ``V = d_true . v``: innovation ``V - d . v_nav = d . dv + phi . (d x v_nav)``,
  variance the Doppler noise squared;
* range ``rho`` as a height ``h_meas = -rho (n' . d)`` above the ground plane estimated in the
  navigation's frame: innovation ``h_meas - h_nav = dh + h (-gy, gx, 0) . phi`` (the plane tilts
  with the beams, see :func:`range_row`), variance the range noise projected on the vertical
  plus the ground-gradient uncertainty seen at the beam's ground point.

Each update is the Joseph form written out for a scalar measurement (valid for any gain, symmetric
by construction): ``P' = P - k m^T - m k^T + s k k^T`` with ``m = P h^T``, ``s = h m + r``,
``k = m / s``. An innovation beyond ``innovation_gate_sigma`` predicted sigmas is rejected. The
error estimate is injected at once (``h``, ``v``, ``q <- (1, phi/2) q``, bias) and reset to zero.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import flight_function
from .navigation_layout import (
    C_GATE,
    C_Q_BA,
    C_Q_H,
    C_Q_PHI,
    C_Q_V,
    C_RANGE_FRACTION,
    C_RANGE_NOISE,
    C_VEL_NOISE,
    E_BA,
    E_H,
    E_N,
    E_PHI,
    E_V,
    N_BA,
    N_CINT,
    N_DVF,
    N_GATED,
    N_GRAD,
    N_H,
    N_P,
    N_PG,
    N_Q,
    N_REJECTED,
    N_TCOV,
    N_V,
)


def initial_covariance(sigma_h_m: float, sigma_v_m_s: float, sigma_phi_rad: float,
                       sigma_ba_m_s2: float) -> np.ndarray:
    """(E_N * E_N,) diagonal initial covariance, row-major (the ``N_P`` block of the state)."""
    sig = np.array([sigma_h_m] + [sigma_v_m_s] * 3 + [sigma_phi_rad] * 3 + [sigma_ba_m_s2] * 3)
    return np.diag(sig * sig).ravel()


@flight_function
def accumulate(s, r, fx, fy, fz, dt):
    """Add one strapdown step to the covariance increments: ``R_LB`` (9,) row-major, ``f_L dt``."""
    s[N_DVF] += fx
    s[N_DVF + 1] += fy
    s[N_DVF + 2] += fz
    for i in range(9):
        s[N_CINT + i] += r[i] * dt
    s[N_TCOV] += dt


@flight_function
def propagate_covariance(s, c):
    """Bring the covariance up to now with the increments accumulated since the last step.

    Only the rows h, v of ``N = Phi - I`` are non-zero, and in the v rows only the columns phi
    and bias: ``Phi P`` changes the rows h, v of ``P`` and ``(Phi P) Phi^T`` its columns h, v, so
    only those are computed, and a product with a zero of ``N`` (by structure, or by the data)
    is skipped. The other entries stay ``P``'s, symmetrised like the rest.
    """
    t = s[N_TCOV]
    if not t > 0.0:
        return
    n0, n1 = -s[N_GRAD], -s[N_GRAD + 1]
    a0, a1, a2 = s[N_DVF], s[N_DVF + 1], s[N_DVF + 2]
    nm = np.zeros((4, E_N))  # the non-zero rows (h, v) of N = Phi - I
    nm[0, E_V], nm[0, E_V + 1], nm[0, E_V + 2] = n0 * t, n1 * t, t
    # -[dVf x]
    nm[1, E_PHI + 1], nm[1, E_PHI + 2] = a2, -a1
    nm[2, E_PHI], nm[2, E_PHI + 2] = -a2, a0
    nm[3, E_PHI], nm[3, E_PHI + 1] = a1, -a0
    for i in range(3):
        for j in range(3):
            nm[1 + i, E_BA + j] = -s[N_CINT + 3 * i + j]
    for j in range(E_PHI, E_N):
        nm[0, j] = 0.5 * t * (n0 * nm[1, j] + n1 * nm[2, j] + nm[3, j])
    # the sums run over k in ascending order, each over a whole row or column at once
    m = np.empty((4, E_N))  # m = Phi P: its rows h, v (the others are P's)
    for i in range(4):
        for j in range(E_N):
            m[i, j] = s[N_P + E_N * i + j]
        for k in range(1 if i == E_H else E_PHI, E_N):  # N[v, h or v] = 0
            if nm[i, k] != 0.0:
                for j in range(E_N):
                    m[i, j] += nm[i, k] * s[N_P + E_N * k + j]
    q = np.empty((E_N, 4))  # q = m Phi^T: its columns h, v (the others are m's)
    for j in range(4):
        for i in range(4):
            q[i, j] = m[i, j]
        for i in range(4, E_N):
            q[i, j] = s[N_P + E_N * i + j]
        for k in range(1 if j == E_H else E_PHI, E_N):
            if nm[j, k] != 0.0:
                for i in range(4):
                    q[i, j] += m[i, k] * nm[j, k]
                for i in range(4, E_N):
                    q[i, j] += s[N_P + E_N * i + k] * nm[j, k]
    noise = (c[C_Q_H], c[C_Q_V], c[C_Q_PHI], c[C_Q_BA])
    for i in range(E_N):
        for j in range(i, E_N):
            if j < 4:
                v = 0.5 * (q[i, j] + q[j, i])
            elif i < 4:  # column j of q is m's
                v = 0.5 * (m[i, j] + q[j, i])
            else:  # P's own entries (read here only, before they are written)
                v = 0.5 * (s[N_P + E_N * i + j] + s[N_P + E_N * j + i])
            if i == j:
                v += noise[_block(i)] * t
            s[N_P + E_N * i + j] = v
            s[N_P + E_N * j + i] = v
    for i in range(3):
        s[N_DVF + i] = 0.0
    for i in range(9):
        s[N_CINT + i] = 0.0
    s[N_TCOV] = 0.0


@flight_function(inline="always")
def _block(i):
    """Process-noise block of error state ``i``: 0 height, 1 velocity, 2 attitude, 3 bias."""
    if i == E_H:
        return 0
    if i < E_PHI:
        return 1
    if i < E_BA:
        return 2
    return 3


@flight_function
def scalar_update(s, c, h, innovation, r):
    """One scalar measurement: row ``h`` (E_N,), innovation, variance ``r``; True when applied.

    Joseph form for a scalar measurement, symmetric by construction; a gated innovation
    (beyond ``C_GATE`` predicted sigmas) counts in ``N_GATED`` and changes nothing.
    """
    m = np.zeros(E_N)  # P h^T, its sums over k in ascending order, a column of P at a time
    for k in range(E_N):
        if h[k] != 0.0:
            for i in range(E_N):
                m[i] += s[N_P + E_N * i + k] * h[k]
    sv = r
    for i in range(E_N):
        sv += h[i] * m[i]
    if not (sv > 0.0 and math.isfinite(innovation)):
        s[N_REJECTED] += 1.0
        return False
    if innovation * innovation > c[C_GATE] * c[C_GATE] * sv:
        s[N_GATED] += 1.0
        return False
    k = np.empty(E_N)
    for i in range(E_N):
        k[i] = m[i] / sv
    for i in range(E_N):
        for j in range(i, E_N):
            v = (s[N_P + E_N * i + j] - k[i] * m[j] - m[i] * k[j] + sv * (k[i] * k[j]))
            s[N_P + E_N * i + j] = v
            s[N_P + E_N * j + i] = v
    _inject(s, k, innovation)
    return True


@flight_function
def _inject(s, k, innovation):
    """Add the error estimate ``k * innovation`` to the nominal state (it is then zero)."""
    s[N_H] += k[E_H] * innovation
    for i in range(3):
        s[N_V + i] += k[E_V + i] * innovation
        s[N_BA + i] += k[E_BA + i] * innovation
    e1 = 0.5 * k[E_PHI] * innovation
    e2 = 0.5 * k[E_PHI + 1] * innovation
    e3 = 0.5 * k[E_PHI + 2] * innovation
    q0, q1, q2, q3 = s[N_Q], s[N_Q + 1], s[N_Q + 2], s[N_Q + 3]
    # (1, phi / 2) * q: the rotation phi in L applied after q_LB
    n0 = q0 - e1 * q1 - e2 * q2 - e3 * q3
    n1 = q1 + e1 * q0 + e2 * q3 - e3 * q2
    n2 = q2 - e1 * q3 + e2 * q0 + e3 * q1
    n3 = q3 + e1 * q2 - e2 * q1 + e3 * q0
    kn = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    s[N_Q], s[N_Q + 1], s[N_Q + 2], s[N_Q + 3] = n0 * kn, n1 * kn, n2 * kn, n3 * kn


@flight_function
def doppler_row(s, d0, d1, d2, h):
    """Doppler measurement of a beam along ``d`` (L): its row into ``h``, the predicted velocity.

    ``V = d_true . v`` with ``d_true = d + phi x d``: the row is ``d`` on ``dv`` and
    ``d x v_nav`` on ``phi`` (``(phi x d) . v = phi . (d x v)``).
    """
    vx, vy, vz = s[N_V], s[N_V + 1], s[N_V + 2]
    for i in range(E_N):
        h[i] = 0.0
    h[E_V], h[E_V + 1], h[E_V + 2] = d0, d1, d2
    h[E_PHI] = d1 * vz - d2 * vy
    h[E_PHI + 1] = d2 * vx - d0 * vz
    h[E_PHI + 2] = d0 * vy - d1 * vx
    return d0 * vx + d1 * vy + d2 * vz


@flight_function
def range_row(s, d0, d1, d2, rho, h):
    """Range ``rho`` along ``d`` as a height: its row into ``h``; returns ``h_meas`` [m].

    ``h_meas = -rho (n' . d)``, the vertical distance to the ground plane through the beam's
    ground point, ``n' = (-dz/dx, -dz/dy, 1)`` from the estimated ground gradient. That gradient
    is estimated from the same beams in the navigation's own frame (the three-beam plane,
    :func:`gnc.dvdm_geometry.ground_gradient`), so an attitude error ``phi`` tilts the beams and
    the plane together and ``n' . d`` is unchanged (a rotation keeps scalar products); what
    changes is the vertical along which the distance is taken: with the true plane's normal ``n``,
    ``h_meas = h n_z / (n_z - (phi x n)_z)``, so ``h_meas - h_nav = dh + h (-gy, gx, 0) . phi``
    to first order: no attitude information on flat ground.
    """
    gx, gy = s[N_GRAD], s[N_GRAD + 1]
    for i in range(E_N):
        h[i] = 0.0
    h[E_H] = 1.0
    h[E_PHI] = -gy * s[N_H]
    h[E_PHI + 1] = gx * s[N_H]
    return -rho * (d2 - gx * d0 - gy * d1)


@flight_function
def correct_beam(s, c, d0, d1, d2, rho, velocity):
    """Doppler and range updates with one beam (direction ``d`` in L); True when one applied.

    The beam is rejected whole (``N_REJECTED``) when its ground point is not below the lander
    (``h_meas <= 0``: a beam looking up, Schiaparelli 2016).
    """
    h = np.zeros(E_N)
    h_meas = range_row(s, d0, d1, d2, rho, h)
    if not h_meas > 0.0:
        s[N_REJECTED] += 1.0
        return False
    propagate_covariance(s, c)
    vn = c[C_VEL_NOISE]
    applied = scalar_update(s, c, h, velocity - doppler_row(s, d0, d1, d2, h), vn * vn)
    h_meas = range_row(s, d0, d1, d2, rho, h)
    e_h = (c[C_RANGE_NOISE] + c[C_RANGE_FRACTION] * rho) * (d2 - s[N_GRAD] * d0
                                                            - s[N_GRAD + 1] * d1)
    r_h = e_h * e_h + s[N_PG] * rho * rho * (d0 * d0 + d1 * d1)
    if scalar_update(s, c, h, h_meas - s[N_H], r_h):
        applied = True
    return applied
