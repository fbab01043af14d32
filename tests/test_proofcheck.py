"""Numerical proof checks on the compiled C: all pass on 1000 states, and they can fail."""

from __future__ import annotations

import numpy as np
import pytest

from phforce.binding import CController
from phforce.proofcheck import closed_loop_rates, run_checks, sample_states


@pytest.fixture(scope="module")
def checks(spec, ref, lib):
    return run_checks(spec, CController(lib, spec.name, "robust"), ref, samples=1000, seed=0)


@pytest.mark.parametrize(
    "name",
    ["c_vs_numpy", "cskew_skew", "TT_minus_A", "xdot_minus_T_pi", "KE_minus_half_pi_sq",
     "closed_loop_residual", "max_eig_symQ"],
)
def test_check_passes_on_1000_states(checks, name):
    c = checks[name]
    assert c.samples == 1000
    assert c.passed, f"{name}: worst {c.worst:.3g} > {c.tolerance:g}"


def test_tolerances_are_the_issue_s():
    from phforce.proofcheck import TOLERANCES

    assert TOLERANCES["c_vs_numpy"] <= 1e-8
    assert all(TOLERANCES[k] <= 1e-9 for k in TOLERANCES if k != "c_vs_numpy")
    assert TOLERANCES["max_eig_symQ"] <= 1e-12


def test_closed_loop_residual_detects_a_wrong_controller(spec, ref, lib):
    """A controller whose kpi differs from the one in Q breaks dchi/dt = Q dJcl/dchi'."""
    ctrl = CController(lib, spec.name, "robust")
    wrong = np.array(spec.params_vector())
    wrong[2] *= 1.5  # kpi
    ctrl.set_params(wrong)
    params = np.array(spec.params_vector())
    worst = 0.0
    for s in sample_states(spec, ref, 50, seed=1):
        dchi, qgrad = closed_loop_rates(spec, ref, ctrl, s, params)
        worst = max(worst, np.linalg.norm(dchi - qgrad) / np.linalg.norm(qgrad))
    assert worst > 1e-3


def test_literal_C_of_z_fails_the_closed_loop(spec, ref, lib):
    """Eqs 28/37 print C(x, z); with it in Q the closed-loop identity fails (method notes)."""
    from phforce.proofcheck import q_matrix

    ctrl = CController(lib, spec.name, "robust")
    params = np.array(spec.params_vector())
    kf, ks, kpi, ksigma = params[:4]
    worst = 0.0
    for s in sample_states(spec, ref, 50, seed=2):
        dchi, _ = closed_loop_rates(spec, ref, ctrl, s, params)
        t = ref.terms(s.q, s.qdot)
        du = ref.grad_u(t.x, s.f, params)
        z = t.pi + kpi * du
        # C_skew is linear in pi: C_skew(x, z) = C_skew evaluated with the momentum behind z
        p_z = t.J.T @ np.linalg.solve(t.T, z)
        qd_z = np.linalg.solve(t.M, p_z)
        tz = ref.terms(s.q, qd_z)
        Q = q_matrix(t.T, tz.C_skew + t.C_sym, kpi, ksigma, spec.m)
        grad = np.concatenate([du, z, (s.sigma - s.d) / ksigma])
        worst = max(worst, np.linalg.norm(dchi - Q @ grad) / np.linalg.norm(Q @ grad))
    assert worst > 1e-6
