"""Where an integration's time goes: a ``perf`` profile of the compiled CVODES session.

A child process integrates Example N (the compiled loop, 80 s, the study's tolerances) many
times; ``perf record`` samples it, and each sampled symbol is put in one group:

- **CasADi's per-call overhead**: what CasADi's integrator interface does around every
  right-hand-side and Jacobian call it makes for CVODES, besides the call: reading the process
  CPU clock and the wall clock for its statistics (``std::clock`` is a system call; the kernel's
  CPU-time accounting is counted here), looking the function and its statistics up by name,
  locking the function's memory pool, checking for a Python interrupt, wrapping the arguments;
- **model**: the compiled right-hand side and Jacobian (the loop's own library, and libm);
- **linear algebra**: CasADi's sparse QR factorisation and solves (the Newton systems);
- **CVODES**: the integrator's own step logic and vector operations;
- **Python and start-up**: the interpreter, imports and the rest of the child process (its
  share falls as the number of integrations grows).

The shares of the integration exclude the last group. Without ``perf`` (or where it may not
sample), the section records why and is skipped.

:func:`cpu_clock_cost` measures the largest item of the first group directly: the same child
is timed as it is, and with ``clock()`` replaced by a stub that returns 0 (a two-line C file
compiled here and put in front with ``LD_PRELOAD``; a diagnostic only, the numbers of the
integration are unchanged).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["GROUPS", "callback_overhead", "cpu_clock_cost"]

_CHILD = r"""
import sys, numpy as np
from rabc.study import EXAMPLES
mod = EXAMPLES[int(sys.argv[1])]
loop = mod.loop("rabc")
o = mod.scenario().options
tout = np.linspace(0.0, mod.T_FINAL, int(round(mod.T_FINAL / o.dt)) + 1)[1:]
F = loop.integrator(0.0, tout, o.rtol, o.atol, o.max_steps)
s0, P = loop.initial_state(), loop.pack()
X = np.empty((s0.size, tout.size), order="F")
F([s0, None, P], [X.reshape(-1, order="F")])
import time
t0 = time.perf_counter()
for _ in range(int(sys.argv[2])):
    F([s0, None, P], [X.reshape(-1, order="F")])
print((time.perf_counter() - t0) / int(sys.argv[2]), float(X[0, -1]))
"""

#: kernel symbols of the process-CPU-clock system call (``clock_gettime`` of
#: ``CLOCK_PROCESS_CPUTIME_ID``, which sums the CPU time of the process's threads)
_CLOCK_KERNEL = (r"_raw_spin_(un)?lock|do_syscall_64|entry_SYSCALL|syscall_(exit|return)|"
                 r"exit_to_user_mode|__x64_sys_clock_gettime|posix_cpu_clock_get|"
                 r"cpu_clock_sample|thread_group_cputime|task_sched_runtime|put_timespec64|"
                 r"_copy_to_user|__rcu_read_(un)?lock|sched_clock|update_rq_clock|ktime_get|"
                 r"clock_gettime|read_tsc|__task_rq_lock|psi_|update_curr")

#: group -> patterns of ``dso symbol`` lines of ``perf report``
GROUPS = {
    "casadi_call_overhead": [r"\[k\] (" + _CLOCK_KERNEL + ")", r"clock_gettime", r"\bclock\b",
                             r"libcasadi\.so", r"CvodesInterface::", r"pthread_mutex",
                             r"memcmp", r"take_gil|drop_gil|PyGILState|PyErr_CheckSignals",
                             r"libstdc\+\+"],
    "model": [r"rabc-loop-", r"libm\.so"],
    "linear_algebra": [r"linsol"],
    "cvodes": [r"libcasadi_integrator_cvodes", r"sundials"],
}


def _classify(line: str) -> str | None:
    for group, pats in GROUPS.items():
        if any(re.search(p, line) for p in pats):
            return group
    return None


def callback_overhead(example: int, runs: int = 300) -> dict:
    """Profile ``runs`` integrations of Example ``example``; the share of each group."""
    perf = shutil.which("perf")
    if perf is None:
        return {"skipped": "perf is not installed"}
    env = _child_env()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "perf.data"
        rec = subprocess.run([perf, "record", "-q", "-o", str(data), "--", sys.executable,
                              "-c", _CHILD, str(example), str(runs)],
                             capture_output=True, text=True, env=env)
        if rec.returncode != 0 or not data.exists():
            return {"skipped": f"perf record failed: {(rec.stderr or '').strip()[-300:]}"}
        rep = subprocess.run([perf, "report", "-i", str(data), "--no-children", "--stdio",
                              "--sort", "dso,symbol", "--percent-limit", "0"],
                             capture_output=True, text=True)
    shares = {g: 0.0 for g in GROUPS}
    other = 0.0
    for line in rep.stdout.splitlines():
        m = re.match(r"\s*([0-9.]+)%\s+(.*)", line)
        if not m:
            continue
        pct, rest = float(m.group(1)), m.group(2)
        g = _classify(rest)
        if g is None:
            other += pct
        else:
            shares[g] += pct
    total = sum(shares.values())
    if total <= 0:
        return {"skipped": "perf recorded no samples of the integration"}
    return {"runs": runs, "percent_of_process": {**shares, "python_and_startup": other},
            "share_of_integration": {g: v / total for g, v in shares.items()}}


def _child_env() -> dict:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")])
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def cpu_clock_cost(example: int, runs: int = 100, rounds: int = 3) -> dict:
    """Time of one integration of Example ``example`` with and without CasADi's ``clock()``.

    Alternating rounds of ``runs`` integrations each, the best round of each kind.
    """
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        return {"skipped": "needs Linux and a C compiler"}
    with tempfile.TemporaryDirectory() as tmp:
        stub = Path(tmp) / "noclock.c"
        stub.write_text("#include <time.h>\nclock_t clock(void) { return 0; }\n")
        lib = Path(tmp) / "noclock.so"
        subprocess.run([cc, "-O2", "-shared", "-fPIC", str(stub), "-o", str(lib)], check=True)
        best = {"with_clock_s": float("inf"), "clock_stubbed_s": float("inf")}
        final = {}
        for _ in range(rounds):
            for key, extra in (("with_clock_s", {}), ("clock_stubbed_s", {"LD_PRELOAD": str(lib)})):
                out = subprocess.run([sys.executable, "-c", _CHILD, str(example), str(runs)],
                                     capture_output=True, text=True, check=True,
                                     env={**_child_env(), **extra}).stdout.split()
                best[key] = min(best[key], float(out[0]))
                final[key] = float(out[1])
    return {**best, "runs": runs, "rounds": rounds,
            "clock_share": 1.0 - best["clock_stubbed_s"] / best["with_clock_s"],
            "same_result": final["with_clock_s"] == final["clock_stubbed_s"]}
