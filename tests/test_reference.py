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


# -- set-point references ------------------------------------------------------------------
def _sample(ref, order, t):
    f = ref.derivatives(order)
    return np.asarray(f.map(t.size)(t.reshape(1, -1)))


@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("rate, accel", [(0.02, 0.005), (0.02, None), (None, 0.005),
                                         (1.0, 0.005)])
def test_a_setpoint_keeps_its_rate_and_acceleration_limits_and_arrives(n, rate, accel):
    steps = [[0, 0.1], [10, 0.62], [70, -0.3]]
    ref = Reference.setpoint(steps, rate=rate, accel=accel, order=n)
    t = np.linspace(0.0, 200.0, 200001)
    d = _sample(ref, 2, t)
    y, yd1, yd2 = d
    assert y[0] == 0.1 and y[t <= 10].max() == y[t <= 10].min() == 0.1
    assert abs(y[-1] + 0.3) < 1e-12
    tol = 1e-9
    if rate is not None:
        assert np.abs(yd1).max() <= rate * (1 + tol)
    if accel is not None:
        assert np.abs(yd2).max() <= accel * (1 + tol)
    # the value is the integral of the rate (an independent check of the closed form)
    integ = 0.1 + np.concatenate([[0.0], np.cumsum(0.5 * (yd1[1:] + yd1[:-1]) * np.diff(t))])
    np.testing.assert_allclose(y, integ, atol=1e-8)
    # each move runs at the highest rate the limits allow, between its start and its end
    for mv in ref.moves:
        seg = (t >= mv.start) & (t <= mv.end)
        assert np.abs(yd1[seg]).max() == pytest.approx(mv.peak_rate, rel=1e-6)
        assert np.abs(yd2[seg]).max() == pytest.approx(mv.peak_accel, rel=1e-3)
        assert (rate is not None and mv.peak_rate == pytest.approx(rate)) or \
            (accel is not None and mv.peak_accel == pytest.approx(accel, rel=1e-12))
        assert np.all(yd1[(t > mv.end + 1e-6) & (t < mv.end + 1)] == 0)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_a_setpoint_has_n_plus_one_continuous_derivatives_and_no_more(n):
    ref = Reference.setpoint([[0, 0.0], [2, 1.0]], rate=0.5, accel=0.4, order=n)
    mv = ref.moves[0]
    joins = [mv.start, mv.start + mv.T_a, mv.start + mv.T_c, mv.end]
    h = 1e-7
    tt = ca.SX.sym("t")
    ex = ref.expressions(n + 1, tt)
    f = ca.Function("f", [tt], [ca.vertcat(*ex, ca.jacobian(ex[-1], tt))])  # … y_d^(n+2)
    jumps = []
    for tj in joins:
        left = np.asarray(f(tj - h)).ravel()
        right = np.asarray(f(tj + h)).ravel()
        assert np.all(np.isfinite(left)) and np.all(np.isfinite(right))
        scale = np.abs(np.asarray(f.map(200)(np.linspace(0, mv.end + 1, 200).reshape(1, -1))))
        jump = np.abs(right - left) / (scale.max(axis=1) + 1e-300)
        assert np.all(jump[:n + 2] < 1e-4), (tj, jump)  # y_d … y_d^(n+1) continuous
        jumps.append(jump[n + 2])
    assert max(jumps) > 1e-2  # y_d^(n+2) jumps at a join: the order is the one claimed
    # the order a controller asks for is allowed; beyond C^(n+1) it is refused
    ref.expressions(n + 1)
    with pytest.raises(ValueError, match="not differentiable enough.*C\\^" + str(n + 1)):
        ref.expressions(n + 3)


def test_wrap_takes_the_shortest_way_and_starts_from_the_wrapped_error():
    import math
    # 3.0 rad to -3.0 rad: 0.283 rad the short way round, not 6 rad back
    ref = Reference.setpoint([[0, 3.0], [5, -3.0]], rate=0.1, order=2, wrap=math.pi)
    (mv,) = ref.moves
    assert mv.to - mv.frm == pytest.approx(2 * math.pi - 6.0)
    assert math.cos(float(ref(100.0)[0])) == pytest.approx(math.cos(-3.0))
    # the initial heading -3.1: z1(0) = y0 - y_d(0) is the wrapped difference
    y0 = -3.1
    ref = Reference.setpoint([[0, 3.0]], rate=0.1, order=2, wrap=math.pi, y0=y0)
    e = y0 - float(ref(0.0)[0])
    assert e == pytest.approx(math.atan2(math.sin(y0 - 3.0), math.cos(y0 - 3.0)))
    assert abs(e) < math.pi
    # without wrap the same file goes the long way
    ref = Reference.setpoint([[0, 3.0], [5, -3.0]], rate=0.1, order=2)
    assert ref.moves[0].to - ref.moves[0].frm == -6.0


@pytest.mark.parametrize("kw, pattern", [
    (dict(steps=[[0, 0.0], [1, 1.0]]), "needs rate or accel"),
    (dict(steps=[[0, 0.0], [1, 1.0], [2, 0.0]], rate=0.1), r"the move at t = 2 s starts "
                                                            r"before the previous one ends"),
    (dict(steps=[[2, 0.0], [1, 1.0]], rate=0.1), "increase"),
    (dict(steps=[[0, 0.0]], rate=-1.0), "rate must be a finite number > 0"),
])
def test_setpoint_refusals(kw, pattern):
    with pytest.raises(ValueError, match=pattern):
        Reference.setpoint(order=2, **kw)


def test_a_setpoint_without_a_pair_at_zero_starts_from_zero():
    ref = Reference.setpoint([[5, 2.0]], rate=0.5, order=1)
    assert float(ref(0.0)[0]) == 0.0 and float(ref(5.0)[0]) == 0.0
    assert float(ref(100.0)[0]) == pytest.approx(2.0, abs=1e-12)
    assert ref.moves[0].start == 5.0 and ref.moves[0].end == pytest.approx(5.0 + 2 * 4.0)
