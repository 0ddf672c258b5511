"""Bad input raises ValueError naming the parameter and what is allowed — never a CasADi traceback."""

import casadi as ca
import pytest

from rabc import RABC, DeadZone, DeadZoneModel, Delta, StrictFeedbackSystem
from rabc.paper import example2


def sys2(**kw):
    args = dict(n=2, phi=lambda x, t: [[0 * x[0]], [-x[1]]], theta_min=[0.0], theta_max=[10.0],
                deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    args.update(kw)
    return StrictFeedbackSystem(**args)


@pytest.mark.parametrize("kw,msg", [
    (dict(mr=0.0, ml=1.0, br=1.0, bl=-1.0), "mr must be > 0, got 0"),
    (dict(mr=1.0, ml=-2.0, br=1.0, bl=-1.0), "ml must be > 0, got -2"),
    (dict(mr=1.0, ml=1.0, br=-0.5, bl=-1.0), "br must be >= 0, got -0.5"),
    (dict(mr=1.0, ml=1.0, br=1.0, bl=0.3), "bl must be <= 0, got 0.3"),
])
def test_deadzone_values(kw, msg):
    with pytest.raises(ValueError, match=msg):
        DeadZone(**kw)


def test_inverted_theta_box():
    with pytest.raises(ValueError, match=r"theta_min\[0\] = 3 exceeds theta_max\[0\] = 1"):
        sys2(theta_min=[3.0], theta_max=[1.0])


def test_inverted_Theta_box():
    with pytest.raises(ValueError, match=r"Theta_min\[1\] = 5 exceeds Theta_max\[1\] = 2"):
        RABC(k=[1.0, 1.0], Theta_min=[0.0, 5.0], Theta_max=[1.0, 2.0]).synthesize(sys2())


@pytest.mark.parametrize("eps", [0.0, -0.1])
def test_nonpositive_eps(eps):
    with pytest.raises(ValueError, match=f"eps must be > 0, got {eps:g}"):
        example2.rabc(eps=eps).synthesize(example2.system())


def test_regressor_rows_must_match_n():
    with pytest.raises(ValueError, match=r"phi must return n = 2 rows \(one per step\), got 1"):
        sys2(phi=lambda x, t: [[x[0]]])


def test_regressor_rows_must_match_p():
    with pytest.raises(ValueError, match="phi row 2 has 2 entries; every row must have p = 1"):
        sys2(phi=lambda x, t: [[x[0]], [x[1], x[0]]])


def test_regressor_must_be_strict_feedback():
    with pytest.raises(ValueError, match="phi row 1 depends on x2 or later"):
        sys2(phi=lambda x, t: [[x[1]], [x[0]]])


def test_gain_vector_of_wrong_length():
    with pytest.raises(ValueError, match="k must have length 2, got 3"):
        RABC(k=[1.0, 2.0, 3.0]).synthesize(sys2())


@pytest.mark.parametrize("name", ["k", "c", "k_s", "Gamma", "gamma", "M"])
def test_nonpositive_gains(name):
    with pytest.raises(ValueError, match=rf"{name}\[0\] must be > 0, got 0"):
        example2.rabc(**{name: 0.0}).synthesize(example2.system())


@pytest.mark.parametrize("field,value", [("a3", 0.0), ("a1", -1.0), ("a2", 0.0)])
def test_delta_must_be_positive(field, value):
    with pytest.raises(ValueError, match=f"delta.{field} must be > 0, got {value:g}"):
        Delta(**{field: value})


def test_initial_estimate_outside_its_box():
    with pytest.raises(ValueError, match=r"theta_hat0\[0\] = 20 lies outside its box \[0, 10\]"):
        example2.rabc(theta_hat0=20.0).synthesize(example2.system())


def test_simulation_arguments():
    loop = example2.loop("rabc")
    with pytest.raises(ValueError, match="t_final must be > 0, got 0"):
        loop.simulate(0.0)
    with pytest.raises(ValueError, match="unknown parameter"):
        loop.simulate(1.0, params={"kk": 1.0})
    with pytest.raises(ValueError, match="br must be >= 0, got -1"):
        loop.simulate(1.0, params={"br": -1.0})
    with pytest.raises(TypeError, match="unknown keyword argument"):
        loop.simulate(1.0, tolerance=1e-3)


def test_reference_errors_are_in_user_terms():
    from rabc import Reference

    with pytest.raises(ValueError, match="reference must be a scalar expression of t"):
        Reference(lambda t: ca.vertcat(t, t))
    with pytest.raises(ValueError, match="reference could not be built"):
        Reference(lambda t: t.undefined_attribute)
