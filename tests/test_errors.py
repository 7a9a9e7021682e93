from __future__ import annotations

import math

import numpy as np
import pytest

from flexctl import _validate as v
from flexctl.errors import ParameterError


def test_parameter_error_message_names_field_value_rule() -> None:
    err = ParameterError("balloon.I_T", -1.0, "must be > 0")
    assert str(err) == "balloon.I_T: must be > 0 (got -1.0)"
    assert "\n" not in str(err)


@pytest.mark.parametrize("bad", [0.0, -2.0, math.nan, math.inf, "abc", None, True])
def test_positive_rejects(bad: object) -> None:
    with pytest.raises(ParameterError, match=r"^x\.y: must be"):
        v.positive("x.y", bad)


def test_matrix_shape_message() -> None:
    with pytest.raises(ParameterError) as info:
        v.matrix_shape("paddle.modes.translational_coupling", np.zeros((3, 6)), (3, 7))
    assert str(info.value) == "paddle.modes.translational_coupling: expected 3 x 7, got 3 x 6"


def test_spd() -> None:
    v.symmetric_positive_definite("M", np.eye(3))
    with pytest.raises(ParameterError, match="symmetric"):
        v.symmetric_positive_definite("M", [[1.0, 2.0], [0.0, 1.0]])
    with pytest.raises(ParameterError, match="positive definite"):
        v.symmetric_positive_definite("M", [[1.0, 0.0], [0.0, -1.0]])


def test_open_interval() -> None:
    assert v.in_open_interval("K3", 0.5, 0.0, 1.0) == 0.5
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ParameterError, match=r"K3: must be in \(0, 1\)"):
            v.in_open_interval("K3", bad, 0.0, 1.0)
