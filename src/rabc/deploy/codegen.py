"""C export of the controller step.

CasADi generates C99 for the step Function of :mod:`rabc.design.discrete` (the same graph the
stepping object and the sampled-data simulation call). rabc adds a small documented
interface, ``rabc_step()``, that passes caller-provided work arrays; ``rabc_reset()`` and
``rabc_sample()``, that keep a controller's state and its time origin in a caller-owned struct;
the default parameters and initial state as constant data; an example loop at the sample
rate, a replay program that checks a build against Python, a step benchmark, a Makefile and
a README with the export's measured resources (:mod:`rabc.deploy.resources`); their text is
in ``rabc/deploy/templates``. The generated code allocates nothing and keeps no state of its
own: everything that changes lives in the caller's arrays. It is written in ``double`` or,
for single-precision FPUs, in ``float`` throughout, and long generated bodies are cut into
functions that a compiler handles in linear time. Every name it declares carries the export's
prefix (two exports link into one image), internal functions are ``static`` and every source
includes its own header. Given the closed loop, the export first checks its sampled loop at
``Ts`` and, in float, its command against double (:mod:`rabc.deploy.checks`).
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Mapping
from pathlib import Path

import casadi as ca
import numpy as np

from .. import _validate as V
from .._io import atomic_write_text
from ..design.discrete import Discretisation, step_function
from ..design.law import ControllerLaw
from ..errors import InputTypeError, ParameterError
from ..model.reference import Reference
from ..model.values import ParamValues
from .checks import check_export
from .context import (
    CFLAGS,
    CHECKFLAGS,
    REALS,
    ExportContext,
    FunctionSizes,
    core_name,
    estimator_name,
    render_template,
)
from .observer import DeployedEstimator
from .resources import NOT_MEASURED, measure
from .runtime import check_discretisation, check_law_and_reference

__all__ = [
    "CFLAGS",
    "CHECKFLAGS",
    "MAX_STATEMENTS",
    "REALS",
    "PhaseReference",
    "c_sources",
    "check_folder",
    "check_period",
    "export_c",
    "generate",
    "render_template",
]

#: Statements per C function: longer straight-line bodies are cut into functions of this
#: length, which keeps the compiler's time and memory linear in the size of the law.
MAX_STATEMENTS = 1000

_CG_OPTS = {
    "with_header": True,
    "casadi_real": "double",
    "casadi_int": "int",
    "avoid_stack": True,   # intermediate values in the caller's work array, not on the stack
    "verbose": False,
    "mex": False,
    "main": False,
    "cpp": False,
}

# a function definition whose opening brace ends the line (CasADi's style)
_DEF = re.compile(r"^(?P<head>(?:static |CASADI_SYMBOL_EXPORT )?[A-Za-z_][\w \*]*?\b\w+"
                  r"\((?P<params>[^()]*)\)\s*)\{[ \t]*$", re.M)


def _mark_parameters_used(src: str) -> str:
    """Add ``(void)name;`` for every parameter of every multi-line function definition.

    CasADi's generated functions take ``iw``, ``w`` and ``mem`` whether they use them or not;
    this keeps ``-Wall -Wextra -Werror`` (and other compilers' equivalents) quiet without
    disabling a warning.
    """

    def fix(m: re.Match) -> str:
        names = []
        for par in m.group("params").split(","):
            par = par.strip()
            if par and par != "void":
                names.append(re.findall(r"\w+", par)[-1])
        if not names:
            return m.group(0)
        return m.group(0) + "\n  " + " ".join(f"(void){nm};" for nm in names)

    return _DEF.sub(fix, src)


# a floating-point literal in generated code: 30. 2.5e-01 1e-3 .5 (not part of a name)
_FLOAT_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?"
                            r"|\d+[eE][+-]?\d+)(?![\w.])")
# the C99 <math.h> functions CasADi's code calls, by their double names
_MATH = re.compile(r"\b(sin|cos|tan|asin|acos|atan|atan2|sinh|cosh|tanh|asinh|acosh|atanh|exp|"
                   r"expm1|log|log1p|log10|sqrt|cbrt|pow|fabs|fmax|fmin|floor|ceil|fmod|erf|"
                   r"erfc|hypot|copysign|round|trunc)\(")


def _single_precision(src: str) -> str:
    """Generated code in ``float`` throughout: ``f`` literals and the ``float`` math functions.

    CasADi writes ``casadi_real`` for every value but double literals (``0.5``) and the double
    functions (``sin``), which would promote each expression to double; the exported code is
    checked with ``-Wdouble-promotion -Wfloat-conversion``.
    """
    out = []
    for line in src.split("\n"):
        if line.lstrip().startswith(("#", "/*", "*")):  # preprocessor lines and comments
            out.append(line)
            continue
        line = _FLOAT_LITERAL.sub(lambda m: m.group(1) + "f", line)
        out.append(_MATH.sub(lambda m: m.group(1) + "f(", line))
    return "\n".join(out)


# the SX function bodies CasADi writes with avoid_stack: one statement per line on w[]
_SX_HEAD = re.compile(r"^static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* "
                      r"res, casadi_int\* iw, casadi_real\* w, int mem\) \{$")


def _split_functions(src: str, max_statements: int = MAX_STATEMENTS) -> str:
    """Cut each long generated function into consecutive parts of ``max_statements``.

    Every intermediate value lives in the caller's work array ``w`` (``avoid_stack``), so a
    part needs only ``arg``, ``res`` and ``w``, and calling the parts in order is the original
    function. Compilers optimise per function with costs that grow faster than its length;
    cut, the time and memory to compile grow linearly with the law.
    """
    lines, out, i = src.split("\n"), [], 0
    while i < len(lines):
        m = _SX_HEAD.match(lines[i])
        end = lines.index("}", i) if m else i
        body = lines[i + 1:end]
        # body: the first line (void) marks, the statements, "return 0;"
        if not m or len(body) < 2 + max_statements or body[-1].strip() != "return 0;":
            out.extend(lines[i:end + 1])
            i = end + 1
            continue
        stmts, parts = body[:-1], []
        for k in range(0, len(stmts), max_statements):
            parts.append(f"{m.group(1)}_part{len(parts)}")
            out.append(f"static void {parts[-1]}(const casadi_real** arg, casadi_real** res, "
                       "casadi_real* w) {")
            out.extend(stmts[k:k + max_statements])
            out.append("}\n")
        out.append(lines[i])
        out.extend(f"  {nm}(arg, res, w);" for nm in parts)
        out.extend([body[-1], "}"])
        i = end + 1
    return "\n".join(out)


# CasADi's preprocessor blocks that the export replaces by prefixed names
_PREFIX_BLOCK = re.compile(r"/\* How to prefix internal symbols \*/\n#ifdef CASADI_CODEGEN_PREFIX"
                           r"\n.*?\n#endif\n", re.S)
_EXPORT_BLOCK = re.compile(r"/\* Symbol visibility in DLLs \*/\n#ifndef CASADI_SYMBOL_EXPORT\n"
                           r".*?\n#endif\n(?=\n)", re.S)
_TYPE_BLOCK = re.compile(r"#ifndef casadi_(real|int)\n#define casadi_\1 \w+\n#endif\n\n?")
_INTERNAL_DEFINES = re.compile(r"/\* Add prefix to internal symbols \*/\n"
                               r"(?:#define casadi_\w+ CASADI_PREFIX\(\w+\)\n)*")
# a function defined at file scope without ``static`` (after the renaming)
_EXTERNAL_DEF = re.compile(r"^(?!static |typedef |#|\s)(?P<head>[A-Za-z_][\w \*]*?\b(?P<name>\w+)"
                           r"\([^()]*\)\s*)\{", re.M)


def _types(prefix: str, real: str) -> str:
    """The typedefs of an export's generated code, ``<prefix>_real`` and ``<prefix>_int``.

    Guarded, so that the step's header and the FMU's outputs header (the same prefix) may be
    included together; two exports with different prefixes have different names.
    """
    PU = prefix.upper()
    return (f"#ifndef {PU}_REAL_DEFINED\n#define {PU}_REAL_DEFINED\n"
            f"typedef {real} {prefix}_real;  /* every value of this export */\n"
            f"typedef int {prefix}_int;\n#endif\n")


def _prefixed(src: str, hdr: str, core: str, prefix: str, real: str) -> tuple[str, str]:
    """CasADi's source and header with every name prefixed, for two exports in one image.

    CasADi's ``casadi_real``/``casadi_int`` macros become the typedefs ``<prefix>_real`` and
    ``<prefix>_int`` (a header of another precision no longer changes them); its internal
    functions and constants ``casadi_f0``, ``casadi_sq``, ``casadi_s0``… become ``static``
    ``<core>_f0``… (no macro renames them); the source includes its own header, so that every
    external function has its prototype; the header gets an include guard. Only names change:
    the arithmetic is CasADi's, statement for statement.
    """
    guard = f"{core.upper()}_H"

    def rename(text: str) -> str:
        text = re.sub(r"\bcasadi_real\b", f"{prefix}_real", text)
        text = re.sub(r"\bcasadi_int\b", f"{prefix}_int", text)
        return re.sub(r"\bcasadi_(\w+)", rf"{core}_\1", text)

    hdr = _TYPE_BLOCK.sub("", hdr)
    hdr = hdr.replace('#ifdef __cplusplus\nextern "C" {',
                      f'#ifndef {guard}\n#define {guard}\n\n{_types(prefix, real)}\n'
                      '#ifdef __cplusplus\nextern "C" {', 1)
    hdr = rename(hdr).rstrip("\n") + f"\n\n#endif /* {guard} */\n"
    src = _TYPE_BLOCK.sub("", _INTERNAL_DEFINES.sub("", _EXPORT_BLOCK.sub(
        "", _PREFIX_BLOCK.sub("", src))))
    src = src.replace("CASADI_SYMBOL_EXPORT ", "")
    src = src.replace("#include <math.h>\n", f'#include <math.h>\n#include "{core}.h"\n', 1)
    src = rename(src)
    declared = set(re.findall(r"\b(\w+)\(", hdr))

    def local(m: re.Match) -> str:
        return m.group(0) if m.group("name") in declared else "static " + m.group(0)

    src = _EXTERNAL_DEF.sub(local, src)
    if re.search(r"\bCASADI_", src + hdr):  # pragma: no cover - a CasADi change would show here
        raise RuntimeError("the generated code has a CasADi macro rabc does not prefix")
    return src, hdr


def generate(fn: ca.Function, real: str = "double", prefix: str = "rabc") -> tuple[str, str]:
    """C source and header of ``fn`` as the export writes them: ``(source, header)``.

    CasADi's code generator with intermediate values in the caller's work array, long bodies
    cut into parts (:data:`MAX_STATEMENTS`), every parameter marked used, in ``float``
    arithmetic throughout when ``real="float"``, and every name prefixed: the types are
    ``<prefix>_real`` and ``<prefix>_int``, the internal functions ``static``, the header
    guarded and included by the source.
    """
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{fn.name()}.c", {**_CG_OPTS, "casadi_real": real})
        cg.add(fn)
        cg.generate(tmp + "/")
        src = (Path(tmp) / f"{fn.name()}.c").read_text()
        hdr = (Path(tmp) / f"{fn.name()}.h").read_text()
    src = _mark_parameters_used(_split_functions(src))
    if real == "float":
        src = _single_precision(src)
    src, hdr = _prefixed(src, hdr, fn.name(), prefix, real)
    if "malloc" in src or "calloc" in src:  # pragma: no cover - a CasADi change would show here
        raise RuntimeError("the generated code allocates memory; refusing to export it")
    return src, hdr


def export_c(
    law: ControllerLaw,
    out,
    *,
    reference: Reference | None = None,
    discretisation: Discretisation | None = None,
    ts_source: str | None = None,
    params: ParamValues | None = None,
    xi0=None,
    real: str = "double",
    prefix: str = "rabc",
    force: bool = False,
    title: str = "",
    report: bool = True,
    estimator: DeployedEstimator | None = None,
    loop=None,
    reference_period: float | None = None,
) -> list[Path]:
    """Write C99 source for one controller step into the folder ``out``.

    Parameters
    ----------
    law : ControllerLaw
    out : path
        The export folder. Created if needed; one that exists and is not empty is refused
        unless ``force`` (then rabc's files in it are overwritten, others are left alone).
    reference : Reference, optional
        Compiled into the step: ``rabc_step()`` then takes ``t`` and computes
        ``y_d(t), …, y_d^(n)(t)`` itself. Without one, ``rabc_step()`` takes ``r``.
    discretisation : Discretisation, optional
        The sample period the example and the defaults are made for (``rabc_step()`` takes
        ``Ts`` as an argument), the discretisation of the adaptation laws (see
        :mod:`rabc.design.discrete`) and whether the raw estimates are clipped to their
        projection sets after the step (default: ``Discretisation()``).
    ts_source : str, optional
        Where ``Ts`` came from, in words, for the header and the README (``rabc export-c``
        says "the scenario file's sample_time" or "the --sample-time option"). Default:
        the discretisation given, or rabc's default.
    params : mapping, optional
        Overrides of the controller parameters; the result is the constant
        ``<prefix>_p_default`` (the caller may pass any other vector).
    xi0 : array_like, optional
        The initial controller state written as ``<prefix>_xi0`` (default: the law's).
    real : {"double", "float"}
        The arithmetic of the code and of its interface; ``"float"`` is single precision
        throughout (``float`` literals and math functions).
    prefix : str
        A C identifier; the interface is ``<prefix>_step()`` in ``<prefix>.h``.
    force : bool
        Write into a folder that is not empty, and write an export whose check run (``loop``)
        diverges, with an :class:`~rabc.deploy.checks.ExportCheckWarning`.
    title : str
        A line for the README and the header comment (e.g. the scenario's name).
    report : bool
        Compile the export (when a C compiler is found) and add its resources to the README:
        code size, stack use, static and work memory, the time to compile and one step's
        time (see :mod:`rabc.deploy.resources`).
    estimator : DeployedEstimator, optional
        Run inside ``<prefix>_sample()``, which then takes the measured outputs ``y`` in
        place of the state (see :mod:`rabc.deploy.observer`); its state lives in the
        controller record beside ``xi`` and ``<prefix>_reset()`` restarts it.
    loop : ClosedLoop, optional
        The closed loop the export is for (plant, reference, start). When given, the export
        runs the sampled loop at its ``Ts`` over a short horizon before writing anything
        (:mod:`rabc.deploy.checks`): a loop that diverges is refused with the state and the
        time (:class:`~rabc.errors.InputError`) unless ``force``; a float export reports its
        largest command difference from double and warns above
        :data:`~rabc.deploy.checks.FLOAT_TOLERANCE`. The results go into the README.
    reference_period : float, optional
        A period ``P > 0`` of ``reference`` (checked on its derivatives): the step then
        evaluates the reference at the phase ``fmod(t, P)`` instead of ``t``, so that the
        arguments of its sin/cos stay within one period however long the controller has run
        (the time of ``δ(t)`` stays ``t``). For ``t < P`` the step is the same to the last
        bit; later the phase differs from ``t − kP`` by the rounding of ``P``. A reference
        that repeats only after a start-up (``atan(sin t)(1 − exp(−0.01 t³))``) is evaluated at
        ``t`` until the first whole period ``t_p`` from which it repeats, then at
        ``t_p + fmod(t − t_p, P)``.

    Returns
    -------
    list of Path
        The files written.

    Examples
    --------
    >>> import tempfile
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> files = export_c(law, tempfile.mkdtemp(), reference=example2.reference(),
    ...                  report=False)
    >>> sorted(f.name for f in files)[:4]
    ['Makefile', 'README.md', 'bench.c', 'main.c']
    """
    out = check_folder(out, force)
    files, ctx = c_sources(law, reference=reference, discretisation=discretisation,
                           ts_source=ts_source, params=params, xi0=xi0, real=real,
                           prefix=prefix, title=title, estimator=estimator,
                           reference_period=reference_period)
    checks = (check_export(files, ctx, loop, force=force).markdown() if loop is not None
              else NOT_CHECKED)
    resources = measure(files, ctx).markdown() if report else NOT_MEASURED
    files = {**files, "README.md": render_template("README.md", {**ctx.template_values(),
                                                                 "resources": resources,
                                                                 "checks": checks})}
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in files.items():
        atomic_write_text(out / name, text)
        written.append(out / name)
    return written


def check_folder(out, force: bool) -> Path:
    """``out`` as a folder rabc may write an export into (see :func:`export_c`)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("out", f"export folder {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ParameterError("force", f"export folder {str(out)!r} exists and is not empty; "
                                      "choose another folder, or overwrite rabc's files in it "
                                      "with force=True")
    return out


def c_sources(law: ControllerLaw, *, reference: Reference | None = None,
              discretisation: Discretisation | None = None, ts_source: str | None = None,
              params: ParamValues | None = None, xi0=None, real: str = "double",
              prefix: str = "rabc", title: str = "",
              estimator: DeployedEstimator | None = None, reference_period: float | None = None,
              ) -> tuple[Mapping[str, str], ExportContext]:
    """The files of a C export, ``{name: text}``, and the context they were rendered with.

    The README is rendered by the caller (it reports the resources of the other files).
    Arguments as in :func:`export_c`.
    """
    check_law_and_reference(law, reference)
    d = check_discretisation(discretisation)
    step_reference = reference
    if reference_period is not None:
        reference_period, start = check_period(reference, reference_period, law.system.n)
        step_reference = PhaseReference(reference, reference_period, start)
    if ts_source is None:
        ts_source = ("the discretisation given to the export" if discretisation is not None
                     else "rabc's default: no discretisation given")
    core = core_name(prefix)
    p = law.params.pack(params)
    xi_init = law.xi0 if xi0 is None else V.vector("xi0", xi0, law.n_states)
    fn = step_function(law, d.method, step_reference, guard=d.guard, signals=False)
    fn = ca.Function(core, fn.sx_in(), fn.call(fn.sx_in()), fn.name_in(), fn.name_out())
    if estimator is not None and not isinstance(estimator, DeployedEstimator):
        raise InputTypeError("estimator must be a DeployedEstimator or None")
    efn = None
    if estimator is not None:
        e = estimator.function
        efn = ca.Function(estimator_name(prefix), e.sx_in(), e.call(e.sx_in()), e.name_in(),
                          e.name_out())
    ctx = ExportContext(law=law, discretisation=d, reference=reference,  # validated here,
                        p=tuple(float(v) for v in p),                 # before generating
                        xi0=tuple(float(v) for v in xi_init),
                        real=real, prefix=prefix, title=title, sizes=FunctionSizes.of(fn),
                        ts_source=str(ts_source), estimator=estimator,
                        estimator_sizes=None if efn is None else FunctionSizes.of(efn),
                        reference_period=reference_period,
                        reference_start=start if reference_period is not None else 0.0)
    src, hdr = generate(fn, real, prefix)
    values = ctx.template_values()
    files = {f"{core}.c": src, f"{core}.h": hdr}
    if efn is not None:
        files[f"{ctx.estimator_core}.c"], files[f"{ctx.estimator_core}.h"] = generate(efn, real,
                                                                               prefix)
    for template, name in _TEMPLATES:
        files[name.format(P=prefix)] = render_template(template, values)
    return files, ctx


class PhaseReference(Reference):
    """``reference`` evaluated at a bounded phase: ``t`` before ``start``, then
    ``start + fmod(t − start, period)``. Its derivatives are the reference's, taken before the
    phase is substituted (``d fmod(t, P)/dt = 1``)."""

    def __init__(self, reference: Reference, period: float, start: float = 0.0) -> None:
        self.__dict__.update(reference.__dict__)
        self._cache = {}
        self.period, self.start = float(period), float(start)
        self._base = reference

    def phase(self, t: ca.SX) -> ca.SX:
        """The time the reference is evaluated at."""
        wrapped = ca.fmod(t - self.start, self.period) if self.start else ca.fmod(t, self.period)
        if not self.start:
            return wrapped
        return ca.if_else(t < self.start, t, self.start + wrapped)

    def expressions(self, order: int, t: ca.SX | None = None) -> list[ca.SX]:
        t = self._t if t is None else t
        return self._base.expressions(order, self.phase(t))


#: Periods of start-up a reference may take before it repeats (``check_period``).
MAX_START_PERIODS = 64


def check_period(reference: Reference | None, period, order: int) -> tuple[float, float]:
    """``(period, start)``: ``period`` if ``reference`` and its ``order`` derivatives repeat
    with it (to 1e-12 of their largest value) from ``start``, the first whole number of periods
    from which they do (a start-up such as ``1 − exp(−t³)`` ends)."""
    if reference is None:
        raise ParameterError("reference_period", "reference_period needs the reference compiled "
                                                 "into the step (not the reference as an input)")
    P = V.positive("reference_period", period)
    f = reference.derivatives(order)
    u = np.linspace(0.0, P, 97)
    for k in range(MAX_START_PERIODS + 1):
        t = k * P + u
        a = np.asarray(f.map(t.size)(t[None, :]))
        gaps = [np.abs(a - np.asarray(f.map(t.size)(t[None, :] + m * P))) for m in (1, 7)]
        scale = max(1.0, float(np.max(np.abs(a))))
        if all(np.all(np.isfinite(g)) and g.max() <= 1e-12 * scale for g in gaps):
            return P, k * P
        if k == 0:
            first = gaps[0]
    kk, j = np.unravel_index(int(np.nanargmax(np.where(np.isfinite(first), first, np.inf))),
                             first.shape)
    what = "y_d" if kk == 0 else f"y_d^({kk})"
    raise ParameterError("reference_period", f"reference_period {P!r} is not a period of the "
                         f"reference y_d(t) = {reference.text}: {what}(t + {P!r}) differs from "
                         f"{what}(t) by {float(first[kk, j]):.3g} at t = {u[j]:.6g}, and it does "
                         f"not repeat from any of the first {MAX_START_PERIODS} periods")


#: The README's check section when the export was written without its closed loop.
NOT_CHECKED = ("Not checked: the export was written without its closed loop (`rabc export-c` "
               "checks it; from Python, pass `loop=` to `export_c`).")


# -- the files ------------------------------------------------------------------------------
#: template in rabc/deploy/templates -> the file it becomes
_TEMPLATES = (("prefix.h", "{P}.h"), ("prefix.c", "{P}.c"), ("main.c", "main.c"),
              ("replay.c", "replay.c"), ("bench.c", "bench.c"), ("Makefile", "Makefile"))

