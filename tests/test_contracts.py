"""What crosses a layer is a typed, frozen record, not a dict of string keys (DESIGN.md).

The public signatures of every module outside ``rabc/scenarios/`` and ``rabc/commands/`` are
read: no annotation may be ``dict``/``Dict`` or ``Mapping[str, Any | object]`` (a mapping of
one kind of value by name, ``Mapping[str, float]``, is a mapping, not a record), and every
public function and method says what it returns. The records round-trip through JSON where
they are stored.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
import math
import pkgutil
import re
import sys
import types

import numpy as np
import pytest

import rabc
from rabc import Metrics, Outcome, Result
from rabc.analysis.verdict import RunCheck
from rabc.campaign import Backend, CampaignDef, Distribution, RunRecord, RunStatus
from rabc.cli import build_parser
from rabc.errors import ParameterError
from rabc.scenarios import ScenarioRunner, loads, packaged
from rabc.simulation.metrics import CertificateMetrics, WindowError
from rabc.study.report import ClaimCheck
from rabc.tuning.optimizer import Candidate, ConstraintResult, RunKind

#: Where plain dicts may be taken or returned: the scenario tree and the command line.
OUTSIDE = ("rabc.scenarios", "rabc.commands")
#: The serialisation boundary of the records themselves.
SERIALISERS = {"to_json", "from_json"}
#: JSON documents kept verbatim (the scenario's own data, as the file had it), not records.
JSON_DOCUMENTS = {
    "rabc.campaign.store.Store.meta -> dict",
    "rabc.campaign.store.Store.claim(definition: dict)",
}

_RECORD = re.compile(r"\b(dict|Dict)\b|Mapping\[str,\s*(Any|object)\]")


def _text(annotation) -> str:
    return annotation if isinstance(annotation, str) else inspect.formatannotation(annotation)


def _callable(qual: str, fn, returns: bool = True) -> list[str]:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):  # (a builtin)
        return []
    out = [f"{qual}({p.name}: {_text(p.annotation)})" for p in sig.parameters.values()
           if p.annotation is not p.empty and _RECORD.search(_text(p.annotation))]
    if returns and sig.return_annotation is sig.empty:
        out.append(f"{qual}: no return annotation")
    elif returns and _RECORD.search(_text(sig.return_annotation)):
        out.append(f"{qual} -> {_text(sig.return_annotation)}")
    return out


def _class(qual: str, cls: type) -> list[str]:
    out = []
    if dataclasses.is_dataclass(cls):
        out += [f"{qual}.{f.name}: {_text(f.type)}" for f in dataclasses.fields(cls)
                if _RECORD.search(_text(f.type))]
    elif "__init__" in vars(cls):
        out += _callable(f"{qual}.__init__", vars(cls)["__init__"], returns=False)
    for name, member in vars(cls).items():
        if name.startswith("_") or name in SERIALISERS:
            continue
        if isinstance(member, property):
            out += _callable(f"{qual}.{name}", member.fget)
        elif isinstance(member, (classmethod, staticmethod)):
            out += _callable(f"{qual}.{name}", member.__func__)
        elif inspect.isfunction(member):
            out += _callable(f"{qual}.{name}", member)
    return out


def findings(module: types.ModuleType) -> tuple[list[str], int]:
    """The record-like annotations of ``module``'s public callables, and how many it has."""
    out, seen = [], 0
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj):
            seen += 1
            out += _callable(f"{module.__name__}.{name}", obj)
        elif inspect.isclass(obj):
            seen += 1
            out += _class(f"{module.__name__}.{name}", obj)
    return out, seen


def _modules():
    for info in pkgutil.walk_packages(rabc.__path__, "rabc."):
        parts = info.name.split(".")[1:]
        if info.name.startswith(OUTSIDE) or any(p.startswith("_") for p in parts):
            continue
        yield importlib.import_module(info.name)


def test_no_public_signature_takes_or_returns_a_dict_record():
    found, seen = [], 0
    for mod in _modules():
        f, n = findings(mod)
        found += f
        seen += n
    assert seen > 200  # the scan reads the package (211 public functions and classes today)
    assert sorted(set(found) - JSON_DOCUMENTS) == []
    assert sorted(JSON_DOCUMENTS - set(found)) == []  # typed since: remove it


