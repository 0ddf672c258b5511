"""A catalogue of bad inputs: each one is refused in the user's terms.

Every case of :data:`CASES` makes one bad call and states what must come back:

* the exception type: :class:`rabc.ParameterError` (a ``ValueError`` whose ``.name`` is the
  refused parameter) for a value that is not allowed, ``TypeError`` for a value of the wrong
  type or an unknown keyword argument, :class:`rabc.ScenarioError` for a scenario file (its
  message starts ``file:line:col: key:``);
* the ``.name`` it carries (``None`` for a ``TypeError``);
* the message: exact (:class:`Exact`) or a fragment that says what is allowed.

A command-line case (:func:`cli`) runs :func:`rabc.cli.main` and expects exit status 2 and
one line on stderr, ``rabc COMMAND: error: MESSAGE``.

No case may run the paper's study: a refusal comes before any long work.

The catalogue is shared: ``tests/test_catalogue.py`` checks every refusal, and
``benchmarks/robustness/refusals.py`` times each one.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

import rabc.study.reproduce
from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    ParameterError,
    Plant,
    Reference,
    ScenarioError,
    StrictFeedbackSystem,
    lemma1_bound,
    phi_l,
    phi_r,
    project,
    smooth_inverse,
)
from rabc.model.projection import projection_integral
from rabc.scenarios import loads, packaged
from rabc.study import example1, example2


def edit(text: str, old: str, new: str, *, times: int = 1) -> str:
    """``text`` with ``old`` replaced by ``new``; ``old`` must occur exactly ``times`` times
    (an edit whose pattern is not in the text fails, instead of silently leaving the text, and
    the case's premise, unchanged).

    >>> edit("t_final = 80.0\\n", "t_final = 80.0", "t_final = 1.0")
    't_final = 1.0\\n'
    """
    found = text.count(old)
    if found != times:
        raise AssertionError(f"{old!r} occurs {found} times in the text, expected {times}")
    return text.replace(old, new)


# -- the table's vocabulary --------------------------------------------------------------------
class Exact(str):
    """The whole message, word for word."""


@dataclass(frozen=True)
class Case:
    id: str
    call: Callable[[Path], object] | None  # the bad call; gets a fresh temporary folder
    exc: type[BaseException] | None  # None: a command-line case
    name: str | None  # the expected .name (None for a TypeError)
    message: str | Callable[[Path], str]  # str, Exact, or built from the temporary folder
    argv: Callable[[Path], list[str]] | None = None  # a command-line case


def case(id, call, exc, name, message):
    return Case(id, call, exc, name, message)


def cli(id, argv, message):
    """``rabc.cli.main(argv)`` refuses with exit status 2 and ``rabc CMD: error: message``."""
    return Case(id, None, None, None, message, argv)


@dataclass(frozen=True)
class ScenarioEdit:
    """The shipped Example 2 file (t_final = 1) with one line replaced."""

    old: str
    new: str

    def text(self) -> str:
        base = edit(packaged("example2").read_text(), "t_final = 80.0", "t_final = 1.0")
        return edit(base, self.old, self.new)

    def where(self) -> str:
        """``line:col`` of the new value (TOML lines and columns count from 1)."""
        marker = self.new.splitlines()[-1]
        lines = self.text().splitlines()
        line = next(i for i, ln in enumerate(lines, 1) if ln.startswith(marker))
        return f"{line}:{lines[line - 1].index(' = ') + 4}"


def scenario(id, edit: ScenarioEdit, key: str, reason: str):
    """Reading ``edit`` (and building its loop) raises ScenarioError at the key."""
    return case(id, lambda tmp: loads(edit.text(), "bad.toml").loop(), ScenarioError, key,
                Exact(f"bad.toml:{edit.where()}: {key}: {reason}"))


def scenario_cli(id, edit: ScenarioEdit, key: str, reason: str):
    """``rabc simulate FILE`` on ``edit``: the same refusal, with the path as given."""
    def argv(tmp):
        f = tmp / "bad.toml"
        f.write_text(edit.text())
        return ["simulate", str(f), "--out", str(tmp / "out")]

    return cli(id, argv, lambda tmp: f"{tmp / 'bad.toml'}:{edit.where()}: {key}: {reason}")


# -- building blocks of the bad calls ----------------------------------------------------------
@functools.cache
def loop2():
    """Example 2's loop, built once for the whole module."""
    return example2.loop("rabc")


def sim(*args, **kw):
    """A call of ``loop2().simulate`` (horizon 1 s unless given)."""
    return lambda tmp: loop2().simulate(*(args or (1.0,)), **kw)


def synth(**changes):
    """Example 2's RABC with ``changes``, synthesised for Example 2's system."""
    return lambda tmp: example2.rabc(**changes).synthesize(example2.system())


def sys2(**kw):
    args = dict(n=2, phi=lambda x, t: [[0 * x[0]], [-x[1]]], theta_min=[0.0], theta_max=[10.0],
                deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    args.update(kw)
    return StrictFeedbackSystem(**args)


def sys1(n=1, phi=lambda x, t: [[x[0]]], theta_min=(0.0,), theta_max=(1.0,)):
    return StrictFeedbackSystem(n, phi, list(theta_min), list(theta_max),
                                DeadZoneModel.symmetric(1.0))


def deadzone(**kw):
    args = dict(mr=1.0, ml=1.0, br=1.0, bl=-1.0)
    args.update(kw)
    return lambda tmp: DeadZone(**args)


def plant2(**kw):
    args = dict(theta=[3.0], deadzone=DeadZone(1.0, 1.0, 5.0, -3.0), x0=[0.0, 0.0])
    args.update(kw)
    return lambda tmp: Plant(example2.system(), **args)


def a_file(tmp: Path) -> Path:
    f = tmp / "a-file"
    if not f.exists():
        f.write_text("x")
    return f


def under_a_file(tmp: Path) -> Path:
    # chmod does not stop root; a path under a regular file cannot be created by anyone
    return a_file(tmp) / "out"


def not_writable(tmp: Path) -> str:
    return f"output folder {str(under_a_file(tmp))!r} is not writable: Not a directory"


def not_a_folder(tmp: Path) -> str:
    return f"output folder {str(a_file(tmp))!r} exists and is not a folder"


PLANT_PARAMS = "theta, mr, ml, br, bl"  # the start of Example 2's list of parameters

GAINS = ["k", "c", "k_s", "Gamma", "gamma", "M", "width_theta", "width_Theta"]

CASES = [
    # -- dead-zone values ----------------------------------------------------------------------
    case("deadzone-mr-zero", deadzone(mr=0.0), ParameterError, "mr",
         Exact("mr must be > 0, got 0")),
    case("deadzone-ml-negative", deadzone(ml=-2.0), ParameterError, "ml",
         Exact("ml must be > 0, got -2")),
    case("deadzone-br-negative", deadzone(br=-0.5), ParameterError, "br",
         Exact("br must be >= 0, got -0.5")),
    case("deadzone-bl-positive", deadzone(bl=0.3), ParameterError, "bl",
         Exact("bl must be <= 0, got 0.3")),
    case("deadzone-mr-nan", deadzone(mr=float("nan")), ParameterError, "mr",
         Exact("mr must be finite, got nan")),
    case("deadzone-ml-inf", deadzone(ml=float("inf")), ParameterError, "ml",
         Exact("ml must be finite, got inf")),
    case("deadzone-br-string", deadzone(br="one"), TypeError, None,
         Exact("br must be a real number, got 'one'")),
    case("deadzone-model-slope-bound", lambda tmp: DeadZoneModel.all_unknown(0.0, 2.0, 1.0),
         ParameterError, "m_min", Exact("m_min must be > 0, got 0")),
    case("deadzone-model-known-slope", lambda tmp: DeadZoneModel.known_slopes(0.0, 1.0),
         ParameterError, "mr", Exact("mr must be > 0, got 0")),
    case("deadzone-does-not-fit-model",
         lambda tmp: Plant(example1.system(), theta=[1.0], deadzone=DeadZone(1.0, 1.0, 1.0, -2.0),
                           x0=[0.0]),
         ParameterError, "deadzone",
         Exact("the dead-zone DeadZone(mr=1.0, ml=1.0, br=1.0, bl=-2.0) does not fit the "
               "controller's dead-zone model (symmetric: known θ_d entries [1.0, 0.0, 1.0, "
               "0.0]); check the known slopes or the symmetry of the breakpoints")),
    case("run-override-br", sim(params={"br": -1.0}), ParameterError, "br",
         Exact("br must be >= 0, got -1")),
    case("inverse-slope-estimate", lambda tmp: smooth_inverse(1.0, [0.0, 1.0, 1.0, -1.0], 0.1),
         ParameterError, "theta_d_hat[0]",
         Exact("theta_d_hat[0] (the slope estimate m̂_r) must be > 0: the inverse divides by "
               "it; got 0")),

    # -- inverted boxes ------------------------------------------------------------------------
    case("box-theta-inverted", lambda tmp: sys1(theta_min=[3.0], theta_max=[1.0]),
         ParameterError, "theta_min",
         Exact("theta_min[0] = 3 exceeds theta_max[0] = 1; a box needs theta_min <= theta_max")),
    case("box-Theta-inverted", synth(Theta_min=[0.0, 5.0], Theta_max=[1.0, 2.0]),
         ParameterError, "Theta_min",
         Exact("Theta_min[1] = 5 exceeds Theta_max[1] = 2; a box needs Theta_min <= Theta_max")),
    case("box-eta-inverted",
         lambda tmp: DeadZoneModel(A=[[1.0], [0.0], [0.0], [0.0]], a=[0.0, 0.0, 1.0, 0.0],
                                   names=("mr",), eta_min=[1.0], eta_max=[0.0]),
         ParameterError, "eta_min",
         Exact("eta_min[0] = 1 exceeds eta_max[0] = 0; a box needs eta_min <= eta_max")),
    case("box-slope-inverted", lambda tmp: DeadZoneModel.all_unknown(2.0, 1.0, 1.0),
         ParameterError, "m_min", Exact("m_min = 2 exceeds m_max = 1")),
    case("box-projection-inverted", lambda tmp: project(0.5, 1.0, 0.0, 0.1, 1),
         ParameterError, "lo",
         Exact("the projection box is inverted: lo = 1.0 exceeds hi = 0.0; a box needs "
               "lo <= hi")),
    case("box-Theta-min-negative", synth(Theta_min=-1.0), ParameterError, "Theta_min",
         Exact("Theta_min[0] must be >= 0 (Θ bounds a magnitude), got -1")),
    case("box-theta-hat0-outside", synth(theta_hat0=20.0), ParameterError, "theta_hat0",
         Exact("theta_hat0[0] = 20 lies outside its box [0, 10]")),

    # -- wrong lengths and shapes --------------------------------------------------------------
    case("length-k", synth(k=[1.0, 2.0, 3.0]), ParameterError, "k",
         Exact("k must have length 2, got 3")),
    case("length-Gamma", synth(Gamma=[1.0, 2.0]), ParameterError, "Gamma",
         Exact("Gamma must have length 1, got 2")),
    case("length-delta", synth(delta=[Delta()]), ParameterError, "delta",
         Exact("delta must be a Delta or a sequence of n = 2 Delta, got 1")),
    case("length-theta-box", lambda tmp: sys1(theta_min=[0.0, 1.0]), ParameterError,
         "theta_min", Exact("theta_min must have length 1, got 2")),
    case("phi-rows-not-n", lambda tmp: sys1(n=2), ParameterError, "phi",
         Exact("phi must return n = 2 rows (one per step), got 1")),
    case("phi-row-entries-not-p", lambda tmp: sys2(phi=lambda x, t: [[x[0]], [x[1], x[0]]]),
         ParameterError, "phi", "phi row 2 has 2 entries; every row must have p = 1"),
    case("phi-not-strict-feedback", lambda tmp: sys2(phi=lambda x, t: [[x[1]], [x[0]]]),
         ParameterError, "phi",
         "phi row 1 depends on x2 or later; a strict-feedback regressor φ_1 may use x1"),
    case("length-true-theta", plant2(theta=[1.0, 2.0]), ParameterError, "theta",
         Exact("theta must have length 1, got 2")),
    case("length-plant-x0", plant2(x0=[0.0, 0.0, 0.0]), ParameterError, "x0",
         Exact("x0 must have length 2, got 3")),
    case("length-disturbance", plant2(disturbance=lambda x, t: [ca.sin(t)]), ParameterError,
         "disturbance", Exact("disturbance must return n = 2 entries, got 1")),
    case("length-simulation-x0", sim(x0=[0.0]), ParameterError, "x0",
         Exact("x0 must have length 2, got 1")),
    case("length-run-override-k", sim(params={"k": [1.0, 2.0, 3.0]}), ParameterError, "k",
         Exact("k must have length 2, got 3")),
    case("shape-deadzone-model-A",
         lambda tmp: DeadZoneModel(A=[[1.0], [0.0], [0.0]], a=[0.0] * 4, names=("x",)),
         ParameterError, "A",
         Exact("A must have 4 rows (one per entry of θ_d), got shape (3, 1)")),

    # -- ε, δ, gains, widths, order ------------------------------------------------------------
    case("eps-zero", synth(eps=0.0), ParameterError, "eps", Exact("eps must be > 0, got 0")),
    case("eps-negative", synth(eps=-0.1), ParameterError, "eps",
         Exact("eps must be > 0, got -0.1")),
    case("eps-phi_r", lambda tmp: phi_r(0.0, 0.0), ParameterError, "eps",
         Exact("eps must be > 0, got 0")),
    case("eps-phi_l", lambda tmp: phi_l(0.0, 0.0), ParameterError, "eps",
         Exact("eps must be > 0, got 0")),
    case("eps-inverse",
         lambda tmp: smooth_inverse(1.0, DeadZone(1.0, 1.0, 1.0, -1.0).theta_d, -0.01),
         ParameterError, "eps", Exact("eps must be > 0, got -0.01")),
    case("eps-lemma1", lambda tmp: lemma1_bound(0.0, DeadZone(1.0, 1.0, 1.0, -1.0), 0.0),
         ParameterError, "eps", Exact("eps must be > 0, got 0")),
    case("delta-a3", lambda tmp: Delta(a3=0.0), ParameterError, "delta.a3",
         Exact("delta.a3 must be > 0, got 0")),
    case("delta-a1", lambda tmp: Delta(a1=-1.0), ParameterError, "delta.a1",
         Exact("delta.a1 must be > 0, got -1")),
    case("delta-a2", lambda tmp: Delta(a2=0.0), ParameterError, "delta.a2",
         Exact("delta.a2 must be > 0, got 0")),
    case("delta-a-string",
         lambda tmp: RABC(k=1.0, delta="5000/(t^2+1)").synthesize(example1.system()),
         TypeError, None, Exact("delta must be a Delta or a sequence of n = 1 Delta")),
    *[case(f"gain-{g}", synth(**{g: 0.0}), ParameterError, g, Exact(f"{g}[0] must be > 0, got 0"))
      for g in GAINS],
    case("run-override-gain", sim(params={"k": [-1.0, 20.0]}), ParameterError, "k",
         Exact("k[0] must be > 0, got -1")),
    case("projection-width-zero", lambda tmp: project(0.5, 0.0, 1.0, 0.0, 1), ParameterError,
         "width", Exact("the projection width must be finite and > 0, got 0.0")),
    case("projection-integral-width-negative",
         lambda tmp: projection_integral(0.5, 0.2, 0.0, 1.0, -1.0, 1), ParameterError, "width",
         Exact("the projection width must be finite and > 0, got -1.0")),
    case("order-zero", lambda tmp: sys1(n=0), ParameterError, "n",
         Exact("n (the order) must be an integer >= 1, got 0")),

    # -- simulation settings -------------------------------------------------------------------
    case("sim-dt", sim(dt=0.0), ParameterError, "dt", Exact("dt must be > 0, got 0")),
    case("sim-rtol", sim(rtol=-1e-8), ParameterError, "rtol",
         Exact("rtol must be > 0, got -1e-08")),
    case("sim-atol", sim(atol=0.0), ParameterError, "atol", Exact("atol must be > 0, got 0")),
    case("sim-state-bound", sim(state_bound=0.0), ParameterError, "state_bound",
         Exact("state_bound must be > 0, got 0")),
    case("sim-state-bound-of-x1", sim(state_bound={"x1": -1.0}), ParameterError,
         "state_bound['x1']", Exact("state_bound['x1'] must be > 0, got -1")),
    case("sim-max-steps", sim(max_steps=0), ParameterError, "max_steps",
         Exact("max_steps must be an integer >= 1, got 0")),
    # `chunks` is no longer an option (one CVODES session per run): an unknown keyword
    case("sim-chunks-is-gone", sim(chunks=0), TypeError, None,
         Exact("unknown simulation option(s): chunks; known: atol, compiled, dt, integrator, "
               "max_steps, rtol, state_bound, timeout")),
    case("sim-unknown-keyword", sim(tolerance=1e-3), TypeError, None,
         Exact("unknown simulation option(s): tolerance; known: atol, compiled, dt, "
               "integrator, max_steps, rtol, state_bound, timeout")),
    case("sim-integrator-unknown", sim(integrator="scipy"), ParameterError, "integrator",
         Exact("integrator must be one of auto, native, casadi, got 'scipy'")),
    case("sim-native-interpreted", sim(integrator="native", compiled=False), ParameterError,
         "integrator", Exact("integrator='native' runs compiled code; it cannot be combined "
                             "with compiled=False")),
    case("sim-timeout", sim(timeout=0.0), ParameterError, "timeout",
         Exact("timeout must be > 0, got 0")),
    case("sim-unknown-parameter", sim(params={"kk": 1.0}), ParameterError, "kk",
         f"unknown parameter(s) kk; known: {PLANT_PARAMS}"),
    case("horizon-zero", sim(0.0), ParameterError, "t_final", Exact("t_final must be > 0, got 0")),
    case("horizon-negative", sim(-1.0), ParameterError, "t_final",
         Exact("t_final must be > 0, got -1")),
    case("horizon-nan", sim(float("nan")), ParameterError, "t_final",
         Exact("t_final must be finite, got nan")),
    case("horizon-string", sim("80 s"), TypeError, None,
         Exact("t_final must be a real number, got '80 s'")),

    # -- references ----------------------------------------------------------------------------
    case("reference-abs-at-order-2",
         lambda tmp: ClosedLoop(example2.plant(), example2.rabc().synthesize(example2.system()),
                                Reference(lambda t: ca.sin(t) * ca.fabs(ca.sin(t)),
                                          text="sin(t)*abs(sin(t))")),
         ParameterError, "reference",
         Exact("reference 'sin(t)*abs(sin(t))' is not differentiable enough: a controller of "
               "order 2 needs 2 continuous derivatives of y_d, but y_d itself uses abs; use a "
               "smooth expression (e.g. sqrt(x^2 + c) instead of abs(x))")),
    # C¹ but not C²: fine for order 1, not for a third-order design (it needs y_d''')
    case("reference-kink-at-order-3",
         lambda tmp: Reference(lambda t: ca.fmax(t, 0) ** 2, text="max(t, 0)^2").expressions(3),
         ParameterError, "reference",
         Exact("reference 'max(t, 0)^2' is not differentiable enough: a controller of order 3 "
               "needs 3 continuous derivatives of y_d, but y_d itself uses max; use a smooth "
               "expression (e.g. sqrt(x^2 + c) instead of abs(x))")),
    case("reference-not-callable", lambda tmp: Reference(3), TypeError, None,
         Exact("reference must be a callable of t, got 3")),
    case("reference-not-scalar", lambda tmp: Reference(lambda t: ca.vertcat(t, t)),
         ParameterError, "reference", "reference must be a scalar expression of t"),
    case("reference-cannot-be-built", lambda tmp: Reference(lambda t: t.undefined_attribute),
         ParameterError, "reference", "reference could not be built from its expression"),

    # -- output folders (checked before any simulation) ----------------------------------------
    case("reproduce-folder-under-a-file",
         lambda tmp: rabc.study.reproduce.reproduce(under_a_file(tmp)), ParameterError, "out",
         lambda tmp: Exact(not_writable(tmp))),
    case("reproduce-folder-is-a-file",
         lambda tmp: rabc.study.reproduce.reproduce(a_file(tmp)), ParameterError, "out",
         lambda tmp: Exact(not_a_folder(tmp))),
    cli("cli-reproduce-folder-under-a-file",
        lambda tmp: ["reproduce", "--out", str(under_a_file(tmp))], not_writable),
    cli("cli-reproduce-folder-is-a-file",
        lambda tmp: ["reproduce", "--out", str(a_file(tmp))], not_a_folder),
    cli("cli-simulate-folder-is-a-file",
        lambda tmp: ["simulate", "example2", "--out", str(a_file(tmp))], not_a_folder),

    # -- the same checks from a scenario file: file:line:col, the key, what is allowed ---------
    scenario("scenario-deadzone-br", ScenarioEdit("br = 5.0", "br = -1.0"),
             "plant.deadzone.br", "must be >= 0, got -1"),
    scenario("scenario-length-x0", ScenarioEdit("x0 = [0.0, 0.0]", "x0 = [0.0]"),
             "plant.x0", "must have 2 entries, got 1"),
    scenario("scenario-length-k", ScenarioEdit("k = [200.0, 20.0]", "k = [200.0, 20.0, 1.0]"),
             "controller.k", "k must have length 2, got 3"),
    scenario("scenario-box-Theta", ScenarioEdit("Theta_min = 0.0", "Theta_min = 70.0"),
             "controller.Theta_min",
             "Theta_min[0] = 70 exceeds Theta_max[0] = 60; a box needs Theta_min <= Theta_max"),
    scenario("scenario-eps", ScenarioEdit("eps = 0.1", "eps = 0.0"), "controller.eps",
             "eps must be > 0, got 0"),
    scenario("scenario-horizon", ScenarioEdit("t_final = 1.0", "t_final = 0.0"),
             "simulation.t_final", "must be > 0, got 0"),
    scenario("scenario-max-steps", ScenarioEdit("dt = 0.01", "dt = 0.01\nmax_steps = 0"),
             "simulation.max_steps", "must be >= 1, got 0"),
    scenario("scenario-chunks-is-gone", ScenarioEdit("dt = 0.01", "dt = 0.01\nchunks = 4"),
             "simulation.chunks", "unknown key 'chunks' in [simulation]; valid keys: t_final, "
                                  "dt, rtol, atol, max_steps, state_bound, timeout, sample_time, "
                                  "method, "
                                  "noise, quantisation, saturation, rate_limit, inverse_width, "
                                  "delay, noise_seed, plant_integrator"),
    scenario("scenario-reference-abs",
             ScenarioEdit('expression = "atan(sin(t)) * (1 - exp(-0.01*t^3))"',
                          'expression = "abs(sin(t))"'),
             "reference.expression",
             "reference 'abs(sin(t))' is not differentiable enough: a controller of order 2 "
             "needs 2 continuous derivatives of y_d, but y_d itself uses abs; use a smooth "
             "expression (e.g. sqrt(x^2 + c) instead of abs(x))"),
    scenario_cli("cli-scenario-deadzone-br", ScenarioEdit("br = 5.0", "br = -1.0"),
                 "plant.deadzone.br", "must be >= 0, got -1"),

    # -- command-line options ------------------------------------------------------------------
    cli("cli-sample-time-negative",
        lambda tmp: ["simulate", "example2", "--out", str(tmp / "o"), "--sample-time", "-1e-3"],
        "--sample-time must be > 0, got -0.001"),
    cli("cli-noise-needs-sample-time",
        lambda tmp: ["simulate", "example2", "--out", str(tmp / "o"), "--noise", "1e-3"],
        "--noise need(s) --sample-time (a sampled-data run)"),
]
