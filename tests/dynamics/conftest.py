"""Fixtures shared by the plant tests: the reference vehicle and its numba plant."""

import pytest

from marsbrake.dynamics import Plant, load_vehicle


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="module")
def plant(vehicle):
    return Plant(vehicle)
