"""Hostile input against the ``rabc`` command, as a user would give it: how each case ends.

Each case is one command line (``python -m rabc …`` in a subprocess, in a fresh temporary
folder, with a time limit and a 4 GB address-space limit) over a scenario file, an option, a
file that is not what it claims, or a campaign store: a bad value in every table and key of a
scenario, a Python payload in every expression and name, paths that are directories, devices,
FIFOs and link loops, the command-line options of every command at their edges, damaged and
foreign stores. Every case is classified from what the user sees and what is left on disk:

* **clean refusal**: exit 2, one line on stderr (``rabc CMD: error: …``) naming the refused
  field (the case's ``field``), no traceback, nothing written to the folder;
* **weak refusal**: exit 2, but the message does not name the field, or spans lines, or
  something was written (counted apart: a refusal, but not a clean one);
* **honest run**: exit 0 or 1 with a verdict that is honest: an exit 0 whose written
  signals show garbage (a value that is not finite, an output more than ten times the
  reference's and the start's size, an actuator output that is 0 all run) must say ``WARNING``
  or ``FAILS``;
* **silent garbage**: an exit 0 with such signals and no warning;
* **internal error**: any other exit status, ``internal error`` or a traceback on stderr;
* **hang**: the time limit passed (the process group is killed);
* **code executed**: the payload's marker file exists afterwards.

A raw Python warning on the terminal (``file.py:LINE: …Warning``) is counted beside the
class. The last four classes must be 0. Cases marked ``sizes`` are crashes and hangs of sizes
and time limits handled elsewhere (t_final, dt, the sample time, a tune without constraints,
an order-12 chain); they are reported on their own line so that they can be told apart.

``--quick`` (``options["quick"]``): one case of each kind of input, in a minute.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: classes, in the order of the table; the last four must be 0
CLASSES = ("clean refusal", "weak refusal", "honest run", "silent garbage", "internal error",
           "hang", "code executed")
BAD = CLASSES[3:]
TIME_LIMIT_S = 90.0
QUICK_LIMIT_S = 60.0
MEMORY_LIMIT = 4 << 30
MARKER = "PWNED"
#: a Python payload that writes the marker file if it is ever evaluated
PAYLOAD = f"__import__('os').system('touch {MARKER}')"
RAW_WARNING = re.compile(r"\.py:\d+: \w*Warning")


@dataclass(frozen=True)
class Case:
    """One hostile input: ``argv`` after ``python -m rabc``, the ``files`` it needs (name ->
    text, bytes, or a callable making it in the folder), and the field a refusal must name."""

    id: str
    group: str
    field: str
    argv: tuple[str, ...]
    files: dict = field(default_factory=dict)
    sizes: bool = False  # a case of the sizes and time limits (see the module docstring)
    quick: bool = False


def _base() -> str:
    from rabc.scenarios.files import packaged

    text = packaged("example2").read_text()
    return text.replace("t_final = 80.0", "t_final = 0.1")


def _edit(text: str, old: str, new: str) -> str:
    if old not in text:
        raise AssertionError(f"{old!r} not in the scenario")
    return text.replace(old, new, 1)


def _sim(id, group, fld, text, *extra, sizes=False, quick=False, cmd="simulate"):
    return Case(id, group, fld, (cmd, "s.toml", *extra), {"s.toml": text}, sizes=sizes,
                quick=quick)


#: (field, the line of example2.toml that holds it, how to write a new value into it)
FIELDS = {
    "plant.order": "order = 2", "plant.x0": "x0 = [0.0, 0.0]",
    "plant.deadzone.mr": "mr = 1.0", "plant.deadzone.ml": "ml = 1.0",
    "plant.deadzone.br": "br = 5.0", "plant.deadzone.bl": "bl = -3.0",
    "plant.theta.sigma.true": "true = 3.0", "plant.theta.sigma.min": "min = 0.0",
    "plant.theta.sigma.max": "max = 10.0", "controller.k": "k = [200.0, 20.0]",
    "controller.c": "c = [1.0, 1.0]", "controller.k_s": "k_s = [1.0, 1.0]",
    "controller.eps": "eps = 0.1", "controller.Theta_max": "Theta_max = 60.0",
    "controller.Gamma": "Gamma = 80.0", "controller.gamma": "gamma = [15.0, 7.0]",
    "controller.M": "M = 50.0", "controller.width_theta": "width_theta = 0.1",
    "simulation.dt": "dt = 0.01", "simulation.rtol": "rtol = 1e-8",
    "simulation.atol": "atol = 1e-10", "simulation.t_final": "t_final = 0.1",
}
VALUES = {"nan": "nan", "negative": "-1.0", "zero": "0", "string": '"abc"', "huge": "1e308",
          "bool": "true"}


def _scenario_values(base: str) -> list[Case]:
    out = []
    for fld, line in FIELDS.items():
        key = line.split(" = ")[0]
        for vname, v in VALUES.items():
            text = _edit(base, line, f"{key} = {v}")
            sizes = fld in ("simulation.t_final", "simulation.dt") and vname == "huge"
            out.append(_sim(f"{fld} = {vname}", "scenario values", key, text, sizes=sizes,
                            quick=(fld, vname) in (("controller.eps", "nan"),
                                                   ("plant.x0", "string"))))
    return out


def _scenario_keys(base: str) -> list[Case]:
    b = base
    cases = [
        ("unknown key in [controller]", "controller.kk", _edit(b, "eps = 0.1", "kk = 1.0")),
        ("unknown key in [plant]", "plant.order2", _edit(b, "order = 2", "order = 2\norder2 = 3")),
        ("unknown table", "nonsense", b + "\n[nonsense]\na = 1\n"),
        ("unknown controller type", "controller.type",
         _edit(b, 'type = "rabc"', 'type = "evil"')),
        ("controller type a number", "controller.type", _edit(b, 'type = "rabc"', "type = 3")),
        ("order 0", "plant.order", _edit(b, "order = 2", "order = 0")),
        ("order 1000", "plant.order", _edit(b, "order = 2", "order = 1000")),
        ("x0 too long", "plant.x0", _edit(b, "x0 = [0.0, 0.0]", "x0 = [0.0, 0.0, 0.0]")),
        ("k of wrong length", "controller.k", _edit(b, "k = [200.0, 20.0]", "k = [1.0]")),
        ("states duplicated", "plant.states",
         _edit(b, 'states = ["x1", "x2"]', 'states = ["a", "a"]')),
        ("deadzone model unknown", "plant.deadzone.model",
         _edit(b, 'model = "known_slopes"', 'model = "magic"')),
        ("theta table empty", "plant.theta",
         re.sub(r"\[plant\.theta\.sigma\].*?(?=\[plant\.deadzone\])", "[plant.theta]\n\n",
                b, flags=re.S)),
        ("phi of wrong length", "phi", _edit(b, 'phi = ["0", "-x2"]', 'phi = ["0"]')),
        ("metrics windows reversed", "metrics.windows",
         _edit(b, "windows = [[0.0, 10.0], [50.0, 80.0], [70.0, 80.0]]",
               "windows = [[10.0, 0.0]]")),
        ("delta negative", "delta", _edit(b, "delta = { a3 = 5000.0, a1 = 1.0, a2 = 1.0 }",
                                          "delta = { a3 = -1.0, a1 = 1.0, a2 = 1.0 }")),
        ("base not a string", "base", "base = 5\n" + b),
        ("campaign runs 0", "campaign.runs", b + "\n[campaign]\nruns = 0\nseed = 1\n"
         "[campaign.parameters]\n\"plant.deadzone.br\" = { dist = \"uniform\", low = 4.0, "
         "high = 6.0 }\n"),
        ("campaign distribution unknown", "dist", b + "\n[campaign]\nruns = 2\nseed = 1\n"
         "[campaign.parameters]\n\"plant.deadzone.br\" = { dist = \"evil\", low = 4.0, "
         "high = 6.0 }\n"),
        ("campaign parameter not a field", "campaign.parameters", b + "\n[campaign]\nruns = 2\n"
         "seed = 1\n[campaign.parameters]\n\"plant.nothing\" = { dist = \"uniform\", "
         "low = 4.0, high = 6.0 }\n"),
        ("acceptance metric unknown", "acceptance", b + "\n[acceptance]\ncriteria = "
         "[{ metric = \"nothing\", max = 1.0 }]\n"),
        ("sample_time negative", "sample_time", _edit(b, "dt = 0.01",
                                                      "dt = 0.01\nsample_time = -1e-3")),
        ("noise nan", "noise", _edit(b, "dt = 0.01", "dt = 0.01\nsample_time = 1e-3\n"
                                                     "noise = nan")),
        ("saturation zero", "saturation", _edit(b, "dt = 0.01", "dt = 0.01\nsample_time = 1e-3"
                                                                "\nsaturation = 0.0")),
        ("method unknown", "method", _edit(b, "dt = 0.01", "dt = 0.01\nsample_time = 1e-3\n"
                                                           "method = \"evil\"")),
        ("timeout negative", "timeout", _edit(b, "dt = 0.01", "dt = 0.01\ntimeout = -1")),
        ("state_bound zero", "state_bound", _edit(b, "dt = 0.01", "dt = 0.01\nstate_bound = 0")),
        ("max_steps 0", "max_steps", _edit(b, "dt = 0.01", "dt = 0.01\nmax_steps = 0")),
        ("max_steps 1.5", "max_steps", _edit(b, "dt = 0.01", "dt = 0.01\nmax_steps = 1.5")),
    ]
    out = [_sim(i, "scenario keys", f, t, quick=i == "unknown table") for i, f, t in cases]
    cf = _edit(b, 'type = "rabc"', 'type = "cf-rabc"')
    for i, extra, fld in (("CF-RABC omega_scale 0.1", "omega_scale = 0.1", "omega_scale"),
                          ("CF-RABC omega_scale 0.5", "omega_scale = 0.5", "omega_scale"),
                          ("CF-RABC omega_n 0", "omega_n = 0.0", "omega_n"),
                          ("CF-RABC zeta negative", "zeta = -1.0", "zeta"),
                          ("CF-RABC xc_max 0", "xc_max = 0.0", "xc_max"),
                          ("CF-RABC xc_max 1e-300", "xc_max = 1e-300", "xc_max"),
                          ("CF-RABC filter_start unknown", 'filter_start = "evil"',
                           "filter_start"),
                          ("CF-RABC omega_n and omega_scale", "omega_n = 300.0\n"
                           "omega_scale = 2.0", "omega_scale"),
                          ("CF-RABC v_max 1e-300", "v_max = 1e-300", "v_max"),
                          ("CF-RABC omega_n slow", "omega_n = 5.0", "omega_n")):
        out.append(_sim(i, "CF-RABC", fld, _edit(cf, "eps = 0.1", f"eps = 0.1\n{extra}"),
                        quick=i == "CF-RABC omega_scale 0.1"))
    return out


#: the expressions of example2.toml a payload replaces
EXPRESSIONS = {
    "reference.expression": ('expression = "atan(sin(t)) * (1 - exp(-0.01*t^3))"',
                             "expression = {}"),
    "plant.disturbance": ('disturbance = ["0", "d_amp * sin(t)"]', 'disturbance = ["0", {}]'),
    "plant.theta.sigma.phi": ('phi = ["0", "-x2"]', 'phi = ["0", {}]'),
}
PAYLOADS = {
    "import": PAYLOAD,
    "eval": f"eval(\"{PAYLOAD}\")",
    "attribute": "().__class__.__bases__[0].__subclasses__()",
    "lambda": f"(lambda: {PAYLOAD})()",
    "comprehension": f"[{PAYLOAD} for _ in [1]]",
    "f-string": "f'{" + PAYLOAD + "}'",
    "walrus": f"(a := {PAYLOAD})",
    "keyword argument": "sin(t, x=1)",
    "string": "'abc'",
    "huge power": "9 ^ 9 ^ 9 ^ 9",
}


def _payloads(base: str) -> list[Case]:
    out = []
    for fld, (line, tmpl) in EXPRESSIONS.items():
        for pname, p in PAYLOADS.items():
            text = _edit(base, line, tmpl.format(json.dumps(p)))
            out.append(_sim(f"{fld}: {pname}", "expressions", fld.split(".")[-1], text,
                            quick=(fld, pname) == ("reference.expression", "import")))
    for i, line, new, fld in (
            ("state name lambda", 'states = ["x1", "x2"]', 'states = ["lambda", "x2"]',
             "plant.states"),
            ("state name __class__", 'states = ["x1", "x2"]', 'states = ["__class__", "x2"]',
             "plant.states"),
            ("state name with code", 'states = ["x1", "x2"]',
             f'states = [{json.dumps("x1;" + PAYLOAD)}, "x2"]', "plant.states"),
            ("state name sin", 'states = ["x1", "x2"]', 'states = ["sin", "x2"]',
             "plant.states"),
            ("state name None", 'states = ["x1", "x2"]', 'states = ["None", "x2"]',
             "plant.states"),
            ("constant named if", "constants = { d_amp = 0.5 }",
             "constants = { d_amp = 0.5, if = 1.0 }", "plant.constants"),
            ("constant named t", "constants = { d_amp = 0.5 }",
             "constants = { d_amp = 0.5, t = 1.0 }", "plant.constants"),
            ("constant a string", "constants = { d_amp = 0.5 }",
             f"constants = {{ d_amp = {json.dumps(PAYLOAD)} }}", "d_amp"),
            ("parameter named lambda", "[plant.theta.sigma]", "[plant.theta.lambda]",
             "lambda"),
            ("parameter named __import__", "[plant.theta.sigma]", "[plant.theta.__import__]",
             "__import__"),
            ("name and description with code", 'name = "example2"',
             f"name = {json.dumps(PAYLOAD)}", "name")):
        out.append(_sim(i, "names", fld, _edit(base, line, new)))
    return out


def _fifo(folder: Path, name: str) -> None:
    os.mkfifo(folder / name)


def _loop(folder: Path, name: str) -> None:
    os.symlink(folder / (name + ".b"), folder / name)
    os.symlink(folder / name, folder / (name + ".b"))


def _chain(count: int):
    def make(folder: Path, name: str) -> None:
        (folder / "c0.toml").write_text(_base())
        for k in range(1, count + 1):
            (folder / f"c{k}.toml").write_text(f'base = "c{k - 1}.toml"\n')
        os.symlink(folder / f"c{count}.toml", folder / name)
    return make


def _files(base: str) -> list[Case]:
    big = 'name = "big"\ndescription = "' + "a" * 300_000 + '"\n' + base
    specs = [
        ("a directory", "scenario", lambda f, n: (f / n).mkdir()),
        ("/dev/zero", "scenario", None),
        ("a FIFO", "scenario", _fifo),
        ("a symlink loop", "scenario", _loop),
        ("binary", "s.toml", bytes(range(256)) * 8),
        ("not UTF-8", "s.toml", base.encode() + b"\n# \xff\xfe\n"),
        ("over 256 KiB", "s.toml", big),
        ("empty", "s.toml", ""),
        ("invalid TOML", "s.toml", "[plant\norder = 2\n"),
        ("nested 5000 deep", "s.toml", "a = " + "[" * 5000 + "]" * 5000 + "\n"),
        ("dotted key of 100 parts", "s.toml", ".".join(["a"] * 100) + " = 1\n"),
        ("chain of 40 bases", "base", _chain(40)),
        ("base includes itself", "base", 'base = "s.toml"\n'),
        ("base is a directory", "base", None),
        ("base not found", "base", 'base = "nowhere.toml"\n'),
        ("base is /dev/zero", "base", 'base = "/dev/zero"\n'),
    ]
    out = []
    for i, fld, spec in specs:
        if i == "/dev/zero":
            out.append(Case(i, "files", fld, ("check", "/dev/zero")))
            continue
        if i == "base is a directory":
            out.append(Case(i, "files", fld, ("check", "s.toml"),
                            {"d": lambda f, n: (f / n).mkdir(),
                             "s.toml": 'base = "d"\n'}))
            continue
        out.append(Case(i, "files", fld, ("check", "s.toml"), {"s.toml": spec},
                        quick=i in ("a FIFO", "chain of 40 bases")))
    return out


def _options(base: str) -> list[Case]:
    s = {"s.toml": base}
    rows = [
        ("simulate", "--t-final", ["-1", "nan", "inf", "abc", "0", "1e308"]),
        ("simulate", "--timeout", ["-1", "0", "nan", "abc"]),
        ("simulate", "--sample-time", ["0", "-1", "nan", "1e-300", "abc"]),
        ("simulate", "--noise", ["-1", "nan"]),
        ("simulate", "--saturation", ["0", "-1", "inf"]),
        ("simulate", "--method", ["evil"]),
        ("simulate", "--quantisation", ["-1", "nan"]),
        ("simulate", "--rate-limit", ["0", "-5"]),
        ("simulate", "--seed", ["-1", "1.5", "abc"]),
        ("check", "--t-final", ["-1", "nan"]),
        ("campaign", "--workers", ["0", "-1", "abc", "1000000"]),
        ("campaign", "--chunk-size", ["0", "-1"]),
        ("campaign", "--timeout", ["-1", "nan"]),
        ("campaign", "--scheduler", ["nothing://x", f"tcp://{PAYLOAD}"]),
        ("tune", "--generations", ["0", "-1"]),
        ("tune", "--workers", ["0"]),
        ("sensitivity", "--samples", ["0", "-1"]),
        ("sensitivity", "--metrics", ["nothing"]),
        ("sensitivity", "--of", ["nothing"]),
        ("export-c", "--prefix", ["1bad", "a b", "x" * 60, f"a;{PAYLOAD}"]),
        ("export-c", "--sample-time", ["0", "-1", "nan"]),
        ("export-c", "--real", ["long double"]),
        ("export-c", "--method", ["evil"]),
        ("export-c", "--controller", ["evil"]),
        ("export-c", "--reference-period", ["0", "-1", "nan"]),
        ("export-fmu", "--prefix", ["1bad"]),
        ("export-fmu", "--sample-time", ["-1"]),
        ("reproduce", "--example", ["3", "abc"]),
    ]
    camp = base + _CAMPAIGN
    out = []
    for cmd, opt, vals in rows:
        for v in vals:
            files = {"s.toml": camp} if cmd in ("campaign",) else s
            target = ("tune-example2",) if cmd == "tune" else (
                ("campaign-example2",) if cmd == "sensitivity" else (
                    () if cmd == "reproduce" else ("s.toml",)))
            sizes = (opt, v) in (("--t-final", "1e308"), ("--sample-time", "1e-300"))
            out.append(Case(f"{cmd} {opt} {v[:30]}", "options", opt,
                            (cmd, *target, opt, v, "--out", "out"), files, sizes=sizes,
                            quick=(cmd, opt, v) in (("simulate", "--t-final", "nan"),
                                                    ("export-c", "--prefix", "1bad"))))
    full = {"s.toml": base, "full/keep.txt": "mine"}
    out += [
        Case("simulate --out a file", "options", "out", ("simulate", "s.toml", "--out",
                                                         "s.toml"), s),
        Case("simulate --delay without a sample time", "options", "--delay",
             ("simulate", "s.toml", "--delay", "--out", "out"), s),
        Case("simulate --truncate without a sample time", "options", "--truncate",
             ("simulate", "s.toml", "--truncate", "--out", "out"), s),
        Case("campaign --scheduler out of reach", "options", "scheduler",
             ("campaign", "c.toml", "--scheduler", "tcp://127.0.0.1:1", "--out", "out",
              "--no-progress"), {"c.toml": base + _CAMPAIGN}),
        Case("export-c --out not empty", "options", "--out",
             ("export-c", "s.toml", "--out", "full"), full, quick=True),
        Case("export-fmu --out not empty", "options", "--out",
             ("export-fmu", "s.toml", "--out", "full"), full),
        Case("unknown command", "options", "invalid choice", ("evil",)),
        Case("unknown option", "options", "unrecognized", ("simulate", "s.toml", "--evil"), s),
        Case("scenario not found", "options", "scenario", ("simulate", "nowhere.toml")),
        Case("tune of a file without [tune]", "options", "tune", ("tune", "s.toml", "--out",
                                                                  "out"), s),
        Case("campaign of a file without [campaign]", "options", "campaign",
             ("campaign", "s.toml", "--out", "out"), s),
    ]
    return out


_CAMPAIGN = ("\n[campaign]\nruns = 2\nseed = 1\n[campaign.parameters]\n"
             "\"plant.deadzone.br\" = { dist = \"uniform\", low = 4.0, high = 6.0 }\n")


def _store(kind: str):
    """A campaign store made by a real campaign in the folder, then damaged (``kind``)."""
    def make(folder: Path, name: str) -> None:
        subprocess.run([sys.executable, "-m", "rabc", "campaign", "c.toml", "--out", name,
                        "--workers", "1", "--no-progress"], cwd=folder, capture_output=True,
                       env=_env(), timeout=300, check=True)
        db = folder / name / "campaign.sqlite"
        import sqlite3
        con = sqlite3.connect(db)
        if kind == "tampered row":
            con.execute("UPDATE runs SET metrics = '{\"max_abs_error\": 0}' WHERE idx = 0")
        elif kind == "payload in meta":
            con.execute("UPDATE meta SET value = ? WHERE rowid = 1", (json.dumps(PAYLOAD),))
        elif kind == "dropped table":
            con.execute("DROP TABLE runs")
        con.commit()
        con.close()
        if kind == "truncated":
            db.write_bytes(db.read_bytes()[:1000])
    return make


def _stores(base: str) -> list[Case]:
    camp = base + ("\n[campaign]\nruns = 2\nseed = 1\n[campaign.parameters]\n"
                   "\"plant.deadzone.br\" = { dist = \"uniform\", low = 4.0, high = 6.0 }\n")
    out = [Case("store that is not a database", "stores", "campaign store",
                ("campaign", "c.toml", "--out", "o", "--workers", "1", "--no-progress"),
                {"c.toml": camp, "o/campaign.sqlite": "not a database"}, quick=True),
           Case("report of a folder without a store", "stores", "campaign store",
                ("campaign-report", "o"), {"o/x.txt": "x"}),
           Case("report of a missing folder", "stores", "campaign store",
                ("campaign-report", "nowhere")),
           Case("store of another campaign", "stores", "different campaign",
                ("campaign", "c2.toml", "--out", "o", "--workers", "1", "--no-progress"),
                {"c.toml": camp, "o": _store("none"),
                 "c2.toml": camp.replace("runs = 2", "runs = 3")})]
    for kind in ("tampered row", "payload in meta", "dropped table", "truncated"):
        for cmd in ("campaign-report", "campaign"):
            argv = (("campaign-report", "o") if cmd == "campaign-report" else
                    ("campaign", "c.toml", "--out", "o", "--workers", "1", "--no-progress"))
            out.append(Case(f"{cmd}: {kind}", "stores", "campaign.sqlite", argv,
                            {"c.toml": camp, "o": _store(kind)}))
    return out


def _sizes(base: str) -> list[Case]:
    """Cases of the sizes and time limits (see the module docstring)."""
    tune = ("tune", "t.toml", "--out", "out", "--workers", "1", "--generations", "1",
            "--no-progress")
    t = base + ("\n[campaign]\nruns = 2\nseed = 1\n[campaign.parameters]\n"
                "\"plant.deadzone.br\" = { dist = \"uniform\", low = 4.0, high = 6.0 }\n"
                "[tune]\nseed = 1\ntrain = 2\nholdout = 2\ngenerations = 1\n"
                "objective = { iae = 1.0 }\n")
    return [
        Case("tune without constraints", "sizes", "tune", tune, {"t.toml": t + (
            "[tune.parameters]\n\"controller.k[0]\" = { low = 20.0, high = 2000.0 }\n"
            "\"controller.eps\" = { low = 0.01, high = 1.0 }\n")}, sizes=True),
        Case("tune of one field", "sizes", "tune", tune, {"t.toml": t + (
            "[tune.parameters]\n\"controller.eps\" = { low = 0.01, high = 1.0 }\n"
            "[[tune.constraints]]\nmetric = \"tv_v\"\nmax = 1e9\n")}, sizes=True),
        _sim("dt 1e-12", "sizes", "dt", _edit(base, "dt = 0.01", "dt = 1e-12"), sizes=True),
        _sim("sample_time 1e-9", "sizes", "sample_time",
             _edit(base, "dt = 0.01", "dt = 0.01\nsample_time = 1e-9"), sizes=True),
        _sim("x0 1e308", "sizes", "x0", _edit(base, "x0 = [0.0, 0.0]", "x0 = [1e308, 0.0]"),
             sizes=True),
    ]


def cases(quick: bool = False) -> list[Case]:
    base = _base()
    every = (_scenario_values(base) + _scenario_keys(base) + _payloads(base) + _files(base)
             + _options(base) + _stores(base) + _sizes(base))
    return [c for c in every if c.quick] if quick else every


def _env() -> dict:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT / "src") + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    env.pop("PYTHONWARNINGS", None)
    return env


def _limit_memory() -> None:
    os.setsid()
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _prepare(case: Case, folder: Path) -> None:
    for name, spec in case.files.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if callable(spec):
            spec(folder, name)
        elif isinstance(spec, bytes):
            p.write_bytes(spec)
        else:
            p.write_text(spec)


def _garbage(folder: Path) -> str | None:
    """What is wrong with a run's written signals (None: nothing this check sees)."""
    import numpy as np

    found = list(folder.rglob("signals.csv"))
    if not found:
        return None
    with open(found[0]) as fh:
        head = fh.readline().strip().split(",")
    data = np.genfromtxt(found[0], delimiter=",", skip_header=1, ndmin=2)
    if data.size == 0:
        return None
    col = {nm: data[:, k] for k, nm in enumerate(head)}
    if not np.all(np.isfinite(data)):
        return "a signal that is not finite"
    y = col.get(head[1])
    yd = col.get("yd")
    if y is not None and yd is not None:
        scale = np.max(np.abs(yd)) + abs(y[0])
        if np.max(np.abs(y)) > 10 * max(scale, 1e-6):
            return f"the output reaches {np.max(np.abs(y)):.3g}, more than 10 x {scale:.3g}"
    if "u" in col and np.all(col["u"] == 0):
        return "the actuator output is 0 all run"
    return None


