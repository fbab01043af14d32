"""Paper audit: eq 45 (both readings of E) and the literal C(x, z) of eqs 28/37 fail with
measured residuals; the corrected forms hold; the audit's formulas agree with compiled variants."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import variant_libraries

from phforce.binding.controller import CController
from phforce.check import audit
from phforce.check import proofcheck as pc


@pytest.fixture(scope="module")
def states(spec):
    return pc.sample_batch(spec, 2000, seed=11)


@pytest.fixture(scope="module")
def evaluation(spec, ref, lib, states):
    return pc.evaluate_batch(spec, CController(lib, spec.name, "robust"), ref, states)


@pytest.fixture(scope="module")
def items(evaluation):
    return {it.name: it for it in audit.audit_batch(evaluation)}


def test_every_item_comes_out_as_the_method_notes_say(items):
    wrong = [name for name, it in items.items() if not it.as_expected]
    assert wrong == []


@pytest.mark.parametrize("reading", ["as_printed", "transposed"])
def test_eq45_fails_under_either_reading_of_E(items, reading):
    for kind in ("vs_eq7", "eq43", "closed_loop"):
        it = items[f"eq45_{kind}_E_{reading}"]
        assert not it.holds
        assert it.median > 1e-4, (it.name, it.median)  # not round-off: order of the term itself
    assert items[f"eq45_eq43_E_{reading}"].median > 0.1


def test_eq44_holds_only_with_the_transpose(items):
    assert items["eq44_E_transposed"].holds and items["eq44_E_transposed"].worst < 1e-11
    assert items["eq44_E_as_printed"].median > 0.1


def test_literal_C_of_z_fails_and_C_of_pi_holds(items):
    assert items["eq28_37_literal_C_x_z"].median > 1e-2
    assert items["eq31_with_C_x_z"].median > 1e-4
    assert items["eq28_37_corrected_C_x_pi"].worst < 1e-12


def test_eq40_needs_both_corrections(items):
    assert items["eq40_as_printed"].median > 1e-3
    assert items["eq40_corrected"].worst < 1e-12


def test_e_matrices_satisfy_eq44_by_hand(spec, ref, evaluation):
    """E^T p = dKE/dq' at one state, with dKE/dq from finite differences at fixed p."""
    i = 7
    q, qd = evaluation.states.q[i], evaluation.states.qdot[i]
    p = ref.mass(q)[0] @ qd
    h = 1e-6
    dke = []
    for j in range(2):
        e = np.eye(2)[j] * h
        ke = [0.5 * p @ np.linalg.solve(ref.mass(q + s * e)[0], p) for s in (1, -1)]
        dke.append((ke[0] - ke[1]) / (2 * h))
    E = audit.e_matrices(evaluation)["transposed"][i]
    np.testing.assert_allclose(E @ p, dke, rtol=1e-7, atol=1e-9 * np.abs(dke).max())
    assert np.abs(dke).max() > 1e-3  # a real test: KE depends on q here


@pytest.fixture(scope="module")
def variant_libs(spec, tmp_path_factory):
    return variant_libraries(spec, ("eq45", "c_at_z"), tmp_path_factory)


def test_compiled_eq45_controller_has_the_audited_residual(
    spec, ref, states, evaluation, items, variant_libs
):
    """derive(variant='eq45') compiled and run through the checks gives, state by state, the
    closed-loop residual the audit computes in NumPy."""
    ctrl = CController(variant_libs["eq45"], spec.name, "robust")
    ev45 = pc.evaluate_batch(spec, ctrl, ref, states)
    measured = pc.batch_residuals(ev45)["closed_loop_residual"]
    assert np.median(measured) == pytest.approx(
        items["eq45_closed_loop_E_transposed"].median, rel=1e-6
    )
    c45 = audit.c_skew_eq45(evaluation, audit.e_matrices(evaluation)["transposed"])
    kpi = evaluation.params[2]
    dz = -np.einsum("nij,nj->ni", c45 - evaluation.ref.C_skew, kpi * evaluation.du)
    np.testing.assert_allclose(
        ev45.dchi[:, 2:4] - evaluation.dchi[:, 2:4], dz, rtol=1e-7, atol=1e-9 * np.abs(dz).max()
    )


def test_compiled_c_at_z_controller_matches_the_audit(spec, ref, states, evaluation, variant_libs):
    ctrl = CController(variant_libs["c_at_z"], spec.name, "robust")
    evz = pc.evaluate_batch(spec, ctrl, ref, states)
    cz = audit.c_skew_at(evaluation, evaluation.z)
    kpi = evaluation.params[2]
    dz = -np.einsum("nij,nj->ni", cz - evaluation.ref.C_skew, kpi * evaluation.du)
    np.testing.assert_allclose(
        evz.dchi[:, 2:4] - evaluation.dchi[:, 2:4], dz, rtol=1e-7, atol=1e-9 * np.abs(dz).max()
    )
    assert not pc.summarise(
        "closed_loop_residual", pc.batch_residuals(evz)["closed_loop_residual"]
    ).passed


def test_symbolic_appendix_b_reports_unavailability(monkeypatch):
    import phforce.derive.symbolic as sym

    def missing(seed=2014):
        raise NotImplementedError

    monkeypatch.setattr(sym, "check_appendix_b_shortcut", missing)
    assert "not implemented" in audit.symbolic_appendix_b()
