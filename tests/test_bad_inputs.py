"""A catalogue of bad inputs: each one is refused with a ValueError that names the parameter and
what is allowed, in the user's terms. And outputs are written atomically."""

import os
import re

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
import pytest

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    StrictFeedbackSystem,
    _io,
    lemma1_bound,
    phi_l,
    phi_r,
    plots,
    project,
    smooth_inverse,
    write_metrics_csv,
)
from rabc.paper import example1, example2
from rabc.projection import projection_integral


def raises(msg):
    return pytest.raises(ValueError, match="^" + re.escape(msg) + "$")


@pytest.fixture(scope="module")
def loop2():
    return example2.loop("rabc")


# -- dead-zone values -----------------------------------------------------------------------
@pytest.mark.parametrize("kw,msg", [
    (dict(mr=0.0), "mr must be > 0, got 0"),
    (dict(ml=-2.0), "ml must be > 0, got -2"),
    (dict(br=-0.5), "br must be >= 0, got -0.5"),
    (dict(bl=0.3), "bl must be <= 0, got 0.3"),
    (dict(mr=float("nan")), "mr must be finite, got nan"),
    (dict(ml=float("inf")), "ml must be finite, got inf"),
    (dict(br="one"), "br must be a real number, got 'one'"),
])
def test_invalid_deadzone_values(kw, msg):
    args = dict(mr=1.0, ml=1.0, br=1.0, bl=-1.0)
    args.update(kw)
    with raises(msg):
        DeadZone(**args)


def test_deadzone_model_slope_bounds():
    with raises("m_min must be > 0, got 0"):
        DeadZoneModel.all_unknown(0.0, 2.0, 1.0)


def test_known_slope_must_be_positive():
    with raises("mr must be > 0, got 0"):
        DeadZoneModel.known_slopes(0.0, 1.0)


def test_true_deadzone_must_fit_the_model():
    with raises("the dead-zone DeadZone(mr=1.0, ml=1.0, br=1.0, bl=-2.0) does not fit the "
                "controller's dead-zone model (symmetric: known θ_d entries [1.0, 0.0, 1.0, "
                "0.0]); check the known slopes or the symmetry of the breakpoints"):
        Plant(example1.system(), theta=[1.0], deadzone=DeadZone(1.0, 1.0, 1.0, -2.0), x0=[0.0])


def test_run_override_of_a_deadzone_value(loop2):
    with raises("br must be >= 0, got -1"):
        loop2.simulate(1.0, params={"br": -1.0})


def test_inverse_refuses_a_nonpositive_slope_estimate():
    with raises("theta_d_hat[0] (the slope estimate m̂_r) must be > 0: the inverse divides by "
                "it; got 0"):
        smooth_inverse(1.0, [0.0, 1.0, 1.0, -1.0], 0.1)


# -- inverted boxes -----------------------------------------------------------------------------
def test_inverted_theta_box():
    with raises("theta_min[0] = 3 exceeds theta_max[0] = 1; a box needs theta_min <= theta_max"):
        StrictFeedbackSystem(1, lambda x, t: [[x[0]]], [3.0], [1.0], DeadZoneModel.symmetric(1.0))


def test_inverted_Theta_box():
    with raises("Theta_min[1] = 5 exceeds Theta_max[1] = 2; a box needs Theta_min <= Theta_max"):
        example2.rabc(Theta_min=[0.0, 5.0], Theta_max=[1.0, 2.0]).synthesize(example2.system())


def test_inverted_eta_box():
    with raises("eta_min[0] = 1 exceeds eta_max[0] = 0; a box needs eta_min <= eta_max"):
        DeadZoneModel(A=[[1.0], [0.0], [0.0], [0.0]], a=[0.0, 0.0, 1.0, 0.0], names=("mr",),
                      eta_min=[1.0], eta_max=[0.0])


def test_inverted_slope_box():
    with raises("m_min = 2 exceeds m_max = 1"):
        DeadZoneModel.all_unknown(2.0, 1.0, 1.0)


