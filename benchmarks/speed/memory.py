"""Peak resident memory, measured in fresh subprocesses and in the benchmark process."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys

__all__ = ["fresh_process_rss", "peak_rss_mb"]

_SCRIPT = r"""
import json, resource, sys, time
def peak():  # VmHWM: this process's own peak (ru_maxrss would include the parent's at fork)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
out = {"after_python": peak()}
import rabc
from rabc.study import example2
out["after_import"] = peak()
compiled = sys.argv[1] != "interpreted"
loop = example2.loop("rabc")
loop.library(compiled)  # compiled code from the cache (built by the benchmark beforehand)
out["after_build"] = peak()
t0 = time.perf_counter()
res = loop.simulate(80.0, compiled=compiled)
out["sim_s"] = time.perf_counter() - t0
out["success"] = bool(res.success)
out["max_abs_error_50_80"] = res.max_abs_error(50.0, 80.0)
out["peak_rss_mb"] = peak()
print(json.dumps(out))
"""


def peak_rss_mb() -> float:
    """Peak RSS of this process so far (``VmHWM``, else ``getrusage``), in MB."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def fresh_process_rss(variant: str = "default") -> dict:
    """Run Example 2 (RABC, 80 s) alone in a new interpreter and report its peak RSS.

    ``variant`` is ``"default"`` (compiled) or ``"interpreted"``. The child inherits ``sys.path``
    through ``PYTHONPATH`` so that it imports the same rabc as this process. Its peak is read from
    ``/proc/self/status`` (``VmHWM``): on Linux ``ru_maxrss`` survives ``fork``/``exec`` and
    would report this process's own peak instead.
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, variant], capture_output=True,
                          text=True, env=env, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"the Example 2 memory run failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])
