"""``polar``: the distance to an anchor and the angle about it, in a plane of the task frame
(the paper's choice for the planar elbow, section V)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.tasks.base import (
    PLANES,
    AnchorAuthoring,
    Chart,
    TaskKind,
    parse_plane_and_anchor,
    register,
    toml_list,
)

if TYPE_CHECKING:
    import casadi as cs

    from phforce.core.spec import RobotSpec, TaskSpec
    from phforce.reference.model import Reference


@register
class Polar(AnchorAuthoring, TaskKind):
    """With d = tool - anchor in the plane (axes i, j): distance |d| and angle atan2(d_j, d_i)."""

    name = "polar"
    coordinates = ("distance", "angle")
    angular = ("angle",)
    keys = {"plane": str, "anchor": list}
    summary = "the `distance` to `anchor` and the `angle` about it, in `plane`"
    key_docs = (
        "`anchor` (m, required), `plane` (`xy`, `yz` or `zx` of the task frame; default `xy`)"
    )
    environment_docs = (
        'an elastic chain (a spatial tendon) from the anchor, constrained = `["distance"]`'
    )
    vectorised = True
    exports_c = True
    authorable = True
    default_joints = 2
    default_constrained = ("distance",)
    constrainable = ("distance",)

    def parse(self, t: dict[str, Any], where: str) -> dict[str, Any]:
        """plane, then the anchor (required)."""
        return {"coordinates": self.coordinates, **parse_plane_and_anchor(t, self.name, where)}

    def casadi_coordinates(self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None) -> cs.SX:
        """r = |d| (constrained) and s = atan2(d_2, d_1) (free) of d = tool - anchor in plane."""
        import casadi as cs

        i, j = PLANES[task.plane]
        dx = tool[i] - task.anchor[i]
        dy = tool[j] - task.anchor[j]
        r = cs.sqrt(dx * dx + dy * dy)
        s = cs.atan2(dy, dx)
        return cs.vertcat(r, s)

    def reference_chart(self, ref: Reference, q: np.ndarray) -> Chart:
        """x = [r, s] (polar about the anchor, natural order), J and dJ/dq_j (hand-written
        derivatives)."""
        e, je, hess = ref.tool_kinematics(q)
        i0, i1 = PLANES[ref.spec.task.plane]
        anchor = ref.spec.task.anchor
        d = np.array([e[i0] - anchor[i0], e[i1] - anchor[i1]])
        jp = je[[i0, i1]]  # 2 x n
        hp = hess[[i0, i1]]  # 2 x n x n
        r2 = d @ d
        r = np.sqrt(r2)
        x = np.array([r, np.arctan2(d[1], d[0])])
        g = np.array([[d[0] / r, d[1] / r], [-d[1] / r2, d[0] / r2]])  # dx/dd
        # dg/dd_k
        dg = np.zeros((2, 2, 2))
        for k in range(2):
            dk = np.eye(2)[k]
            dg[0, :, k] = dk / r - d * d[k] / r**3
            dg[1, 0, k] = -dk[1] / r2 + 2 * d[1] * d[k] / r2**2
            dg[1, 1, k] = dk[0] / r2 - 2 * d[0] * d[k] / r2**2
        J = g @ jp
        dJ = np.zeros((2, ref.n, ref.n))
        for j in range(ref.n):
            dd = jp[:, j]
            dJ[:, :, j] = np.einsum("abk,k->ab", dg, dd) @ jp + g @ hp[:, :, j]
        return x, J, dJ

    def batch_chart(self, ref: Reference, raw: dict[str, np.ndarray]) -> Chart:
        """Polar coordinates about the anchor on arrays (natural order: distance, angle)."""
        e, je, he = raw["e"], raw["je"], raw["he"]
        N = len(e)
        i0, i1 = PLANES[ref.spec.task.plane]
        anchor = ref.spec.task.anchor
        d = np.stack([e[:, i0] - anchor[i0], e[:, i1] - anchor[i1]], axis=1)
        jp = je[:, [i0, i1]]  # (N, 2, n)
        hp = he[:, [i0, i1]]  # (N, 2, n, n)
        r2 = np.einsum("ni,ni->n", d, d)
        r = np.sqrt(r2)
        x = np.stack([r, np.arctan2(d[:, 1], d[:, 0])], axis=1)
        g = np.empty((N, 2, 2))
        g[:, 0, 0], g[:, 0, 1] = d[:, 0] / r, d[:, 1] / r
        g[:, 1, 0], g[:, 1, 1] = -d[:, 1] / r2, d[:, 0] / r2
        dg = np.empty((N, 2, 2, 2))  # dg[:, a, b, k] = d g_ab / d d_k
        eye = np.eye(2)
        for k in range(2):
            dg[:, 0, :, k] = eye[k] / r[:, None] - d * (d[:, k] / r**3)[:, None]
            dg[:, 1, 0, k] = -eye[k, 1] / r2 + 2 * d[:, 1] * d[:, k] / r2**2
            dg[:, 1, 1, k] = eye[k, 0] / r2 - 2 * d[:, 0] * d[:, k] / r2**2
        J = g @ jp
        n = ref.n
        dJ = np.empty((N, 2, n, n))
        for j in range(n):
            dJ[:, :, :, j] = np.einsum("nabk,nk->nab", dg, jp[:, :, j]) @ jp + g @ hp[:, :, :, j]
        return x, J, dJ

    def measure(self, task: TaskSpec, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """(distance, angle) of pos - anchor in ``plane``."""
        i, j = PLANES[task.plane]
        dx, dy = pos[i] - task.anchor[i], pos[j] - task.anchor[j]
        return np.array([math.hypot(dx, dy), math.atan2(dy, dx)])

    def environment(self, spec: RobotSpec) -> str:
        """An elastic chain along the distance."""
        return self.chain_environment(spec)

    def chain_length(
        self, task: TaskSpec, d: np.ndarray, axes: list[np.ndarray], grad: np.ndarray
    ) -> float:
        """The in-plane distance (the tendon's 3-D length equals it in the anchor's plane)."""
        ei, ej = axes[PLANES[task.plane][0]], axes[PLANES[task.plane][1]]
        di, dj = float(ei @ d), float(ej @ d)
        dist = math.hypot(di, dj)
        if dist > 0.0:
            grad[:] = (di / dist) * ei + (dj / dist) * ej
        else:  # tool on the anchor: the direction of r is undefined
            grad[:] = 0.0
        return dist

    def chain_dims(self, task: TaskSpec) -> list[int]:
        """The plane's two axes."""
        return list(PLANES[task.plane])

    # ``phforce new`` writes the xy plane, the anchor on the tool's -y side
    def authoring_rows(self, jg: np.ndarray) -> np.ndarray:
        """Jv's x and y rows."""
        return jg[:2]

    def authoring_direction(self, constrained: str) -> np.ndarray:
        """+y: the anchor lies on the tool's -y side."""
        away = np.array([0.0, 1.0, 0.0])
        return away / np.linalg.norm(away)

    def authoring_jacobian(
        self, pos: np.ndarray, jg: np.ndarray, anchor: np.ndarray | None
    ) -> np.ndarray:
        """d(distance, angle)/dp of d = pos - anchor in the xy plane, times Jv."""
        if anchor is None:
            raise ValueError("polar coordinates need an anchor")
        d = pos - anchor
        rho2 = d[0] ** 2 + d[1] ** 2
        rows = np.array([[d[0], d[1], 0.0] / np.sqrt(rho2), [-d[1], d[0], 0.0] / rho2])
        return rows @ jg[:3]

    def authoring_values(self, pos: np.ndarray, anchor: np.ndarray | None) -> dict[str, float]:
        """The distance and angle of pos - anchor in the xy plane."""
        if anchor is None:
            raise ValueError("polar coordinates need an anchor")
        d = pos[:2] - anchor[:2]
        rho = float(np.linalg.norm((pos - anchor)[:2]))
        return {"distance": rho, "angle": math.atan2(d[1], d[0])}

    def authoring_task_lines(self, anchor: np.ndarray | None, rot: np.ndarray) -> list[str]:
        """The xy plane and the anchor."""
        if anchor is None:
            raise ValueError("polar coordinates need an anchor")
        return ['plane = "xy"', f"anchor = {toml_list(anchor)}"]
