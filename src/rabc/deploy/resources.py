"""What an export costs, measured on the machine that writes it.

Every C export (and FMU) reports in its README the size of its source, the memory the caller
provides, the static memory and stack frames of the compiled objects (``-fstack-usage``), the
time and peak memory of compiling the step with the export's flags, and the time of one step
(the export's own ``bench.c``). Where no C compiler is found, or a tool is missing, the report
says which figures were not measured and why.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..simulation.compiled import compiler
from .context import CFLAGS, ExportContext

__all__ = ["NOT_MEASURED", "Resources", "measure"]

#: The README's resource section when the export was written with ``report=False``.
NOT_MEASURED = "Not measured (the export was written without its resource report)."

#: Seconds a compile or the step benchmark may take before the report gives up on it.
TIMEOUT_S = 1800.0


@dataclass(frozen=True)
class Resources:
    """The resources of one export (``None`` where a figure was not measured)."""

    source_bytes: int
    instructions: int
    work_bytes: int
    real: str
    compiler: str | None = None
    compile_s: float | None = None
    compile_peak_mb: float | None = None
    sections: Mapping[str, int] | None = None
    frames: Mapping[str, int] = field(default_factory=dict)
    step_us: float | None = None
    notes: tuple[str, ...] = ()

    def markdown(self) -> str:
        """The README's resource section."""
        rows = [
            ("C source of the step", f"{self.source_bytes / 1024:.1f} KiB"),
            ("CasADi instructions in one step", f"{self.instructions}"),
            ("work memory the caller provides (`work`)", f"{self.work_bytes} bytes"),
            ("arithmetic", f"`{self.real}`"),
        ]
        if self.compile_s is not None:
            rows.append(("compiling the step", f"{self.compile_s:.1f} s, peak "
                         + (f"{self.compile_peak_mb:.0f} MB" if self.compile_peak_mb
                            else "memory not measured") + f" (`{self.compiler}`)"))
        if self.sections:
            rows.append(("static memory of the objects", ", ".join(
                f"{k} {v} bytes" for k, v in self.sections.items())))
        if self.frames:
            big = max(self.frames, key=self.frames.get)
            rows.append(("stack", f"largest frame {self.frames[big]} bytes (`{big}`); all "
                         f"{len(self.frames)} frames together {sum(self.frames.values())} "
                         "bytes (a bound on the deepest call chain: nothing recurses)"))
        if self.step_us is not None:
            rows.append(("one step", f"{self.step_us:.3g} µs (`bench`, fastest of five "
                                     "rounds)"))
        lines = ["| | |", "|---|---|"] + [f"| {a} | {b} |" for a, b in rows]
        if self.notes:
            lines += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(lines)


def _run(cmd: list[str], cwd: Path) -> tuple[float, float | None, str]:
    """Run ``cmd``: (seconds, peak memory of the process tree in MB or None, stderr)."""
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=err)
        peak = None
        try:
            if hasattr(os, "wait4"):
                deadline = t0 + TIMEOUT_S
                while True:
                    pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
                    if pid:
                        proc.returncode = os.waitstatus_to_exitcode(status)
                        scale = 1.0 if sys.platform == "darwin" else 1024.0  # bytes vs KiB
                        peak = usage.ru_maxrss * scale / 1e6
                        break
                    if time.perf_counter() > deadline:
                        raise subprocess.TimeoutExpired(cmd, TIMEOUT_S)
                    time.sleep(0.01)
            else:  # pragma: no cover - not POSIX
                proc.wait(TIMEOUT_S)
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        seconds = time.perf_counter() - t0
        err.seek(0)
        text = err.read().decode(errors="replace")
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{text[-2000:]}")
    return seconds, peak, text


_SU = re.compile(r"^[^\t]*:(?P<fn>\w+)\t(?P<bytes>\d+)\t", re.M)


