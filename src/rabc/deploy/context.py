"""What a C export is rendered from: one typed record, validated when built.

:class:`ExportContext` holds the choices of an export (the law, its :class:`Discretisation`, the
reference or none, the default parameters and initial state, the arithmetic, the prefix) and
the sizes of the generated step (:class:`FunctionSizes`). The templates in
``rabc/deploy/templates`` are filled from :meth:`ExportContext.template_values`; the resource
report (:mod:`rabc.deploy.resources`) and the FMU (:mod:`rabc.deploy.fmu`) read its fields.
"""

from __future__ import annotations

import re
import string
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass
from importlib.resources import files as package_files

import casadi as ca
import numpy as np

from ..design.discrete import Discretisation
from ..design.law import ControllerLaw
from ..errors import InputError, ParameterError
from ..model.reference import Reference
from .observer import DeployedEstimator

__all__ = ["CFLAGS", "CHECKFLAGS", "REALS", "ExportContext", "FunctionSizes", "c_literal",
           "check_prefix", "check_real", "core_name"]

#: The flags the exported code is checked with. ``-ffp-contract=off``: no multiply-add is fused
#: into one rounding, whatever the compiler's default mode (GCC's GNU modes fuse them on targets
#: with FMA), so that a build computes what rabc's Python run computes.
CFLAGS = "-std=c99 -O2 -ffp-contract=off -Wall -Wextra -Werror"

#: The warnings ``make check`` adds: every external function has a prototype in a header.
CHECKFLAGS = "-Wmissing-prototypes -Wmissing-declarations -Werror"

#: The arithmetic the export can be written in (``<prefix>_real``).
REALS = ("double", "float")


def c_literal(value: float, real: str = "double") -> str:
    """A finite floating-point literal of type ``real`` (``1.5`` or ``1.5f``)."""
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise InputError(f"a parameter or initial state is not finite ({text}); "
                         "the C export needs finite values")
    return text + "f" if real == "float" else text


def check_real(real: str) -> str:
    """``real`` if it is one of :data:`REALS`."""
    if real not in REALS:
        raise ParameterError("real", f"real must be one of {', '.join(REALS)}, got {real!r}")
    return real


def check_prefix(prefix: str) -> str:
    """``prefix`` if it is a C identifier of at most 41 characters."""
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z_]\w{0,40}", prefix):
        raise ParameterError("prefix", f"prefix must be a C identifier (letters, digits, _), "
                                       f"got {prefix!r}")
    return prefix


def core_name(prefix: str) -> str:
    """The generated step Function's name for an export ``prefix``."""
    return f"{check_prefix(prefix)}_step_casadi"


def estimator_name(prefix: str) -> str:
    """The generated estimator Function's name for an export ``prefix``."""
    return f"{check_prefix(prefix)}_estimate_casadi"


def render_template(template: str, values: Mapping[str, str]) -> str:
    """The text of ``rabc/deploy/templates/<template>`` with ``values`` substituted."""
    text = (package_files("rabc.deploy") / "templates" / template).read_text()
    return string.Template(text).substitute(values)


def _c_array(values: tuple[float, ...], real: str) -> str:
    return "{" + ", ".join(c_literal(v, real) for v in values) + "}" if values else "{0.0}"


def _ascii(text: str) -> str:
    """``text`` with the paper's symbols spelled out, for C comments."""
    for sym, word in (("Θ̂", "Theta_hat"), ("δ", "delta"), ("²", "^2"), ("`", "")):
        text = text.replace(sym, word)
    return text


def _macro(name: str) -> str:
    return re.sub(r"\W", "_", name)  # case kept: theta_min and Theta_min are different


@dataclass(frozen=True)
class FunctionSizes:
    """The work arrays and instruction count of a generated CasADi Function."""

    sz_arg: int
    sz_res: int
    sz_iw: int
    sz_w: int
    instructions: int

    @classmethod
    def of(cls, fn: ca.Function) -> FunctionSizes:
        """The sizes of ``fn`` (work arrays of at least one entry, as C needs)."""
        return cls(fn.sz_arg(), fn.sz_res(), max(1, fn.sz_iw()), max(1, fn.sz_w()),
                   fn.n_instructions())


