"""The NumPy/Pinocchio reference: exact derivatives, the square root, and its independence."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

from phforce.reference.model import dsqrtm_spd, sqrtm_spd


def test_derivatives_match_finite_differences(spec, ref):
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(10):
        q = rng.uniform(spec.q_min, spec.q_max)
        _, _, dJ = ref.task(q)
        _, dM = ref.mass(q)
        qd = rng.normal(size=2)
        t = ref.terms(q, qd)
        for j in range(spec.n):
            e = np.eye(spec.n)[j] * h
            fd_J = (ref.task(q + e)[1] - ref.task(q - e)[1]) / (2 * h)
            fd_M = (ref.mass(q + e)[0] - ref.mass(q - e)[0]) / (2 * h)
            fd_T = (ref.terms(q + e, qd).T - ref.terms(q - e, qd).T) / (2 * h)
            np.testing.assert_allclose(dJ[:, :, j], fd_J, atol=1e-7 * np.abs(dJ).max())
            np.testing.assert_allclose(dM[:, :, j], fd_M, atol=1e-7 * np.abs(dM).max())
            np.testing.assert_allclose(t.dT[:, :, j], fd_T, atol=1e-7 * np.abs(t.dT).max())


def test_sqrtm_and_sylvester_derivative():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 4))
    a = a @ a.T + 0.5 * np.eye(4)
    t, lam, vec = sqrtm_spd(a)
    np.testing.assert_allclose(t @ t, a, atol=1e-12)
    da = rng.normal(size=(4, 4))
    da = da + da.T
    x = dsqrtm_spd(lam, vec, da)
    np.testing.assert_allclose(t @ x + x @ t, da, atol=1e-12)


def test_eq43_holds_with_eq7(spec, ref):
    """-C_skew pi = (dpi/dq) qdot - T J^-T dKE/dq' (eq 43) at fixed p, with C_skew from eq 7."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(spec.q_min, spec.q_max)
        qd = rng.normal(size=2)
        t = ref.terms(q, qd)
        minv = np.linalg.inv(t.M)
        # dKE/dq_j at fixed p = -1/2 p' M^-1 dM_j M^-1 p
        dke = np.array([-0.5 * t.p @ minv @ t.dM[:, :, j] @ minv @ t.p for j in range(2)])
        rhs = t.dpi_dq @ qd - t.T @ np.linalg.solve(t.J.T, dke)
        np.testing.assert_allclose(-t.C_skew @ t.pi, rhs, atol=1e-12 * np.abs(rhs).max() + 1e-15)


def test_reference_shares_no_code_with_the_casadi_path():
    src = Path(__file__).resolve().parents[1] / "phforce" / "reference" / "model.py"
    imported = set()
    for node in ast.walk(ast.parse(src.read_text())):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
    assert not any(
        m.startswith(("casadi", "phforce.derive", "phforce.codegen", "adam")) for m in imported
    ), imported


def test_inverse_task_reaches_target(spec, ref):
    x = np.array([0.3, 1.1])
    q = ref.inverse_task(x, np.array(spec.q_seed))
    np.testing.assert_allclose(ref.task(q)[0], x, atol=1e-12)
