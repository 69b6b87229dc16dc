"""Fixtures shared by the core tests: the shipped parameters and a plant built from them."""

from __future__ import annotations

import pytest

from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def plant(params):
    return Plant(params)