@dataclass(frozen=True)
class ExportContext:
    """The values a C export is rendered with.

    Attributes
    ----------
    law : ControllerLaw
    discretisation : Discretisation
        ``Ts`` (the example loop's and the defaults' sample period), the method and the guards
        compiled into the step.
    reference : Reference or None
        Compiled into the step, or ``None`` when ``rabc_step()`` takes ``r``.
    p : tuple of float
        The default controller parameters (``<prefix>_p_default``).
    xi0 : tuple of float
        The initial controller state (``<prefix>_xi0``).
    real : {"double", "float"}
    prefix : str
        A C identifier: the interface is ``<prefix>_step()`` in ``<prefix>.h``.
    title : str
        A line for the README and the header comment.
    sizes : FunctionSizes
        Of the generated step ``<prefix>_step_casadi``.
    ts_source : str
        Where ``discretisation.Ts`` came from, in words for the header and the README (e.g.
        ``"the scenario file's sample_time"``).
    estimator : DeployedEstimator or None
        Run inside ``<prefix>_sample()``, which then takes the measured outputs ``y``; ``None``
        when the controller reads the state.
    estimator_sizes : FunctionSizes or None
        Of the generated estimator ``<prefix>_estimate_casadi``.
    reference_period : float or None
        A period ``P`` of the reference: the step evaluates ``y_d`` and its derivatives at the
        phase ``fmod(t, P)``, so that their sin/cos arguments stay within one period however
        long the controller runs. ``None``: at ``t``.
    reference_start : float
        With a period: the time from which the reference repeats (a whole number of periods);
        before it the step evaluates the reference at ``t``, after it at
        ``start + fmod(t − start, P)``.
    """

    law: ControllerLaw
    discretisation: Discretisation
    reference: Reference | None
    p: tuple[float, ...]
    xi0: tuple[float, ...]
    real: str
    prefix: str
    title: str
    sizes: FunctionSizes
    ts_source: str = "the discretisation given to the export"
    estimator: DeployedEstimator | None = None
    estimator_sizes: FunctionSizes | None = None
    reference_period: float | None = None
    reference_start: float = 0.0

    def __post_init__(self) -> None:
        check_real(self.real)
        check_prefix(self.prefix)
        for v in (*self.p, *self.xi0):
            c_literal(v)  # finite, before any work
        if (self.estimator is None) != (self.estimator_sizes is None):
            raise InputError("an export with an estimator needs its sizes, and only then")
        if self.estimator is not None:
            self.estimator.check_for(self.law, self.discretisation.Ts)
            for v in self.estimator.s0:
                c_literal(v)
        if not self.title:
            object.__setattr__(self, "title", f"order n = {self.law.system.n}")

    @property
    def core(self) -> str:
        """The name of the generated step Function (and of its C files)."""
        return core_name(self.prefix)

    @property
    def estimator_core(self) -> str:
        """The name of the generated estimator Function (and of its C files)."""
        return estimator_name(self.prefix)

    @property
    def sources(self) -> tuple[str, ...]:
        """The C files of the controller (without the example, replay and benchmark)."""
        extra = (f"{self.estimator_core}.c",) if self.estimator is not None else ()
        return (f"{self.prefix}.c", f"{self.core}.c", *extra)

    @property
    def n(self) -> int:
        return self.law.system.n

    @property
    def real_bytes(self) -> int:
        """Bytes of one ``real``."""
        return 4 if self.real == "float" else 8

    def time_uses(self) -> str:
        """What the step evaluates at its time argument ``t``, as a sentence in Markdown."""
        parts = []
        if self.reference is not None:
            ref = f"the reference `y_d(t) = {self.reference.text}` and its derivatives"
            P, t_p = self.reference_period, self.reference_start
            if P is not None:
                ref += (f" at the phase `fmod(t, {P!r})`" if not t_p else
                        f" at `t` until `t = {t_p!r}` s (where the reference starts to repeat) "
                        f"and at the phase `{t_p!r} + fmod(t - {t_p!r}, {P!r})` after it")
                ref += (f" (`{P!r}` is its period: the arguments of its sin/cos stay within "
                        "one period however long the controller runs)")
            parts.append(ref)
        if "delta_a3" in self.law.params.names:
            parts.append("`δ(t) = delta_a3 / (delta_a1 t² + delta_a2)` (plus `delta_min` when "
                         "set), largest at `t = 0` and decaying, so that the robust term's "
                         "gain `k_s Θ̂²/δ(t)` grows with `t`")
        if not parts:
            return "Nothing in this law depends on `t` (the reference is an input)."
        return "The step evaluates at `t`: " + "; ".join(parts) + "."

    def template_values(self) -> Mapping[str, str]:
        """The substitutions of the export's templates, ``${name}`` → text."""
        law, P, PU, R = self.law, self.prefix, self.prefix.upper(), self.real
        ref, n, d, sz = self.reference is not None, self.n, self.discretisation, self.sizes
        ref_text = self.reference.text if self.reference is not None else ""
        offs, rows, off = [], [], 0
        defaults = law.params.unpack(np.asarray(self.p))
        for nm in law.params.names:
            size = law.params.sizes[nm]
            offs.append(f"#define {PU}_P_{_macro(nm):<14s} {off:3d}  /* {nm}, {size} entr"
                        f"{'y' if size == 1 else 'ies'} */")
            rows.append(f"| `{nm}` | {off} | {size} | "
                        f"{', '.join(f'{v:g}' for v in defaults[nm])} |")
            off += size
        r = f"const {R} r[{PU}_NR], " if not ref else ""
        sig = (f"int {P}_step({R} t, const {R} x[{PU}_N], "
               f"const {R} xi[{PU}_NXI], {r}const {R} p[{PU}_NP], {R} Ts,\n"
               f"    {R} *v, {R} xi_next[{PU}_NXI], {P}_work *work)")
        sample_sig = (f"int {P}_sample({P}_controller *ctl, {R} t, const {R} x[{PU}_N],\n"
                      f"    {r}const {R} p[{PU}_NP], {R} Ts, {R} *v, {P}_work *work)")
        args = ["&t", "x", "xi"] + ([] if ref else ["r"]) + ["p", "&Ts"]
        ref_stub = "" if ref else f"""
/* The reference [y_d, y_d', ..., y_d^(n)] at t (replace with the rig's trajectory). */
static void read_reference({R} t, {R} r[{PU}_NR]) {{
  int i;
  for (i = 0; i < {PU}_NR; ++i) r[i] = 0 * t;
}}
"""
        uses = self.time_uses()
        values = {
            "P": P, "PU": PU, "core": self.core, "n": n, "nxi": law.n_states, "nr": n + 1,
            "np": law.params.size, "Ts": c_literal(d.Ts, R), "method": d.method,
            "Ts_source": self.ts_source,
            "time_uses_c": "\n * ".join(textwrap.wrap(_ascii(uses), 88)),
            "time_uses": uses,
            "samples": max(1, round(1.0 / d.Ts)), "real": R,
            "sz_arg": sz.sz_arg, "sz_res": sz.sz_res, "sz_iw": sz.sz_iw, "sz_w": sz.sz_w,
            "title": self.title, "law": law.name,
            "p_default": _c_array(self.p, R), "xi0": _c_array(self.xi0, R),
            "signature": sig,
            "signature_comment": sig.replace("\n", "\n *   "),
            "sample_signature": sample_sig,
            "sample_signature_comment": sample_sig.replace("\n", "\n *   "),
            "ref_comment": (f" * The reference y_d(t) = {ref_text} and its derivatives are "
                            "computed inside\n * the step from t." if ref else
                            f" * The caller passes the reference r = [y_d, y_d', ..., "
                            f"y_d^({n})] at t."),
            "state_comment": "\n".join(f" *   xi[{i}] = {nm}"
                                       for i, nm in enumerate(law.state_names)),
            "x_comment": "\n".join(f" *   x[{i}] = {nm}"
                                   for i, nm in enumerate(law.system.state_names)),
            "ref_inside": 1 if ref else 0,
            "ref_or": "" if ref else " or r",
            "r_check": "" if ref else f" || !all_finite(r, {PU}_NR)",
            "offsets": "\n".join(offs),
            "set_args": "\n".join(f"  arg[{i}] = {a};" for i, a in enumerate(args)),
            "ref_stub": ref_stub,
            "ref_decl": "" if ref else f"  {R} r[{PU}_NR];\n",
            "ref_zero": "" if ref else "  memset(r, 0, sizeof r);\n",
            "ref_read": "" if ref else "    read_reference(t, r);\n",
            "ref_arg": "" if ref else "r, ",
            "ref_columns": "" if ref else " r_0 ... r_n",
            "ref_columns_readme": "" if ref else " r_0 … r_n",
            "nr_in": 0 if ref else n + 1,
            "r_arg": "" if ref else f"rin + 1 + {PU}_N, ",
            "r_arg_readme": "" if ref else ", r",
            "cflags": CFLAGS,
            "checkflags": CHECKFLAGS,
            "objs": f"{P}.c {self.core}.c",
            "ref_line": (f"The reference `y_d(t) = {ref_text}` and its {n} derivatives "
                         "are compiled into the step: `t` is all it needs." if ref else
                         f"The caller passes `r = [y_d, y_d', …, y_d^({n})]` at `t` "
                         f"(`{PU}_NR` entries)."),
            "state_rows": "\n".join(f"| {i} | `{nm}` |"
                                    for i, nm in enumerate(law.state_names)),
            "x_rows": "\n".join(f"| {i} | `{nm}` |"
                                for i, nm in enumerate(law.system.state_names)),
            "param_rows": "\n".join(rows),
            "sample_def": sample_sig,
            # main.c, replay.c and bench.c: what the loop reads (the state here, the measured
            # outputs with an estimator) and what bench calls
            "in_name": "x", "in_size": f"{PU}_N", "in_read": "read_state", "in_what": "state",
            "in_columns": "x_1 ... x_n", "replay_what": "input sequence",
            "bench_call": "step", "bench_chain": "xi_next fed back, the state varied",
            "bench_kept": "xi", "bench_vars": f", xi[{PU}_NXI], xi_next[{PU}_NXI]",
            "bench_reset": f"memcpy(xi, {P}_xi0, sizeof xi);",
            "bench_warm": self._bench_step(P, PU, R, "                  "),
            "bench_timed": self._bench_step(P, PU, R, "                    ")
            + "\n      else\n        ++failed;",
        }
        values.update(self._estimator_values(r))
        return {k: str(v) for k, v in values.items()}

    def _bench_step(self, P: str, PU: str, R: str, indent: str) -> str:
        """bench.c's call of the step, the state fed back on success."""
        ref_arg = "" if self.reference is not None else "r, "
        return (f"      if ({P}_step(({R})k * {PU}_TS, x, xi, {ref_arg}{P}_p_default, {PU}_TS, "
                f"&v, xi_next,\n{indent}&work) == {PU}_OK)\n"
                "        memcpy(xi, xi_next, sizeof xi);")

    def _estimator_values(self, r: str) -> Mapping[str, str]:
        """The substitutions that add the estimator to the templates (all empty without one:
        the files are then those of a state-feedback export, to the byte)."""
        est, es = self.estimator, self.estimator_sizes
        keys = ("est_readme", "est_comment", "est_include", "est_defines", "est_work", "est_extern",
                "est_controller", "est_const", "est_reset", "est_sample", "est_main",
                "est_replay_in", "est_replay_out", "est_replay_s0", "est_replay_print",
                "est_bench", "est_bench_ctl", "est_check")
        if est is None or es is None:
            return dict.fromkeys(keys, "")
        P, PU, R, E = self.prefix, self.prefix.upper(), self.real, self.estimator_core
        ref_arg = "" if self.reference is not None else "r, "
        tail = f"\n    {r}const {R} p[{PU}_NP], {R} Ts, {R} *v, {P}_work *work)"
        sample_sig = f"int {P}_sample({P}_controller *ctl, {R} t, const {R} y[{PU}_NY],{tail}"
        args = ("&t", "s", "y", "&u", "xi", "p", "&Ts")
        est_sig = (f"int {P}_estimate({R} t, const {R} s[{PU}_NS], const {R} y[{PU}_NY], "
                   f"{R} u,\n    const {R} xi[{PU}_NXI], const {R} p[{PU}_NP], {R} Ts, "
                   f"{P}_work *work)")
        values = {
            "sample_signature": sample_sig,
            "sample_signature_comment": sample_sig.replace("\n", "\n *   "),
            "sample_def": (f"static int {P}_sample_state({P}_controller *ctl, {R} t, "
                           f"const {R} x[{PU}_N],{tail}"),
            "est_comment": (
                f"\n *\n * Estimator ({est.kind}): {P}_sample takes the measured outputs y, "
                "not the state:\n"
                + "\n".join(f" *   y[{i}] = {nm}" for i, nm in enumerate(est.output_names))
                + f"\n * Each sample it advances the estimator's state ctl->s with y and the "
                "command of the\n * last sample ctl->u (both over Ts), then runs "
                f"{P}_step on the estimate x_hat;\n * {P}_reset also sets ctl->s = {P}_s0 "
                "and ctl->u = 0. Estimator state:\n"
                + "\n".join(f" *   s[{i}] = {nm}" for i, nm in enumerate(est.state_names))),
            "est_readme": (
                f"\n\n## The estimator inside\n\nThis export runs an estimator ({est.kind}): "
                f"`{P}_sample()` takes the measured outputs `y[{PU}_NY]` in place of `x` "
                "(" + ", ".join(f"`y[{i}]` = `{nm}`" for i, nm in enumerate(est.output_names))
                + f"). Each sample it advances the estimator with `y` and the command of the "
                f"last sample (`ctl.u`), from its state `ctl.s[{PU}_NS]`, then runs "
                f"`{P}_step()` on the estimate `work.x_hat`; `ctl.s` and `ctl.u` advance with "
                f"`ctl.xi`, only on success. `{P}_reset()` also sets `ctl.s = {P}_s0` (the "
                f"initial estimate and covariance) and `ctl.u = 0`. `{P}_estimate()` is the "
                f"estimator's sample alone. `replay` reads lines `t y_1 … y_m` and prints "
                f"`v`, `ctl.xi` and `ctl.s` after each sample; `bench` times `{P}_sample()`."),
            "est_include": f'\n#include "{E}.h"',
            "est_defines": (f"\n#define {PU}_NY   {est.ny}   /* measured outputs: entries of y */"
                            f"\n#define {PU}_NS   {est.ns}   /* estimator state: entries of "
                            "ctl->s */"
                            f"\n#define {PU}_ESZ_ARG {es.sz_arg}\n#define {PU}_ESZ_RES {es.sz_res}"
                            f"\n#define {PU}_ESZ_IW  {es.sz_iw}\n#define {PU}_ESZ_W   {es.sz_w}"),
            "est_work": (f"\n  {P}_int est_iw[{PU}_ESZ_IW];\n  {P}_real est_w[{PU}_ESZ_W];"
                         f"\n  {P}_real s_next[{PU}_NS], x_hat[{PU}_N];  /* the estimator's "
                         "result */"),
            "est_extern": (f"\nextern const {R} {P}_s0[{PU}_NS];\n\n/* The estimator's sample "
                           f"alone (see above): work->s_next and work->x_hat from the\n * "
                           f"estimator's state s, the outputs y, the last command u and the "
                           f"law's state xi;\n * the return value as {P}_step's. */\n"
                           f"{est_sig};"),
            "est_controller": (f"\n  /* the estimator's state at the next sample (see above) */"
                               f"\n  {R} s[{PU}_NS];\n  /* the command of the last sample, "
                               f"the estimator's input */\n  {R} u;"),
            "est_const": f"\nconst {R} {P}_s0[{PU}_NS] = {_c_array(est.s0, R)};",
            "objs": " ".join(self.sources),
            # main.c, replay.c and bench.c read the measured outputs and call the sample
            "in_name": "y", "in_size": f"{PU}_NY", "in_read": "read_outputs",
            "in_what": "outputs", "in_columns": "y_1 ... y_m",
            "replay_what": "sequence of measurements",
            "r_arg": "" if self.reference is not None else f"rin + 1 + {PU}_NY, ",
            "est_main": ", which\n * reads the measured outputs and runs the estimator inside",
            "est_replay_in": " (the measured outputs)",
            "est_replay_out": " s_1 ... s_k",
            "est_replay_s0": f" and the\n * estimator's state s = {P}_s0",
            "est_replay_print": (f"\n    for (i = 0; i < {PU}_NS; ++i) printf(\" %.17g\", "
                                 "(double)ctl.s[i]);"),
            # make check compiles the estimator's source too (make expands $(...) here)
            "est_check": f"\n\t$(CC) $(CFLAGS) $(CHECKFLAGS) -c -o /dev/null {E}.c",
            "est_bench": " (the estimator and the step)",
            "est_bench_ctl": f"\n  {P}_controller ctl;",
            "bench_call": "sample", "bench_chain": "the controller record carried, y varied",
            "bench_kept": "ctl", "bench_vars": "", "bench_reset": f"{P}_reset(&ctl, 0);",
            "bench_warm": f"      {P}_sample(&ctl, ({R})k * {PU}_TS, y, {ref_arg}{P}_p_default, "
                          f"{PU}_TS, &v, &work);",
            "bench_timed": (f"      if ({P}_sample(&ctl, ({R})k * {PU}_TS, y, {ref_arg}"
                            f"{P}_p_default, {PU}_TS, &v,\n                      &work) != "
                            f"{PU}_OK)\n        ++failed;"),
            "est_reset": (f"\n  for (i = 0; i < {PU}_NS; ++i) ctl->s[i] = {P}_s0[i];"
                          "\n  ctl->u = 0;"),
        }
        values["est_sample"] = "\n\n" + render_template("sample_estimator.c", {
            "P": P, "PU": PU, "real": R, "est_core": E, "sample_signature": sample_sig,
            "estimate_signature": est_sig,
            "ref_arg": "" if not r else "r, ",
            "set_args": "\n".join(f"  arg[{i}] = {a};" for i, a in enumerate(args))}).rstrip("\n")
        return values

