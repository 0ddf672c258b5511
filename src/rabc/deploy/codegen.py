"""C export of the controller step.

CasADi generates C99 for the step Function of :mod:`rabc.design.discrete` (the same graph the
stepping object and the sampled-data simulation call). rabc adds a small documented
interface, ``rabc_step()``, that passes caller-provided work arrays, the default parameters and
initial state as constant data, a 1 kHz example loop, a replay program that checks a build
against Python, a step benchmark, a Makefile and a README with the export's measured resources
(:mod:`rabc.deploy.resources`); their text is in ``rabc/deploy/templates``. The generated code
allocates nothing and keeps no state of its own: everything that changes lives in the caller's
arrays. It is written in ``double`` or, for single-precision FPUs, in ``float`` throughout, and
long generated bodies are cut into functions that a compiler handles in linear time.
"""

from __future__ import annotations

import re
import string
import tempfile
from collections.abc import Mapping
from importlib.resources import files as package_files
from pathlib import Path

import casadi as ca
import numpy as np

from .. import _validate as V
from .._io import atomic_write_text
from ..design.discrete import check_method, step_function
from ..design.law import ControllerLaw
from ..errors import InputError, ParameterError
from ..model.reference import Reference
from .resources import NOT_MEASURED, measure
from .runtime import check_law_and_reference

__all__ = [
    "CFLAGS",
    "MAX_STATEMENTS",
    "REALS",
    "c_sources",
    "check_folder",
    "export_c",
    "generate",
    "render_template",
]

#: The flags the exported code is checked with.
CFLAGS = "-std=c99 -O2 -Wall -Wextra -Werror"

#: The arithmetic the export can be written in (``casadi_real``).
REALS = ("double", "float")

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


def _c_array(values, real: str = "double") -> str:
    vals = [repr(float(v)) for v in np.asarray(values, dtype=float).ravel()]
    for v in vals:
        if v in ("inf", "-inf", "nan"):
            raise InputError(f"a parameter or initial state is not finite ({v}); "
                             "the C export needs finite values")
    vals = [_literal(v, real) for v in vals]
    return "{" + ", ".join(vals) + "}" if vals else "{0.0}"


def _literal(text: str, real: str) -> str:
    """A floating-point literal of type ``real`` (``1.5`` or ``1.5f``)."""
    return text + "f" if real == "float" else text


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


