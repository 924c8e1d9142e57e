"""The GainSet flattened to a float array for the flight software: the one packing place.

The layout follows the dataclass fields (``GainSet`` tables in order, each table's fields in
order), so it cannot drift from :mod:`gnc.gains`; the kernels read it through the index constants
below, each looked up by its dotted field name (a renamed field fails at import). Element 0
holds :data:`LAYOUT_ID`, a checksum of the names: a kernel compiled (and cached by numba) for
another layout sees a different value and refuses to fly.
"""

from __future__ import annotations

import dataclasses
import typing
import zlib

import numpy as np

from .gains import GainSet


def _leaf_names() -> tuple[str, ...]:
    hints = typing.get_type_hints(GainSet)
    return tuple(f"{table.name}.{f.name}" for table in dataclasses.fields(GainSet)
                 if dataclasses.is_dataclass(hints[table.name])
                 for f in dataclasses.fields(hints[table.name]))


FIELDS: tuple[str, ...] = _leaf_names()
"""Dotted names of the packed gains, in array order (after element 0)."""
LAYOUT_ID = float(zlib.crc32(",".join(FIELDS).encode()))
"""Checksum of :data:`FIELDS`, stored in element 0 of a packed array."""
N_GAINS = len(FIELDS) + 1


def index(name: str) -> int:
    """Array index of the dotted gain ``name`` (``"vertical.a_pr_m_s2"``)."""
    return FIELDS.index(name) + 1


def pack_gains(gains: GainSet) -> np.ndarray:
    """Return the (N_GAINS,) float array of ``gains`` (SI, as in the dataclass)."""
    out = np.empty(N_GAINS)
    out[0] = LAYOUT_ID
    for i, name in enumerate(FIELDS):
        table, field = name.split(".")
        out[i + 1] = float(getattr(getattr(gains, table), field))
    return out


_LAST_PACKED: tuple = (None, None)


def packed_gains(gains: GainSet) -> np.ndarray:
    """:func:`pack_gains` of ``gains``, packed once per object: the array is shared, read only.

    A ``GainSet`` is frozen and holds numbers only, so one object always packs to the same
    array: the array of the last object asked for is kept for as long as that object is asked
    for again (every case of a campaign asks with its config's one object). The callers read it
    (:func:`gnc.onboard.new_onboard` gives the flight a copy).
    """
    global _LAST_PACKED
    last = _LAST_PACKED  # one read: another thread may replace it meanwhile
    if last[0] is not gains:
        last = _LAST_PACKED = (gains, pack_gains(gains))
    return last[1]


# vertical channel (UPR)
V_G = index("vertical.gravity_m_s2")
V_A_PR = index("vertical.a_pr_m_s2")
V_H_K = index("vertical.h_k_m")
V_T_MAX = index("vertical.t_max_s")
V_T_MAX_DRIFT = index("vertical.t_max_drift_s")
V_DRIFT_NULL = index("vertical.drift_null_factor")
V_IT_LEAD = index("vertical.it_lead_s")
V_IP9_RATE = index("vertical.ip9_speed_rate_m_s2")
V_DV0_CATCH = index("vertical.dv0_catch_up")
V_IP11_SLOW = index("vertical.ip11_drift_slowdown_s_per_m")
V_IP11_FREE = index("vertical.ip11_drift_free_m_s")
V_IP11_FUNNEL = index("vertical.ip11_funnel_s")
V_IP11_FLOOR = index("vertical.ip11_funnel_floor_m")
V_TRIM_SHARE = index("vertical.trim_share_max")
V_A_PR_MIN = index("vertical.a_pr_min_m_s2")
V_WARMUP = index("vertical.warmup_s")
V_OPEN_LOOP = index("vertical.open_loop_s")
V_DEL_WARMUP = index("vertical.del_warmup_rad")
V_FORECAST = index("vertical.forecast_cycles")
V_CPC = index("vertical.v_cpc_m_s")
V_DV0 = index("vertical.dv0_m_s")
V_DV_T = index("vertical.dv_time_constant_s")
Y_TIMES = index("cyclogram.screen_separation_s")  # then gear, damping, dvdm: ip 2..5 starts
assert index("cyclogram.dvdm_on_s") == Y_TIMES + 3
# drives
D_TCD_MIN = index("drives.tcd_min_rad")
D_TCD_MAX = index("drives.tcd_max_rad")
D_TCC_MAX = index("drives.tcc_max_rad")
# segments ip = 9, 10, 11: the same fields, one block each
SEG9 = index("segment9.s_vr_rad_per_m_s")
SEG_N = index("segment10.s_vr_rad_per_m_s") - SEG9
S_VR = 0
S_INT = index("segment9.s_int_rad_per_m") - SEG9
S_DEL = index("segment9.del_ip_rad") - SEG9
S_SN = index("segment9.sn_y") - SEG9  # then Z_b: S_SN + 1, and likewise below
S_T = index("segment9.t_y_s") - SEG9
S_S = index("segment9.s_y_per_s") - SEG9
S_DELK = index("segment9.delk24_0_rad") - SEG9
assert (index("segment9.sn_z"), index("segment9.t_z_s"), index("segment9.s_z_per_s"),
        index("segment9.delk13_0_rad")) == tuple(SEG9 + i + 1 for i in (S_SN, S_T, S_S, S_DELK))
assert index("segment11.delk13_0_rad") == SEG9 + 2 * SEG_N + S_DELK + 1
# horizontal channel (C_3)
H_KVN = index("horizontal.kvn_rad_per_m_s")
H_KVN_INT = index("horizontal.kvn_int_rad_per_m")
H_VN_PR = index("horizontal.vn_pr_m_s")
H_VN_MIN = index("horizontal.vn_min_m_s")
H_VN_LEAD = index("horizontal.vn_zero_lead_s")
H_DRIFT_ATT = index("horizontal.drift_attitude_error_rad")
H_F_MAX = index("horizontal.f_max_rad")
H_F_MAX_W = index("horizontal.f_max_withdrawal_rad")
H_W_MAX = index("horizontal.tilt_rate_max_rad_s")
H_TRIM_EXP = index("horizontal.trim_thrust_exponent")
# C_2 and C_1
L_DEAD = index("lte.dead_zone_rad")
L_ROLL_DEAD = index("lte.roll_dead_zone_rad")
L_T = index("lte.t_s")
C1_W_HIGH = index("damping.w_high_rad_s")
C1_W_LOW = index("damping.w_low_rad_s")
C1_DT_MAX = index("damping.dt_max_s")
C1_DT_MIN = index("damping.dt_min_s")

