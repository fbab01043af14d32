"""Exact SymPy proofs of the method's identities (derive/symbolic.py) and the planar model."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from phforce.core.spec import load_spec
from phforce.derive import symbolic as sym

REQUIRED = ("cskew_skew", "TT_equals_A", "KE_equals_half_pi_sq", "symQ_block_diag")
Q_TEST = [(0.0, 0.0), (0.3, 1.6), (-0.6, 0.9), (1.4, 2.3), (2.1, -1.2), (-2.9, 3.0)]


@pytest.fixture(scope="module")
def proofs() -> list[sym.ProofResult]:
    return sym.prove_planar_identities()


@pytest.fixture(scope="module")
def urdf_model():
    pin = pytest.importorskip("pinocchio")
    spec = load_spec("planar_elbow")
    model = pin.buildModelFromUrdf(str(spec.urdf))
    params = sym.planar_params_from_urdf(spec.urdf, ee_frame=spec.ee_frame, anchor=spec.task.anchor)
    return pin, spec, model, params


def test_every_identity_proven_in_both_layers(proofs):
    assert {r.name for r in proofs} == set(sym.IDENTITY_NAMES)
    assert set(REQUIRED) <= {r.name for r in proofs}
    for layer in ("generic", "planar model"):
        names = [r.name for r in proofs if r.scope.startswith(layer)]
        assert names == list(sym.IDENTITY_NAMES), layer
    for r in proofs:
        assert r.proven, (r.name, r.scope, r.residual)
        assert r.residual == "0"
        assert r.statement and r.seconds >= 0.0


def test_wrong_square_root_is_caught():
    wrong = sym.prove_planar_identities(
        sqrt_fn=lambda a: a,
        names=["TT_equals_A", "KE_equals_half_pi_sq", "cskew_eq43", "cskew_skew"],
    )
    by = {(r.name, r.scope.split(":")[0].split(",")[0]): r for r in wrong}
    for layer in ("generic", "planar model"):
        for name in ("TT_equals_A", "KE_equals_half_pi_sq", "cskew_eq43"):
            r = by[(name, layer)]
            assert not r.proven, (name, layer)
            assert r.residual != "0"
        # eq 7 is X - X' by construction: skew for any symmetric T, even a wrong one.
        assert by[("cskew_skew", layer)].proven
    a, b, c = sp.symbols("a b c")
    generic_tt = sp.sympify(by[("TT_equals_A", "generic")].residual, locals={"a": a, "b": b})
    assert sp.expand(generic_tt - (a**2 + b**2 - a)) == 0  # (A A - A)[0, 0]


def test_reduce_to_zero_is_exact():
    x, y = sp.symbols("x y", positive=True)
    ok, red, dens = sym.reduce_to_zero(1 / (sp.sqrt(x) + 1) - (sp.sqrt(x) - 1) / (x - 1))
    assert ok and red == 0
    assert set(dens) == {sp.sqrt(x) + 1, x - 1}  # valid wherever these do not vanish
    t = sym.spd_sqrt_2x2(sp.Matrix([[x, y], [y, x + 2]]))
    assert all(sym.reduce_to_zero(e)[0] for e in t * t - sp.Matrix([[x, y], [y, x + 2]]))
    ok, red, _ = sym.reduce_to_zero(sp.sqrt(x) - x)
    assert not ok and red != 0
    assert not sym.reduce_to_zero(sp.sqrt(2) * sp.Rational(10**20 + 1, 10**20) - sp.sqrt(2))[0]
    with pytest.raises(ValueError):
        sym.reduce_to_zero(sp.Float(0.5) * x)
    with pytest.raises(ValueError):
        sym.reduce_to_zero(sp.sin(x))


def test_mass_matrix_from_kinetic_energy_is_the_textbook_one():
    s = sym.planar_model_symbols()
    q2 = s.q[1]
    h = s.m2 * s.l1 * s.c2 * sp.cos(q2)
    m22 = s.I2 + s.m2 * s.c2**2
    m11 = s.I1 + s.m1 * s.c1**2 + m22 + s.m2 * s.l1**2 + 2 * h
    textbook = sp.Matrix([[m11, m22 + h], [m22 + h, m22]])
    assert sp.simplify(sym.planar_mass_matrix_expr() - textbook) == sp.zeros(2, 2)


def test_params_from_urdf(urdf_model):
    _, _, model, params = urdf_model
    assert params["l1"] == pytest.approx(0.29, abs=1e-15)
    assert params["l2"] == pytest.approx(0.31, abs=1e-15)
    assert params["m1"] == pytest.approx(5.0, abs=1e-15)
    # the 1 g tool link is merged into link 2 by Pinocchio
    assert params["m2"] == pytest.approx(3.001, abs=1e-12)
    assert params["c1"] == pytest.approx(0.145, abs=1e-15)
    assert (params["ax"], params["ay"]) == (0.2, 0.0)


def test_mass_matrix_matches_pinocchio(urdf_model):
    pin, _, model, params = urdf_model
    data = model.createData()
    mass = sym.planar_mass_matrix(params)
    for q in Q_TEST:
        qa = np.array(q, dtype=float)
        m_pin = np.array(pin.crba(model, data, qa))
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        np.testing.assert_allclose(mass(qa), m_pin, rtol=0.0, atol=1e-12)


def test_tool_position_and_task_coordinates_match_pinocchio(urdf_model):
    pin, spec, model, params = urdf_model
    data = model.createData()
    fid = model.getFrameId(spec.ee_frame)
    tool = sym.planar_tool_position(params)
    task = sym.planar_task_coordinates(params)
    jac = sym.planar_jacobian(params)
    anchor = np.array(spec.task.anchor[:2])
    for q in Q_TEST:
        qa = np.array(q, dtype=float)
        pin.framesForwardKinematics(model, data, qa)
        e_pin = np.array(data.oMf[fid].translation[:2])
        np.testing.assert_allclose(tool(qa), e_pin, rtol=0.0, atol=1e-12)
        d = e_pin - anchor
        np.testing.assert_allclose(
            task(qa), [np.hypot(*d), math.atan2(d[1], d[0])], rtol=0.0, atol=1e-12
        )
        # J = dx/dq against central differences of the Pinocchio-based polar coordinates
        h = 1e-6
        fd = np.zeros((2, 2))
        for k in range(2):
            cols = []
            for sgn in (1.0, -1.0):
                qq = qa.copy()
                qq[k] += sgn * h
                pin.framesForwardKinematics(model, data, qq)
                dd = np.array(data.oMf[fid].translation[:2]) - anchor
                cols.append(np.array([np.hypot(*dd), math.atan2(dd[1], dd[0])]))
            fd[:, k] = (cols[0] - cols[1]) / (2 * h)
        np.testing.assert_allclose(jac(qa), fd, rtol=0.0, atol=1e-7)


def test_appendix_b_shortcut_is_not_exact():
    res = {r.name: r for r in sym.check_appendix_b_shortcut()}
    assert res["eq44_E_transposed"].proven
    assert not res["eq44_E_as_printed"].proven
    assert not res["eq45_eq43_E_as_printed"].proven
    assert not res["eq45_eq43_E_transposed"].proven
