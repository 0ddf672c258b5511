"""What a C export checks about its controller before it is written.

Given the closed loop the export is for, the export runs rabc's sampled-data loop at the
export's ``Ts``, method and guards over a short horizon (:func:`check_horizon`):

- **stability at Ts**: a run that leaves the state bound, or fails, diverges; the export is
  refused (or, forced, written with a warning) with the state and the time the run names;
- **float fidelity** (``real="float"``): the run's measured states, replayed through the
  float step compiled from the export's own files, give the command the board will send; its
  largest difference from the double command of the run, relative to the run's largest
  ``|v|``, is reported, and above :data:`FLOAT_TOLERANCE` the export warns and says what to do.

Both results go into the export's README (:meth:`ExportChecks.markdown`).
"""

from __future__ import annotations

import dataclasses
import subprocess
import tempfile
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..simulation.compiled import compiler
from ..simulation.sampled import simulate_sampled
from .context import CFLAGS, ExportContext

__all__ = ["FLOAT_TOLERANCE", "ExportCheckWarning", "ExportChecks", "check_export",
           "check_horizon"]

#: The largest command difference of a float export from double, relative to the run's largest
#: ``|v|``, that the export accepts without a warning (1 %: a float step that differs more is a
#: different controller on the same inputs).
FLOAT_TOLERANCE = 1e-2


#: How the refusal of a diverging export names the way to write it anyway (the command line
#: says ``--force``).
FORCE = "force=True"


class ExportCheckWarning(UserWarning):
    """A C export was written although its sampled loop diverges or its float command departs
    from double."""


def check_horizon(Ts: float) -> float:
    """The horizon of the export's check run: one second, and at least 100 samples."""
    return max(1.0, 100.0 * Ts)


@dataclass(frozen=True)
class ExportChecks:
    """The results of an export's check run.

    Attributes
    ----------
    Ts, horizon : float
        The sample period and the horizon of the run (s).
    diverged : str or None
        The run's message when it diverged (it names the state and the time), else ``None``.
    samples : int
        Samples taken by the run.
    max_v : float
        The run's largest ``|v|`` (double).
    float_dv : float or None
        Float exports: the largest ``|v_float − v_double|`` over the run; ``None`` otherwise or
        when not measured (``float_note`` says why).
    float_note : str or None
        Why ``float_dv`` was not measured.
    float_failure : str or None
        Float exports: where the float step failed on the run's inputs (the float controller
        diverges where double does not), else ``None``.
    """

    Ts: float
    horizon: float
    diverged: str | None
    samples: int
    max_v: float
    float_dv: float | None = None
    float_note: str | None = None
    float_failure: str | None = None

    @property
    def float_ratio(self) -> float | None:
        """``float_dv`` relative to ``max_v`` (``None`` when not measured)."""
        if self.float_dv is None:
            return None
        return self.float_dv / max(self.max_v, np.finfo(float).tiny)

    def warnings(self) -> list[str]:
        """What the user must be told: divergence, a float command far from double."""
        out = []
        if self.diverged:
            out.append(f"the sampled loop at Ts = {self.Ts:g} s diverges: {self.diverged}")
        if self.float_failure:
            out.append(f"{self.float_failure}: export in double (--real double)")
        r = self.float_ratio
        if r is not None and r > FLOAT_TOLERANCE:
            out.append(f"the float step's command differs from double by up to "
                       f"{self.float_dv:.3g} ({100 * r:.3g} % of the largest |v| = "
                       f"{self.max_v:.3g}) on the same inputs over {self.horizon:g} s, above "
                       f"{100 * FLOAT_TOLERANCE:g} %: export in double (--real double), or "
                       "rescale the plant's states so that the law's values are of order one")
        return out

    def markdown(self) -> str:
        """The README's section on the checks."""
        lines = [f"rabc ran the sampled loop (plant, reference and start of the scenario) at "
                 f"`Ts` = {self.Ts:g} s over {self.horizon:g} s ({self.samples} samples):"]
        lines.append(f"- stability: **diverges** — {self.diverged}" if self.diverged else
                     f"- stability: bounded over the horizon, largest |v| {self.max_v:.4g}")
        if self.float_dv is not None:
            verdict = ("above" if self.float_ratio > FLOAT_TOLERANCE else "within")
            lines.append(f"- float fidelity: the float step replayed on the run's inputs differs "
                         f"from the double command by at most {self.float_dv:.3g} "
                         f"({100 * self.float_ratio:.3g} % of the largest |v|), {verdict} the "
                         f"{100 * FLOAT_TOLERANCE:g} % rabc accepts")
        elif self.float_failure:
            lines.append(f"- float fidelity: **{self.float_failure}**")
        elif self.float_note:
            lines.append(f"- float fidelity: {self.float_note}")
        return "\n".join(lines)


