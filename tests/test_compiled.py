"""The compiled-code path: the same numbers as the interpreter, one library per loop cached on
disk and reused by later processes, and a clean fallback where nothing can be compiled."""

import os
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

import rabc
from rabc.simulation import compiled
from rabc.study import example1, example2

needs_cc = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler")


@needs_cc
@pytest.mark.parametrize("example", [example1, example2])
def test_compiled_run_equals_the_interpreted_run_bit_for_bit(example):
    loop = example.loop("rabc")
    a = loop.simulate(10.0, compiled=False)
    b = loop.simulate(10.0, compiled=True, integrator="casadi")  # CasADi's CVODES, compiled
    assert a.success and b.success
    assert loop.library() is not None
    assert a.stats.nsteps == b.stats.nsteps and a.stats.nfev == b.stats.nfev
    for name in a.signals:  # the same operations in the same order
        np.testing.assert_array_equal(b.signals[name], a.signals[name], err_msg=name)
    ca_, cb = rabc.certify(loop, a), rabc.certify(loop, b)
    np.testing.assert_array_equal(ca_.margin_57, cb.margin_57)


@needs_cc
def test_one_library_serves_every_horizon_and_grid(tmp_path, monkeypatch):
    monkeypatch.setenv("RABC_CACHE_DIR", str(tmp_path))
    loop = example2.loop("rabc")
    for t_final, dt in ((1.0, 0.01), (3.0, 0.05), (2.5, 0.001)):
        assert loop.simulate(t_final, dt=dt).success
    libs = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("rabc-loop-"))
    assert len(libs) == 1, libs
    # another loop of the same structure (other numbers are inputs) finds it in the cache
    other = example2.loop("rabc", k=[100.0, 10.0])
    assert other.library().path == loop.library().path


_RUN = textwrap.dedent("""
    import rabc
    from rabc.study import example2
    loop = example2.loop("rabc")
    res = loop.simulate(2.0)
    print(rabc.certify(loop, res).ok, loop.library().path.name)
""")


@needs_cc
def test_a_second_process_does_not_compile_again(tmp_path):
    """A compiler wrapper logs every compilation: the second process makes none."""
    log = tmp_path / "compilations.log"
    cc = tmp_path / "cc"
    cc.write_text(f'#!/bin/sh\ncase " $* " in *" -shared "*) echo "$*" >> "{log}";; esac\n'
                  f'exec "{compiled.compiler()[0]}" "$@"\n')
    cc.chmod(0o755)
    env = {**os.environ, "CC": str(cc), "RABC_CACHE_DIR": str(tmp_path / "cache")}
    outs = []
    for _ in range(2):
        p = subprocess.run([sys.executable, "-c", _RUN], env=env, capture_output=True,
                           text=True, check=True)
        outs.append(p.stdout.split())
        outs[-1].append(len(log.read_text().splitlines()) if log.exists() else 0)
    (ok1, lib1, n1), (ok2, lib2, n2) = outs
    assert ok1 == ok2 == "True" and lib1 == lib2
    assert n1 == 3  # the loop's library, the certificate's and the health metrics' terms
    assert n2 == n1  # nothing compiled by the second process


def test_without_a_compiler_the_interpreter_is_used_with_one_notice(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, gcc or clang
    monkeypatch.delenv("CC", raising=False)
    loop = example1.loop("rabc")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = loop.simulate(1.0)
        loop.simulate(1.0)  # the loop does not try again
    notes = [w for w in caught if issubclass(w.category, rabc.CompiledCodeWarning)]
    assert len(notes) == 1 and "no C compiler found" in str(notes[0].message)
    assert res.success and loop.library() is None
    with pytest.raises(RuntimeError, match="no C compiler found"):
        example1.loop("rabc").simulate(1.0, compiled=True)


def test_compilation_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("RABC_COMPILE", "0")
    with pytest.warns(rabc.CompiledCodeWarning, match=r"\$RABC_COMPILE=0"):
        res = example2.loop("rabc").simulate(1.0)
    assert res.success


@needs_cc
def test_a_failing_compiler_falls_back_with_its_first_message(tmp_path, monkeypatch):
    cc = tmp_path / "cc"
    cc.write_text('#!/bin/sh\ncase " $* " in *" --version "*) echo "fake cc 1.0"; exit 0;; '
                  'esac\necho "lib.c: fatal error: out of memory" >&2\nexit 1\n')
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    monkeypatch.setenv("RABC_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.warns(rabc.CompiledCodeWarning, match="out of memory"):
        res = example1.loop("rabc").simulate(1.0)
    assert res.success
    assert not any((tmp_path / "cache").glob(".build-*"))  # no build folder left behind


@needs_cc
def test_code_too_large_is_interpreted_with_a_notice(monkeypatch):
    monkeypatch.setattr(compiled, "MAX_SOURCE_BYTES", 1000)
    with pytest.warns(rabc.CompiledCodeWarning, match="too large to compile quickly"):
        assert example1.loop("rabc").simulate(1.0).success


@needs_cc
def test_concurrent_first_compilations_leave_one_whole_library(tmp_path):
    env = {**os.environ, "RABC_CACHE_DIR": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", _RUN], env=env, stdout=subprocess.PIPE,
                              text=True) for _ in range(3)]
    outs = [p.communicate()[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert len({o[1] for o in outs}) == 1 and all(o[0] == "True" for o in outs)
    assert not list(tmp_path.glob(".build-*"))
    assert len(list(tmp_path.glob("rabc-loop-*"))) == 1
