"""The safe transfer-function parser: grammar, exact arithmetic, errors, no evaluation."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexctl.errors import ExpressionError
from flexctl.expr import parse_rational, parse_transfer_function


@pytest.mark.parametrize(
    "text, num, den",
    [
        ("(s+2)/(s*(s^2+2*s+5))", [1, 2], [1, 2, 5, 0]),
        ("10*(s+1)^2/(s^3+4s^2+3s)", [10, 20, 10], [1, 4, 3, 0]),
        ("1/(s+1)/(s+2)", [1], [1, 3, 2]),
        ("2(s+1)(s+2)/s^3", [2, 6, 4], [1, 0, 0, 0]),
        ("(s + 1) ** 2 / (s ** 3 + 1)", [1, 2, 1], [1, 0, 0, 1]),
        ("s^-1", [1], [1, 0]),
        ("s^(-2)", [1], [1, 0, 0]),
        ("-s^2 + 1", [-1, 0, 1], [1]),
        ("1e-3/(s+.5)", [0.001], [1, 0.5]),
        ("1/s + 1/s", [2], [1, 0]),  # common factor of the sum cancelled exactly
        ("1/s + 1/(s+1)", [2, 1], [1, 1, 0]),
        ("(s+1)/(s+1)", [1, 1], [1, 1]),  # factors written in a quotient are kept
        ("3/(2*s+4)", [1.5], [1, 2]),  # denominator made monic
        ("(0.1*s + 1)/(s*(10*s+1))", [0.01, 0.1], [1, 0.1, 0]),
    ],
)
def test_parses_to_the_expected_coefficients(text: str, num: list, den: list) -> None:
    n, d = parse_transfer_function(text)
    assert np.allclose(n, num, rtol=1e-15, atol=0) and np.allclose(d, den, rtol=1e-15, atol=0)


def test_exact_rational_arithmetic() -> None:
    r = parse_rational("1/3 + 1/6")
    assert r.num == (Fraction(1, 2),) and r.den == (Fraction(1),)
    r = parse_rational("(0.1 + 0.2)s")
    assert r.num == (Fraction(0), Fraction(3, 10))


@pytest.mark.parametrize(
    "text, pos, rule",
    [
        ("(s+2", 5, "missing ')' for the '(' at position 1"),
        ("s+", 3, "unexpected end of text"),
        ("x+1", 1, "unknown name 'x'"),
        ("__import__('os')", 1, "unknown name '__import__'"),
        ("1/(s-s)", 2, "division by zero"),
        ("s^1.5", 3, "exponent must be an integer"),
        ("s^s", 3, "exponent must be an integer"),
        ("", 1, "empty expression"),
        ("2 3", 3, "unexpected '3'"),
        ("s^100", 3, "exponent must satisfy |n| <= 64"),
        ("nan", 1, "unknown name 'nan'"),
        ("inf*s", 1, "unknown name 'inf'"),
        ("s;1", 2, "unexpected character ';'"),
        ("(s+1))", 6, "unexpected ')'"),
    ],
)
def test_errors_name_position_and_rule(text: str, pos: int, rule: str) -> None:
    with pytest.raises(ExpressionError) as info:
        parse_transfer_function(text)
    msg = str(info.value)
    assert "\n" not in msg
    assert rule in msg
    assert f"at position {pos} " in msg


def test_implicit_multiplication_can_be_switched_off() -> None:
    assert parse_transfer_function("4*s") == ([4.0, 0.0], [1.0])
    with pytest.raises(ExpressionError, match="implicit multiplication is off"):
        parse_transfer_function("4s", implicit_multiplication=False)


def test_zero_and_overflow() -> None:
    with pytest.raises(ExpressionError, match="identically zero"):
        parse_transfer_function("s - s")
    with pytest.raises(ExpressionError, match="overflows"):
        parse_transfer_function("1e400*s/(s+1)")


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.lists(st.integers(-9, 9), min_size=1, max_size=5).filter(lambda c: c[0] != 0),
    st.lists(st.integers(-9, 9), min_size=1, max_size=5).filter(lambda c: c[0] != 0),
)
def test_round_trip_of_printed_polynomials(num: list[int], den: list[int]) -> None:
    def show(c: list[int]) -> str:
        deg = len(c) - 1
        return " + ".join(f"({a})*s^{deg - i}" for i, a in enumerate(c))

    n, d = parse_transfer_function(f"({show(num)})/({show(den)})")
    lead = den[0]
    assert np.allclose(n, np.array(num) / lead, rtol=1e-15)
    assert np.allclose(d, np.array(den) / lead, rtol=1e-15)
