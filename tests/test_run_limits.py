"""Runs too large to hold, initial states outside the state bound: refused from the file (or the
option) with the limit and the number, before anything is built, allocated or written."""

from __future__ import annotations

import re
import time

import pytest

from rabc import ParameterError, simulate
from rabc.cli import main
from rabc.scenarios import ScenarioError, loads
from rabc.simulation.sampled import simulate_sampled
from rabc.simulation.sizes import MAX_POINTS, check_points
from rabc.study import example2

BASE = 'base = "example2"\n'


def _refused(tmp_path, capsys, text: str, argv=(), command="simulate") -> str:
    f = tmp_path / "s.toml"
    f.write_text(BASE + text)
    out = tmp_path / "deep" / "o"
    t0 = time.perf_counter()
    extra = ["--out", str(out)] if command == "simulate" else []
    assert main([command, str(f), *extra, *argv]) == 2
    assert time.perf_counter() - t0 < 10.0  # refused from the file: no synthesis, no run
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "internal error" not in err, err
    assert not (tmp_path / "deep").exists()
    return err


@pytest.mark.parametrize("text, argv, key, number", [
    ("[simulation]\nt_final = 1e308\n", (), "simulation.t_final: t_final = 1e+308", "inf"),
    ("", ("--t-final", "1e308"), "--t-final 1e+308", "inf"),
    ("[simulation]\ndt = 1e-12\n", (), "simulation.dt: dt = 1e-12", "8e+13"),
    ("[simulation]\nsample_time = 1e-9\n", (), "simulation.sample_time: sample_time = 1e-09",
     "8e+10"),
    ("", ("--sample-time", "1e-300", "--truncate"), "--sample-time 1e-300", "8e+301"),
])
def test_a_run_with_too_many_output_points_is_refused_with_the_limit_and_the_number(
        tmp_path, capsys, text, argv, key, number):
    err = _refused(tmp_path, capsys, text, argv)
    assert key in err, err
    assert f"gives {number} output points" in err, err
    assert "at most 10 000 000 are allowed" in err, err


@pytest.mark.parametrize("text", ["[simulation]\nt_final = 1e308\n",
                                  "[simulation]\ndt = 1e-12\n",
                                  "[simulation]\nsample_time = 1e-9\n",
                                  "[plant]\nx0 = [1e308, 0.0]\n"])
def test_rabc_check_refuses_the_same_files(tmp_path, capsys, text):
    _refused(tmp_path, capsys, text, command="check")


def test_a_grid_within_the_points_but_beyond_the_memory_is_refused_with_its_size():
    # 9e6 points are within the limit of points; of 39 signals (a 12th-order plant) they take
    # 9e6 × 39 × 8 bytes = 2.81 GB, beyond 2 GiB
    assert MAX_POINTS > 9_000_001
    with pytest.raises(ParameterError, match=r"dt = 1e-05 gives 9e\+06 output points \(t_final "
                                             r"/ dt = 90 / 1e-05\) of 39 signals, about 2\.81 GB "
                                             r"of memory; at most 2\.15 GB is allowed"):
        check_points(90.0, 1e-5, columns=39)


def test_an_initial_state_beyond_the_state_bound_is_refused_naming_it(tmp_path, capsys):
    err = _refused(tmp_path, capsys, "[plant]\nx0 = [1e308, 0.0]\n")
    assert re.search(r"s\.toml:\d+:\d+: plant\.x0\[0\]: x1\(0\) = 1e\+308 is beyond "
                     r"state_bound = 1e\+08", err), err
    with pytest.raises(ScenarioError, match=r"plant\.x0\[1\]: x2\(0\) = 4 is beyond "
                                            r"state_bound = 3"):
        loads(BASE + "[plant]\nx0 = [0.0, 4.0]\n[simulation]\nstate_bound = { x2 = 3.0 }\n")


def test_the_library_refuses_a_grid_too_large_before_allocating_it():
    loop = example2.loop("rabc")
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match=r"dt = 0\.01 gives inf output points"):
        simulate(loop, 1e308)
    with pytest.raises(ParameterError, match=r"dt = 1e-12 gives 8e\+13 output points"):
        simulate(loop, 80.0, dt=1e-12)
    with pytest.raises(ParameterError, match=r"Ts = 1e-09 gives 8e\+10 output points"):
        simulate_sampled(loop, 80.0, Ts=1e-9)
    assert time.perf_counter() - t0 < 5.0
