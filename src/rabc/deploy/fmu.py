"""FMI 2.0 co-simulation FMU of the controller step.

The FMU wraps the files of the C export (:func:`~rabc.deploy.codegen.c_sources`, the same
``rabc_step()``) in the FMI 2.0 co-simulation interface (``fmu.c``), with a second generated
function for the outputs that are not the command (``u_d`` and the estimates). It carries
``modelDescription.xml``, the library compiled for this platform under ``binaries/`` and
every source under ``sources/``, so that an importer on another platform can rebuild it.

Variables (value references in this order): the parameter ``Ts``; the inputs ``x[1] … x[n]``
(and ``r[1] … r[n+1]`` = ``y_d, …, y_d^(n)`` when the reference is an input); the outputs
``v``, ``u_d`` and the estimates (``theta_hat[j]``, ``Theta_hat[i]``, ``eta_hat[j]``,
1-based); the controller's parameters, tunable, one scalar per entry (``k[1]``,
``Gamma[1]``, …) with the export's values as start values; the parameter ``t0``, the
controller's time origin (the step sees the simulation time minus ``t0``). With an estimator
(:mod:`rabc.deploy.observer`) the inputs are the measured outputs ``y[1] … y[m]`` in place
of ``x``, and the estimator runs inside, its state beside the controller's.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from importlib.resources import files as package_files
from pathlib import Path
from xml.sax.saxutils import quoteattr

import casadi as ca
import numpy as np

from .._io import atomic_write, atomic_write_text
from ..design.discrete import Discretisation
from ..design.law import ControllerLaw
from ..errors import InputError, ParameterError
from ..model.reference import Reference
from ..model.values import ParamValues
from ..simulation.compiled import compiler
from .codegen import c_sources, check_folder, generate, render_template
from .context import CFLAGS, ExportContext, FunctionSizes
from .observer import DeployedEstimator
from .resources import NOT_MEASURED, measure

__all__ = ["FMI_HEADERS", "FmuVariable", "export_fmu", "fmu_variables"]

#: The FMI 2.0 headers (Modelica Association, 2-clause BSD) shipped in ``sources/``.
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")


#: The most samples one ``fmi2DoStep`` call takes (a longer step is refused with fmi2Error).
MAX_SAMPLES = 1_000_000


def _platform() -> tuple[str, str]:
    """FMI's name for this platform's binaries folder, and the library suffix."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("linux"):
        return f"linux{bits}", ".so"
    if sys.platform == "darwin":
        return f"darwin{bits}", ".dylib"
    if sys.platform in ("win32", "cygwin"):
        return f"win{bits}", ".dll"
    raise ParameterError("platform", f"no FMI binaries folder is defined for {sys.platform!r}")


def _estimates(law: ControllerLaw) -> list[tuple[str, int]]:
    """The law's estimates: ``(signal block name, size)`` in state order."""
    return [(b.estimate, b.size) for b in law.states if b.estimate]


@dataclass(frozen=True)
class FmuVariable:
    """One scalar variable of the FMU (``modelDescription.xml``).

    ``param`` is ``(name, entry)`` of the controller parameter it sets, for the tunable
    parameters; ``None`` otherwise.
    """

    name: str
    causality: str
    variability: str
    description: str
    param: tuple[str, int] | None = None


def fmu_variables(law: ControllerLaw, reference_input: bool,
                  estimator: DeployedEstimator | None = None) -> list[FmuVariable]:
    """The FMU's variables in value-reference order (with an estimator, the inputs are the
    measured outputs ``y[1] … y[m]`` in place of the state).

    Examples
    --------
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> [v.name for v in fmu_variables(law, False)][:8]
    ['Ts', 'x[1]', 'x[2]', 'v', 'u_d', 'theta_hat[1]', 'Theta_hat[1]', 'Theta_hat[2]']
    """
    n, V = law.system.n, FmuVariable
    out = [V("Ts", "parameter", "fixed", "sample period (s)")]
    if estimator is None:
        out += [V(f"x[{i + 1}]", "input", "continuous", f"measured state x{i + 1}")
                for i in range(n)]
    else:
        out += [V(f"y[{j + 1}]", "input", "continuous",
                  f"measured output {nm} (the {estimator.kind} estimates the state from it)")
                for j, nm in enumerate(estimator.output_names)]
    if reference_input:
        out += [V(f"r[{i + 1}]", "input", "continuous",
                  "y_d" if i == 0 else f"y_d derivative {i}") for i in range(n + 1)]
    out.append(V("v", "output", "discrete",
                 "command v sent to the actuator (held between samples)"))
    out.append(V("u_d", "output", "discrete",
                 "desired actuator output u_d, before the dead-zone inverse"))
    for blk, size in _estimates(law):
        out += [V(f"{blk}[{j + 1}]", "output", "discrete", f"estimate {blk} {j + 1}")
                for j in range(size)]
    for nm in law.params.names:
        out += [V(f"{nm}[{j + 1}]", "parameter", "tunable",
                  f"controller parameter {nm}, entry {j + 1}", param=(nm, j))
                for j in range(law.params.sizes[nm])]
    out.append(V("t0", "parameter", "fixed",
                 "time origin (s): the controller's own time, since its start, is the "
                 "simulation time minus t0"))
    names = [v.name for v in out]
    if len(set(names)) != len(names):  # pragma: no cover - a law with clashing names
        raise InputError(f"FMU variable names are not unique: {names}")
    return out


