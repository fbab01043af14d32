"""The estimator table (phforce/core/estimator_kinds.py) against the C runtime, the NumPy
references, the spec loader, the spec schema and the emitter.

Checklist for adding an estimator kind (nothing else is edited by hand):

1. its entry in ``KINDS`` of phforce/core/estimator_kinds.py (name, ``PHF_EST_*`` constant
   and value, equation, the keys it reads, the reference class's name, whether it reads r and rdot,
   the documentation text), and a ``Param`` in ``PARAMS`` for each key no kind had;
2. its NumPy reference class in phforce/reference/estimators.py, a ``ReferenceEstimator``
   subclass (it registers itself under its class name), written from the paper's equation;
3. its ``PHF_EST_*`` constant in ``phf_estimator_kind`` (runtime/include/phforce.h);
4. its C implementation in runtime/src/estimators.c: the kind check of ``phf_estimator_init`` and
   a case of ``phf_estimator_update``'s switch;
5. ``python -m phforce.core.spec_schema`` (re-renders docs/spec.md's table and
docs/spec.schema.json).

A new key is also a field of ``phf_estimator_config`` (the header) and of its mirrors
(``phforce.binding.estimators._Config``, ``phforce.core.spec.EstimatorSpec``,
``phforce.reference.estimators.EstimatorConfig``), which
``test_every_key_is_a_field_of_each_config`` checks. Then these tests cover the kind: the
header's enum and defaults equal the table's, its reference and its C agree on a trajectory, the
loader, the schema, the emitter and ``simulate --backend numpy`` know it.
"""

from __future__ import annotations

import ctypes
import dataclasses
import re
from dataclasses import replace

import numpy as np
import pytest
from conftest import copy_spec

from phforce.binding.controller import CController
from phforce.binding.estimators import CEstimator, _Config, config_struct, state_view
from phforce.codegen.emit import _estimator_c
from phforce.core import estimator_kinds, spec_schema
from phforce.core.errors import PhforceError, SpecError
from phforce.core.paths import runtime_dir
from phforce.core.spec import EstimatorSpec, load_spec
from phforce.reference.estimators import (
    EstimatorConfig,
    ReferenceEstimator,
    config_of,
    make_estimator,
)
from phforce.sim.simulate import NumpyController

NAMES = list(estimator_kinds.NAMES)
DT = 0.004


def _header() -> str:
    return (runtime_dir() / "include" / "phforce.h").read_text()


def test_enum_equals_the_header():
    """phf_estimator_kind's constants and values, in order, are the table's."""
    body = re.search(r"typedef enum \{(.*?)\} phf_estimator_kind;", _header(), re.S)
    assert body is not None
    enum = [(n, int(v)) for n, v in re.findall(r"\b(PHF_EST_\w+)\s*=\s*(\d+)", body.group(1))]
    assert enum == [(k.c_enum, k.value) for k in estimator_kinds.KINDS]


def test_runtime_defaults_equal_the_table():
    """Every PHF_DEFAULT_FDOT_* macro is a table key's default, and every key that names one has
    it in the header with its value."""
    macros = {
        n: float(v) for n, v in re.findall(r"#define (PHF_DEFAULT_FDOT_\w+) (\S+)", _header())
    }
    table = {p.c_default: p.default for p in estimator_kinds.PARAMS if p.c_default is not None}
    assert macros and macros == table


def test_table_is_consistent():
    """Names, enum values and keys are unique; each kind's keys are table keys; the default kind
    is the first; every vector template is per direction of k_hat or numbers."""
    kinds = estimator_kinds.KINDS
    assert len({k.name for k in kinds}) == len({k.value for k in kinds}) == len(kinds)
    assert [k.value for k in kinds] == list(range(len(kinds)))
    keys = [p.key for p in estimator_kinds.PARAMS]
    assert len(set(keys)) == len(keys) and all(k.startswith("fdot_") for k in keys)
    for k in kinds:
        assert k.keys and set(k.keys) <= set(keys), k.name
        assert re.fullmatch(r"eq \d+", k.equation), k.equation
    assert estimator_kinds.DEFAULT_KIND == kinds[0].name == "secant"
    for p in estimator_kinds.PARAMS:
        if p.shape == estimator_kinds.SCALAR:
            assert p.default is not None and p.admits(p.default) and not p.template, p.key
        else:
            assert p.default is None and p.template, p.key
            assert len(p.template) == (3 if p.shape == estimator_kinds.CUBIC else 1)


