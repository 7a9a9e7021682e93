"""Frequency responses and margins: closed forms and python-control."""

from __future__ import annotations

import control
import numpy as np
import pytest

from flexctl.balloon import model, preset
from flexctl.errors import ParameterError
from flexctl.lti.frequency import frequency_response, loop_responses, stability_margins


def test_frequency_response_closed_form() -> None:
    w = np.logspace(-2, 2, 50)
    fr = frequency_response(control.tf([1.0], [1.0, 1.0]), w)
    np.testing.assert_allclose(fr.response, 1.0 / (1j * w + 1.0), rtol=1e-13)
    np.testing.assert_allclose(fr.magnitude_db, -10 * np.log10(1 + w**2), atol=1e-10)
    np.testing.assert_allclose(fr.phase_deg, -np.degrees(np.arctan(w)), atol=1e-10)


def test_loop_responses_match_balloon_closed_loop_and_error() -> None:
    p = preset("30cm")
    w = np.logspace(-1, 1.5, 80)
    for form in ("full", "simplified"):
        lr = loop_responses(model.open_loop(p, 1.0, None, form), w)
        cl = frequency_response(model.closed_loop(p, 1.0, None, form), w)
        er = frequency_response(model.error_tf(p, 1.0, None, form), w)
        np.testing.assert_allclose(lr.output.response, cl.response, rtol=1e-10)
        np.testing.assert_allclose(lr.error.response, er.response, rtol=1e-10)
        np.testing.assert_allclose(lr.output.response + lr.error.response, 1.0, atol=1e-12)


def test_margins_textbook_cubic() -> None:
    # L = 1/(s (s+1)(s+2)): phase crossover at w = sqrt(2), gain margin 6
    m = stability_margins(control.tf([1.0], [1.0, 3.0, 2.0, 0.0]))
    assert m.gain_margin == pytest.approx(6.0, rel=1e-9)
    assert m.gain_margin_omega == pytest.approx(np.sqrt(2.0), rel=1e-9)
    assert m.gain_margin_db == pytest.approx(20 * np.log10(6.0), rel=1e-9)
    d = m.as_dict()
    assert set(d) >= {"gain_margin", "phase_margin_deg", "stability_margin"}


def test_bad_omega() -> None:
    with pytest.raises(ParameterError, match="omega"):
        frequency_response(control.tf([1.0], [1.0, 1.0]), [0.0, 1.0])