def _outputs_function(law: ControllerLaw, reference: Reference | None, name: str) -> ca.Function:
    """``(t, x, xi, [r,] p) -> [u_d; estimates]`` at the sample, as one SX Function."""
    n = law.system.n
    f = law.function.expand()
    t, x = ca.SX.sym("t"), ca.SX.sym("x", n)
    xi, p = ca.SX.sym("xi", law.n_states), ca.SX.sym("p", law.params.size)
    r_in = ca.SX.sym("r", n + 1) if reference is None else None
    r = r_in if r_in is not None else ca.vertcat(*reference.expressions(n, t))
    sig = f(t, x, xi, r, p)[2]
    idx = [law.signals["u_d"].offset] + [i for blk, _ in _estimates(law)
                                         for i in law.signals[blk].indices]
    ins = [t, x, xi] + ([r_in] if r_in is not None else []) + [p]
    names = ["t", "x", "xi"] + (["r"] if r_in is not None else []) + ["p"]
    return ca.Function(name, ins, [ca.vertcat(*[sig[i] for i in idx])], names, ["y"])


def _estimator_values(ctx: ExportContext, x_in: str) -> dict[str, str]:
    """The substitutions that add the estimator to ``fmu.c`` (empty without one)."""
    PU, R = ctx.prefix.upper(), ctx.real
    values = {"fmu_nx": f"{PU}_N", "fmu_x": x_in}
    keys = ("fmu_est_fields", "fmu_est_start", "fmu_est_eval", "fmu_est_decl",
            "fmu_est_backup", "fmu_est_restore", "fmu_est_commit")
    if ctx.estimator is None:
        return {**values, **dict.fromkeys(keys, "")}
    return {
        "fmu_nx": f"{PU}_NY", "fmu_x": x_in,
        "fmu_est_fields": (f"\n  {R} s[{PU}_NS], u; /* the estimator's state, the last "
                           "command */"),
        "fmu_est_start": f"\n  memcpy(m->s, {ctx.prefix}_s0, sizeof m->s);\n  m->u = 0;",
        "fmu_est_eval": (f"  code = {ctx.prefix}_estimate(t, m->s, m->x, m->u, m->xi, m->p, "
                         f"Ts, &m->work);\n  if (code != {PU}_OK) return code;\n"),
        "fmu_est_decl": f"\n  {R} s[{PU}_NS], u = m->u;",
        "fmu_est_backup": "\n  memcpy(s, m->s, sizeof s);",
        "fmu_est_restore": "\n      memcpy(m->s, s, sizeof s);\n      m->u = u;",
        "fmu_est_commit": ("\n    memcpy(m->s, m->work.s_next, sizeof m->s);"
                           "\n    m->u = m->v;"),
    }


