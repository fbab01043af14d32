"""derive/inertia.py: the composite-inertia M(q), g(q) against adam-robotics' CRBA and RNEA."""

from __future__ import annotations

import re

import casadi as cs
import numpy as np
import pytest
from adam.casadi import KinDynComputations

from phforce.core.spec import load_spec
from phforce.derive.inertia import world_dynamics

GRAVITY = (0.3, -0.2, -9.81)  # tilted, so that every axis carries a gravity torque


def _compare(urdf_text: str, joints: list[str], samples: int = 20) -> tuple[float, float]:
    """Largest relative differences (M, g) between world_dynamics and adam at random q."""
    kd = KinDynComputations(urdf_text, joints, gravity=np.array([*GRAVITY, 0.0, 0.0, 0.0]))
    n = len(joints)
    q = cs.SX.sym("q", n)
    dyn = world_dynamics(kd, q, GRAVITY)
    base = cs.SX.eye(4)
    f = cs.Function(
        "f",
        [q],
        [dyn.M, dyn.gravity, kd.mass_matrix(base, q)[6:, 6:], kd.gravity_term(base, q)[6:]],
    )
    rng = np.random.default_rng(0)
    worst_m = worst_g = 0.0
    for _ in range(samples):
        m, g, m_ref, g_ref = (np.array(v) for v in f(rng.uniform(-np.pi, np.pi, n)))
        worst_m = max(worst_m, np.abs(m - m_ref).max() / np.abs(m_ref).max())
        worst_g = max(worst_g, np.abs(g - g_ref).max() / max(np.abs(g_ref).max(), 1e-12))
    return worst_m, worst_g


@pytest.mark.parametrize("robot", ["ur5", "jaco2", "planar_elbow"])
def test_shipped_robots_match_adam(robot):
    spec = load_spec(robot)
    text = re.sub(r"<mujoco>.*?</mujoco>", "", spec.urdf.read_text(), flags=re.S)
    worst_m, worst_g = _compare(text, list(spec.joints))
    assert worst_m < 1e-13, worst_m
    assert worst_g < 1e-13, worst_g


def _link(name: str, mass: float, com: str, rpy: str = "0 0 0") -> str:
    return (
        f'<link name="{name}"><inertial><mass value="{mass}"/><origin xyz="{com}" rpy="{rpy}"/>'
        '<inertia ixx="0.03" ixy="0.004" ixz="-0.002" iyy="0.05" iyz="0.001" izz="0.02"/>'
        "</inertial></link>"
    )


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, axis: str) -> str:
    # adam (0.5) moves a prismatic joint along its axis in the parent's frame, URDF (and
    # Pinocchio) in the joint's: the two agree only for an unrotated origin (a rotated one is
    # refused at derive time by derive/model.py's crosscheck_with_pinocchio)
    rpy = "0 0 0" if kind == "prismatic" else "0.1 -0.2 0.3"
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
        '<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>'
    )


#: a tree: base -> a (revolute) -> {b (revolute) -> d (revolute, not actuated), c (prismatic)},
#: plus a massless frame on b and a fixed child with mass on c
TREE = (
    '<?xml version="1.0"?><robot name="tree">'
    + _link("base", 2.0, "0 0 0")
    + _link("a", 1.5, "0.1 0 0.2", "0.2 0 0")
    + _link("b", 0.8, "0 0.1 0.05")
    + _link("c", 0.6, "0.05 0 0")
    + _link("d", 0.4, "0 0 0.1")
    + _link("e", 0.3, "0.02 0.01 0")
    + '<link name="tip"/>'
    + _joint("ja", "revolute", "base", "a", "0 0 0.1", "0 0 1")
    + _joint("jb", "revolute", "a", "b", "0.3 0 0", "0 1 0")
    + _joint("jc", "prismatic", "a", "c", "0 0.2 0", "1 0 0")
    + _joint("jd", "revolute", "b", "d", "0 0 0.2", "1 0 0")
    + _joint("je", "fixed", "c", "e", "0.1 0 0", "1 0 0")
    + _joint("jt", "fixed", "b", "tip", "0.1 0 0", "1 0 0")
    + "</robot>"
)


