"""The native CVODES path (rabc's driver of the system's SUNDIALS) against CasADi's CVODES:
the same trajectories to the integration's own error, about the same steps, the same failure
reports; and without SUNDIALS a one-line notice and CasADi's results."""

import re
import warnings

import casadi as ca
import numpy as np
import pytest
from test_closedloop import third_order_loop  # the benchmark's third-order plant
from test_failures import first_order_loop, negate_command

import rabc
from rabc import ParameterError, SimOptions, Status
from rabc.simulation import compiled, native
from rabc.study import example1, example2

_FOUND = native.sundials()
needs_native = pytest.mark.skipif(
    not isinstance(_FOUND, native.Sundials) or compiled.compiler() is None
    or not compiled.enabled(),
    reason="native CVODES path not available here: " + (
        _FOUND if isinstance(_FOUND, str) else "no C compiler, or compilation turned off"))


def _cases():
    return [pytest.param(lambda: (example1.loop("rabc"), example1.scenario().options, 80.0),
                         id="example1"),
            pytest.param(lambda: (example2.loop("rabc"), example2.scenario().options, 80.0),
                         id="example2"),
            pytest.param(lambda: (third_order_loop(), SimOptions(), 20.0),
                         id="third-order")]


@needs_native
@pytest.mark.parametrize("case", _cases())
def test_native_and_casadi_paths_agree_to_the_integration_error(case):
    loop, opts, T = case()
    res = {k: loop.simulate(T, options=opts.replace(integrator=k)) for k in ("native", "casadi")}
    assert all(r.success for r in res.values()), {k: r.message for k, r in res.items()}
    assert loop.native(opts.integrator) is not None
    # a reference a thousand times tighter; errors in units of the tolerance on each state,
    # rtol·max|x| + atol (several states cross zero, where rtol·|x| alone would vanish)
    ref = loop.simulate(T, options=opts.replace(integrator="casadi", rtol=opts.rtol * 1e-3,
                                                atol=opts.atol * 1e-3, max_steps=10**8)).states
    unit = opts.rtol * np.abs(ref).max(axis=1) + opts.atol
    err_casadi = (np.abs(res["casadi"].states - ref).max(axis=1)) / unit
    diff = (np.abs(res["native"].states - res["casadi"].states).max(axis=1)) / unit
    # the paths differ by no more than twice the CasADi path's own global error, state by
    # state (measured: at most 1.03 times; a wrong term or parameter would be orders more)
    assert (diff <= 2.0 * err_casadi).all(), dict(zip(loop.state_names, diff / err_casadi,
                                                        strict=True))
    a, b = res["native"].stats, res["casadi"].stats
    assert abs(a.nsteps / b.nsteps - 1) <= 0.05, (a, b)
    assert abs(a.nfev / b.nfev - 1) <= 0.05, (a, b)
    assert a.njev == a.nlu  # a fresh Jacobian at every linear-solver setup, as CasADi's
    assert a.n_newton_iterations >= a.nsteps and a.wall_s > 0
    for name in res["native"].signals:  # signals come from the same compiled functions
        assert res["native"].signals[name].shape == res["casadi"].signals[name].shape


def _masked(message: str) -> str:
    return re.sub(r"[-+]?\d[\d.e+-]*", "#", message)


FAILURES = {
    "state bound": (lambda: negate_command(example1.loop("rabc")), 10.0, {},
                    Status.STATE_BOUND),
    "one state's bound": (lambda: example1.loop("rabc"), 10.0, {"state_bound": {"x1": 0.6}},
                          Status.STATE_BOUND),
    "NaN in a signal": (lambda: first_order_loop(disturbance=lambda x, t: [ca.sqrt(1 - t)]),
                        3.0, {}, Status.NONFINITE),
    "escape": (lambda: first_order_loop(disturbance=lambda x, t: [ca.exp(x[0] ** 2)], x0=1.0),
               10.0, {}, Status.INTEGRATOR_FAILURE),
    "budget of an output step": (lambda: example1.loop("rabc"), 5.0,
                                 {"dt": 1.0, "max_steps": 60}, Status.STEP_BUDGET),
    "budget of the run": (lambda: example1.loop("rabc"), 5.0, {"max_steps": 50},
                          Status.STEP_BUDGET),
}


