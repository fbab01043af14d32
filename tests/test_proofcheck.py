"""Numerical proof checks on the compiled C: all pass on 1000 states, and they can fail."""

from __future__ import annotations

import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.check.proofcheck import closed_loop_rates, run_checks, sample_states
from phforce.reference.batch import reference_batch


@pytest.fixture(scope="module")
def checks(spec, ref, lib):
    return run_checks(spec, CController(lib, spec.name, "robust"), ref, samples=1000, seed=0)


@pytest.mark.parametrize(
    "name",
    [
        "c_vs_numpy",
        "cskew_skew",
        "TT_minus_A",
        "xdot_minus_T_pi",
        "KE_minus_half_pi_sq",
        "closed_loop_residual",
        "max_eig_symQ",
    ],
)
def test_check_passes_on_1000_states(checks, name):
    c = checks[name]
    assert c.samples == 1000
    assert c.passed, f"{name}: worst {c.worst:.3g} > {c.tolerance:g}"


def test_tolerances_are_the_issue_s():
    from phforce.check.proofcheck import TOLERANCES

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
    from phforce.check.proofcheck import q_matrix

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


def test_residual_checks_report_a_state_scaled_margin(checks):
    """run_checks judges the residual checks state by state against max(floor, c cond(A) eps)
    and reports the worst ratio and where it occurs."""
    from phforce.check.proofcheck import SCALED_TOLERANCES

    for name, c in checks.items():
        if name in SCALED_TOLERANCES:
            assert c.rule == SCALED_TOLERANCES[name].rule() and c.rule.startswith("max(")
            assert c.margin_cond is not None and c.margin_cond >= 1.0
            assert 0 <= c.margin_index < c.samples
            assert c.margin <= 1.0 and c.margin == pytest.approx(
                max(c.worst / c.tolerance, 0.0), rel=1e-12
            )  # planar_elbow is well conditioned: its tolerance is the floor everywhere


def test_scaled_tolerance_accepts_round_off_at_a_badly_conditioned_state():
    """A residual of 1e3 cond(A) eps at a state with cond(A) = 1e6 (2.2e-7) is round-off for a
    law that solves with sqrtm(A): the fixed tolerance rejects it, the scaled one accepts it,
    and the margin names that state."""
    from phforce.check.proofcheck import EPS, SCALED_TOLERANCES, summarise

    cond = np.array([20.0, 1e6, 50.0])
    values = np.array([1e-13, 1e3 * EPS * 1e6, 3e-13])
    fixed = summarise("c_vs_numpy", values)  # no cond: the floor, the old fixed 1e-8
    assert not fixed.passed and fixed.worst > fixed.tolerance == 1e-8
    scaled = summarise("c_vs_numpy", values, cond=cond)
    assert scaled.passed and scaled.margin_index == 1 and scaled.margin_cond == 1e6
    assert scaled.margin_tolerance == pytest.approx(SCALED_TOLERANCES["c_vs_numpy"].c * EPS * 1e6)
    assert scaled.margin == pytest.approx(1e3 / SCALED_TOLERANCES["c_vs_numpy"].c)
    # a NaN residual fails whatever the conditioning
    assert not summarise("c_vs_numpy", np.array([1e-13, np.nan, 0.0]), cond=cond).passed


def test_scaled_tolerance_rejects_a_perturbed_torque_at_a_well_conditioned_state(spec, ref, lib):
    """The compiled torque off by 1e-6 (relative) at one state of planar_elbow, where cond(A)
    is small, fails c_vs_numpy with the per-state tolerance; unperturbed it passes."""
    from phforce.check import proofcheck as pc

    ev = pc.evaluate_batch(
        spec, CController(lib, spec.name, "robust"), ref, pc.sample_batch(spec, 200, seed=5)
    )
    cond = ev.ref.cond_A
    assert cond.max() < 1e3
    assert pc.summarise("c_vs_numpy", pc.batch_residuals(ev)["c_vs_numpy"], cond=cond).passed
    i = int(np.argmin(cond))
    ev.tau_c[i] *= 1.0 + 1e-6
    res = pc.summarise("c_vs_numpy", pc.batch_residuals(ev)["c_vs_numpy"], cond=cond)
    assert not res.passed and res.margin_index == i and res.margin > 10


@pytest.mark.parametrize("robot", ["planar_elbow", "ur5", "jaco2"])
def test_scaled_tolerances_do_not_loosen_the_shipped_robots(robot):
    """Over the sampled workspace of every shipped robot the per-state tolerance is the floor
    (the former fixed tolerance): the scaling only acts beyond their conditioning. cond_A is
    the 2-norm condition number of the reference's A."""
    from phforce.check import proofcheck as pc
    from phforce.core.spec import load_spec
    from phforce.reference.model import Reference

    spec = load_spec(robot)
    states = pc.sample_batch(spec, 2000, seed=0)
    bt = reference_batch(Reference(spec), states.q, states.qdot)
    np.testing.assert_allclose(bt.cond_A[:20], np.linalg.cond(bt.A[:20]), rtol=1e-8)
    for name, rule in pc.SCALED_TOLERANCES.items():
        assert np.all(rule.at(bt.cond_A) == rule.floor), (name, bt.cond_A.max())
        assert rule.floor == pc.VERIFY_TOLERANCES[name]