def test_inverted_projection_box():
    with raises("the projection box is inverted: lo = 1.0 exceeds hi = 0.0; a box needs lo <= hi"):
        project(0.5, 1.0, 0.0, 0.1, 1)


def test_negative_Theta_min():
    with raises("Theta_min[0] must be >= 0 (Θ bounds a magnitude), got -1"):
        example2.rabc(Theta_min=-1.0).synthesize(example2.system())


def test_initial_estimate_outside_its_box():
    with raises("theta_hat0[0] = 20 lies outside its box [0, 10]"):
        example2.rabc(theta_hat0=20.0).synthesize(example2.system())


# -- wrong lengths ------------------------------------------------------------------------------
def test_gain_vector_of_wrong_length():
    with raises("k must have length 2, got 3"):
        example2.rabc(k=[1.0, 2.0, 3.0]).synthesize(example2.system())


def test_rate_vector_of_wrong_length():
    with raises("Gamma must have length 1, got 2"):
        example2.rabc(Gamma=[1.0, 2.0]).synthesize(example2.system())


def test_delta_sequence_of_wrong_length():
    with raises("delta must be a Delta or a sequence of n = 2 Delta"):
        example2.rabc(delta=[Delta()]).synthesize(example2.system())


def test_theta_box_of_wrong_length():
    with raises("theta_min must have length 1, got 2"):
        StrictFeedbackSystem(1, lambda x, t: [[x[0]]], [0.0, 1.0], [1.0],
                             DeadZoneModel.symmetric(1.0))


def test_regressor_rows_of_wrong_number():
    with raises("phi must return n = 2 rows (one per step), got 1"):
        StrictFeedbackSystem(2, lambda x, t: [[x[0]]], [0.0], [1.0], DeadZoneModel.symmetric(1.0))


def test_true_theta_of_wrong_length():
    with raises("theta must have length 1, got 2"):
        Plant(example2.system(), theta=[1.0, 2.0], deadzone=DeadZone(1.0, 1.0, 5.0, -3.0),
              x0=[0.0, 0.0])


def test_initial_state_of_wrong_length():
    with raises("x0 must have length 2, got 3"):
        Plant(example2.system(), theta=[3.0], deadzone=DeadZone(1.0, 1.0, 5.0, -3.0),
              x0=[0.0, 0.0, 0.0])


def test_disturbance_of_wrong_length():
    with raises("disturbance must return n = 2 entries, got 1"):
        Plant(example2.system(), theta=[3.0], deadzone=DeadZone(1.0, 1.0, 5.0, -3.0),
              x0=[0.0, 0.0], disturbance=lambda x, t: [ca.sin(t)])


def test_simulation_initial_state_of_wrong_length(loop2):
    with raises("x0 must have length 2, got 1"):
        loop2.simulate(1.0, x0=[0.0])


def test_run_override_of_wrong_length(loop2):
    with raises("k must have length 2, got 3"):
        loop2.simulate(1.0, params={"k": [1.0, 2.0, 3.0]})


def test_deadzone_model_matrix_of_wrong_shape():
    with raises("A must have 4 rows (one per entry of θ_d), got shape (3, 1)"):
        DeadZoneModel(A=[[1.0], [0.0], [0.0]], a=[0.0] * 4, names=("x",))


# -- non-positive ε, δ, gains, tolerances ---------------------------------------------------------
@pytest.mark.parametrize("eps", [0.0, -0.1])
def test_nonpositive_eps_at_synthesis(eps):
    with raises(f"eps must be > 0, got {eps:g}"):
        example2.rabc(eps=eps).synthesize(example2.system())


@pytest.mark.parametrize("fn", [phi_r, phi_l])
def test_nonpositive_eps_in_the_indicators(fn):
    with raises("eps must be > 0, got 0"):
        fn(0.0, 0.0)


def test_nonpositive_eps_in_the_inverse():
    with raises("eps must be > 0, got -0.01"):
        smooth_inverse(1.0, DeadZone(1.0, 1.0, 1.0, -1.0).theta_d, -0.01)