@needs_native
@pytest.mark.parametrize("name", list(FAILURES))
def test_failures_are_reported_identically(name):
    make, T, kw, status = FAILURES[name]
    loop = make()
    a = loop.simulate(T, integrator="native", **kw)
    b = loop.simulate(T, integrator="casadi", **kw)
    assert a.status == b.status == status, (a.message, b.message)
    assert _masked(a.message) == _masked(b.message), (a.message, b.message)
    # the first time named (where it happened) agrees to an output step
    ta, tb = (float(re.search(r"t = ([0-9.e+-]+) s", r.message).group(1)) for r in (a, b))
    assert abs(ta - tb) <= a.options.dt + 1e-9, (a.message, b.message)
    assert abs(a.time.size - b.time.size) <= 1
    if status == Status.STATE_BOUND:  # found on the output grid: the same point
        assert a.message == b.message


@needs_native
def test_the_wall_clock_limit_stops_between_output_intervals():
    loop = example2.loop("rabc")
    drv = loop.native()
    assert drv is not None and drv.version == _FOUND.version
    s0, P = loop.initial_state(), loop.pack()
    tout = np.linspace(0.01, 80.0, 8000)
    out = np.full((s0.size, tout.size), np.nan, order="F")
    st, flag = drv(0.0, tout, s0, P, 1e-8, 1e-10, 10_000, out, wall_limit=1e-7)
    assert flag == native.WALL_CLOCK_FLAG and st["done"] < tout.size
    assert np.isfinite(out[:, :st["done"]]).all() and np.isnan(out[:, st["done"]:]).all()
    st, flag = drv(0.0, tout, s0, P, 1e-8, 1e-10, 10_000, out, wall_limit=60.0)
    assert flag is None and st["done"] == tout.size and np.isfinite(out).all()
    with pytest.raises(ValueError, match="Fortran-ordered"):
        drv(0.0, tout, s0, P, 1e-8, 1e-10, 10_000, np.zeros((tout.size, s0.size)))


def test_the_integrator_option_is_validated():
    assert SimOptions().integrator == "auto"
    with pytest.raises(ParameterError, match="integrator must be one of auto, native, casadi"):
        SimOptions(integrator="scipy")
    with pytest.raises(ParameterError, match="cannot be combined with compiled=False"):
        SimOptions(integrator="native", compiled=False)


def test_without_sundials_a_notice_and_casadi_results(tmp_path, monkeypatch):
    """$RABC_SUNDIALS_DIR naming a folder without SUNDIALS stands for a machine without it."""
    monkeypatch.setenv("RABC_SUNDIALS_DIR", str(tmp_path))
    monkeypatch.setenv("RABC_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_NOTICED", set())  # a process that has not said it yet
    assert native.sundials() == "SUNDIALS CVODES was not found"
    loop = example1.loop("rabc")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = loop.simulate(5.0)
    notes = [str(w.message) for w in caught if issubclass(w.category,
                                                          rabc.NativeIntegratorWarning)]
    assert len(notes) == 1 and "\n" not in notes[0], notes
    assert notes[0].startswith("SUNDIALS CVODES was not found: continuous runs use "
                               "CasADi's CVODES"), notes[0]
    assert "libsundials-dev" in notes[0]
    ref = loop.simulate(5.0, integrator="casadi")
    assert res.success and res.stats.nsteps == ref.stats.nsteps
    np.testing.assert_array_equal(res.states, ref.states)
    with pytest.warns(rabc.NativeIntegratorWarning):  # asking for it explicitly: the same
        assert loop.simulate(1.0, integrator="native").success


def test_an_unsupported_version_is_named(tmp_path, monkeypatch):
    (tmp_path / "include" / "cvodes").mkdir(parents=True)
    (tmp_path / "include" / "sundials").mkdir()
    (tmp_path / "include" / "cvodes" / "cvodes.h").write_text("")
    (tmp_path / "include" / "sundials" / "sundials_config.h").write_text(
        '#define SUNDIALS_VERSION "5.7.0"\n')
    (tmp_path / "lib").mkdir()
    for lib in native._LIBS:
        (tmp_path / "lib" / f"lib{lib}.so").write_text("")
    monkeypatch.setenv("RABC_SUNDIALS_DIR", str(tmp_path))
    why = native.sundials()
    assert why == f"SUNDIALS 5.7.0 in {tmp_path} is not supported (CVODES 6.x or 7.x is)"
