"""The tool kinematics the runtime's wrench-to-force mapping needs (phf_wrench_force, phforce.h).

``<robot>_tool(q) -> (p, R, Jg, g_tool)``:

* ``p`` (3): the end-effector frame's origin in the task frame;
* ``R`` (3 x 3): the end-effector frame's orientation in the task frame;
* ``Jg`` (6 x n): its geometric Jacobian [v; omega] = Jg qdot (origin velocity and angular
  velocity, both in the task frame), the chain's joint axes and origins (derive/model.py);
* ``g_tool`` (3): the spec's gravity vector (given in the world frame) in the end-effector frame,
  R' R_b' g with R_b the task frame's orientation in the world frame.

With these the runtime maps a wrench w = [F; tau] acting at the tool frame's origin (task frame)
to the generalized force conjugate to the task coordinates x: J' f_x = Jg' w (virtual work,
Jg' w is the joint torque of w), f = f_x[:m] the part along the constrained r (eqs 12-13). The
same function serves both paths (closed form, n = 2, and kernels).
"""

from __future__ import annotations

import casadi as cs

from phforce.core.spec import RobotSpec
from phforce.derive.model import FUNCTION_OPTIONS, RigidBodyModel


def tool_function(spec: RobotSpec, rb: RigidBodyModel) -> cs.Function:
    """``<robot>_tool(q) -> (p (3), R (3 x 3), Jg (6 x n), g_tool (3))`` (see the module)."""
    if rb.trig is None or rb.rotation is None or rb.frame_rotation is None:
        raise ValueError("tool_function needs build_rigid_body_model's trig form and rotations")
    jg = rb.trig.to_q(rb.trig.velocity_jacobian)
    g_world = cs.DM(list(spec.gravity))
    g_tool = rb.rotation.T @ (rb.frame_rotation.T @ g_world)
    d = cs.densify  # dense column-major outputs (the runtime reads every entry)
    return cs.Function(
        f"{spec.name}_tool",
        [rb.q],
        [d(rb.tool), d(rb.rotation), d(jg), d(g_tool)],
        ["q"],
        ["p", "R", "Jg", "g_tool"],
        FUNCTION_OPTIONS,
    )
