"""The compiled closed loop and the vectorised signal evaluation give the same numbers."""

import shutil
import warnings

import numpy as np
import pytest

from rabc import ClosedLoop
from rabc.paper import example1

RTOL, ATOL = 1e-8, 1e-10  # the study's CVODES tolerances


def _loop(**kw):
    s = example1.system()
    return ClosedLoop(example1.plant(s), example1.rabc().synthesize(s), example1.reference(),
                      **kw)


@pytest.mark.skipif(not (shutil.which("gcc") or shutil.which("cc")), reason="no C compiler")
def test_jit_run_equals_the_interpreted_run():
    plain, fast = _loop(), _loop(jit=True)
    assert fast.jit and not plain.jit
    # one chunk: one integrator, compiled once
    a = plain.simulate(5.0, rtol=RTOL, atol=ATOL, chunks=1)
    b = fast.simulate(5.0, rtol=RTOL, atol=ATOL, chunks=1)
    assert a.success and b.success
    assert a.stats["nsteps"] == b.stats["nsteps"]
    # the same operations in the same order: equal far below the integration tolerance (in
    # practice bit for bit)
    for name in a.signals:
        np.testing.assert_allclose(b.signals[name], a.signals[name], rtol=1e-3 * RTOL,
                                   atol=1e-3 * ATOL, err_msg=name)


def test_jit_without_a_compiler_warns_and_stays_interpreted(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # no gcc, no cc
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loop = _loop(jit=True)
    assert not loop.jit
    assert any(issubclass(w.category, RuntimeWarning) and "jit=True" in str(w.message)
               for w in caught)
    assert loop.simulate(0.5).success


def test_signals_on_matches_pointwise_evaluation():
    loop = _loop()
    res = loop.simulate(1.0, dt=0.05)
    S = np.vstack([res.signals[nm] for nm in loop.state_names])
    P = loop.pack()
    P[0] = 3.0  # the chunk start is ignored: times are absolute
    out = loop.signals_on(res.time, S, P)
    P[0] = 0.0
    for j in (0, 7, res.time.size - 1):
        ref = np.asarray(loop.signals_fn(res.time[j], S[:, j], P)).ravel()
        np.testing.assert_array_equal(out[:, j], ref)
    assert out.shape == (len(loop.signal_names), res.time.size)