def _model_description(variables: list[FmuVariable], ctx: ExportContext, sources: list[str],
                       guid: str) -> str:
    def attrs(**kw) -> str:
        return " ".join(f"{k}={quoteattr(str(v))}" for k, v in kw.items())

    rows, outputs = [], []
    p_values = ctx.law.params.unpack(np.asarray(ctx.p))
    Ts = ctx.discretisation.Ts
    for vr, var in enumerate(variables):
        a = dict(name=var.name, valueReference=vr, description=var.description,
                 causality=var.causality, variability=var.variability)
        if var.causality == "parameter":
            a["initial"] = "exact"
            start = ({"Ts": Ts, "t0": 0.0}[var.name] if var.param is None
                     else float(p_values[var.param[0]][var.param[1]]))
            real = f'<Real start="{float(start)!r}"/>'
        elif var.causality == "input":
            real = '<Real start="0.0"/>'
        else:
            outputs.append(vr + 1)  # ModelStructure indices are 1-based
            real = "<Real/>"
        rows.append(f"    <ScalarVariable {attrs(**a)}>\n      {real}\n    </ScalarVariable>")
    srcs = "\n".join(f'        <File name="{s}"/>' for s in sources)
    unknowns = "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
    law = ctx.law.name
    head = attrs(fmiVersion="2.0", modelName=f"{law} controller ({ctx.title})",
                 guid=guid, description=f"the {law} controller step exported by rabc "
                                        f"({ctx.discretisation.method}, {ctx.real}; Ts = "
                                        f"{Ts:g} s from {ctx.ts_source})",
                 generationTool="rabc", variableNamingConvention="structured",
                 numberOfEventIndicators=0)
    cs = attrs(modelIdentifier=ctx.prefix, needsExecutionTool="false",
               canHandleVariableCommunicationStepSize="true",
               canBeInstantiatedOnlyOncePerProcess="false",
               canNotUseMemoryManagementFunctions="false", canGetAndSetFMUstate="false",
               canSerializeFMUstate="false", providesDirectionalDerivative="false")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription {head}>
  <CoSimulation {cs}>
    <SourceFiles>
{srcs}
    </SourceFiles>
  </CoSimulation>
  <DefaultExperiment startTime="0.0" stepSize="{Ts!r}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def export_fmu(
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
) -> Path:
    """Write an FMI 2.0 co-simulation FMU of the controller step into the folder ``out``.

    Writes ``<prefix>.fmu`` and a ``README.md`` with its variables and resources. Arguments
    as in :func:`~rabc.deploy.codegen.export_c`; ``prefix`` is the FMU's model identifier.
    Building the FMU's binary needs a C compiler (``$CC``, or ``cc``, ``gcc`` or ``clang``).

    Returns
    -------
    Path
        The ``.fmu`` file.

    Examples
    --------
    >>> import tempfile
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> fmu = export_fmu(law, tempfile.mkdtemp(), reference=example2.reference(),
    ...                  report=False)
    >>> fmu.name
    'rabc.fmu'
    """
    out = check_folder(out, force)
    cc = compiler()
    if cc is None:
        raise ParameterError("compiler", "export-fmu needs a C compiler to build the FMU's "
                                         "binary: set CC, or install cc, gcc or clang (rabc "
                                         "export-c writes the C sources without one)")
    files, ctx = c_sources(law, reference=reference, discretisation=discretisation,
                           ts_source=ts_source, params=params, xi0=xi0, real=real,
                           prefix=prefix, title=title, estimator=estimator)
    resources = measure(files, ctx).markdown() if report else NOT_MEASURED
    files = {k: v for k, v in files.items()  # the FMU has its own
             if k not in ("main.c", "replay.c", "bench.c", "Makefile")}
    P, Ts = ctx.prefix, ctx.discretisation.Ts
    outputs = f"{P}_outputs_casadi"
    ofn = _outputs_function(law, reference, outputs)
    files[f"{outputs}.c"], files[f"{outputs}.h"] = generate(ofn, ctx.real, P)
    variables = fmu_variables(law, reference is None, estimator)
    x_in = "m->x" if estimator is None else "m->work.x_hat"  # the law's state, or its estimate
    args = ["&t", x_in, "m->xi"] + ([] if reference is not None else ["m->r"]) + ["m->p"]
    osz = FunctionSizes.of(ofn)
    sources = [*ctx.sources, f"{outputs}.c", "fmu.c"]
    h = hashlib.sha256(repr((sorted(files.items()), variables, Ts)).encode()).hexdigest()
    guid = "{" + f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"
    values = {
        **ctx.template_values(),
        "outputs": outputs, "ny": str(1 + sum(s for _, s in _estimates(law))),
        "fmu_r_arg": "" if reference is not None else "m->r, ",
        "osz_arg": str(osz.sz_arg), "osz_res": str(osz.sz_res), "osz_iw": str(osz.sz_iw),
        "osz_w": str(osz.sz_w), "Ts_double": repr(Ts), "guid": guid,
        "set_outputs_args": "\n".join(f"  arg[{i}] = {a};" for i, a in enumerate(args)),
        "max_samples": str(MAX_SAMPLES),
        **_estimator_values(ctx, x_in),
    }
    files["fmu.c"] = render_template("fmu.c", values)
    for hdr in FMI_HEADERS:
        files[hdr] = (package_files("rabc.deploy") / "templates" / "fmi2" / hdr).read_text()
    md = _model_description(variables, ctx, sources, guid)

    platform, suffix = _platform()
    with tempfile.TemporaryDirectory(prefix="rabc-fmu-") as tmp:
        d = Path(tmp)
        for name, text in files.items():
            (d / name).write_text(text)
        lib = d / f"{P}{suffix}"
        cmd = [cc[0], *CFLAGS.split(), "-fPIC", "-shared", "-o", str(lib), *sources, "-lm"]
        proc = subprocess.run(cmd, cwd=d, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"building the FMU's binary failed:\n{proc.stderr[-4000:]}")
        out.mkdir(parents=True, exist_ok=True)
        target = out / f"{P}.fmu"

        def write_zip(path: str) -> None:
            with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", md)
                z.write(lib, f"binaries/{platform}/{lib.name}")
                for name in files:
                    z.write(d / name, f"sources/{name}")

        atomic_write(target, write_zip)
    values["resources"] = resources
    values["variable_rows"] = "\n".join(
        f"| {vr} | `{v.name}` | {v.causality} | {v.variability} | {v.description} |"
        for vr, v in enumerate(variables))
    values["platform"] = platform
    atomic_write_text(out / "README.md", render_template("fmu_README.md", values))
    return target