def test_the_scan_finds_what_it_must(monkeypatch):
    """A dict record, a loose Mapping and a missing return annotation are each found; a
    mapping of one kind of value and the serialisers are not."""
    mod = types.ModuleType("rabc.fake")
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    exec(
        "from __future__ import annotations\n"
        "from collections.abc import Mapping\n"
        "from dataclasses import dataclass\n"
        "def row(x: float) -> dict:\n    return {}\n"
        "def loose(values: Mapping[str, object]) -> float:\n    return 0.0\n"
        "def bare(x: float):\n    return x\n"
        "def fine(values: Mapping[str, float]) -> Mapping[str, float]:\n    return values\n"
        "@dataclass(frozen=True)\n"
        "class Rec:\n    extra: dict[str, float]\n"
        "    def to_json(self) -> dict:\n        return {}\n", mod.__dict__)
    found, seen = findings(mod)
    assert seen == 5
    assert found == ["rabc.fake.row -> dict", "rabc.fake.loose(values: Mapping[str, object])",
                     "rabc.fake.bare: no return annotation",
                     "rabc.fake.Rec.extra: dict[str, float]"]


# -- the Result is the run's and is never changed ----------------------------------------------
@pytest.fixture(scope="module")
def short_run():
    sc = loads(packaged("example2").read_text().replace("t_final = 80.0", "t_final = 1.0"),
               "e.toml")
    return sc, sc.simulate()


def test_result_is_frozen_and_certify_leaves_it_as_it_was(short_run):
    sc, out = short_run
    res = out.result
    assert isinstance(out, Outcome) and out.certificate.ok
    assert dataclasses.is_dataclass(Result) and Result.__dataclass_params__.frozen
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.status = rabc.Status.TIMEOUT
    before = {f.name: getattr(res, f.name) for f in dataclasses.fields(res)}
    signals = dict(res.signals)
    cert = rabc.certify(sc.loop(), res)
    assert cert.ok
    assert all(getattr(res, k) is v for k, v in before.items())
    assert dict(res.signals).keys() == signals.keys()
    assert all(res.signals[k] is v for k, v in signals.items())
    assert "certificate" not in {f.name for f in dataclasses.fields(Result)}
    assert "attach" not in inspect.signature(rabc.certify).parameters
    # the pair carries the certificate's columns; the Result alone does not
    assert out.metrics().certificate == cert.metrics()
    assert res.metrics().certificate is None


def test_scenario_simulate_is_the_runner_with_no_values(short_run):
    sc, out = short_run
    again = ScenarioRunner(sc).run()
    np.testing.assert_array_equal(again.result.signals["z1"], out.result.signals["z1"])
    assert again.metrics(sc.windows) == out.metrics(sc.windows)


def test_a_sampled_run_is_built_with_its_status_and_options():
    sc = loads(packaged("example2").read_text().replace("t_final = 80.0", "t_final = 0.2"),
               "e.toml")
    o = rabc.SampledOptions(Ts=1e-3)
    res = rabc.simulate_sampled(sc.loop(), 0.2, options=o)
    assert res.success and res.options is o and res.stats.samples == 200


# -- the records round-trip through JSON ----------------------------------------------------
def _json(d: dict) -> dict:
    return json.loads(json.dumps(d))


def test_metrics_round_trip(short_run):
    sc, out = short_run
    for m in (out.metrics(sc.windows), out.result.metrics(),
              Metrics(False, "state_bound", 0.5, 0.1, 0.05, 0.1, 0.01, 3.0, 4.0, 5.0, None,
                      samples=500, windows=(WindowError(0.0, 10.0, None),),
                      certificate=CertificateMetrics(applies=False, gain_lambda_min=2.0))):
        assert Metrics.from_json(_json(m.to_json())) == m
    m = out.metrics(sc.windows)
    assert [k for k, _ in m.columns()][:11] == list(rabc.simulation.metrics.BASE_METRICS)
    assert m.window(0, 10) is None and m.column("max_abs_error_0_10") is None  # a 1 s run
    assert m.column("certificate_ok") is True
    with pytest.raises(KeyError, match="no metric 'nope'; available: success, status"):
        m.column("nope")


