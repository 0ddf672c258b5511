"""Examples 1 and 2 with RABC, 80 s: rabc against SciPy and python-control, side by side.

Every implementation integrates the same closed loop at the same rtol/atol and logs the same
0.01 s grid. rabc is ``loop.simulate(80)`` as a user calls it, on the default path: the loop
compiled to C (the cached library is built before timing, as after a user's first run), CVODES
driven by rabc's native driver where SUNDIALS is found (``rabc_native`` says whether it was),
and no certificate (the baselines compute none); its run also evaluates every logged signal on
the grid, which the baselines do not. Beside it: the same compiled loop in CasADi's CVODES
(``integrator="casadi"``) and in CasADi's interpreter (``compiled=False``). The runs are
interleaved (each implementation once, then again), so that load from other processes on a
shared machine falls on all of them alike. The certificate is timed beside ``simulate`` on the
same loop, and one plain CVODES call on the loop's right-hand side gives the step count a
single uninterrupted session takes.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from . import baselines as B

__all__ = ["WINDOW", "bench_example", "single_call_steps", "third_order_steps"]

WINDOW = (70.0, 80.0)


def window(t_final: float) -> tuple[float, float]:
    """The last eighth of the horizon: :data:`WINDOW` for the study's 80 s."""
    return (0.875 * t_final, t_final)


def _window_max(time_: np.ndarray, e: np.ndarray, win: tuple[float, float]) -> float:
    m = (time_ >= win[0] - 1e-12) & (time_ <= win[1] + 1e-12)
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


def single_call_steps(loop, t_final: float, dt: float, rtol: float, atol: float) -> dict:
    """Steps of one plain, uninterrupted CasADi CVODES call on the loop's right-hand side
    (interpreted, default CasADi options besides the tolerances), on the same output grid."""
    sym = loop.symbols
    grid = np.linspace(0.0, t_final, round(t_final / dt) + 1)
    F = ca.integrator("plain", "cvodes", {"x": sym.s, "t": sym.t, "p": sym.p, "ode": sym.ode},
                      0.0, grid[1:], {"abstol": atol, "reltol": rtol,
                                      "max_num_steps": 10_000_000})
    F(x0=loop.initial_state(), p=loop.pack())
    st = F.stats()
    return {"nsteps": int(st["nsteps"]), "nfev": int(st["nfevals"])}


