"""``pose``: the tool position and the rotation vector of R_ref' R (6-D, for a 6-DOF arm)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.core import model_urdf
from phforce.core.errors import SpecError
from phforce.tasks.base import (
    AxisAuthoring,
    Chart,
    TaskKind,
    axis_length,
    floats,
    register,
    rpy_matrix,
    skew_batch,
    toml_list,
)

if TYPE_CHECKING:
    import casadi as cs

    from phforce.core.spec import RobotSpec, TaskSpec
    from phforce.reference.model import Reference


@register
class Pose(AxisAuthoring, TaskKind):
    """x = [e; phi]: the tool position e and phi = log(R_ref' R), R the tool orientation and
    R_ref the reference orientation (``reference_rpy``), both in the task frame."""

    name = "pose"
    coordinates = ("x", "y", "z", "rx", "ry", "rz")
    angular = ("rx", "ry", "rz")
    rotations = ("rx", "ry", "rz")
    keys = {"reference_rpy": list, "reference_rpy_deg": list}
    summary = (
        "`x`, `y`, `z` and the rotation vector `rx`, `ry`, `rz` of R_ref' R. The rotation "
        "vector is 0 at R_ref and singular at 180 degrees from it: keep the workspace well inside"
    )
    key_docs = (
        "`reference_rpy` or `reference_rpy_deg`: R_ref in the task frame (roll, pitch, yaw, URDF "
        "convention; default identity)"
    )
    environment_docs = (
        "an ideal spring along each constrained position axis; a rotational spring on each "
        "constrained `rx`, `ry`, `rz` (a compliant surface, `[environment] rotational_stiffness`; "
        "`export-plant` refuses it)"
    )
    vectorised = True
    exports_c = True
    authorable = True
    default_joints = 6
    redundant = True
    default_constrained = ("z",)
    constrainable = ("x", "y", "z")

    def parse(self, t: dict[str, Any], where: str) -> dict[str, Any]:
        """``reference_rpy`` (rad) or ``reference_rpy_deg``, not both."""
        rpy: tuple[float, ...] = (0.0, 0.0, 0.0)
        if "reference_rpy" in t and "reference_rpy_deg" in t:
            raise SpecError("task.reference_rpy", "give reference_rpy or reference_rpy_deg", where)
        if "reference_rpy" in t:
            rpy = floats(t["reference_rpy"], "task.reference_rpy", where, 3)
        elif "reference_rpy_deg" in t:
            rpy = tuple(
                math.radians(v)
                for v in floats(t["reference_rpy_deg"], "task.reference_rpy_deg", where, 3)
            )
        return {"coordinates": self.coordinates, "reference_rpy": rpy}

    def casadi_coordinates(self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None) -> cs.SX:
        """[tool; rotation_vector(R_ref' R)] (derive/task.py's rotation vector)."""
        import casadi as cs

        from phforce.derive.task import rotation_vector

        if rotation is None:
            raise ValueError("pose coordinates need the tool rotation")
        r_ref = cs.DM(rpy_matrix(task.reference_rpy))
        return cs.vertcat(tool, rotation_vector(r_ref.T @ rotation))

    def casadi_jacobian(
        self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None, velocity_jacobian: cs.SX
    ) -> cs.SX:
        """The linear rows, then Jl(phi)^-1 R_ref' times the angular rows."""
        import casadi as cs

        from phforce.derive.task import rotation_vector, so3_left_jacobian_inverse

        if rotation is None:
            raise ValueError("pose coordinates need the tool rotation")
        lin, ang = velocity_jacobian[:3, :], velocity_jacobian[3:, :]
        r_ref = cs.DM(rpy_matrix(task.reference_rpy))
        phi = rotation_vector(r_ref.T @ rotation)
        return cs.vertcat(lin, so3_left_jacobian_inverse(phi) @ (r_ref.T @ ang))

    def reference_chart(self, ref: Reference, q: np.ndarray) -> Chart:
        """x = [e; phi], phi = log(R_ref' R): phi' = Jl^-1(phi) R_ref' jw qdot, with the exact
        derivative of Jl^-1 (reference.so3_log, so3_jl_inv)."""
        from phforce.reference.model import skew, so3_jl_inv, so3_log

        k = ref.kinematics(q)
        n = ref.n
        r_ref = ref.r_ref
        phi = so3_log(r_ref.T @ k["R"])
        jinv, beta, dbeta = so3_jl_inv(phi)
        om = r_ref.T @ k["jw"]  # 3 x n
        jphi = jinv @ om
        P = skew(phi)
        dJ = np.zeros((6, n, n))
        dJ[:3] = k["hess"]
        for j in range(n):
            dp = jphi[:, j]  # dphi/dq_j
            D = skew(dp)
            djinv = -0.5 * D + dbeta * (phi @ dp) * P @ P + beta * (D @ P + P @ D)
            dJ[3:, :, j] = djinv @ om + jinv @ (r_ref.T @ k["dw"][:, :, j])
        x = np.concatenate([k["e"], phi])
        return x, np.vstack([k["je"], jphi]), dJ

    def batch_chart(self, ref: Reference, raw: dict[str, np.ndarray]) -> Chart:
        """x = [e; phi], phi = log(R_ref' R), phi' = Jl^-1(phi) R_ref' jw qdot, and dJ (the
        formulas and series branches of reference.so3_log / so3_jl_inv, on arrays)."""
        from phforce.reference import model as refmod

        small = float(getattr(refmod, "SERIES_ANGLE", 0.05))
        r_ref = np.asarray(ref.r_ref)
        Rr = np.einsum("ba,nbc->nac", r_ref, raw["R"])  # R_ref' R
        c = np.clip(0.5 * (np.trace(Rr, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
        w = 0.5 * np.stack(
            [Rr[:, 2, 1] - Rr[:, 1, 2], Rr[:, 0, 2] - Rr[:, 2, 0], Rr[:, 1, 0] - Rr[:, 0, 1]],
            axis=1,
        )
        sn = np.linalg.norm(w, axis=1)
        theta = np.arctan2(sn, c)
        t2 = theta * theta
        series = theta < small
        safe_sn = np.where(series, 1.0, sn)
        k = np.where(
            series,
            1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0 + 31.0 * t2**3 / 15120.0,
            theta / safe_sn,
        )
        phi = k[:, None] * w
        # Jl^-1(phi) = I - [phi]x / 2 + beta [phi]x^2, beta'(theta) / theta
        th = np.linalg.norm(phi, axis=1)
        t2 = th * th
        series = th < small
        ths = np.where(series, 1.0, th)
        sn, cs_ = np.sin(ths), np.cos(ths)
        beta_far = 1 / ths**2 - (1 + cs_) / (2 * ths * sn)
        dq = (-sn * ths * sn - (1 + cs_) * (sn + ths * cs_)) / (2 * ths**2 * sn * sn)
        dbeta_far = (-2 / ths**3 - dq) / ths
        beta = np.where(series, 1 / 12 + t2 / 720 + t2**2 / 30240 + t2**3 / 1209600, beta_far)
        dbeta = np.where(series, 1 / 360 + t2 / 7560 + t2**2 / 201600 + t2**3 / 5987520, dbeta_far)
        P = skew_batch(phi)
        PP = P @ P
        jinv = np.eye(3) - 0.5 * P + beta[:, None, None] * PP
        om = np.einsum("ba,nbj->naj", r_ref, raw["jw"])
        jphi = jinv @ om
        N, n = om.shape[0], om.shape[2]
        dJ = np.empty((N, 6, n, n))
        dJ[:, :3] = raw["he"]
        dw = np.einsum("ba,nbjk->najk", r_ref, raw["dw"])
        for j in range(n):
            dp = jphi[:, :, j]
            D = skew_batch(dp)
            coef = (dbeta * np.einsum("ni,ni->n", phi, dp))[:, None, None]
            djinv = -0.5 * D + coef * PP + beta[:, None, None] * (D @ P + P @ D)
            dJ[:, 3:, :, j] = djinv @ om + jinv @ dw[..., j]
        x = np.concatenate([raw["e"], phi], axis=1)
        return x, np.concatenate([raw["je"], jphi], axis=1), dJ

    def measure(self, task: TaskSpec, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """(pos, the rotation vector of R_ref' rot), the latter from MuJoCo's quaternion
        (plant.rotation_vector)."""
        from phforce.sim.plant import rotation_vector

        r_ref = np.array(rpy_matrix(task.reference_rpy))
        return np.concatenate([pos, rotation_vector(r_ref.T @ rot)])

    def environment(self, spec: RobotSpec) -> str:
        """Springs along the constrained position axes, rotational springs on rx, ry, rz."""
        return self.spring_environment(spec, ("x", "y", "z"))

    def spring_length(
        self,
        task: TaskSpec,
        name: str,
        d: np.ndarray,
        axes: list[np.ndarray],
        grad: np.ndarray,
    ) -> float:
        """r = g' d along the frame axis g."""
        return axis_length(name, d, axes, grad)

    def authoring_rows(self, jg: np.ndarray) -> np.ndarray:
        """All six rows."""
        return jg

    def authoring_jacobian(
        self, pos: np.ndarray, jg: np.ndarray, anchor: np.ndarray | None
    ) -> np.ndarray:
        """The geometric rows (the chart's J at the seed, where R_ref = R)."""
        return jg

    def authoring_values(self, pos: np.ndarray, anchor: np.ndarray | None) -> dict[str, float]:
        """The tool position and a zero rotation vector (R_ref is the seed's orientation)."""
        return {"x": pos[0], "y": pos[1], "z": pos[2], "rx": 0.0, "ry": 0.0, "rz": 0.0}

    def authoring_task_lines(self, anchor: np.ndarray | None, rot: np.ndarray) -> list[str]:
        """``reference_rpy``: the seed's orientation."""
        rpy = model_urdf.matrix_rpy(rot.tolist())
        return [f"reference_rpy = {toml_list(rpy)}  # the seed's orientation"]