@pytest.mark.parametrize("record", [
    RunRecord(0, RunStatus.OK, {"plant.deadzone.br": 4.0},
              Metrics(True, "success", 1.0, 0.1, 0.05, 0.1, 0.01, 3.0, 4.0, 5.0, 120),
              wall_s=0.25, worker="host:1/native"),
    RunRecord(1, RunStatus.FAILED, {"plant.x0[1]": 2000.0},
              Metrics(False, "state_bound", 0.0, 0.1, 0.0, 0.0, 0.0, 3.0, 0.0, math.nan, 1),
              message="state x2 left its bound", kind="state_bound"),
    RunRecord(2, RunStatus.ERROR, {"plant.deadzone.ml": -1.0}, None, "ml: must be > 0",
              "error"),
])
def test_run_records_round_trip(record):
    back = RunRecord.from_json(_json(record.to_json()))
    assert (back.idx, back.status, back.drawn, back.message, back.kind) == (
        record.idx, record.status, record.drawn, record.message, record.kind)
    assert (back.metrics is None) == (record.metrics is None)
    if record.metrics is not None:  # (NaN != NaN: compare the JSON)
        assert back.metrics.to_json().keys() == record.metrics.to_json().keys()
        assert json.dumps(back.metrics.to_json()) == json.dumps(record.metrics.to_json())


def test_campaign_definition_round_trips_and_the_report_reads_it():
    sc = loads(packaged("campaign-example2").read_text(), "c.toml")
    cd = rabc.campaign.campaign_def(sc)
    back = CampaignDef.from_json(_json(cd.to_json()))
    assert back == cd and back.total == cd.total and back.design() == cd.design()
    grid = CampaignDef(3, 1, 0.05, "iae", {"a": Distribution("grid", {"values": [1.0, 2.0]}),
                                           "b": Distribution("uniform", {"low": 0, "high": 1})})
    assert CampaignDef.from_json(_json(grid.to_json())).total == 6
    import rabc.campaign.report as report

    assert "_total" not in vars(report)  # no second count of the runs


def test_tune_constraint_results_and_candidates_are_typed():
    limit = ConstraintResult("worst case of tv_v <= 1.2e5", True, 1.0e5, 1.2e5)
    check = ConstraintResult("gain condition (53)", False, -0.5)
    assert limit.is_limit and not check.is_limit
    for c in (limit, check):
        assert ConstraintResult.from_json(_json(c.to_json())) == c
    assert list(check.to_json()) == ["constraint", "value", "ok"]  # tune.json as before
    assert list(limit.to_json()) == ["constraint", "value", "limit", "ok"]
    cand = Candidate(0, 1, {"controller.eps": 0.2}, 0.5, False, [limit, check], 1)
    assert _json(cand.to_json())["constraints"] == [limit.to_json(), check.to_json()]


def test_tune_run_kinds_have_ranges_of_their_own():
    assert [k.idx(0) for k in RunKind] == [0, 10**9, 2 * 10**9, 3 * 10**9]
    for k in RunKind:
        assert RunKind.of(k.idx(0)) is k and RunKind.of(k.idx(10**9 - 1)) is k


# -- one backend, one set of options -----------------------------------------------------
def test_one_backend_object_is_checked_when_built():
    assert Backend() == Backend(None, None, None, None)
    with pytest.raises(ParameterError, match="workers must be >= 1, got 0"):
        Backend(workers=0)
    with pytest.raises(ParameterError, match="chunk_size must be >= 1"):
        Backend(chunk_size=-2)
    with pytest.raises(ParameterError, match="mp_context must be one of"):
        Backend(mp_context="threads")
    for fn in (rabc.run_campaign, rabc.campaign.execute, rabc.tuning.run_tune,
               rabc.tuning.sensitivity.run_sensitivity):
        params = inspect.signature(fn).parameters
        assert "backend" in params
        assert not {"workers", "scheduler", "chunk_size", "mp_context"} & set(params), fn


def test_the_commands_share_the_backend_options():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("campaign", "tune", "sensitivity"):
        opts = {o for a in sub.choices[name]._actions for o in a.option_strings}
        assert {"--workers", "--scheduler", "--chunk-size"} <= opts, name


# -- names -------------------------------------------------------------------------------
def test_no_two_public_classes_share_a_name():
    seen: dict[str, str] = {}
    clashes = []
    for mod in [*_modules(), *(importlib.import_module(m) for m in list(sys.modules)
                               if m.startswith(OUTSIDE))]:
        for name, obj in vars(mod).items():
            if inspect.isclass(obj) and not name.startswith("_") \
                    and obj.__module__ == mod.__name__:
                if name in seen and seen[name] != mod.__name__:
                    clashes.append(f"{name}: {seen[name]} and {mod.__name__}")
                seen.setdefault(name, mod.__name__)
    assert clashes == []
    assert RunCheck is not ClaimCheck and "Check" not in seen
