"""The reference and its derivatives by AD."""

import casadi as ca
import numpy as np
import pytest

from rabc import Reference


def test_derivatives_match_closed_form():
    ref = Reference(lambda t: ca.sin(2 * t) + t**3)
    f = ref.derivatives(4)
    for t in (0.0, 0.7, 3.1):
        d = np.asarray(f(t)).ravel()
        expected = [np.sin(2 * t) + t**3, 2 * np.cos(2 * t) + 3 * t**2,
                    -4 * np.sin(2 * t) + 6 * t, -8 * np.cos(2 * t) + 6, 16 * np.sin(2 * t)]
        np.testing.assert_allclose(d, expected, rtol=1e-12, atol=1e-12)


def test_paper_reference_against_finite_differences():
    from rabc.study.common import reference

    ref = reference()
    f = ref.derivatives(3)
    h = 1e-4
    for t in (0.5, 2.0, 7.3):
        d = np.asarray(f(t)).ravel()
        for k in range(3):
            fd = (float(f(t + h)[k]) - float(f(t - h)[k])) / (2 * h)
            assert d[k + 1] == pytest.approx(fd, rel=1e-6, abs=1e-8)


def test_nonsmooth_reference_rejected_at_the_order_that_needs_it():
    ref = Reference(lambda t: ca.fabs(t - 1) * t, text="abs(t - 1)*t")
    ref.expressions(0)  # fine: y_d itself is continuous
    with pytest.raises(ValueError, match=r"needs 2 continuous derivatives of y_d, but y_d itself "
                                         r"uses abs"):
        ref.expressions(2)


def test_reference_vectorised_call():
    ref = Reference(lambda t: 2 * t)
    np.testing.assert_allclose(ref([0.0, 1.0, 2.5]), [0.0, 2.0, 5.0])