def test_nonpositive_eps_in_lemma1():
    with raises("eps must be > 0, got 0"):
        lemma1_bound(0.0, DeadZone(1.0, 1.0, 1.0, -1.0), 0.0)


@pytest.mark.parametrize("field,value", [("a3", 0.0), ("a1", -1.0), ("a2", 0.0)])
def test_nonpositive_delta(field, value):
    with raises(f"delta.{field} must be > 0, got {value:g}"):
        Delta(**{field: value})


def test_delta_of_wrong_type():
    with raises("delta must be a Delta or a sequence of n = 1 Delta"):
        RABC(k=1.0, delta="5000/(t^2+1)").synthesize(example1.system())


@pytest.mark.parametrize("name", ["k", "c", "k_s", "Gamma", "gamma", "M", "width_theta",
                                  "width_Theta"])
def test_nonpositive_gains(name):
    with raises(f"{name}[0] must be > 0, got 0"):
        example2.rabc(**{name: 0.0}).synthesize(example2.system())


def test_run_override_of_a_gain(loop2):
    with raises("k[0] must be > 0, got -1"):
        loop2.simulate(1.0, params={"k": [-1.0, 20.0]})


def test_nonpositive_projection_width():
    with raises("the projection width must be finite and > 0, got 0.0"):
        project(0.5, 0.0, 1.0, 0.0, 1)
    with raises("the projection width must be finite and > 0, got -1.0"):
        projection_integral(0.5, 0.2, 0.0, 1.0, -1.0, 1)


@pytest.mark.parametrize("kw,msg", [
    (dict(dt=0.0), "dt must be > 0, got 0"),
    (dict(rtol=-1e-8), "rtol must be > 0, got -1e-08"),
    (dict(atol=0.0), "atol must be > 0, got 0"),
    (dict(state_bound=0.0), "state_bound must be > 0, got 0"),
    (dict(state_bound={"x1": -1.0}), "state_bound['x1'] must be > 0, got -1"),
    (dict(max_steps=0), "max_steps must be >= 1, got 0"),
    (dict(chunks=0), "chunks must be >= 1, got 0"),
])
def test_nonpositive_simulation_settings(loop2, kw, msg):
    with raises(msg):
        loop2.simulate(1.0, **kw)


def test_order_must_be_a_positive_integer():
    with raises("n (the order) must be an integer >= 1, got 0"):
        StrictFeedbackSystem(0, lambda x, t: [[x[0]]], [0.0], [1.0], DeadZoneModel.symmetric(1.0))


# -- a reference that is not differentiable enough ----------------------------------------------
def test_reference_with_abs_at_order_2():
    ref = Reference(lambda t: ca.sin(t) * ca.fabs(ca.sin(t)), text="sin(t)*abs(sin(t))")
    with raises("reference 'sin(t)*abs(sin(t))' is not differentiable enough: a controller of "
                "order 2 needs 2 continuous derivatives of y_d, but y_d itself uses abs; use a "
                "smooth expression (e.g. sqrt(x^2 + c) instead of abs(x))"):
        ClosedLoop(example2.plant(), example2.rabc().synthesize(example2.system()), ref)


def test_reference_with_a_kink_in_its_derivative():
    # C¹ but not C²: fine for order 1, not for a third-order design (it needs y_d''')
    ref = Reference(lambda t: ca.fmax(t, 0) ** 2, text="max(t, 0)^2")
    with raises("reference 'max(t, 0)^2' is not differentiable enough: a controller of order 3 "
                "needs 3 continuous derivatives of y_d, but y_d itself uses max; use a smooth "
                "expression (e.g. sqrt(x^2 + c) instead of abs(x))"):
        ref.expressions(3)


def test_reference_must_be_callable():
    with raises("reference must be a callable of t, got 3"):
        Reference(3)


# -- t_final <= 0 ---------------------------------------------------------------------------------
@pytest.mark.parametrize("t_final,msg", [
    (0.0, "t_final must be > 0, got 0"),
    (-1.0, "t_final must be > 0, got -1"),
    (float("nan"), "t_final must be finite, got nan"),
    ("80 s", "t_final must be a real number, got '80 s'"),
])
def test_nonpositive_horizon(loop2, t_final, msg):
    with raises(msg):
        loop2.simulate(t_final)