def test_every_key_is_a_field_of_each_config():
    """The table's keys set phf_estimator_config's fields in its order (the ctypes mirror), and
    EstimatorSpec and EstimatorConfig carry the same fields; EstimatorConfig's scalar defaults are
    the table's."""
    fields = [p.field for p in estimator_kinds.PARAMS]
    assert [name for name, _ in _Config._fields_] == ["kind", "m", *fields]
    assert [f.name for f in dataclasses.fields(EstimatorSpec)] == ["kind", *fields]
    assert [f.name for f in dataclasses.fields(EstimatorConfig)] == ["kind", "m", *fields]
    cfg = EstimatorConfig()
    assert cfg.kind == estimator_kinds.DEFAULT_KIND
    for p in estimator_kinds.PARAMS:
        if p.shape == estimator_kinds.SCALAR:
            assert getattr(cfg, p.field) == p.default, p.key


def _trajectory(seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r on two sines, the force of a cubic chain plus 0.05 N noise (4 s at 4 ms)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 4.0, DT)
    w1, w2 = 2 * np.pi * 0.4, 2 * np.pi * 1.3
    r = 0.3 + 0.04 * np.sin(w1 * t) + 0.01 * np.sin(w2 * t)
    rdot = 0.04 * w1 * np.cos(w1 * t) + 0.01 * w2 * np.cos(w2 * t)
    d = r - 0.25
    f = 300 * d + 2e4 * d**3 + rng.normal(0.0, 0.05, t.size)
    return r, rdot, f


def _config(name: str) -> EstimatorConfig:
    """The table's defaults for ``name``, the vectors started from k_hat = 300 N/m."""
    vectors = {
        p.field: tuple(300.0 if t == "k_hat" else float(t) for t in p.template)
        for p in estimator_kinds.PARAMS
        if p.shape != estimator_kinds.SCALAR
    }
    return EstimatorConfig(kind=name, m=1, **vectors)


def _run(est, r, rdot, f) -> np.ndarray:
    return np.array(
        [est.update(f[i : i + 1], r[i : i + 1], rdot[i : i + 1], DT)[0] for i in range(r.size)]
    )


