"""C export of the controller step.

CasADi generates C99 for the step Function of :mod:`rabc.runtime` (the same graph the stepping
object and the sampled-data simulation call). rabc adds a small documented interface,
``rabc_step()``, that passes caller-provided work arrays, the default parameters and initial
state as constant data, a 1 kHz example loop, a replay program that checks a build against
Python, a Makefile and a README. The generated code allocates nothing and keeps no state of its
own: everything that changes lives in the caller's arrays.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Mapping
from pathlib import Path

import casadi as ca
import numpy as np

from . import _validate as V
from ._io import atomic_write_text
from .law import ControllerLaw
from .reference import Reference
from .runtime import _method, step_function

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
        Discretisation of the adaptation laws (see :mod:`rabc.runtime`).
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
    >>> from rabc.paper import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> files = export_c(law, tempfile.mkdtemp(), reference=example2.reference())
    >>> sorted(f.name for f in files)[:4]
    ['Makefile', 'README.md', 'main.c', 'rabc.c']
    """
    if not isinstance(law, ControllerLaw):
        raise ValueError("law must be a ControllerLaw (from a controller's synthesize())")
    if reference is not None and not isinstance(reference, Reference):
        raise ValueError("reference must be a Reference or None")
    Ts = V.positive("Ts", Ts)
    method = _method(method)
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z_]\w{0,40}", prefix):
        raise ValueError(f"prefix must be a C identifier (letters, digits, _), got {prefix!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"export folder {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ValueError(f"export folder {str(out)!r} exists and is not empty; choose another "
                         "folder or pass --force (force=True) to overwrite rabc's files in it")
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
    files = {
        f"{core}.c": src,
        f"{core}.h": hdr,
        f"{prefix}.h": _header(law, ctx),
        f"{prefix}.c": _wrapper(ctx),
        "main.c": _main(ctx),
        "replay.c": _replay(ctx),
        "Makefile": _makefile(ctx),
        "README.md": _readme(law, ctx),
    }
    written = []
    for name, text in files.items():
        atomic_write_text(out / name, text)
        written.append(out / name)
    return written


# -- the files ------------------------------------------------------------------------------
def _step_signature(c: dict) -> str:
    r = f"const double r[{c['PU']}_NR], " if not c["ref"] else ""
    return (f"int {c['P']}_step(double t, const double x[{c['PU']}_N], "
            f"const double xi[{c['PU']}_NXI], {r}const double p[{c['PU']}_NP], double Ts,\n"
            f"    double *v, double xi_next[{c['PU']}_NXI], {c['P']}_work *work)")


def _header(law: ControllerLaw, c: dict) -> str:
    PU = c["PU"]
    offs, off = [], 0
    for nm in law.params.names:
        sz = law.params.sizes[nm]
        offs.append(f"#define {PU}_P_{_macro(nm):<14s} {off:3d}  /* {nm}, {sz} entr"
                    f"{'y' if sz == 1 else 'ies'} */")
        off += sz
    states = "\n".join(f" *   xi[{i}] = {nm}" for i, nm in enumerate(law.state_names))
    ref = (f" * The reference y_d(t) = {c['ref_text']} and its derivatives are computed inside\n"
           " * the step from t."
           if c["ref"] else
           f" * The caller passes the reference r = [y_d, y_d', ..., y_d^({c['n']})] at t.")
    return f"""/* {c['P']}.h: one sample of the {c['law']} controller ({c['title']}),
 * exported by rabc.
 *
 *   {_step_signature(c).replace(chr(10), chr(10) + ' *   ')};
 *
 * returns the command *v at sample time t from the measured state x and the controller
 * state xi, and writes the state for the next sample into xi_next (adaptation laws advanced
 * over Ts by {c['method']}, inputs held; raw estimates clipped to their projection sets).
{ref}
 * The return value is 0 on success.
 *
 * No dynamic allocation, no state outside the caller's arrays: work is scratch memory the
 * caller owns (one per thread), and {c['P']}_p_default / {c['P']}_xi0 are constant data.
 * xi and xi_next must not overlap.
 *
 * Controller state:
{states}
 */
#ifndef {PU}_H
#define {PU}_H

#include "{c['core']}.h"

#define {PU}_N    {c['n']}   /* plant order: entries of x */
#define {PU}_NXI  {c['nxi']}   /* controller states */
#define {PU}_NR   {c['nr']}   /* reference entries [y_d, ..., y_d^(n)] */
#define {PU}_NP   {c['np']}  /* parameters */
#define {PU}_TS   {c['Ts']}  /* sample period of this export (s) */
#define {PU}_SZ_ARG {c['sz_arg']}
#define {PU}_SZ_RES {c['sz_res']}
#define {PU}_SZ_IW  {c['sz_iw']}
#define {PU}_SZ_W   {c['sz_w']}
#define {PU}_REFERENCE_INSIDE {1 if c['ref'] else 0}

/* Offsets of the named parameters in p (see README.md). */
{chr(10).join(offs)}

/* Scratch memory for one call; the caller owns it (stack, static or heap). */
typedef struct {{
  casadi_int iw[{PU}_SZ_IW];
  casadi_real w[{PU}_SZ_W];
}} {c['P']}_work;

/* The parameters and the initial controller state the export was made with. */
extern const double {c['P']}_p_default[{PU}_NP];
extern const double {c['P']}_xi0[{PU}_NXI];

{_step_signature(c)};

#endif /* {PU}_H */
"""


def _wrapper(c: dict) -> str:
    PU = c["PU"]
    args = ["&t", "x", "xi"] + ([] if c["ref"] else ["r"]) + ["p", "&Ts"]
    set_args = "\n".join(f"  arg[{i}] = {a};" for i, a in enumerate(args))
    return f"""/* {c['P']}.c: the documented interface around the CasADi-generated step
 * (see {c['P']}.h). */
#include "{c['P']}.h"

const double {c['P']}_p_default[{PU}_NP] = {c['p_default']};
const double {c['P']}_xi0[{PU}_NXI] = {c['xi0']};

{_step_signature(c)} {{
  const casadi_real *arg[{PU}_SZ_ARG];
  casadi_real *res[{PU}_SZ_RES];
  int i;
  for (i = 0; i < {PU}_SZ_ARG; ++i) arg[i] = 0;
  for (i = 0; i < {PU}_SZ_RES; ++i) res[i] = 0;
{set_args}
  res[0] = v;
  res[1] = xi_next;
  return {c['core']}(arg, res, work->iw, work->w, 0);
}}
"""


def _main(c: dict) -> str:
    P, PU = c["P"], c["PU"]
    ref_decl = "" if c["ref"] else f"  double r[{PU}_NR];\n"
    ref_read = "" if c["ref"] else "    read_reference(t, r);\n"
    ref_arg = "" if c["ref"] else "r, "
    ref_stub = "" if c["ref"] else f"""
/* The reference [y_d, y_d', ..., y_d^(n)] at t (replace with the rig's trajectory). */
static void read_reference(double t, double r[{PU}_NR]) {{
  int i;
  for (i = 0; i < {PU}_NR; ++i) r[i] = 0.0 * t;
}}
"""
    return f"""/* main.c: a control loop at 1/{PU}_TS Hz (1 kHz for Ts = 1e-3) around {P}_step().
 * Replace read_state(), apply_command() and wait_for_next_tick() with the rig's I/O and timer.
 * Build: make example   (or: cc -std=c99 -O2 main.c {P}.c {c['core']}.c -lm) */
#include <stdio.h>
#include <string.h>
#include "{P}.h"

/* The measured state at t (here: a stub that reads zeros). */
static void read_state(double t, double x[{PU}_N]) {{
  int i;
  for (i = 0; i < {PU}_N; ++i) x[i] = 0.0 * t;
}}
{ref_stub}
/* Send the command to the actuator (here: nothing). */
static void apply_command(double v) {{ (void)v; }}

/* Block until the next sample instant (here: return at once). */
static void wait_for_next_tick(void) {{ }}

int main(void) {{
  double x[{PU}_N], xi[{PU}_NXI], xi_next[{PU}_NXI], v = 0.0;
{ref_decl}  {P}_work work;
  long k, samples = (long)(1.0 / {PU}_TS + 0.5); /* one second of samples */
  memcpy(xi, {P}_xi0, sizeof xi);
  for (k = 0; k < samples; ++k) {{
    double t = k * {PU}_TS;
    read_state(t, x);
{ref_read}    if ({P}_step(t, x, xi, {ref_arg}{P}_p_default, {PU}_TS, &v, xi_next, &work) != 0) {{
      fprintf(stderr, "{P}_step failed at t = %g\\n", t);
      return 1;
    }}
    apply_command(v);
    memcpy(xi, xi_next, sizeof xi);
    wait_for_next_tick();
  }}
  printf("%ld samples, last command v = %.6g\\n", samples, v);
  return 0;
}}
"""


def _replay(c: dict) -> str:
    P, PU = c["P"], c["PU"]
    nr = 0 if c["ref"] else c["nr"]
    r_arg = "" if c["ref"] else "in + 1 + " + f"{PU}_N, "
    return f"""/* replay.c: run {P}_step() over a recorded input sequence, to check a build.
 * stdin: one sample per line, "t x_1 ... x_n{'' if c['ref'] else ' r_0 ... r_n'}".
 * stdout: one line per sample, "v xi_next_1 ... xi_next_m", printed with 17 digits.
 * The controller starts from {P}_xi0 with the parameters {P}_p_default. */
#include <stdio.h>
#include <string.h>
#include "{P}.h"

#define NIN (1 + {PU}_N + {nr})

int main(void) {{
  double in[NIN], xi[{PU}_NXI], xi_next[{PU}_NXI], v;
  {P}_work work;
  int i;
  memcpy(xi, {P}_xi0, sizeof xi);
  for (;;) {{
    for (i = 0; i < NIN; ++i)
      if (scanf("%lf", &in[i]) != 1) return i == 0 ? 0 : 2;
    if ({P}_step(in[0], in + 1, xi, {r_arg}{P}_p_default, {PU}_TS, &v, xi_next, &work) != 0)
      return 1;
    printf("%.17g", v);
    for (i = 0; i < {PU}_NXI; ++i) printf(" %.17g", xi_next[i]);
    printf("\\n");
    memcpy(xi, xi_next, sizeof xi);
  }}
}}
"""


def _makefile(c: dict) -> str:
    P = c["P"]
    objs = f"{P}.c {c['core']}.c"
    return f"""# Build the example loop and the replay check, with the flags rabc tests the
# export with.
CC ?= cc
CFLAGS ?= {CFLAGS}

all: example replay

example: main.c {objs} {P}.h {c['core']}.h
\t$(CC) $(CFLAGS) -o $@ main.c {objs} -lm

replay: replay.c {objs} {P}.h {c['core']}.h
\t$(CC) $(CFLAGS) -o $@ replay.c {objs} -lm

clean:
\trm -f example replay

.PHONY: all clean
"""


def _readme(law: ControllerLaw, c: dict) -> str:
    P, PU = c["P"], c["PU"]
    rows = []
    off = 0
    defaults = law.params.unpack(c["p_values"])
    for nm in law.params.names:
        sz = law.params.sizes[nm]
        val = ", ".join(f"{v:g}" for v in defaults[nm])
        rows.append(f"| `{nm}` | {off} | {sz} | {val} |")
        off += sz
    states = "\n".join(f"| {i} | `{nm}` |" for i, nm in enumerate(law.state_names))
    ref_line = (f"The reference `y_d(t) = {c['ref_text']}` and its {c['n']} derivatives are "
                "compiled into the step: `t` is all it needs."
                if c["ref"] else
                f"The caller passes `r = [y_d, y_d', …, y_d^({c['n']})]` at `t` "
                f"(`{PU}_NR` entries).")
    r_arg = "" if c["ref"] else ", r"
    return f"""# {c['title']}: C export of the {c['law']} controller step

Generated by rabc. The step is the same CasADi graph that rabc's stepping controller and
sampled-data simulation evaluate; CasADi wrote `{c['core']}.c/.h`, rabc wrote the interface
`{P}.h/.c`, the example loop `main.c`, the check `replay.c` and this file.

## The call

```c
#include "{P}.h"

{P}_work work;                        /* scratch memory, owned by the caller */
double xi[{PU}_NXI], xi_next[{PU}_NXI], x[{PU}_N], v;
memcpy(xi, {P}_xi0, sizeof xi);        /* initial estimates */
/* every Ts seconds: */
{P}_step(t, x, xi{r_arg}, {P}_p_default, {PU}_TS, &v, xi_next, &work);
/* apply v, then */ memcpy(xi, xi_next, sizeof xi);
```

- `t` — the sample time in seconds (time since the start of the run: `δ(t)` and the
  reference depend on it).
- `x[{PU}_N]` — the measured plant state.
- `xi[{PU}_NXI]` — the controller state at this sample (see the table below); start from
  `{P}_xi0`.
- `p[{PU}_NP]` — the parameters; `{P}_p_default` holds the values of the export. Any other
  vector with the same layout may be passed (e.g. retuned gains) without regenerating.
- `Ts` — the sample period; `{PU}_TS = {c['Ts']}` is the one of the export.
- outputs: `*v`, the command to send now, and `xi_next`, the state for the next sample
  (the adaptation laws advanced over `Ts` by {c['method']} with the inputs held, then each raw
  estimate clipped to its projection set `[min − width, max + width]` read from `p`).
  `xi` and `xi_next` must not overlap.
- returns 0 on success.

{ref_line}

The code is C99, allocates nothing and has no mutable globals: all that changes is in the
caller's `xi`, `xi_next` and `work` (`{PU}_SZ_W` doubles), so one copy of the code can run
several controllers or threads, each with its own arrays.

## Build

    make            # example (the 1 kHz loop of main.c) and replay, with {CFLAGS}

`replay` reads lines `t x_1 … x_n{'' if c['ref'] else ' r_0 … r_n'}` from stdin and prints
`v xi_next…` per line with 17 digits: feed it a run recorded in Python to check a build.

## Controller state

| index | name |
|---|---|
{states}

`vartheta` are the raw states of `θ̂ = π(ϑ)`, `kappa` those of `Θ̂`, `eta` those of `η̂`
(the estimates are their smooth projections).

## Parameters (`p`)

| name | offset | size | value |
|---|---|---|---|
{chr(10).join(rows)}
"""

