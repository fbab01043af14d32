"""The robot's Hamiltonian model as CasADi SX: M(q) from the URDF (through adam-robotics) and the
tool position, plus a cross-check of both against Pinocchio.

H(q, p) = 1/2 p' M(q)^-1 p + V(dr) (eq 3). Only the kinetic part is the robot's; V is the unknown
environment, seen by the controller only through the measured force f = dV/dr' (eqs 12-13).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as cs
import numpy as np

from phforce.core.errors import ModelMismatchError, SpecError
from phforce.core.spec import RobotSpec
from phforce.derive.inertia import WorldDynamics, joint_axis, world_dynamics
from phforce.tasks.base import exact_trig_value

#: The options of every CasADi function derive/ builds for emission: identical subexpressions
#: (sin q_1 reached from two branches, say) computed once.
FUNCTION_OPTIONS = {"cse": True}


@dataclass
class RigidBodyModel:
    """Symbolic rigid-body quantities of the spec's joints.

    ``q`` is the SX joint vector; ``M`` the n x n joint-space mass matrix (CRBA); ``tool`` the
    3-vector position of the end-effector frame origin in the task frame (``task.frame``, by
    default the base frame); ``rotation`` the 3 x 3 orientation of the end-effector frame in the
    task frame; ``gravity`` the n-vector gravity torque g(q) for the spec's gravity vector (so
    that u = u_law + g(q) compensates it); ``trig`` the same quantities, and the geometric
    Jacobian, as SX of (q, cos q, sin q) (TrigForm, for the kernels path); ``frame_rotation``
    the constant 3 x 3 orientation of the task frame in the world frame (the frame the spec's
    gravity vector is given in).
    """

    q: cs.SX
    M: cs.SX
    tool: cs.SX
    rotation: cs.SX | None = None
    gravity: cs.SX | None = None
    trig: TrigForm | None = None
    frame_rotation: cs.SX | None = None


@dataclass
class TrigForm:
    """The model's quantities as SX of (q, c, s), where c and s stand for cos(q) and sin(q).

    adam-robotics computes every joint transform from cos(q_i) and sin(q_i); building the model
    with symbols in their place lets the emitted kernels take the joints' sines and cosines as
    inputs, computed once per law call by the runtime, instead of each kernel calling sincos
    for every joint. :class:`RigidBodyModel`'s own fields are these expressions with
    c = cos(q), s = sin(q) substituted. Derivatives along q are total:
    d/dq = d/dq|_(c,s) - diag(s) d/dc + diag(c) d/ds (derive/general.py).
    """

    q: cs.SX
    c: cs.SX
    s: cs.SX
    M: cs.SX
    tool: cs.SX
    rotation: cs.SX
    gravity: cs.SX
    #: 6 x n geometric Jacobian [v; omega] of the end-effector frame (origin velocity and
    #: angular velocity, both in the task frame), from the kinematic chain's joint axes and origins
    velocity_jacobian: cs.SX
    #: the composite-inertia form M and gravity come from (kernels path; None for the closed
    #: form), with M's derivatives along q written out (derive/inertia.py)
    dynamics: WorldDynamics | None = None
    #: origin (3) and linear velocity Jacobian (3 x n) in the task frame of each link a
    #: self-motion coordinate reads (the swivel angle's shoulder, elbow and wrist)
    points: dict[str, tuple[cs.SX, cs.SX]] = field(default_factory=dict)

    @cached_property
    def _trig_of_q(self) -> tuple[cs.SX, cs.SX]:
        # built once, so that every substituted expression shares the same cos(q), sin(q) nodes
        return cs.vertcat(self.c, self.s), cs.vertcat(cs.cos(self.q), cs.sin(self.q))

    def to_q(self, expr: cs.SX) -> cs.SX:
        """``expr`` (SX of q, c, s) as SX of q alone: c = cos(q), s = sin(q) substituted."""
        return cs.substitute(expr, *self._trig_of_q)


def build_rigid_body_model(spec: RobotSpec) -> RigidBodyModel:
    """Build M(q), g(q) and the tool pose for ``spec`` from adam-robotics' model (CasADi backend).

    For the kernels path M and g come from world-frame composite inertias over adam's joint tree
    (derive/inertia.py): equal to adam's CRBA and gravity term, cheaper to differentiate. The
    closed-form path (n = 2) keeps adam's, from which its SX simplifies better (planar_elbow's
    law: 708 SX instructions, 835 from the composite form).
    """
    from adam.casadi import KinDynComputations

    # urdfdom (under adam) warns about the MuJoCo extension block; it is not part of the model
    urdf_text = re.sub(r"<mujoco>.*?</mujoco>", "", spec.urdf.read_text(), flags=re.S)
    try:
        kd = KinDynComputations(
            urdf_text, list(spec.joints), gravity=np.array([*spec.gravity, 0.0, 0.0, 0.0])
        )
    except Exception as exc:  # adam raises a variety of parse errors
        raise SpecError(
            "urdf", f"adam-robotics cannot load the URDF: {exc}", str(spec.path)
        ) from None
    n = spec.n
    q = cs.SX.sym("q", n)
    c, s = cs.SX.sym("cos_q", n), cs.SX.sym("sin_q", n)
    _trig_symbols(kd, q, c, s)
    base = cs.SX.eye(4)
    dyn: WorldDynamics | None = None
    if spec.law == "kernels":  # differentiated in the kernels: the composite-inertia form
        dyn = world_dynamics(kd, q, spec.gravity)
        M, g_full = dyn.M, dyn.gravity
    else:  # the closed form (n = 2) simplifies better from adam's own CRBA (law: 708 vs 835)
        M, g_full = kd.mass_matrix(base, q)[6:, 6:], kd.gravity_term(base, q)[6:]
    frame = spec.task.frame or spec.base_frame
    try:
        t_ee = kd.forward_kinematics(spec.ee_frame, base, q)
        t_base = kd.forward_kinematics(frame, base, q)
    except Exception as exc:
        field = "ee_frame" if frame == spec.base_frame else "task.frame"
        raise SpecError(
            field, f"adam-robotics cannot find the frame: {exc}", str(spec.path)
        ) from None
    if cs.depends_on(cs.vec(t_base), q):
        field = "base_frame" if frame == spec.base_frame else "task.frame"
        raise SpecError(field, f"frame '{frame}' moves with the joints", str(spec.path))
    # tool position and orientation in the task frame: R_b' (p_ee - p_b), R_b' R_ee
    tool = t_base[:3, :3].T @ (t_ee[:3, 3] - t_base[:3, 3])
    rotation = t_base[:3, :3].T @ t_ee[:3, :3]
    gravity = g_full if spec.gravity_compensation else cs.SX.zeros(n)
    jac = _velocity_jacobian(kd, spec.ee_frame, q, t_base[:3, :3].T)
    points = {}
    for link in sorted({f for sm in spec.task.self_motion for f in sm.frames if f}):
        t_link = kd.forward_kinematics(link, base, q)
        points[link] = (
            t_base[:3, :3].T @ (t_link[:3, 3] - t_base[:3, 3]),
            _velocity_jacobian(kd, link, q, t_base[:3, :3].T)[:3, :],
        )
    trig = TrigForm(
        q=q, c=c, s=s, M=M, tool=tool, rotation=rotation, gravity=gravity, velocity_jacobian=jac,
        dynamics=dyn, points=points,
    )  # fmt: skip
    return RigidBodyModel(
        q=q,
        M=trig.to_q(M),
        tool=trig.to_q(tool),
        rotation=trig.to_q(rotation),
        gravity=trig.to_q(gravity),
        trig=trig,
        frame_rotation=t_base[:3, :3],
    )


def _trig_symbols(kd: Any, q: cs.SX, c: cs.SX, s: cs.SX) -> None:
    """Make adam's CasADi math return c[i], s[i] for cos(q[i]), sin(q[i]) (this instance only).

    A constant argument (a joint origin's roll, pitch or yaw) gets its sine or cosine with the
    rounding residue of pi/2 removed (phforce/tasks/base.py, ``exact_trig_value``, as for the
    pose task's reference orientation); any other argument (an
    expression) goes to CasADi's cos and sin as before.
    """
    from adam.casadi.casadi_like import CasadiLike

    math = kd.rbdalgos.math
    n = q.shape[0]

    def pick(table: cs.SX, fallback: Callable[[object], Any]) -> Callable[[object], object]:
        def trig(x: object) -> object:
            a = x.array if isinstance(x, CasadiLike) else x
            if isinstance(a, cs.SX) and a.is_scalar() and a.is_symbolic():
                for i in range(n):
                    if cs.is_equal(a, q[i]):
                        return CasadiLike(table[i])
            value = fallback(x)
            if isinstance(a, float | int | cs.DM) or (isinstance(a, cs.SX) and a.is_constant()):
                v = value.array if isinstance(value, CasadiLike) else value  # a constant
                return CasadiLike(cs.SX(exact_trig_value(float(cs.DM(v)))))
            return value

        return trig

    math.cos = pick(c, math.cos)
    math.sin = pick(s, math.sin)


def _velocity_jacobian(kd: Any, ee_frame: str, q: cs.SX, r_task: cs.SX) -> cs.SX:
    """[v; omega] = Jg(q) qdot of ``ee_frame``, in the task frame (``r_task``: base to task).

    Walks adam's joint chain from the root to the frame: joint j's axis z_j and origin o_j in
    the base frame; column j is [z_j x (p - o_j); z_j] for a revolute joint and [z_j; 0] for a
    prismatic one, p the frame's origin. The chart-free geometric form: far cheaper as SX, and
    cheaper to differentiate, than differentiating the task coordinates (derive/general.py
    checks the two agree).
    """
    algos = kd.rbdalgos
    n = q.shape[0]
    _, qa = algos._convert_to_arraylike(cs.SX.eye(4), q)
    h = cs.SX.eye(4)
    joints = []
    for joint in algos.model.get_joints_chain(algos.root_link, ee_frame):
        qj = qa[..., joint.idx] if joint.idx is not None else algos.math.zeros_like(qa[..., 0])
        hj = joint.homogeneous(q=qj)
        h = h @ (hj.array if hasattr(hj, "array") else hj)
        if joint.idx is None:
            continue
        joints.append((joint.idx, joint.type, h[:3, :3] @ joint_axis(joint), h[:3, 3]))
    p = h[:3, 3]
    lin = [cs.SX.zeros(3, 1) for _ in range(n)]
    ang = [cs.SX.zeros(3, 1) for _ in range(n)]
    for idx, kind, z, o in joints:
        if kind == "prismatic":
            lin[idx] = z
        else:  # revolute, continuous
            lin[idx] = cs.cross(z, p - o)
            ang[idx] = z
    return cs.vertcat(r_task @ cs.horzcat(*lin), r_task @ cs.horzcat(*ang))


def _worse(worst: float, err: float | np.floating) -> float:
    """The larger of two errors, NaN when either is NaN (Python's max(0.0, nan) is 0.0)."""
    return float(np.maximum(worst, err))


def crosscheck_with_pinocchio(
    spec: RobotSpec, model: RigidBodyModel, samples: int = 50, seed: int = 0, rtol: float = 1e-10
) -> dict[str, float]:
    """Compare M(q) and the tool position with Pinocchio at q sampled in the workspace.

    Returns the largest relative errors; raises ModelMismatchError above ``rtol``.
    """
    import pinocchio as pin

    pmodel = pin.buildModelFromUrdf(str(spec.urdf))
    pdata = pmodel.createData()
    pmodel.gravity.linear[:] = np.array(spec.gravity)
    ee = pmodel.getFrameId(spec.ee_frame, pin.FrameType.BODY)
    base = pmodel.getFrameId(spec.task.frame or spec.base_frame, pin.FrameType.BODY)
    rot = model.rotation if model.rotation is not None else cs.SX.eye(3)
    grav = model.gravity if model.gravity is not None else cs.SX.zeros(spec.n)
    f = cs.Function("rb", [model.q], [model.M, model.tool, rot, grav])
    rng = np.random.default_rng(seed)
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    worst = {"mass_matrix": 0.0, "tool_position": 0.0}
    if model.rotation is not None:
        worst["tool_rotation"] = 0.0
    if model.gravity is not None and spec.gravity_compensation:
        worst["gravity_torque"] = 0.0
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
        m_cs, tool_cs, rot_cs, g_cs = (np.array(v).squeeze() for v in f(q))
        if "tool_rotation" in worst:
            rot_ref = ob.rotation.T @ oe.rotation
            worst["tool_rotation"] = _worse(worst["tool_rotation"], np.abs(rot_cs - rot_ref).max())
        if "gravity_torque" in worst:
            g_ref = pin.computeGeneralizedGravity(pmodel, pdata, qp)[idx]
            scale = max(np.linalg.norm(g_ref), 1e-9 * max(1.0, np.abs(m_ref).max()))
            worst["gravity_torque"] = _worse(
                worst["gravity_torque"], np.linalg.norm(np.atleast_1d(g_cs) - g_ref) / scale
            )
        worst["mass_matrix"] = _worse(
            worst["mass_matrix"], np.linalg.norm(m_cs - m_ref) / np.linalg.norm(m_ref)
        )
        worst["tool_position"] = _worse(
            worst["tool_position"],
            np.linalg.norm(tool_cs - tool_ref) / max(float(np.linalg.norm(tool_ref)), 1e-3),
        )
    for name, err in worst.items():
        if not err <= rtol:  # NaN fails too
            raise ModelMismatchError(
                f"{name}: adam-robotics and Pinocchio disagree by {err:.3g} (relative) on "
                f"{spec.urdf.name}; tolerance {rtol:g}"
            )
    return worst
