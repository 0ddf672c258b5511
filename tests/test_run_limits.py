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


# -- the time limit covers every phase ------------------------------------------------------
def chain(n: int) -> str:
    """A chain plant of order ``n`` with one unknown parameter (``benchmarks/scaling``)."""
    zeros = ", ".join(["0.0"] * n)
    phi = ", ".join(f'"sin(x{i + 1})"' for i in range(n))
    dist = ", ".join(['"0"'] * (n - 1) + ['"0.02*sin(t)"'])
    return f"""name = "chain{n}"
[plant]
order = {n}
x0 = [{zeros}]
disturbance = [{dist}]
[plant.theta.th]
true = 0.05
min = -1.0
max = 1.0
phi = [{phi}]
[plant.deadzone]
mr = 1.0
ml = 1.0
br = 0.1
bl = -0.1
model = "known_slopes"
[reference]
expression = "0.2*sin(0.5*t)"
[controller]
type = "rabc"
k = 1.0
c = 1.0
k_s = 1.0
eps = 0.1
Gamma = 0.01
gamma = 1.0
M = 10.0
Theta_max = 5.0
delta = {{ a3 = 5000.0, a1 = 1.0, a2 = 1.0 }}
[simulation]
t_final = 1.0
"""


def test_an_order_above_the_maximum_is_refused_with_the_predicted_cost(tmp_path, capsys):
    from rabc.design.cost import MAX_ORDER
    f = tmp_path / "c.toml"
    f.write_text(chain(MAX_ORDER + 2))
    t0 = time.perf_counter()
    assert main(["check", str(f)]) == 2
    assert time.perf_counter() - t0 < 10.0
    err = capsys.readouterr().err
    assert re.search(r"plant\.order: must be <= 10, got 12: building the controller of an "
                     r"order-12 plant takes about \d+ s \(about [\d.]+× more per order\)", err)
    assert loads(chain(MAX_ORDER)).order == MAX_ORDER  # the maximum itself is read


def test_a_timeout_shorter_than_the_predicted_build_is_refused(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text(chain(8))
    out = tmp_path / "o"
    t0 = time.perf_counter()
    assert main(["simulate", str(f), "--timeout", "1", "--out", str(out)]) == 2
    assert time.perf_counter() - t0 < 10.0
    err = capsys.readouterr().err
    assert re.search(r"--timeout 1 s is shorter than the controller takes to build: building "
                     r"the controller of an order-8 plant takes about [\d.]+ s", err), err
    assert not out.exists()
    f.write_text(chain(8) + "timeout = 1.0\n")
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    assert "simulation.timeout 1 s is shorter" in capsys.readouterr().err
    assert not out.exists()


def test_the_timeout_stops_a_command_still_building_its_controller(tmp_path):
    # a synthesis that outlasts the timeout (CasADi does not return to Python while it builds):
    # the build of Example 2 made 30 s slower
    import subprocess
    import sys
    out = tmp_path / "o"
    code = ("import sys, time\n"
            "import rabc.commands.simulate as s\n"
            "build = s.build_loop\n"
            "s.build_loop = lambda *a, **k: (time.sleep(30), build(*a, **k))[1]\n"
            "from rabc.cli import main\n"
            f"sys.exit(main(['simulate', 'example2', '--timeout', '1', '--out', {str(out)!r}]))\n")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    wall = time.perf_counter() - t0
    assert proc.returncode == 1, proc
    assert wall < 28.0, wall  # the timeout (1 s), the watchdog's grace (3 s), imports: not 30 s
    assert proc.stderr.strip() == (
        "rabc simulate: timeout: building the controller of the order-2 plant was not done 3 s "
        "after the timeout of 1 s; stopped, nothing was written"), proc.stderr
    assert not out.exists()


def test_a_run_inside_a_deadline_gets_only_the_time_left():
    from rabc.simulation.budget import Budget, deadline
    with deadline(0.5):
        b = Budget(max_steps=100, timeout=10.0, t_final=1.0)
    assert b.shared and 0.0 <= b.timeout <= 0.5
    assert "left of the command's timeout" in b.timeout_message(0.0)
    assert Budget(max_steps=100, timeout=10.0, t_final=1.0).timeout == 10.0


def test_the_compiler_is_stopped_at_the_deadline(tmp_path):
    from rabc.simulation import compiled
    from rabc.simulation.budget import deadline
    cc = tmp_path / "slowcc"
    cc.write_text("#!/bin/sh\nsleep 30\n")
    cc.chmod(0o755)
    t0 = time.perf_counter()
    with deadline(0.5), pytest.raises(RuntimeError, match="did not finish within the time "
                                                          "left of the timeout"):
        compiled._compile("int f(void) { return 0; }\n", str(cc), tmp_path / "cache",
                          tmp_path / "cache" / "lib.so")
    assert time.perf_counter() - t0 < 10.0


def test_under_a_timeout_signals_csv_is_written_in_bounded_time(tmp_path, capsys):
    from rabc.commands.simulate import BOUNDED_CSV_CELLS
    f = tmp_path / "s.toml"
    f.write_text('base = "example1"\n[simulation]\nt_final = 20.0\ndt = 1e-4\n')
    out = tmp_path / "o"
    main(["simulate", str(f), "--timeout", "600", "--out", str(out)])
    lines = (out / "signals.csv").read_text().splitlines()
    cols = len(lines[0].split(","))
    every = -(-200_001 * cols // BOUNDED_CSV_CELLS)
    assert every > 1 and len(lines) - 1 == -(-200_001 // every)
    assert (len(lines) - 1) * cols <= BOUNDED_CSV_CELLS
    assert f"signals.csv: one output point in {every} " in capsys.readouterr().out
    assert float(lines[2].split(",")[0]) == pytest.approx(every * 1e-4)
    # without a timeout, every point
    out2 = tmp_path / "o2"
    main(["simulate", str(f), "--out", str(out2)])
    assert len((out2 / "signals.csv").read_text().splitlines()) == 200_002


def test_a_failure_while_writing_leaves_no_half_written_folder(tmp_path, capsys, monkeypatch):
    from rabc import plots
    saved = []

    def save(fig, path):
        if saved:
            raise RuntimeError("the disk is full")
        saved.append(path)
    monkeypatch.setattr(plots, "save", save)
    f = tmp_path / "s.toml"
    f.write_text(BASE + "[simulation]\nt_final = 1.0\n")
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 1
    assert "internal error" in capsys.readouterr().err
    assert not out.exists()  # no metrics.csv or signals.csv without their figures
    out.mkdir()
    (out / "metrics.csv").write_text("an earlier run\n")
    saved.clear()
    assert main(["simulate", str(f), "--out", str(out)]) == 1
    assert sorted(p.name for p in out.iterdir()) == ["metrics.csv"]
    assert (out / "metrics.csv").read_text() == "an earlier run\n"


def test_an_order_in_the_thousands_is_refused_without_overflowing(tmp_path, capsys):
    """The predicted cost of order 1000 overflows a float: still a refusal naming the order."""
    f = tmp_path / "c.toml"
    f.write_text(chain(1000))
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "plant.order: must be <= 10, got 1000" in err and "internal error" not in err
