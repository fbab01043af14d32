"""derive/closed_loop.py: Q and Jcl in CasADi agree with the checks; Jcl decays as eq 39 says."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.check.proofcheck import q_matrix, sample_states
from phforce.derive.closed_loop import closed_loop_functions
from phforce.derive.law import derive


@pytest.fixture(scope="module")
def derivation(spec):
    return derive(spec)


def test_casadi_q_matches_q_from_compiled_terms(spec, ref, lib, derivation):
    fns = closed_loop_functions(derivation)
    ctrl = CController(lib, spec.name, "robust")
    params = np.array(spec.params_vector())
    for s in sample_states(spec, ref, 100, seed=5):
        c = ctrl.terms(s.q, s.qdot)
        q_num = q_matrix(c["T"], c["C_skew"] + c["C_sym"], params[2], params[3], spec.m)
        q_sx = np.array(fns["Q"](s.q, s.qdot, params))
        np.testing.assert_allclose(q_sx, q_num, atol=1e-12 * np.abs(q_num).max())
        sym = 0.5 * (q_sx + q_sx.T)
        assert np.linalg.eigvalsh(sym).max() <= 1e-12


def test_energy_rate_along_the_true_closed_loop_is_eq39(spec, ref, lib, derivation):
    """dJcl/dt (CasADi AD of Jcl, reference plant, compiled law) = -kpi|dU|_T^2 - |z|_Csym^2."""
    fns = closed_loop_functions(derivation)
    d = derivation
    dist = cs.SX.sym("d", spec.m)
    jcl = fns["energy"](d.q, d.qdot, d.sigma, dist, d.params)
    grads = cs.Function(
        "g",
        [d.q, d.qdot, d.sigma, dist, d.params],
        [cs.gradient(jcl, v) for v in (d.q, d.qdot, d.sigma)],
    )
    ctrl = CController(lib, spec.name, "robust")
    params = np.array(spec.params_vector())
    kpi = params[2]
    worst = 0.0
    for s in sample_states(spec, ref, 100, seed=6):
        t = ref.terms(s.q, s.qdot)
        tau, sdot = ctrl.law(s.q, s.qdot, s.f, s.fdot, s.sigma)
        ext = np.concatenate([-s.f + s.d, np.zeros(spec.n - spec.m)])
        qddot = ref.joint_accel(s.q, s.qdot, tau + t.J.T @ ext)
        gq, gv, gs = (np.array(v).ravel() for v in grads(s.q, s.qdot, s.sigma, s.d, params))
        rate = gq @ s.qdot + gv @ qddot + gs @ sdot
        du = ref.grad_u(t.x, s.f, params)
        z = t.pi + kpi * du
        expected = -kpi * du @ t.T @ du - z @ t.C_sym @ z
        assert expected <= 0
        worst = max(worst, abs(rate - expected) / abs(expected))
    assert worst <= 1e-9