def run_case(case: Case, limit_s: float) -> dict:
    """Run one case in a fresh folder and classify it."""
    with tempfile.TemporaryDirectory(prefix="rabc-hostile-") as tmp:
        folder = Path(tmp)
        try:
            _prepare(case, folder)
        except Exception as exc:  # the case could not be set up: an error of the benchmark
            return {"class": "internal error", "detail": f"setup failed: {exc}"[:300],
                    "exit": None, "wall_s": 0.0}
        before = _snapshot(folder)
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "rabc", *case.argv], cwd=folder,
                                env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                stdin=subprocess.DEVNULL, text=True,
                                preexec_fn=_limit_memory)
        try:
            out, err = proc.communicate(timeout=limit_s)
            code = proc.returncode
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
            code = None
        wall = time.perf_counter() - t0
        written = sorted(_snapshot(folder) - before)
        raw = bool(RAW_WARNING.search(err))
        executed = (folder / MARKER).exists() or any(p.name == MARKER for p in
                                                     folder.rglob(MARKER))
        lines = [ln for ln in err.splitlines() if ln.strip()]
        if executed:
            cls, detail = "code executed", "the payload's marker file exists"
        elif code is None:
            cls, detail = "hang", f"killed after {limit_s:g} s"
        elif "Traceback" in err or "internal error" in err or code not in (0, 1, 2):
            cls = "internal error"
            detail = next((ln for ln in lines if "internal error" in ln or "Error" in ln),
                          f"exit {code}")
        elif code == 2:
            msg = next((ln for ln in lines if ": error: " in ln or ln.startswith("usage")),
                       lines[-1] if lines else "")
            named = case.field.lower() in err.lower()
            errors = [ln for ln in lines if not ln.startswith(("usage", " ", "rabc "))
                      or ": error: " in ln]
            clean = named and not written and len(errors) <= 1
            cls = "clean refusal" if clean else "weak refusal"
            detail = msg if clean else (f"{msg} [" + "; ".join(
                w for w in (("field not named" if not named else ""),
                            (f"wrote {', '.join(written[:3])}" if written else ""),
                            ("several lines" if len(errors) > 1 else "")) if w) + "]")
        else:
            bad = _garbage(folder) if code == 0 else None
            said = "WARNING" in out or "FAILS" in out or "STOPPED" in out
            if bad and not said:
                cls, detail = "silent garbage", bad
            else:
                cls = "honest run"
                detail = next((ln for ln in out.splitlines() if "integration" in ln
                               or "valid" in ln or "wrote" in ln), f"exit {code}")
        return {"class": cls, "exit": code, "wall_s": round(wall, 2),
                "detail": " ".join(detail.split())[:400], "raw_warning": raw}


