"""The stabilisation-engine geometry against the paper's Table 1."""

import numpy as np
import pytest

from marsbrake.dynamics import load_vehicle
from marsbrake.gnc.lte_table import TABLE1

EXPECTED = {
    "table1_nonzero_rows": 26,  # paper, Table 1: 27 rows, one of them all zero
    "torque_per_engine_Nm": 50.0,  # 50 N at 1.0 m
}


def test_table_has_every_flag_combination():
    assert len(TABLE1) == 27
    assert sum(any(row) for row in TABLE1.values()) == EXPECTED["table1_nonzero_rows"]


def test_torque_per_engine():
    tq = load_vehicle().lte.torque_per_engine_B_Nm
    assert np.linalg.norm(tq, axis=1) == pytest.approx([EXPECTED["torque_per_engine_Nm"]] * 8)


@pytest.mark.parametrize("flags", [f for f, row in TABLE1.items() if any(row)])
def test_table1_row_gives_flagged_torque_signs(flags):
    torque = np.asarray(TABLE1[flags]) @ load_vehicle().lte.torque_per_engine_B_Nm
    for axis, flag in enumerate(flags):
        if flag:
            assert np.sign(torque[axis]) == flag and abs(torque[axis]) > 20.0
        else:
            assert abs(torque[axis]) < 1e-9