@pytest.mark.parametrize("name", NAMES)
def test_reference_and_c_agree(name, lib):
    """Each kind's NumPy reference (the class the table names) and its C implementation give
    the same estimates on a noisy trajectory, and the estimate is not identically zero."""
    kind = estimator_kinds.by_name(name)
    ref_est = make_estimator(_config(name))
    assert type(ref_est).__name__ == kind.reference
    assert type(ref_est) is ReferenceEstimator.registry[kind.reference]
    r, rdot, f = _trajectory()
    ref = _run(ref_est, r, rdot, f)
    c_est = CEstimator(lib, _config(name))
    c = _run(c_est, r, rdot, f)
    assert np.max(np.abs(ref)) > 0.1
    assert np.max(np.abs(c - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert c_est.state.config.kind == kind.value
    assert state_view(ctypes.addressof(c_est.state), 1)["config"] == _config(name)


def test_every_reference_class_is_in_the_table():
    assert set(ReferenceEstimator.registry) == {k.reference for k in estimator_kinds.KINDS}


def test_c_refuses_a_kind_outside_the_table(lib):
    """phf_estimator_init refuses the enum value after the last; an update of a state whose kind
    was overwritten returns PHF_ERR_ARG instead of running some other kind."""
    est = CEstimator(lib, _config(estimator_kinds.DEFAULT_KIND))
    cfg = config_struct(_config(estimator_kinds.DEFAULT_KIND))
    cfg.kind = len(estimator_kinds.KINDS)
    assert est.lib.phf_estimator_init(ctypes.byref(est.state), ctypes.byref(cfg)) != 0
    est = CEstimator(lib, _config("broyden"))
    est.update(np.array([1.0]), np.array([0.3]), np.array([0.1]), DT)
    fdot = est.update(np.array([1.2]), np.array([0.301]), np.array([0.1]), DT)
    est.state.config.kind = len(estimator_kinds.KINDS)
    with pytest.raises(PhforceError, match=r"returned -1$"):  # PHF_ERR_ARG
        est.update(np.array([1.3]), np.array([0.302]), np.array([0.1]), DT)
    assert est._out[0] == fdot[0]  # the previous estimate


def test_python_refuses_an_unknown_kind():
    """The table, the reference dispatch, the binding and the emitter raise on a kind the table
    lacks, naming the known ones."""
    with pytest.raises(KeyError, match=f"known: {', '.join(NAMES)}\\)"):
        estimator_kinds.by_name("kalman")
    with pytest.raises(KeyError, match="PHF_EST_SECANT = 0"):
        estimator_kinds.by_value(len(estimator_kinds.KINDS))
    with pytest.raises(KeyError, match="kalman"):
        make_estimator(EstimatorConfig(kind="kalman"))
    with pytest.raises(KeyError, match="kalman"):
        config_struct(EstimatorConfig(kind="kalman"))


def test_emitter_writes_each_kinds_enum(spec):
    assert spec.estimator is not None
    for k in estimator_kinds.KINDS:
        text = _estimator_c(replace(spec, estimator=replace(spec.estimator, kind=k.name)))
        assert f"    .kind = {k.c_enum},\n" in text
    with pytest.raises(KeyError, match="kalman"):
        _estimator_c(replace(spec, estimator=replace(spec.estimator, kind="kalman")))


def test_spec_loader_refuses_an_unknown_kind(tmp_path):
    """One line naming the field, the known kinds and the value given."""
    path = copy_spec(tmp_path, edits={"[servo]": '[servo]\nfdot_estimator = "kalman"'})
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert "\n" not in msg and exc.value.field == "servo.fdot_estimator"
    assert f"must be one of {', '.join(NAMES)}, got 'kalman'" in msg


@pytest.mark.parametrize("name", NAMES)
def test_spec_loader_reads_each_kind_with_the_tables_defaults(tmp_path, name):
    path = copy_spec(tmp_path, edits={"[servo]": f'[servo]\nfdot_estimator = "{name}"'})
    es = load_spec(path).estimator
    assert es is not None and es.kind == name
    for p in estimator_kinds.PARAMS:
        if p.shape == estimator_kinds.SCALAR:
            assert getattr(es, p.field) == p.default, p.key
    k_hat = 300.0  # planar_elbow's [monitor] stiffness
    assert es.stiffness0 == (k_hat,) and es.eta0 == (k_hat, 0.0, 0.0)


@pytest.mark.parametrize(
    ("key", "value", "said"),
    [
        ("fdot_gamma", 1.5, "must lie in (0, 1], got 1.5"),
        ("fdot_k_eta", 2.0, "must lie in (0, 2) (a normalised step), got 2.0"),
        ("fdot_w_reg", -1.0, "must be > 0, got -1.0"),
        ("fdot_cutoff_hz", 0.0, "must be > 0, got 0.0"),
    ],
)
def test_spec_loader_checks_the_tables_ranges(tmp_path, key, value, said):
    shipped = "fdot_cutoff_hz = 80.0"  # the one fdot_* key planar_elbow sets
    edit = (
        {shipped: f"{key} = {value}"}
        if key in shipped
        else {"[servo]": f"[servo]\n{key} = {value}"}
    )
    path = copy_spec(tmp_path, edits=edit)
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    assert exc.value.field == f"servo.{key}" and said in exc.value.message


def test_schema_row_comes_from_the_table():
    """docs/spec.md's ``[servo] fdot_*`` row lists every key of the table (with its kind) and
    names every kind with its equation and each of its keys' defaults."""
    rows = [r for r in spec_schema.ROWS if any(k == "fdot_estimator" for k, _ in r.keys)]
    assert len(rows) == 1
    row = rows[0]
    expected = [("fdot_estimator", spec_schema.STR)] + [
        (p.key, spec_schema.FLOAT if p.shape == estimator_kinds.SCALAR else spec_schema.NUMBERS)
        for p in estimator_kinds.PARAMS
    ]
    assert list(row.keys) == expected
    for k in estimator_kinds.KINDS:
        assert f'`"{k.name}"` (' in row.doc and k.equation in row.doc
    for p in estimator_kinds.PARAMS:
        assert f"`{p.key}`, {p.doc} (" in row.doc and f"default {p.default_text()}" in row.doc
    servo = spec_schema.json_schema()["properties"]["servo"]["properties"]
    assert servo["fdot_gamma"]["description"] == row.doc
    assert servo["fdot_estimator"]["enum"] == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_numpy_backend_runs_the_specs_kind_as_phf_step(name, lib, spec, ref):
    """``simulate --backend numpy`` steps the spec's kind, fed like the C one in phf_step: the
    same torques as the compiled controller running that kind over a short trajectory."""
    assert spec.estimator is not None
    es = replace(spec.estimator, kind=name)
    numpy_ctrl = NumpyController(replace(spec, estimator=es), ref, "robust")
    c = CController(lib, spec.name)
    c.set_estimator(config_of(es, spec.m))
    c.unlimited()  # the numpy backend has no limits
    rng = np.random.default_rng(5)
    q, qdot = np.array(spec.q_seed, dtype=float), np.array([0.2, -0.3])
    for _ in range(50):
        f = 10.0 + 30.0 * (q[:1] - spec.q_seed[0]) + rng.normal(0.0, 0.05, 1)
        tau_c = c.step(q, qdot, f, spec.period_s)
        tau_ref = numpy_ctrl.step(q, qdot, f, spec.period_s)
        np.testing.assert_allclose(tau_ref, tau_c, rtol=1e-9, atol=1e-9)
        q = q + spec.period_s * qdot
    assert np.max(np.abs(c.fdot)) > 0.0
