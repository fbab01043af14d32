"""The robot's Hamiltonian model as CasADi SX: M(q) from the URDF (through adam-robotics) and the
tool position, plus a cross-check of both against Pinocchio.

H(q, p) = 1/2 p' M(q)^-1 p + V(dr) (eq 3). Only the kinetic part is the robot's; V is the unknown
environment, seen by the controller only through the measured force f = dV/dr' (eqs 12-13).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import casadi as cs
import numpy as np

from phforce.errors import ModelMismatchError, SpecError
from phforce.spec import RobotSpec


@dataclass
class RigidBodyModel:
    """Symbolic rigid-body quantities of the spec's joints.

    ``q`` is the SX joint vector; ``M`` the n x n joint-space mass matrix (CRBA); ``tool`` the
    3-vector position of the end-effector frame origin in the base frame.
    """

    q: cs.SX
    M: cs.SX
    tool: cs.SX


def build_rigid_body_model(spec: RobotSpec) -> RigidBodyModel:
    """Build M(q) and the tool position for ``spec`` with adam-robotics (CasADi backend)."""
    from adam.casadi import KinDynComputations

    # urdfdom (under adam) warns about the MuJoCo extension block; it is not part of the model
    urdf_text = re.sub(r"<mujoco>.*?</mujoco>", "", spec.urdf.read_text(), flags=re.S)
    try:
        kd = KinDynComputations(urdf_text, list(spec.joints))
    except Exception as exc:  # adam raises a variety of parse errors
        raise SpecError(
            "urdf", f"adam-robotics cannot load the URDF: {exc}", str(spec.path)
        ) from None
    n = spec.n
    q = cs.SX.sym("q", n)
    base = cs.SX.eye(4)
    m_full = kd.mass_matrix(base, q)
    M = m_full[6:, 6:]
    try:
        t_ee = kd.forward_kinematics(spec.ee_frame, base, q)
        t_base = kd.forward_kinematics(spec.base_frame, base, q)
    except Exception as exc:
        raise SpecError(
            "ee_frame", f"adam-robotics cannot find the frame: {exc}", str(spec.path)
        ) from None
    # tool position in the base frame: R_b' (p_ee - p_b)
    tool = t_base[:3, :3].T @ (t_ee[:3, 3] - t_base[:3, 3])
    return RigidBodyModel(q=q, M=M, tool=tool)


def crosscheck_with_pinocchio(
    spec: RobotSpec, model: RigidBodyModel, samples: int = 50, seed: int = 0, rtol: float = 1e-10
) -> dict[str, float]:
    """Compare M(q) and the tool position with Pinocchio at q sampled in the workspace.

    Returns the largest relative errors; raises ModelMismatchError above ``rtol``.
    """
    import pinocchio as pin

    pmodel = pin.buildModelFromUrdf(str(spec.urdf))
    pdata = pmodel.createData()
    ee = pmodel.getFrameId(spec.ee_frame)
    base = pmodel.getFrameId(spec.base_frame)
    f = cs.Function("rb", [model.q], [model.M, model.tool])
    rng = np.random.default_rng(seed)
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    worst = {"mass_matrix": 0.0, "tool_position": 0.0}
    idx = [pmodel.joints[pmodel.getJointId(j)].idx_q for j in spec.joints]
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        qp = pin.neutral(pmodel)
        qp[idx] = q
        m_ref = pin.crba(pmodel, pdata, qp)
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        m_ref = m_ref[np.ix_(idx, idx)]
        pin.framesForwardKinematics(pmodel, pdata, qp)
        ob, oe = pdata.oMf[base], pdata.oMf[ee]
        tool_ref = ob.rotation.T @ (oe.translation - ob.translation)
        m_cs, tool_cs = (np.array(v).squeeze() for v in f(q))
        worst["mass_matrix"] = max(
            worst["mass_matrix"], np.linalg.norm(m_cs - m_ref) / np.linalg.norm(m_ref)
        )
        worst["tool_position"] = max(
            worst["tool_position"],
            np.linalg.norm(tool_cs - tool_ref) / max(np.linalg.norm(tool_ref), 1e-3),
        )
    for name, err in worst.items():
        if err > rtol:
            raise ModelMismatchError(
                f"{name}: adam-robotics and Pinocchio disagree by {err:.3g} (relative) on "
                f"{spec.urdf.name}; tolerance {rtol:g}"
            )
    return worst
