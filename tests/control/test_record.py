"""Design-record loci: the fast eigenpair-residual locus vs the rlocus package's matrix form."""

from __future__ import annotations

import math

import numpy as np

from flexctl.control import lqg
from flexctl.control.loop import loop_model
from flexctl.control.record import _axis_locus
from flexctl.rlocus import parameter_locus
from flexctl.spacecraft import assemble, ets6_description


def test_axis_locus_equals_the_matrix_form_parameter_locus():
    desc = ets6_description()
    ctl, _ = lqg.design(desc, analyse=False)
    lm = loop_model(assemble(desc, math.pi), ctl)
    for axis in (0, 1):
        ours = _axis_locus(lm, axis)
        ref = parameter_locus(lambda k, a=axis: lm.axis_closed(a, k), 0.0, 2.0, form="matrix",
                              n_initial=17, max_rel_step=1.0)
        np.testing.assert_array_equal(ours.params, ref.params)
        np.testing.assert_allclose(ours.roots, ref.roots, atol=1e-12)
        assert np.max(ours.residuals) < 1e-12
        # at gain 1 the roots are the eigenvalues of the nominal closed loop
        i1 = int(np.argmin(np.abs(ours.params - 1.0)))
        assert ours.params[i1] == 1.0
        np.testing.assert_allclose(np.sort_complex(ours.roots[i1]),
                                   np.sort_complex(np.linalg.eigvals(lm.A_closed)), atol=1e-12)
