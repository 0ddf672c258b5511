"""C export of the controller step.

CasADi generates C99 for the step Function of :mod:`rabc.design.discrete` (the same graph the
stepping object and the sampled-data simulation call). rabc adds a small documented
interface, ``rabc_step()``, that passes caller-provided work arrays, the default parameters and
initial state as constant data, a 1 kHz example loop, a replay program that checks a build
against Python, a Makefile and a README; their text is in ``rabc/deploy/templates``. The
generated code allocates nothing and keeps no state of its own: everything that changes lives
in the caller's arrays.
"""

from __future__ import annotations

import re
import string
import tempfile
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from .. import _validate as V
from .._io import atomic_write_text
from ..design.discrete import check_method, step_function
from ..design.law import ControllerLaw
from ..errors import ParameterError
from ..model.reference import Reference
from .runtime import check_law_and_reference

__all__ = ["export_c", "CFLAGS"]

#: The flags the exported code is checked with.
CFLAGS = "-std=c99 -O2 -Wall -Wextra -Werror"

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


def _c_array(values) -> str:
    vals = [repr(float(v)) for v in np.asarray(values, dtype=float).ravel()]
    for v in vals:
        if v in ("inf", "-inf", "nan"):
            raise ValueError(f"a parameter or initial state is not finite ({v}); "
                             "the C export needs finite values")
    return "{" + ", ".join(vals) + "}" if vals else "{0.0}"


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
    prefix: str = "rabc",
    force: bool = False,
    title: str = "",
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
    prefix : str
        A C identifier; the interface is ``<prefix>_step()`` in ``<prefix>.h``.
    force : bool
        Write into a folder that is not empty.
    title : str
        A line for the README and the header comment (e.g. the scenario's name).

    Returns
    -------
    list of Path
        The files written.

    Examples
    --------
    >>> import tempfile
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> files = export_c(law, tempfile.mkdtemp(), reference=example2.reference())
    >>> sorted(f.name for f in files)[:4]
    ['Makefile', 'README.md', 'main.c', 'rabc.c']
    """
    check_law_and_reference(law, reference)
    Ts = V.positive("Ts", Ts)
    method = check_method(method)
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z_]\w{0,40}", prefix):
        raise ParameterError("prefix", f"prefix must be a C identifier (letters, digits, _), "
                                       f"got {prefix!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("out", f"export folder {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ParameterError("force", f"export folder {str(out)!r} exists and is not empty; "
                                      "choose another folder, or overwrite rabc's files in it "
                                      "with force=True")
    p = law.params.pack(params)
    xi_init = law.xi0 if xi0 is None else V.vector("xi0", xi0, law.n_states)
    P_arr, XI_arr = _c_array(p), _c_array(xi_init)  # check finiteness before writing anything
    out.mkdir(parents=True, exist_ok=True)

    fn = step_function(law, method, reference, guard=guard, signals=False)
    core = f"{prefix}_step_casadi"
    fn = ca.Function(core, fn.sx_in(), fn.call(fn.sx_in()), fn.name_in(), fn.name_out())
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{core}.c", _CG_OPTS)
        cg.add(fn)
        cg.generate(tmp + "/")
        src = (Path(tmp) / f"{core}.c").read_text()
        hdr = (Path(tmp) / f"{core}.h").read_text()
    src = _mark_parameters_used(src)
    if "malloc" in src or "calloc" in src:  # pragma: no cover - a CasADi change would show here
        raise RuntimeError("the generated code allocates memory; refusing to export it")

    n, nxi = law.system.n, law.n_states
    ctx = {
        "P": prefix, "PU": prefix.upper(), "core": core, "n": n, "nxi": nxi, "nr": n + 1,
        "np": law.params.size, "Ts": repr(Ts), "method": method,
        "sz_arg": fn.sz_arg(), "sz_res": fn.sz_res(), "sz_iw": max(1, fn.sz_iw()),
        "sz_w": max(1, fn.sz_w()), "title": title or f"order n = {law.system.n}",
        "law": law.name, "ref": reference is not None,
        "ref_text": reference.text if reference is not None else "",
        "p_default": P_arr, "xi0": XI_arr, "p_values": p,
    }
    ctx.update(_context(law, ctx))
    files = {f"{core}.c": src, f"{core}.h": hdr}
    for template, name in _TEMPLATES:
        files[name.format(P=prefix)] = _render(template, ctx)
    written = []
    for name, text in files.items():
        atomic_write_text(out / name, text)
        written.append(out / name)
    return written


# -- the files ------------------------------------------------------------------------------
#: template in rabc/deploy/templates -> the file it becomes
_TEMPLATES = (("prefix.h", "{P}.h"), ("prefix.c", "{P}.c"), ("main.c", "main.c"),
              ("replay.c", "replay.c"), ("Makefile", "Makefile"), ("README.md", "README.md"))


def _render(template: str, ctx: dict) -> str:
    text = (resources.files("rabc.deploy") / "templates" / template).read_text()
    return string.Template(text).substitute({k: str(v) for k, v in ctx.items()})


def _step_signature(c: dict) -> str:
    r = f"const double r[{c['PU']}_NR], " if not c["ref"] else ""
    return (f"int {c['P']}_step(double t, const double x[{c['PU']}_N], "
            f"const double xi[{c['PU']}_NXI], {r}const double p[{c['PU']}_NP], double Ts,\n"
            f"    double *v, double xi_next[{c['PU']}_NXI], {c['P']}_work *work)")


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
    ref_stub = "" if ref else f"""
/* The reference [y_d, y_d', ..., y_d^(n)] at t (replace with the rig's trajectory). */
static void read_reference(double t, double r[{PU}_NR]) {{
  int i;
  for (i = 0; i < {PU}_NR; ++i) r[i] = 0.0 * t;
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
        "ref_inside": 1 if ref else 0,
        "offsets": "\n".join(offs),
        "set_args": "\n".join(f"  arg[{i}] = {a};" for i, a in enumerate(args)),
        "ref_stub": ref_stub,
        "ref_decl": "" if ref else f"  double r[{PU}_NR];\n",
        "ref_read": "" if ref else "    read_reference(t, r);\n",
        "ref_arg": "" if ref else "r, ",
        "ref_columns": "" if ref else " r_0 ... r_n",
        "ref_columns_readme": "" if ref else " r_0 … r_n",
        "nr_in": 0 if ref else c["nr"],
        "r_arg": "" if ref else f"in + 1 + {PU}_N, ",
        "r_arg_readme": "" if ref else ", r",
        "cflags": CFLAGS,
        "objs": f"{P}.c {c['core']}.c",
        "ref_line": (f"The reference `y_d(t) = {c['ref_text']}` and its {c['n']} derivatives "
                     "are compiled into the step: `t` is all it needs." if ref else
                     f"The caller passes `r = [y_d, y_d', …, y_d^({c['n']})]` at `t` "
                     f"(`{PU}_NR` entries)."),
        "state_rows": "\n".join(f"| {i} | `{nm}` |" for i, nm in enumerate(law.state_names)),
        "param_rows": "\n".join(rows),
    }
