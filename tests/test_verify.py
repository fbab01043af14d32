"""`phforce verify`: the batched checks agree with the per-sample ones, pass on planar_elbow at
1e4 states, and a deliberately broken controller fails the right check (and the CLI exits 1)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import variant_libraries

from phforce.apps.cli import main
from phforce.binding.controller import CController
from phforce.check import proofcheck as pc
from phforce.core.spec import load_spec, shipped_robots
from phforce.derive.law import derive
from phforce.reference import batch as rb
from phforce.reference.model import Reference

SHAPE_CHECKS = (
    "T_symmetric",
    "T_posdef",
    "TT_minus_A",
    "xdot_minus_T_pi",
    "KE_minus_half_pi_sq",
    "cskew_skew",
    "eq43_residual",
    "max_eig_symQ",
)


@pytest.fixture(scope="module")
def evaluation(spec, ref, lib):
    states = pc.sample_batch(spec, 10_000, seed=0)
    return pc.evaluate_batch(spec, CController(lib, spec.name, "robust"), ref, states)


@pytest.fixture(scope="module")
def broken(spec, tmp_path_factory):
    """Compiled robust laws with a wrong C in eq 31 (derive's variants), by variant name."""
    return variant_libraries(spec, ("cskew_flipped", "csym_dropped"), tmp_path_factory)


def test_every_check_passes_at_1e4_samples(spec, evaluation):
    res = pc.batch_residuals(evaluation)
    res["c_vs_casadi"] = pc.casadi_residuals(evaluation, derive(spec).functions())
    assert set(res) == set(pc.VERIFY_TOLERANCES)
    for name, values in res.items():
        c = pc.summarise(name, values)
        assert c.samples == 10_000
        assert c.passed, f"{name}: worst {c.worst:.3g} > {c.tolerance:g}"
    # the sign checks have real margin, the others are at round-off
    assert pc.summarise("T_posdef", res["T_posdef"]).worst < -1e-3
    assert pc.summarise("energy_rate_max", res["energy_rate_max"]).worst < -1e-3
    assert pc.summarise("closed_loop_residual", res["closed_loop_residual"]).worst < 1e-12


def test_batch_reference_equals_the_per_sample_reference(spec, ref, evaluation):
    bt = evaluation.ref
    for i in range(0, 10_000, 997):
        s = evaluation.states
        t = ref.terms(s.q[i], s.qdot[i])
        for name in ("x", "J", "dJ", "M", "dM", "T", "dT", "pi", "dpi_dq", "C_skew", "C_sym"):
            want = getattr(t, name)
            np.testing.assert_allclose(
                getattr(bt, name)[i], want, rtol=1e-11, atol=1e-11 * np.abs(want).max()
            )


def test_batch_closed_loop_equals_closed_loop_rates(spec, ref, lib, evaluation):
    ctrl = CController(lib, spec.name, "robust")
    s = evaluation.states
    for i in range(0, 10_000, 1999):
        st = pc.State(s.q[i], s.qdot[i], s.f[i], evaluation.fdot[i], s.sigma[i], s.d[i])
        dchi, qgrad = pc.closed_loop_rates(spec, ref, ctrl, st, evaluation.params)
        np.testing.assert_allclose(evaluation.dchi[i], dchi, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(evaluation.Qg[i], qgrad, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(
    ("variant", "coefficient", "term"),
    [("cskew_flipped", 2.0, "C_skew kpi dU/dx'"), ("csym_dropped", 1.0, "C_sym kpi dU/dx'")],
)
def test_broken_controller_fails_the_right_check(spec, ref, broken, variant, coefficient, term):
    ctrl = CController(broken[variant], spec.name, "robust")
    ev = pc.evaluate_batch(spec, ctrl, ref, pc.sample_batch(spec, 500, seed=3))
    res = {k: pc.summarise(k, v) for k, v in pc.batch_residuals(ev).items()}
    failed = {k for k, c in res.items() if not c.passed}
    assert {"closed_loop_residual", "energy_rate_residual", "c_vs_numpy"} <= failed
    assert res["closed_loop_residual"].median > 1e-4
    assert not failed & set(SHAPE_CHECKS)  # the model terms are untouched: only the law is wrong
    diag = pc.diagnose_closed_loop(ev)
    assert diag["blocks"]["z"] > 1e3 * (diag["blocks"]["x"] + diag["blocks"]["sigma"])
    assert diag["fits"][term]["coefficient"] == pytest.approx(coefficient, rel=1e-6)
    assert diag["fits"][term]["misfit"] < 1e-6
    assert term in diag["explanation"]


def test_csym_dropped_is_caught_by_the_identity_not_by_the_sign(spec, ref, broken):
    """Without C_sym in eq 31, dJcl/dt = -kpi |dU|_T^2 - |pi|_Csym^2 - kpi dU' C_sym pi stays
    negative at the paper's small kpi: only the identity of eq 39 exposes the wrong law."""
    ctrl = CController(broken["csym_dropped"], spec.name, "robust")
    ev = pc.evaluate_batch(spec, ctrl, ref, pc.sample_batch(spec, 2000, seed=4))
    res = pc.batch_residuals(ev)
    assert pc.summarise("energy_rate_max", res["energy_rate_max"]).passed
    assert not pc.summarise("energy_rate_residual", res["energy_rate_residual"]).passed
    assert np.median(res["energy_rate_residual"]) > 1e-4


FAST = ["--skip", "symbolic", "--skip", "discrete", "--skip", "envelope"]


def test_cli_fails_with_exit_1_on_a_broken_controller(spec, broken, tmp_path):
    js = tmp_path / "v.json"
    code = main(
        [
            "verify",
            "planar_elbow",
            "--lib",
            str(broken["cskew_flipped"]),
            "--samples",
            "400",
            "--out",
            str(tmp_path),
            "--json",
            str(js),
            *FAST,
        ]
    )
    doc = json.loads(js.read_text())
    assert code == 1
    assert doc["passed"] is False
    assert "closed_loop_residual" in doc["failed"]
    assert "TT_minus_A" not in doc["failed"]
    assert "C_skew kpi dU/dx'" in doc["closed_loop_diagnosis"]["explanation"]


def test_cli_passes_and_writes_the_documented_json_and_report(lib, tmp_path):
    js, md = tmp_path / "v.json", tmp_path / "v.md"
    code = main(
        [
            "verify",
            "planar_elbow",
            "--lib",
            str(lib),
            "--samples",
            "2000",
            "--out",
            str(tmp_path),
            "--json",
            str(js),
            "--report",
            str(md),
            *FAST,
        ]
    )
    doc = json.loads(js.read_text())
    assert code == 0, doc["failed"]
    assert doc["schema_version"] == 1
    assert doc["schema"] == "phforce-verify/1" and doc["passed"] and doc["failed"] == []
    assert {
        "robot",
        "spec",
        "library",
        "samples",
        "seed",
        "sections",
        "versions",
        "checks",
        "casadi",
        "closed_loop_diagnosis",
        "throughput_states_per_s",
        "audit",
        "timing_s",
        "passed",
        "failed",
    } <= set(doc)
    assert set(doc["checks"]) == set(pc.VERIFY_TOLERANCES)
    c = doc["checks"]["closed_loop_residual"]
    assert {
        "description",
        "equations",
        "worst",
        "median",
        "tolerance",
        "samples",
        "passed",
        "worst_state",
    } <= set(c)
    assert c["samples"] == 2000 and len(c["worst_state"]["q"]) == 2
    names = {it["name"] for it in doc["audit"]["items"]}
    assert {"eq45_eq43_E_as_printed", "eq45_eq43_E_transposed", "eq28_37_literal_C_x_z"} <= names
    text = md.read_text()
    assert "Verdict: **PASSED**" in text and "## Paper audit" in text
    assert "`eq28_37_literal_C_x_z`" in text and "**fails**" in text


def test_cli_bad_input_exits_2(tmp_path):
    assert main(["verify", "planar_elbow", "--lib", str(tmp_path / "nope.so"), *FAST]) == 2
    assert main(["verify", "planar_elbow", "--samples", "0", "--out", str(tmp_path), *FAST]) == 2


def test_symbolic_results_enter_the_verdict(spec, lib, monkeypatch, tmp_path):
    """A SymPy identity that is not proven fails verify, named with its layer."""
    from rich.console import Console

    import phforce.derive.symbolic as sym
    from phforce.check.verify import VerifyOptions, run_verify

    def fake(**_kw):
        return [
            sym.ProofResult("cskew_skew", "s", True, "0", "generic: any J", 0.1),
            sym.ProofResult("TT_equals_A", "s", False, "x - y", "planar model, 2 samples", 0.1),
        ]

    monkeypatch.setattr(sym, "prove_planar_identities", fake)
    opts = VerifyOptions(
        samples=10,
        lib=lib,
        out_dir=tmp_path,
        skip=frozenset({"checks", "audit", "discrete", "envelope"}),
    )
    doc = run_verify(spec, opts, Console(file=open(tmp_path / "log", "w")))  # noqa: SIM115
    assert doc["failed"] == ["symbolic:TT_equals_A (planar model)"]
    assert [r["proven"] for r in doc["symbolic"]["results"]] == [True, False]


@pytest.mark.parametrize("robot", shipped_robots())
def test_batch_reference_is_generic_over_the_shipped_robots(robot):
    """The vectorised charts (polar, pose, cartesian) and the lean Pinocchio loop equal
    Reference.terms and Reference.gravity on every shipped robot."""
    spec = load_spec(robot)
    ref = Reference(spec)
    states = pc.sample_batch(spec, 40, seed=5)
    bt = rb.reference_batch(ref, states.q, states.qdot)
    for i in range(0, 40, 7):
        t = ref.terms(states.q[i], states.qdot[i])
        for name in ("x", "J", "dJ", "M", "dM", "T", "dT", "pi", "dpi_dq", "C_skew", "C_sym"):
            want = getattr(t, name)
            np.testing.assert_allclose(
                getattr(bt, name)[i],
                want,
                rtol=1e-10,
                atol=1e-10 * np.abs(want).max(),
                err_msg=f"{robot}: {name}",
            )
        if hasattr(ref, "gravity"):
            np.testing.assert_allclose(bt.g[i], ref.gravity(states.q[i]), atol=1e-10)


@pytest.mark.parametrize("robot", shipped_robots())
def test_array_kinematics_equal_the_per_sample_pinocchio_path(robot, monkeypatch):
    """The spatial algebra on arrays (revolute trees) equals the per-sample CRBA path it falls
    back to, and reference_batch's blocks concatenate to the unblocked result."""
    ref = Reference(load_spec(robot))
    q = pc.sample_batch(ref.spec, 30, seed=3).q
    qdot = pc.sample_batch(ref.spec, 30, seed=4).qdot
    fast = rb._pinocchio_batch(ref, q)
    whole = rb.reference_batch(ref, q, qdot)
    monkeypatch.setattr(rb, "REFERENCE_BLOCK", 7)
    blocked = rb.reference_batch(ref, q, qdot)
    monkeypatch.setattr(rb, "_tree_kinematics", lambda *_a: None)
    slow = rb._pinocchio_batch(ref, q)
    assert sorted(fast) == sorted(slow)
    for name, want in slow.items():
        tol = 1e-12 * max(1, np.abs(want).max())
        np.testing.assert_allclose(fast[name], want, rtol=0, atol=tol, err_msg=f"{robot}: {name}")
    for name in ("x", "dJ", "dM", "T", "dT", "C_skew", "g"):
        np.testing.assert_allclose(
            getattr(blocked, name),
            getattr(whole, name),
            rtol=0,
            atol=1e-12 * max(1, np.abs(getattr(whole, name)).max()),
        )


def test_parallel_residuals_equal_the_serial_ones(spec, ref, lib, evaluation):
    states = evaluation.states.take(slice(0, 1500))
    serial = pc.batch_residuals(pc.evaluate_batch(spec, CController(lib, spec.name), ref, states))
    par = pc.parallel_residuals(spec, lib, states, workers=2, casadi=True, chunks=3)
    assert set(par["residuals"]) == set(serial) | {"c_vs_casadi"}
    for name, values in serial.items():
        np.testing.assert_array_equal(par["residuals"][name], values, err_msg=name)
    np.testing.assert_array_equal(par["fdot"], evaluation.fdot[:1500])
    np.testing.assert_array_equal(par["cond_A"], evaluation.ref.cond_A[:1500])
    assert pc.diagnosis_from_sums(par["sums"])["residual_norm"] < 1e-9
