"""Array layouts of the navigation: its state ``N_*``, stored beams ``B_*``, constants ``C_*``.

Shared by :mod:`gnc.navigation` (strapdown, DVDM, the paper's scalar filters) and :mod:`gnc.eskf`
(the error-state Kalman filter); :mod:`gnc.navigation` re-exports every name. Indices are only
ever appended: the flight loop and the telemetry read ``N_H``, ``N_V``, ``N_Q``...
"""

from __future__ import annotations

# state: attitude q_LB, position r_L, velocity v_L, height, body rates, time, start time
N_Q, N_R, N_V, N_H, N_W, N_T, N_T0 = 0, 4, 7, 10, 11, 14, 15
# ground gradient, inertial velocity increment, last good IMU rates, scalar variances (h, v, grad)
N_GRAD, N_ACC, N_LAST, N_PH, N_PV, N_PG = 16, 18, 21, 27, 28, 31
# last correction time, cutoff latch, degraded-mode latch, counters
N_TFIX, N_CUTOFF, N_SINGLE, N_FIXES, N_REJECTED, N_SINGLES = 32, 33, 34, 35, 36, 37
# ESKF: accelerometer bias estimate (body), specific-force increment in L and integral of R_LB dt
# since the last covariance step, time since it, gated measurements, covariance (E_N, E_N)
N_BA, N_DVF, N_CINT, N_TCOV, N_GATED, N_P = 38, 41, 44, 53, 54, 55
E_N = 10
"""Error states of the ESKF: height, velocity (3), attitude error (3, L), accelerometer bias (3)."""
E_H, E_V, E_PHI, E_BA = 0, 1, 4, 7
# a non-finite IMU increment held (the last good one flown instead): samples held in all, in the
# current run, and the latch set when a run outlasts C_IMU_HOLD_MAX
N_IMU_HELD = N_P + E_N * E_N
N_IMU_HELD_RUN, N_IMU_LOST = N_IMU_HELD + 1, N_IMU_HELD + 2
N_SIZE = N_IMU_HELD + 3
# stored beam: valid flag, time, direction in L, range, velocity, position, velocity increment
B_VALID, B_T, B_D, B_RHO, B_VEL, B_R, B_ACC = 0, 1, 2, 5, 6, 7, 10
B_SIZE = 13
# constants: common, scalar filter, beam directions in body axes (3 x 3)
C_G, C_MAX_AGE, C_CUTOFF_H, C_RANGE_NOISE, C_RANGE_FRACTION, C_VEL_NOISE = 0, 1, 2, 3, 4, 5
C_CORRELATION, C_HPN, C_VPN, C_GPN, C_MAX_SLOPE, C_D_B = 6, 7, 8, 9, 10, 11
# filter code (0 scalar, 1 eskf), ESKF process noise (h, v, attitude, bias), covariance period, gate
C_FILTER, C_Q_H, C_Q_V, C_Q_PHI, C_Q_BA, C_COV_PERIOD, C_GATE = 20, 21, 22, 23, 24, 25, 26
C_IMU_HOLD_MAX = 27     # [s] longest run of held IMU samples before the IMU counts as lost
C_SIZE = 28
