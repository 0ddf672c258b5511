"""Examples 1 and 2 with RABC, 80 s: rabc against SciPy and python-control, side by side.

Every implementation integrates the same closed loop at the same rtol/atol and logs the same
0.01 s grid. The runs are interleaved (rabc, rabc JIT, SciPy, python-control, then again), so
that load from other processes on a shared machine falls on all of them alike.
"""

from __future__ import annotations

import time

import numpy as np

from . import baselines as B

__all__ = ["bench_example", "clock_read_us", "WINDOW"]

WINDOW = (70.0, 80.0)


def clock_read_us(n: int = 100_000) -> float:
    """Cost of one read of the process CPU clock (``clock_gettime(CLOCK_PROCESS_CPUTIME_ID)``,
    what C's ``clock()`` does), net of Python's call overhead, in µs."""
    def per_call(fn):
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            best = min(best, (time.perf_counter() - t0) / n)
        return best

    pt = per_call(time.process_time)
    wall = per_call(time.perf_counter)  # served by the vDSO: Python's overhead alone
    return max(0.0, pt - wall) * 1e6


def _window_max(time_: np.ndarray, e: np.ndarray) -> float:
    m = (time_ >= WINDOW[0] - 1e-12) & (time_ <= WINDOW[1] + 1e-12)
    return float(np.max(np.abs(e[m])))


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def _stats(values: list[float]) -> dict:
    a = np.asarray(values)
    med = float(np.median(a))
    return {"median": med, "min": float(a.min()), "max": float(a.max()),
            "spread": float((a.max() - a.min()) / med) if med > 0 else 0.0, "n": int(a.size)}


def bench_example(ex: int, repeats: int = 5, rtol: float = 1e-8, atol: float = 1e-10,
                  dt: float = 0.01, jit: bool = True, log=print) -> dict:
    """Time Example ``ex`` three (four) ways; return medians, ratios and the agreement."""
    from rabc import ClosedLoop
    from rabc.paper import EXAMPLES

    mod = EXAMPLES[ex]
    t_final = mod.T_FINAL
    out: dict = {"example": ex, "t_final": t_final, "rtol": rtol, "atol": atol, "dt": dt,
                 "repeats": repeats}

    # -- build (reported apart from the runs) ---------------------------------------------
    sys_ = mod.system()
    law, out["rabc_synthesis_s"], _ = _timed(lambda: mod.rabc().synthesize(sys_))
    loop, out["rabc_build_s"], _ = _timed(lambda: mod.loop("rabc"))  # synthesis + assembly
    # like for like: the baselines integrate only, so the Lyapunov certificate that
    # simulate() checks by default is left out here and timed apart below
    impl = {"rabc": lambda: loop.simulate(t_final, dt=dt, rtol=rtol, atol=atol,
                                          certificate=False)}
    if jit:
        loop_jit, out["rabc_jit_build_s"], _ = _timed(
            lambda: ClosedLoop(mod.plant(sys_), law, mod.reference(), jit=True))
        out["rabc_jit_compiled"] = bool(loop_jit.jit)
        impl["rabc_jit"] = lambda: loop_jit.simulate(t_final, dt=dt, rtol=rtol, atol=atol,
                                                     certificate=False)
    grid = np.linspace(0.0, t_final, int(round(t_final / dt)) + 1)
    sysc, out["control_build_s"], _ = _timed(lambda: B.control_system(ex))
    impl["scipy"] = lambda: B.solve_scipy(ex, t_final, grid, rtol, atol)
    impl["control"] = lambda: B.solve_control(sysc, ex, grid, rtol, atol)
    # the hand-written right-hand side is rabc's, to rounding
    out["baseline_rhs_max_rel_diff"] = B.check_against(loop, ex)

    certified = [_timed(lambda: loop.simulate(t_final, dt=dt, rtol=rtol, atol=atol))[1]
                 for _ in range(3)]
    out["rabc_certified_s"] = float(np.median(certified))

    # -- warm-up (first rabc run also builds the CVODES integrator) -----------------------
    first = {}
    results = {}
    for name, fn in impl.items():
        results[name], first[name], _ = _timed(fn)
    out["first_run_s"] = first

    # -- interleaved repeats ----------------------------------------------------------------
    wall = {k: [] for k in impl}
    cpu = {k: [] for k in impl}
    for rep in range(repeats):
        for name, fn in impl.items():
            results[name], w, c = _timed(fn)
            wall[name].append(w)
            cpu[name].append(c)
        log(f"  example {ex} repeat {rep + 1}/{repeats}: "
            + ", ".join(f"{k} {wall[k][-1]:.3f}s" for k in impl))
    out["wall_s"] = {k: _stats(v) for k, v in wall.items()}
    out["cpu_s"] = {k: _stats(v) for k, v in cpu.items()}

    # -- the same answer? -----------------------------------------------------------------
    err, steps = {}, {}
    for name in impl:
        r = results[name]
        if name.startswith("rabc"):
            if not r.success:
                raise RuntimeError(f"rabc run of example {ex} failed: {r.message}")
            err[name] = r.max_abs_error(*WINDOW)
            steps[name] = {"nsteps": r.stats["nsteps"]}
        elif name == "scipy":
            err[name] = _window_max(r.t, B.tracking_error(r.t, r.y[0]))
            steps[name] = {"nfev": int(r.nfev), "njev": int(r.njev)}
        else:
            err[name] = _window_max(np.asarray(r.time), np.asarray(r.outputs).ravel())
    out["max_abs_error_70_80"] = err
    out["solver_counts"] = steps
    vals = np.array(list(err.values()))
    out["agreement"] = float((vals.max() - vals.min()) / vals.min())

    # -- where rabc's time goes: one CVODES call over the horizon, with CasADi's counters ---
    probe = loop_jit if jit and out.get("rabc_jit_compiled") else loop
    F = probe.integrator(grid, rtol, atol, 2_000_000)
    F(x0=probe.initial_state(), p=probe.pack())  # warm-up: the first call sets up memory
    (_, w, _) = _timed(lambda: F(x0=probe.initial_state(), p=probe.pack()))
    st = F.stats()
    calls = int(st["n_call_daeF"]) + int(st["n_call_jacF"])
    clk = clock_read_us()
    out["cvodes_profile"] = {
        "loop": "rabc_jit" if probe is not loop else "rabc", "wall_s": w,
        "nsteps": int(st["nsteps"]), "rhs_calls": int(st["n_call_daeF"]),
        "jacobian_calls": int(st["n_call_jacF"]), "netfails": int(st["netfails"]),
        "t_wall_rhs_s": float(st["t_wall_daeF"]), "t_wall_jacobian_s": float(st["t_wall_jacF"]),
        "cpu_clock_read_us": clk,
        # CasADi reads the process CPU clock before and after every call it makes for CVODES
        "cpu_clock_reads_s": 2 * calls * clk * 1e-6,
    }

    # -- ratios of median wall (and CPU) times --------------------------------------------
    best = "rabc_jit" if jit and out.get("rabc_jit_compiled") else "rabc"
    out["rabc_headline"] = best
    for base in ("scipy", "control"):
        for k in impl:
            if k.startswith("rabc"):
                out[f"speedup_{k}_vs_{base}"] = (out["wall_s"][base]["median"]
                                                 / out["wall_s"][k]["median"])
                out[f"cpu_speedup_{k}_vs_{base}"] = (out["cpu_s"][base]["median"]
                                                     / out["cpu_s"][k]["median"])
    return out