# -- output folders -------------------------------------------------------------------------------
def test_output_folder_under_a_regular_file(tmp_path):
    # chmod does not stop root; a path under a regular file cannot be created by anyone
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    target = blocker / "out"
    with raises(f"output folder {str(target)!r} is not writable: Not a directory"):
        _io.ensure_writable_dir(target)


def test_output_folder_that_is_a_file(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with raises(f"output folder {str(blocker)!r} exists and is not a folder"):
        _io.ensure_writable_dir(blocker)


def test_reproduce_checks_its_folder_before_simulating(tmp_path, monkeypatch):
    from rabc import reproduce as rep

    def no_runs(*a, **k):
        raise AssertionError("simulated before checking the output folder")

    monkeypatch.setattr(rep, "run_example", no_runs)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with raises(f"output folder {str(blocker / 'out')!r} is not writable: Not a directory"):
        rep.reproduce(blocker / "out")


# -- atomic output --------------------------------------------------------------------------------
class _Crash(Exception):
    pass


@pytest.fixture
def small_result():
    return example1.loop("rabc").simulate(0.2)


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_crash_while_writing_metrics_leaves_no_partial_file(tmp_path, monkeypatch, small_result):
    target = tmp_path / "metrics.csv"
    real_open = open

    def half_then_crash(path, *a, **k):
        fh = real_open(path, *a, **k)

        class Half:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                fh.close()
                return False

            def write(self, text):
                fh.write(text[: len(text) // 2])
                fh.flush()
                raise _Crash("disk full")

        return Half()

    monkeypatch.setattr(_io, "open", half_then_crash, raising=False)
    with pytest.raises(_Crash):
        write_metrics_csv(target, [small_result])
    assert not target.exists()
    assert _leftovers(tmp_path) == []


def test_crash_while_replacing_keeps_the_previous_metrics(tmp_path, monkeypatch, small_result):
    target = tmp_path / "metrics.csv"
    write_metrics_csv(target, [small_result])
    before = target.read_bytes()

    def crash(*a, **k):
        raise _Crash("killed")

    monkeypatch.setattr(_io.os, "replace", crash)
    with pytest.raises(_Crash):
        write_metrics_csv(target, [small_result, small_result])
    assert target.read_bytes() == before
    assert _leftovers(tmp_path) == []


def test_crash_while_saving_a_figure_leaves_no_partial_file(tmp_path, small_result):
    target = tmp_path / "fig1.png"
    target.write_bytes(b"previous figure")
    fig = plots.fig_reference(small_result)
    real_savefig = fig.savefig

    def half_then_crash(path, **kw):
        real_savefig(path, **kw)
        size = os.path.getsize(path)
        with open(path, "r+b") as fh:
            fh.truncate(size // 2)
        raise _Crash("killed while writing")

    fig.savefig = half_then_crash
    with pytest.raises(_Crash):
        plots.save(fig, target)
    plt.close(fig)
    assert target.read_bytes() == b"previous figure"
    assert _leftovers(tmp_path) == []


def test_figure_is_written_whole(tmp_path, small_result):
    target = tmp_path / "fig1.png"
    plots.save(plots.fig_reference(small_result), target)
    data = target.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")
    assert _leftovers(tmp_path) == []


def test_signal_csv_is_written_atomically(tmp_path, monkeypatch, small_result):
    target = tmp_path / "signals.csv"

    def crash(*a, **k):
        raise _Crash("killed")

    monkeypatch.setattr(_io.os, "replace", crash)
    with pytest.raises(_Crash):
        small_result.to_csv(target)
    assert not target.exists() and _leftovers(tmp_path) == []
    monkeypatch.undo()
    small_result.to_csv(target, ["z1", "v"])
    rows = target.read_text().splitlines()
    assert rows[0] == "time,z1,v" and len(rows) == small_result.time.size + 1
    assert np.isclose(float(rows[-1].split(",")[1]), small_result["z1"][-1])