def test_a_branched_tree_with_a_prismatic_joint_matches_pinocchio():
    # (adam's own CRBA fails on a tree with a prismatic joint.) jd is not actuated, held at 0
    # as adam holds it; jb and jc are on different branches
    import pinocchio as pin

    joints = ["ja", "jb", "jc"]
    kd = KinDynComputations(TREE, joints, gravity=np.zeros(6))
    q = cs.SX.sym("q", 3)
    dyn = world_dynamics(kd, q, GRAVITY)
    f = cs.Function("f", [q], [dyn.M, dyn.gravity])
    pmodel = pin.buildModelFromXML(TREE)
    pmodel.gravity.linear[:] = np.array(GRAVITY)
    pdata = pmodel.createData()
    idx = [pmodel.joints[pmodel.getJointId(j)].idx_q for j in joints]
    rng = np.random.default_rng(0)
    for _ in range(20):
        qv = rng.uniform(-2.0, 2.0, 3)
        qp = pin.neutral(pmodel)
        qp[idx] = qv
        m_ref = pin.crba(pmodel, pdata, qp)
        m_ref = (np.triu(m_ref) + np.triu(m_ref, 1).T)[np.ix_(idx, idx)]
        g_ref = pin.computeGeneralizedGravity(pmodel, pdata, qp)[idx]
        m, g = (np.array(v).squeeze() for v in f(qv))
        assert np.abs(m - m_ref).max() < 1e-13 * np.abs(m_ref).max()
        assert np.abs(g - g_ref).max() < 1e-13 * np.abs(g_ref).max()


def test_joints_on_different_branches_do_not_couple():
    kd = KinDynComputations(TREE, ["ja", "jb", "jc"], gravity=np.zeros(6))
    dyn = world_dynamics(kd, cs.SX.sym("q", 3), (0.0, 0.0, -9.81))
    assert dyn.M[1, 2].is_zero() and dyn.M[2, 1].is_zero()
    assert not dyn.M[0, 1].is_zero() and not dyn.M[0, 2].is_zero()


def _check_derivatives(kd: KinDynComputations, n: int) -> None:
    """directional and gradient against CasADi's forward and reverse mode of the same M."""
    q, u, gm = cs.SX.sym("q", n), cs.SX.sym("u", n), cs.SX.sym("GM", n, n)
    dyn = world_dynamics(kd, q, GRAVITY)
    f = cs.Function(
        "d",
        [q, u, gm],
        [
            dyn.directional(u),
            cs.jtimes(dyn.M, q, u),
            dyn.gradient(gm),
            cs.gradient(cs.sum1(cs.sum2(gm * dyn.M)), q),
        ],
    )
    rng = np.random.default_rng(1)
    for _ in range(10):
        d, d_ad, g, g_ad = (
            np.array(v)
            for v in f(rng.uniform(-2, 2, n), rng.standard_normal(n), rng.standard_normal((n, n)))
        )
        assert np.abs(d - d_ad).max() <= 1e-13 * max(1.0, np.abs(d_ad).max())
        assert np.abs(g - g_ad).max() <= 1e-13 * max(1.0, np.abs(g_ad).max())


@pytest.mark.parametrize("robot", ["ur5", "jaco2"])
def test_written_out_derivatives_match_ad(robot):
    spec = load_spec(robot)
    text = re.sub(r"<mujoco>.*?</mujoco>", "", spec.urdf.read_text(), flags=re.S)
    _check_derivatives(KinDynComputations(text, list(spec.joints)), spec.n)


def test_written_out_derivatives_match_ad_on_a_tree():
    # a non-symmetric GM as well: the gradient is of <GM, M> = <(GM + GM')/2, M>
    _check_derivatives(KinDynComputations(TREE, ["ja", "jb", "jc"], gravity=np.zeros(6)), 3)


def test_rounding_residues_of_constant_rotations_are_dropped(monkeypatch):
    """TRIG_ZERO (phforce/tasks/base.py, read by derive/model.py for adam's joint origins):
    cos(pi/2) = 6.1e-17 of panda's joint origins is exactly 0, so the kernels carry no products
    of it; the URDF's own values (ur5's pi/2 to 11 digits) stay."""
    import math

    from phforce.derive.general import derive_kernels
    from phforce.tasks import base

    assert base.exact_trig_value(math.cos(math.pi / 2)) == 0.0
    assert base.exact_trig_value(math.cos(1.57079632679)) == math.cos(1.57079632679)
    spec = load_spec("panda")
    exact = derive_kernels(spec).functions()["k0"].n_instructions()
    monkeypatch.setattr(base, "TRIG_ZERO", 0.0)
    rounded = derive_kernels(spec).functions()["k0"].n_instructions()
    assert exact < rounded