def generate(fn: ca.Function, real: str = "double") -> tuple[str, str]:
    """C source and header of ``fn`` as the export writes them: ``(source, header)``.

    CasADi's code generator with intermediate values in the caller's work array, long bodies
    cut into parts (:data:`MAX_STATEMENTS`), every parameter marked used, and in ``float``
    arithmetic throughout when ``real="float"``.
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
    if "malloc" in src or "calloc" in src:  # pragma: no cover - a CasADi change would show here
        raise RuntimeError("the generated code allocates memory; refusing to export it")
    return src, hdr


def _macro(name: str) -> str:
    return re.sub(r"\W", "_", name)  # case kept: theta_min and Theta_min are different


def export_c(
    law: ControllerLaw,
    out,
    *,
    reference: Reference | None = None,
    Ts: float = 1e-3,
    method: str = "euler",
    params: Mapping[str, object] | None = None,
    xi0=None,
    guard: bool = True,
    real: str = "double",
    prefix: str = "rabc",
    force: bool = False,
    title: str = "",
    report: bool = True,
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
    Ts : float
        The sample period the example and the defaults are made for (``rabc_step()`` takes
        ``Ts`` as an argument).
    method : {"euler", "rk4"}
        Discretisation of the adaptation laws (see :mod:`rabc.design.discrete`).
    params : mapping, optional
        Overrides of the controller parameters; the result is the constant
        ``<prefix>_p_default`` (the caller may pass any other vector).
    xi0 : array_like, optional
        The initial controller state written as ``<prefix>_xi0`` (default: the law's).
    guard : bool
        Clip the raw estimates to their projection sets after the step.
    real : {"double", "float"}
        The arithmetic of the code and of its interface; ``"float"`` is single precision
        throughout (``float`` literals and math functions).
    prefix : str
        A C identifier; the interface is ``<prefix>_step()`` in ``<prefix>.h``.
    force : bool
        Write into a folder that is not empty.
    title : str
        A line for the README and the header comment (e.g. the scenario's name).
    report : bool
        Compile the export (when a C compiler is found) and add its resources to the README:
        code size, stack use, static and work memory, the time to compile and one step's
        time (see :mod:`rabc.deploy.resources`).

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
    files, ctx = c_sources(law, reference=reference, Ts=Ts, method=method, params=params,
                           xi0=xi0, guard=guard, real=real, prefix=prefix, title=title)
    ctx["resources"] = measure(files, ctx).markdown() if report else NOT_MEASURED
    files["README.md"] = render_template("README.md", ctx)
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


def c_sources(law: ControllerLaw, *, reference: Reference | None = None, Ts: float = 1e-3,
              method: str = "euler", params: Mapping[str, object] | None = None, xi0=None,
              guard: bool = True, real: str = "double", prefix: str = "rabc",
              title: str = "") -> tuple[dict[str, str], dict]:
    """The files of a C export, ``{name: text}``, and the values they were rendered with.

    The README is rendered by the caller (it reports the resources of the other files).
    Arguments as in :func:`export_c`.
    """
    check_law_and_reference(law, reference)
    Ts = V.positive("Ts", Ts)
    method = check_method(method)
    if real not in REALS:
        raise ParameterError("real", f"real must be one of {', '.join(REALS)}, got {real!r}")
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z_]\w{0,40}", prefix):
        raise ParameterError("prefix", f"prefix must be a C identifier (letters, digits, _), "
                                       f"got {prefix!r}")
    p = law.params.pack(params)
    xi_init = law.xi0 if xi0 is None else V.vector("xi0", xi0, law.n_states)
    P_arr, XI_arr = _c_array(p, real), _c_array(xi_init, real)  # finite, before any work

    fn = step_function(law, method, reference, guard=guard, signals=False)
    core = f"{prefix}_step_casadi"
    fn = ca.Function(core, fn.sx_in(), fn.call(fn.sx_in()), fn.name_in(), fn.name_out())
    src, hdr = generate(fn, real)

    n, nxi = law.system.n, law.n_states
    ctx = {
        "P": prefix, "PU": prefix.upper(), "core": core, "n": n, "nxi": nxi, "nr": n + 1,
        "np": law.params.size, "Ts": _literal(repr(Ts), real), "method": method,
        "samples": max(1, round(1.0 / Ts)),
        "real": real, "sz_arg": fn.sz_arg(), "sz_res": fn.sz_res(), "sz_iw": max(1, fn.sz_iw()),
        "sz_w": max(1, fn.sz_w()), "title": title or f"order n = {law.system.n}",
        "law": law.name, "ref": reference is not None,
        "ref_text": reference.text if reference is not None else "",
        "p_default": P_arr, "xi0": XI_arr, "p_values": p, "instructions": fn.n_instructions(),
    }
    ctx.update(_context(law, ctx))
    files = {f"{core}.c": src, f"{core}.h": hdr}
    for template, name in _TEMPLATES:
        files[name.format(P=prefix)] = render_template(template, ctx)
    return files, ctx


# -- the files ------------------------------------------------------------------------------
#: template in rabc/deploy/templates -> the file it becomes
_TEMPLATES = (("prefix.h", "{P}.h"), ("prefix.c", "{P}.c"), ("main.c", "main.c"),
              ("replay.c", "replay.c"), ("bench.c", "bench.c"), ("Makefile", "Makefile"))


def render_template(template: str, ctx: dict) -> str:
    """The text of ``rabc/deploy/templates/<template>`` with ``ctx`` substituted."""
    text = (package_files("rabc.deploy") / "templates" / template).read_text()
    return string.Template(text).substitute({k: str(v) for k, v in ctx.items()})


def _step_signature(c: dict) -> str:
    R, PU = c["real"], c["PU"]
    r = f"const {R} r[{PU}_NR], " if not c["ref"] else ""
    return (f"int {c['P']}_step({R} t, const {R} x[{PU}_N], "
            f"const {R} xi[{PU}_NXI], {r}const {R} p[{PU}_NP], {R} Ts,\n"
            f"    {R} *v, {R} xi_next[{PU}_NXI], {c['P']}_work *work)")


def _context(law: ControllerLaw, c: dict) -> dict:
    """The computed pieces of the templates."""
    P, PU, ref = c["P"], c["PU"], c["ref"]
    offs, rows, off = [], [], 0
    defaults = law.params.unpack(c["p_values"])
    for nm in law.params.names:
        sz = law.params.sizes[nm]
        offs.append(f"#define {PU}_P_{_macro(nm):<14s} {off:3d}  /* {nm}, {sz} entr"
                    f"{'y' if sz == 1 else 'ies'} */")
        rows.append(f"| `{nm}` | {off} | {sz} | {', '.join(f'{v:g}' for v in defaults[nm])} |")
        off += sz
    sig = _step_signature(c)
    args = ["&t", "x", "xi"] + ([] if ref else ["r"]) + ["p", "&Ts"]
    R = c["real"]
    ref_stub = "" if ref else f"""
/* The reference [y_d, y_d', ..., y_d^(n)] at t (replace with the rig's trajectory). */
static void read_reference({R} t, {R} r[{PU}_NR]) {{
  int i;
  for (i = 0; i < {PU}_NR; ++i) r[i] = 0 * t;
}}
"""
    return {
        "signature": sig,
        "signature_comment": sig.replace("\n", "\n *   "),
        "ref_comment": (f" * The reference y_d(t) = {c['ref_text']} and its derivatives are "
                        "computed inside\n * the step from t." if ref else
                        f" * The caller passes the reference r = [y_d, y_d', ..., "
                        f"y_d^({c['n']})] at t."),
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
        "nr_in": 0 if ref else c["nr"],
        "r_arg": "" if ref else f"rin + 1 + {PU}_N, ",
        "r_arg_readme": "" if ref else ", r",
        "cflags": CFLAGS,
        "objs": f"{P}.c {c['core']}.c",
        "ref_line": (f"The reference `y_d(t) = {c['ref_text']}` and its {c['n']} derivatives "
                     "are compiled into the step: `t` is all it needs." if ref else
                     f"The caller passes `r = [y_d, y_d', …, y_d^({c['n']})]` at `t` "
                     f"(`{PU}_NR` entries)."),
        "state_rows": "\n".join(f"| {i} | `{nm}` |" for i, nm in enumerate(law.state_names)),
        "x_rows": "\n".join(f"| {i} | `{nm}` |"
                            for i, nm in enumerate(law.system.state_names)),
        "param_rows": "\n".join(rows),
    }