def bench_example(ex: int, repeats: int = 5, log=print, t_final: float | None = None) -> dict:
    """Time Example ``ex`` four ways and its certificate; return medians, ratios, agreement
    (``t_final``: a shorter horizon than the study's, for a smoke run)."""
    from rabc import certify
    from rabc.study import EXAMPLES

    mod = EXAMPLES[ex]
    opts = mod.scenario().options
    t_final = mod.T_FINAL if t_final is None else t_final
    rtol, atol, dt = opts.rtol, opts.atol, opts.dt
    win = window(t_final)
    out: dict = {"example": ex, "t_final": t_final, "rtol": rtol, "atol": atol, "dt": dt,
                 "repeats": repeats}

    # -- build (reported apart from the runs) ---------------------------------------------
    sys_ = mod.system()
    _, out["rabc_synthesis_s"], _ = _timed(lambda: mod.rabc().synthesize(sys_))
    loop, out["rabc_build_s"], _ = _timed(lambda: mod.loop("rabc"))
    lib, out["rabc_library_s"], _ = _timed(loop.library)  # compile, or load from the cache
    out["rabc_compiled"] = lib is not None
    out["rabc_native"] = loop.native(opts.integrator, opts.compiled) is not None
    impl = {"rabc": lambda: loop.simulate(t_final, options=opts),
            "rabc_casadi": lambda: loop.simulate(t_final,
                                                 options=opts.replace(integrator="casadi")),
            "rabc_interpreted": lambda: loop.simulate(t_final,
                                                      options=opts.replace(compiled=False))}
    grid = np.linspace(0.0, t_final, round(t_final / dt) + 1)
    sysc, out["control_build_s"], _ = _timed(lambda: B.control_system(ex))
    impl["scipy"] = lambda: B.solve_scipy(ex, t_final, grid, rtol, atol)
    impl["control"] = lambda: B.solve_control(sysc, ex, grid, rtol, atol)
    # the hand-written right-hand side is rabc's, to rounding
    out["baseline_rhs_max_rel_diff"] = B.check_against(loop, ex)

    # -- warm-up (the first rabc run also builds its integrator) -------------------------
    first, results = {}, {}
    for name, fn in impl.items():
        results[name], first[name], _ = _timed(fn)
    out["first_run_s"] = first
    cert = certify(loop, results["rabc"])  # builds (or loads) the certificate's functions

    # -- interleaved repeats ----------------------------------------------------------------
    wall = {k: [] for k in impl}
    cpu = {k: [] for k in impl}
    cert_wall = []
    for rep in range(repeats):
        for name, fn in impl.items():
            results[name], w, c = _timed(fn)
            wall[name].append(w)
            cpu[name].append(c)
        cert, w, _ = _timed(lambda: certify(loop, results["rabc"]))
        cert_wall.append(w)
        log(f"  example {ex} repeat {rep + 1}/{repeats}: "
            + ", ".join(f"{k} {wall[k][-1]:.4f}s" for k in impl) + f", certify {w:.4f}s")
    out["wall_s"] = {k: _stats(v) for k, v in wall.items()}
    out["cpu_s"] = {k: _stats(v) for k, v in cpu.items()}
    out["certify_wall_s"] = _stats(cert_wall)
    out["certificate_overhead"] = (out["certify_wall_s"]["median"]
                                   / out["wall_s"]["rabc"]["median"])
    out["certificate_ok"] = bool(cert.ok)

    # -- the same answer? -----------------------------------------------------------------
    err, steps = {}, {}
    for name in impl:
        r = results[name]
        if name.startswith("rabc"):
            if not r.success:
                raise RuntimeError(f"rabc run of example {ex} failed: {r.message}")
            err[name] = r.max_abs_error(*win)
            steps[name] = {"nsteps": r.stats.nsteps, "nfev": r.stats.nfev,
                           "njev": r.stats.njev}
        elif name == "scipy":
            err[name] = _window_max(r.t, B.tracking_error(r.t, r.y[0]), win)
            steps[name] = {"nfev": int(r.nfev), "njev": int(r.njev)}
        else:
            err[name] = _window_max(np.asarray(r.time), np.asarray(r.outputs).ravel(), win)
    out["max_abs_error_70_80"] = err
    out["solver_counts"] = steps
    vals = np.array(list(err.values()))
    out["agreement"] = float((vals.max() - vals.min()) / vals.min())
    plain = single_call_steps(loop, t_final, dt, rtol, atol)
    out["single_call"] = plain
    out["steps_vs_single_call"] = results["rabc"].stats.nsteps / plain["nsteps"]

    # -- ratios of median wall (and CPU) times --------------------------------------------
    for base in ("scipy", "control", "rabc_casadi"):
        for k in ("rabc", "rabc_casadi", "rabc_interpreted"):
            out[f"speedup_{k}_vs_{base}"] = (out["wall_s"][base]["median"]
                                             / out["wall_s"][k]["median"])
            out[f"cpu_speedup_{k}_vs_{base}"] = (out["cpu_s"][base]["median"]
                                                 / out["cpu_s"][k]["median"])
    return out


def third_order_steps(t_final: float | None = None) -> float:
    """rabc's steps on the third-order plant (20 s unless ``t_final``, default path) ÷ those of
    one plain CVODES call."""
    from .plants import THIRD_ORDER_T, third_order_loop

    t_final = THIRD_ORDER_T if t_final is None else t_final
    loop = third_order_loop()
    res = loop.simulate(t_final)
    if not res.success:
        raise RuntimeError(f"third-order run failed: {res.message}")
    o = res.options
    return res.stats.nsteps / single_call_steps(loop, t_final, o.dt, o.rtol, o.atol)["nsteps"]
