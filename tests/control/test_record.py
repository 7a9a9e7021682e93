"""Design-record loci (rlocus parameter locus, matrix form, on the full loop)."""

from __future__ import annotations

import math

import numpy as np

from flexctl.control import freqshape
from flexctl.control.loop import loop_model
from flexctl.control.record import _axis_locus
from flexctl.spacecraft import assemble, ets6_description


def test_axis_locus_at_unit_gain_is_the_closed_loop():
    """Order-73 frequency-shaping loop (the one that took ~25 s per axis before the rlocus
    matrix-form residual became an eigenpair backward error): at k = 1 the locus roots are
    the nominal closed-loop eigenvalues, at k = 0 those of the loop with that axis open."""
    desc = ets6_description()
    ctl, _ = freqshape.design(desc, analyse=False)
    lm = loop_model(assemble(desc, math.pi), ctl)
    data = _axis_locus(lm, 0)
    assert data.params[0] == 0.0 and data.params[-1] == 2.0
    i1 = int(np.argmin(np.abs(data.params - 1.0)))
    assert data.params[i1] == 1.0
    np.testing.assert_allclose(np.sort_complex(data.roots[i1]),
                               np.sort_complex(np.linalg.eigvals(lm.A_closed)), atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(data.roots[0]),
                               np.sort_complex(np.linalg.eigvals(lm.axis_closed(0, 0.0))),
                               atol=1e-10)
    assert np.max(data.residuals) < 1e-10