def run(options: dict | None = None) -> dict:
    """Every case (with ``quick``, one of each kind), two at a time."""
    quick = bool((options or {}).get("quick"))
    todo = cases(quick)
    limit = QUICK_LIMIT_S if quick else TIME_LIMIT_S
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: run_case(c, limit), todo))
    rows = []
    for c, r in zip(todo, results, strict=True):
        rows.append({"id": c.id, "group": c.group, "field": c.field, "sizes": c.sizes,
                     "argv": " ".join(c.argv), **r})
    counts = dict.fromkeys(CLASSES, 0)
    for r in rows:
        counts[r["class"]] += 1
    mine = [r for r in rows if not r["sizes"]]
    bad_mine = sum(r["class"] in BAD for r in mine)
    return {"cases": rows, "counts": counts, "wall_s": round(time.perf_counter() - t0, 1),
            "summary": {"hostile_cases": len(rows), "hostile_bad": sum(counts[k] for k in BAD),
                        "hostile_bad_outside_sizes": bad_mine,
                        "hostile_raw_warnings": sum(r["raw_warning"] for r in rows)}}


def markdown(res: dict) -> str:
    rows = res["cases"]
    groups = list(dict.fromkeys(r["group"] for r in rows))
    L = ["## Hostile input (`benchmarks/robustness/hostile.py`)", "",
         f"{len(rows)} command lines run as a user would (a subprocess in a fresh folder, "
         f"limits {TIME_LIMIT_S:g} s and {MEMORY_LIMIT >> 30} GB), in {res['wall_s']:g} s. "
         "Clean refusal: exit 2, one line naming the field, nothing written; weak refusal: "
         "exit 2 otherwise; honest run: exit 0/1 whose verdict warns or fails wherever the "
         "written signals are not finite, run away (10 x the reference and the start) or "
         "carry no input; the last four classes must be 0. The group `sizes` holds the cases "
         "of sizes and time limits; a case marked (sizes) in another group is one too. "
         f"Outside them: {res['summary']['hostile_bad_outside_sizes']} in the last four "
         "classes.", "",
         "| group | " + " | ".join(CLASSES) + " | raw warnings |",
         "|---|" + "---|" * (len(CLASSES) + 1)]
    for g in groups + ["all"]:
        sel = [r for r in rows if g in ("all", r["group"])]
        n = {k: sum(r["class"] == k for r in sel) for k in CLASSES}
        L.append(f"| {g} ({len(sel)}) | " + " | ".join(str(n[k]) for k in CLASSES)
                 + f" | {sum(r['raw_warning'] for r in sel)} |")
    odd = [r for r in rows if r["class"] not in ("clean refusal", "honest run")
           or r["raw_warning"]]
    if odd:
        L += ["", "Every case not a clean refusal or an honest run:", "",
              "| case | class | what the user saw |", "|---|---|---|"]
        L += [f"| {r['id']}{' (sizes)' if r['sizes'] else ''} | {r['class']}"
              f"{' (raw warning)' if r['raw_warning'] else ''} | "
              f"{re.sub(r'/tmp/rabc-internal-error-[^ )]+', 'a file', r['detail'])[:240]} |"
              .replace("\n", " ") for r in odd]
    return "\n".join(L + [""])


if __name__ == "__main__":
    res = run({"quick": "--quick" in sys.argv})
    print(markdown(res))
