"""probe_common.validators: one policy for numbers and integers at every boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from probe_common.validators import dataclass_from_mapping, is_integer, positive_number
from probe_planner.core.errors import ConfigError
from probe_planner.core.params import PlannerParams


@pytest.mark.parametrize("value", [0, 3, -2, np.int64(7), np.int8(1)])
def test_integers_are_integers(value):
    assert is_integer(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), 2.0, "3", None, 1.5])
def test_bools_floats_and_strings_are_not(value):
    assert not is_integer(value)


@pytest.mark.parametrize("value", [True, math.nan, math.inf, -1.0, 0.0, "x", None])
def test_positive_number_refuses(value):
    with pytest.raises(ValueError):
        positive_number(value, "speed")


def test_positive_number_accepts_and_names_the_value():
    assert (
        positive_number("2.5", "speed") == 2.5 and positive_number(0, "gap", allow_zero=True) == 0
    )
    with pytest.raises(KeyError, match="speed must be finite and > 0, got -1"):
        positive_number(-1, "speed", error=KeyError)


def test_dataclass_from_mapping_names_unknown_keys():
    params = dataclass_from_mapping(PlannerParams, {"generations": 3}, "x", error=ConfigError)
    assert params.generations == 3
    with pytest.raises(ConfigError, match=r"unknown planner knob\(s\): bogus, zzz"):
        dataclass_from_mapping(
            PlannerParams, {"zzz": 1, "bogus": 2}, "planner knob", error=ConfigError
        )


@pytest.mark.parametrize("name", ["generations", "n_contacts", "pyramid_sides", "axis_max_level"])
def test_planner_params_refuse_bool_counts(name):
    with pytest.raises(ConfigError, match=f"{name} must be an integer"):
        PlannerParams(**{name: True})


def test_planner_params_store_numpy_counts_as_int():
    params = PlannerParams(generations=np.int64(4), n_contacts=np.int32(40))
    assert type(params.generations) is int and type(params.n_contacts) is int
    assert params == PlannerParams(generations=4, n_contacts=40)