def check_export(files: Mapping[str, str], ctx: ExportContext, loop, *, force: bool = False,
                 stacklevel: int = 3) -> ExportChecks:
    """Run the checks of an export (see the module); refuse a diverging loop unless ``force``.

    ``files`` are the export's sources (``{name: text}``, as :func:`~rabc.deploy.codegen.
    c_sources` returns them), ``ctx`` their context and ``loop`` the closed loop they are for.
    With ``force``, a diverging loop and a float command above :data:`FLOAT_TOLERANCE` are
    :class:`ExportCheckWarning` warnings; without it a diverging loop raises
    :class:`~rabc.errors.InputError`.
    """
    d = ctx.discretisation
    horizon = check_horizon(d.Ts)
    res = simulate_sampled(loop, horizon, Ts=d.Ts, method=d.method, guard=d.guard,
                           xi0=np.asarray(ctx.xi0), plant_integrator="rk4", compiled=False,
                           truncate=True)
    s = res.extra["samples"]
    v = np.asarray(s["v_cmd"], dtype=float)
    finite = v[np.isfinite(v)]
    max_v = float(np.max(np.abs(finite))) if finite.size else float("nan")
    diverged = None if res.success else res.message
    checks = ExportChecks(Ts=d.Ts, horizon=horizon, diverged=diverged, samples=int(v.size),
                          max_v=max_v)
    if diverged and not force:
        raise InputError(f"the export's sampled loop at Ts = {d.Ts:g} s diverges (checked "
                         f"over {horizon:g} s): {diverged}; nothing was written ({FORCE} "
                         "writes it anyway)")
    if ctx.real == "float" and not diverged:
        checks = _float_fidelity(files, ctx, loop, s, checks)
    for message in checks.warnings():
        warnings.warn(message, ExportCheckWarning, stacklevel=stacklevel)
    return checks


def _float_fidelity(files: Mapping[str, str], ctx: ExportContext, loop, s,
                    checks: ExportChecks) -> ExportChecks:

    cc = compiler()
    if cc is None:
        return dataclasses.replace(checks, float_note="not measured: no C compiler was found "
                                                      "(set CC, or install cc, gcc or clang)")
    t = np.asarray(s["t"], dtype=float)
    rows = [t[:, None], np.asarray(s["x_meas"])]
    if ctx.reference is None:  # the replay takes r: the loop's reference at each sample
        rows.append(np.asarray(loop.reference.derivatives(ctx.n).map(t.size)(t[None, :])).T)
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in np.hstack(rows)) + "\n"
    with tempfile.TemporaryDirectory(prefix="rabc-check-") as tmp:
        d = Path(tmp)
        for name, body in files.items():
            (d / name).write_text(body)
        build = subprocess.run([cc[0], *CFLAGS.split(), "-o", "replay", "replay.c",
                                f"{ctx.prefix}.c", f"{ctx.core}.c", "-lm"], cwd=d,
                               capture_output=True, text=True, check=False)
        if build.returncode != 0:
            first = (build.stderr.strip().splitlines() or ["failed"])[0]
            return dataclasses.replace(checks, float_note=f"not measured: the replay did not "
                                                          f"compile ({first})")
        run = subprocess.run([str(d / "replay")], input=text, capture_output=True, text=True,
                             check=False)
    out = [line.split() for line in run.stdout.splitlines()]
    if run.returncode != 0 or len(out) != len(s["t"]):
        k = len(out)
        return dataclasses.replace(checks, float_failure=f"the float step failed at sample {k} "
                                   f"(t = {t[min(k, t.size - 1)]:.6g} s) of the run, where the "
                                   "double step did not")
    v_float = np.array([float(row[0]) for row in out])
    return dataclasses.replace(
        checks, float_dv=float(np.max(np.abs(v_float - np.asarray(s["v_cmd"], dtype=float)))))