def _work_bytes(ctx: ExportContext) -> int:
    """The work arrays of the step (and of the estimator, with its results, when there is
    one)."""
    out = ctx.sizes.sz_w * ctx.real_bytes + ctx.sizes.sz_iw * 4
    es = ctx.estimator_sizes
    if ctx.estimator is not None and es is not None:
        out += (es.sz_w + ctx.estimator.ns + ctx.n) * ctx.real_bytes + es.sz_iw * 4
    return out


def measure(files: Mapping[str, str], ctx: ExportContext) -> Resources:
    """Compile the export ``files`` (``{name: text}``) in a scratch folder and measure it.

    ``ctx`` is the export's context (its prefix, arithmetic and the sizes of the step). The
    step's two sources are compiled with the export's flags and ``-fstack-usage``;
    ``bench.c`` is linked against them and run.
    """
    res = Resources(
        source_bytes=sum(len(files[f].encode()) for f in ctx.sources),
        instructions=ctx.sizes.instructions,
        work_bytes=_work_bytes(ctx),
        real=ctx.real)
    cc = compiler()
    if cc is None:
        return dataclasses.replace(res, notes=(
            "Compile time, static memory, stack and step time not measured: no C compiler was "
            "found (set CC, or install cc, gcc or clang).",))
    found: dict = {"compiler": Path(cc[0]).name, "frames": {}}
    with tempfile.TemporaryDirectory(prefix="rabc-export-") as tmp:
        try:
            _measure_in(Path(tmp), cc[0], files, ctx.sources, found)
        except (RuntimeError, OSError, ValueError, subprocess.SubprocessError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            found.setdefault("notes", []).append(
                f"Measuring stopped where `{found['compiler']}` or the benchmark failed "
                f"({first}); the figures above are those measured before.")
    found["notes"] = tuple(found.get("notes", ()))
    return dataclasses.replace(res, **found)


def _measure_in(d: Path, cc: str, files: Mapping[str, str], sources: tuple[str, ...],
                found: dict) -> None:
    """Compile, inspect and time the export in the scratch folder ``d``; the figures measured
    go into ``found`` (by :class:`Resources` field), so that a failure keeps the earlier ones."""
    for name, text in files.items():
        (d / name).write_text(text)
    flags = CFLAGS.split()
    total, peak = 0.0, 0.0
    objs = [src[:-2] + ".o" for src in sources]
    for src in sources:
        s, mb, _ = _run([cc, *flags, "-fstack-usage", "-c", src], d)
        total += s
        peak = max(peak, mb or 0.0)
    found["compile_s"], found["compile_peak_mb"] = total, peak or None
    for su in d.glob("*.su"):
        for m in _SU.finditer(su.read_text()):
            found["frames"][m["fn"]] = int(m["bytes"])
    size = shutil.which("size")
    if size:
        out = subprocess.run([size, "-A", *objs], cwd=d, text=True,
                             capture_output=True, check=False).stdout
        sec: dict[str, int] = {}
        for m in re.finditer(r"^(\.text|\.rodata\S*|\.data|\.bss)\s+(\d+)", out, re.M):
            key = ".rodata" if m[1].startswith(".rodata") else m[1]
            sec[key] = sec.get(key, 0) + int(m[2])
        found["sections"] = {k: sec.get(k, 0) for k in (".text", ".rodata", ".data", ".bss")}
    else:
        found.setdefault("notes", []).append(
            "Static memory not measured: binutils' `size` was not found.")
    _run([cc, *flags, "-o", "bench", "bench.c", *objs, "-lm"], d)
    run = subprocess.run([str(d / "bench")], cwd=d, text=True, capture_output=True,
                         timeout=TIMEOUT_S, check=False)
    fields = run.stdout.split()
    if run.returncode == 1 and len(fields) == 4 and int(fields[3]) > 0:
        found.setdefault("notes", []).append(
            f"One step's time not reported: {run.stderr.strip().removeprefix('bench: ')} "
            "(a refused step returns early, so its time is not the controller's).")
        return
    if run.returncode != 0:
        raise RuntimeError(f"bench failed:\n{run.stderr[-2000:]}")
    found["step_us"] = float(fields[0])
