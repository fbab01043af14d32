"""Eq 40's torque decomposition from the generated C: the corrected terms sum to the torque."""

from __future__ import annotations

import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.check.proofcheck import sample_states


@pytest.fixture(scope="module")
def ctrl(lib, spec):
    return CController(lib, spec.name, "robust")


def test_corrected_terms_sum_to_the_robust_torque(ctrl, spec, ref):
    worst = 0.0
    for s in sample_states(spec, ref, 300, seed=7):
        terms, grav = ctrl.torque_terms(s.q, s.qdot, s.f, s.fdot, s.sigma)
        tau, _ = ctrl.law(s.q, s.qdot, s.f, s.fdot, s.sigma)
        worst = max(worst, np.linalg.norm(terms.sum(axis=1) + grav - tau) / np.linalg.norm(tau))
    assert worst <= 1e-12


def test_eq40_as_printed_does_not_sum(ctrl, spec, ref):
    """Dropping the J'[f; 0] feed-forward from tau_1 and flipping tau_3 (eq 40 as printed)."""
    worst = 0.0
    for s in sample_states(spec, ref, 100, seed=8):
        terms, grav = ctrl.torque_terms(s.q, s.qdot, s.f, s.fdot, s.sigma)
        tau, _ = ctrl.law(s.q, s.qdot, s.f, s.fdot, s.sigma)
        J = ref.task(s.q)[1]
        printed = terms.copy()
        printed[:, 0] -= J.T @ np.concatenate([s.f, np.zeros(spec.n - spec.m)])
        printed[:, 2] *= -1
        worst = max(worst, np.linalg.norm(printed.sum(axis=1) + grav - tau) / np.linalg.norm(tau))
    assert worst > 1e-2


def test_terms_follow_the_state(ctrl, spec, ref):
    """tau_5 is -J'[sigma; 0]; tau_4 vanishes with fdot and sdot; tau_2, tau_3 with dU."""
    s = sample_states(spec, ref, 1, seed=9)[0]
    J = ref.task(s.q)[1]
    terms, _ = ctrl.torque_terms(s.q, np.zeros(spec.n), s.f, np.zeros(spec.m), s.sigma)
    np.testing.assert_allclose(terms[:, 4], -J.T @ np.concatenate([s.sigma, [0.0]]), rtol=1e-12)
    np.testing.assert_allclose(terms[:, 3], 0.0, atol=1e-12)
    np.testing.assert_allclose(terms[:, 2], 0.0, atol=1e-12)  # C_skew is linear in pi = 0
