"""CVODES settings compared: the linear solver and the Newton settings, by measurement.

For Examples 1 and 2 (80 s) and the third-order plant with all dead-zone entries unknown
(20 s), each variant integrates the compiled loop at rtol 1e-8, atol 1e-10 on the 0.01 s grid.
Reported: the fastest of five runs, the integrator's counts, and the accuracy against a
reference run at rtol 1e-11, atol 1e-13 (relative deviation of max |e| over the last fifth of
the horizon, and the largest deviation of a state in units of rtol |x| + atol). The variant
rabc uses is ``default`` (CasADi's sparse QR, Newton on the exact Jacobian, BDF up to order
5, CVODES's convergence coefficient 0.1).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

__all__ = ["VARIANTS", "compare"]

VARIANTS = {
    "default": {},
    "linear solver csparse": {"linear_solver": "csparse"},
    "linear solver lapacklu": {"linear_solver": "lapacklu"},
    "linear solver symbolicqr": {"linear_solver": "symbolicqr"},
    "Newton: Jacobian reuse": {"always_recalculate_jacobian": False},
    "Newton: nonlin_conv_coeff 0.2": {"nonlin_conv_coeff": 0.2},
    "Newton: nonlin_conv_coeff 0.05": {"nonlin_conv_coeff": 0.05},
    "BDF order <= 4": {"max_multistep_order": 4},
    "GMRES (Jacobian-free; interpreted)": {"newton_scheme": "gmres"},
}
#: variants that need derivative functions the compiled library does not hold
_INTERPRETED = {"GMRES (Jacobian-free; interpreted)"}


def _cases(scale: float = 1.0):
    """(name, loop, horizon, window): the horizons times ``scale`` (1: 80 s, 80 s, 20 s), the
    window the last fifth."""
    from rabc.study import example1, example2

    from .plants import THIRD_ORDER_T, third_order_loop

    cases = [("Example 1", example1.loop("rabc"), 80.0),
             ("Example 2", example2.loop("rabc"), 80.0),
             ("third order, all dead-zone entries unknown", third_order_loop(), THIRD_ORDER_T)]
    return [(name, loop, scale * T, (0.8 * scale * T, scale * T)) for name, loop, T in cases]


def _run(loop, tout, opts, repeats, compiled=True):
    """The fastest of ``repeats`` runs of the loop's compiled oracle (or the interpreted one)
    with CVODES ``opts``."""
    base = {"abstol": 1e-10, "reltol": 1e-8, "max_num_steps": 2_000_000,
            "disable_internal_warnings": True, "show_eval_warnings": False, **opts}
    lib = loop.library() if compiled else None  # compiled (or loaded from the cache) once
    sym = loop.symbols
    oracle = lib.function("dae") if lib is not None else {
        "x": sym.s, "t": sym.t, "p": sym.p, "ode": sym.ode}
    F = ca.integrator("variant", "cvodes", oracle, 0.0, tout, base)
    s0, P = loop.initial_state(), loop.pack()
    F(x0=s0, p=P)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = F(x0=s0, p=P)
        best = min(best, time.perf_counter() - t0)
    return best, F.stats(), np.hstack([s0[:, None], np.asarray(out["xf"])])


def compare(repeats: int = 5, log=print, scale: float = 1.0) -> dict:
    """Every variant on every case: ``{case: {variant: row}}`` (``scale``: the horizons'
    fraction, for a smoke run)."""
    out = {}
    for name, loop, T, window in _cases(scale):
        grid = np.linspace(0.0, T, round(T / 0.01) + 1)
        sym = loop.symbols
        ref = ca.integrator("ref", "cvodes", {"x": sym.s, "t": sym.t, "p": sym.p,
                                              "ode": sym.ode}, 0.0, grid[1:],
                            {"abstol": 1e-13, "reltol": 1e-11, "max_num_steps": 10**8})
        s0, P = loop.initial_state(), loop.pack()
        Xref = np.hstack([s0[:, None], np.asarray(ref(x0=s0, p=P)["xf"])])
        sig = loop.signals_on(grid, Xref, P)
        yd = sig[loop.signals.index("yd")]
        m = (grid >= window[0]) & (grid <= window[1])
        e_ref = np.max(np.abs(Xref[0, m] - yd[m]))
        rows = {}
        for vname, opts in VARIANTS.items():
            try:
                wall, st, X = _run(loop, grid[1:], opts, repeats, vname not in _INTERPRETED)
            except RuntimeError as exc:
                rows[vname] = {"error": str(exc).strip().splitlines()[-1][:200]}
                continue
            e = np.max(np.abs(X[0, m] - yd[m]))
            tol = 1e-8 * np.abs(Xref) + 1e-10
            rows[vname] = {"wall_s": wall, "nsteps": int(st["nsteps"]),
                           "nfev": int(st["nfevals"]), "nlu": int(st["nlinsetups"]),
                           "netf": int(st["netfails"]), "nncf": int(st["nncfails"]),
                           "window_error_rel_dev": float(abs(e - e_ref) / e_ref),
                           "max_state_dev_tol_units": float(np.max(np.abs(X - Xref) / tol))}
            log(f"  {name}, {vname}: {wall * 1e3:.2f} ms, {st['nsteps']} steps")
        out[name] = rows
    return out


def markdown(res: dict) -> str:
    L = ["## CVODES settings compared (`benchmarks/speed/solver_settings.py`)", "",
         __doc__.split("\n\n", 1)[1].strip(), ""]
    for case, rows in res.get("cases", {}).items():
        base = rows["default"]["wall_s"]
        L += [f"### {case}", "",
              "| variant | time [ms] | × default | steps | RHS | setups | error-test fails "
              "| Newton fails | max\\|e\\| rel. dev. | max state dev. [tol units] |",
              "|---|---|---|---|---|---|---|---|---|---|"]
        for name, r in rows.items():
            if "error" in r:
                L.append(f"| {name} | failed: {r['error']} | | | | | | | | |")
                continue
            L.append(f"| {name} | {1e3 * r['wall_s']:.2f} | {r['wall_s'] / base:.2f} | "
                     f"{r['nsteps']} | {r['nfev']} | {r['nlu']} | {r['netf']} | {r['nncf']} | "
                     f"{r['window_error_rel_dev']:.1e} | {r['max_state_dev_tol_units']:.0f} |")
        L.append("")
    return "\n".join(L)


def run(options: dict) -> dict:
    quick = bool(options.get("quick"))
    return {"benchmark": "CVODES settings",
            "cases": compare(1 if quick else 5, scale=0.05 if quick else 1.0)}
