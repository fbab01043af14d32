"""``cylindrical``: radius, angle and height of the tool about an axis through a centre point."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.tasks.base import (
    NORMALS,
    PLANES,
    Chart,
    TaskKind,
    parse_plane_and_anchor,
    register,
)

if TYPE_CHECKING:
    import casadi as cs

    from phforce.core.spec import RobotSpec, TaskSpec
    from phforce.reference.model import Reference


def _chart_arrays(task: TaskSpec, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """h(e), dh/de and d2h/de2 of the chart on arrays of tool positions e (N, 3): (N, 3),
    (N, 3, 3) and (N, 3, 3, 3) (h[a], dh_a/de_b, d2h_a/de_b de_c), by hand.

    With d = e - centre, (u, v) its components in the plane (axes i, j) and w along the normal
    k: radius rho = sqrt(u^2 + v^2), angle atan2(v, u), height w.
    """
    i, j = PLANES[task.plane]
    k = NORMALS[task.plane]
    d = e - np.asarray(task.anchor)
    u, v, w = d[:, i], d[:, j], d[:, k]
    r2 = u * u + v * v
    rho = np.sqrt(r2)
    n = len(e)
    h = np.stack([rho, np.arctan2(v, u), w], axis=1)
    g = np.zeros((n, 3, 3))
    g[:, 0, i], g[:, 0, j] = u / rho, v / rho
    g[:, 1, i], g[:, 1, j] = -v / r2, u / r2
    g[:, 2, k] = 1.0
    hh = np.zeros((n, 3, 3, 3))
    r3 = rho * r2
    hh[:, 0, i, i], hh[:, 0, j, j] = v * v / r3, u * u / r3
    hh[:, 0, i, j] = hh[:, 0, j, i] = -u * v / r3
    r4 = r2 * r2
    hh[:, 1, i, i], hh[:, 1, j, j] = 2 * u * v / r4, -2 * u * v / r4
    hh[:, 1, i, j] = hh[:, 1, j, i] = (v * v - u * u) / r4
    return h, g, hh


@register
class Cylindrical(TaskKind):
    """Radius and angle in ``plane`` about ``anchor``, and the height along the plane's normal:
    a task about the axis through ``anchor`` normal to ``plane`` (xy: the z axis).

    ``phforce new`` does not write it (not :attr:`authorable`): its authoring methods raise
    PhforceError naming the kind."""

    name = "cylindrical"
    coordinates = ("radius", "angle", "height")
    angular = ("angle",)
    keys = {"plane": str, "anchor": list}
    summary = (
        "the `radius` and `angle` in `plane` about the axis through `anchor` normal to it, and "
        "the `height` along that axis"
    )
    key_docs = (
        "`anchor` (a point of the axis, m, required), `plane` (`xy`, `yz` or `zx` of the task "
        "frame, normal to the axis; default `xy`: the z axis)"
    )
    environment_docs = (
        "an ideal spring along each constrained `radius` (radial, in `plane`) and `height` "
        "(along the axis); the `angle` cannot be constrained"
    )
    vectorised = True

    def parse(self, t: dict[str, Any], where: str) -> dict[str, Any]:
        """plane, then the anchor (required)."""
        return {"coordinates": self.coordinates, **parse_plane_and_anchor(t, self.name, where)}

    def casadi_coordinates(self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None) -> cs.SX:
        """(|d_plane|, atan2 in the plane, d along the normal) of d = tool - anchor."""
        import casadi as cs

        i, j = PLANES[task.plane]
        d = tool - cs.DM(task.anchor)
        return cs.vertcat(
            cs.sqrt(d[i] * d[i] + d[j] * d[j]), cs.atan2(d[j], d[i]), d[NORMALS[task.plane]]
        )

    def reference_chart(self, ref: Reference, q: np.ndarray) -> Chart:
        """:meth:`batch_chart` at one configuration."""
        e, je, hess = ref.tool_kinematics(q)
        x, J, dJ = self.batch_chart(ref, {"e": e[None], "je": je[None], "he": hess[None]})
        return x[0], J[0], dJ[0]

    def batch_chart(self, ref: Reference, raw: dict[str, np.ndarray]) -> Chart:
        """x = h(e), J = h_e je and dJ_j = (h_ee je_j) je + h_e he_j on arrays."""
        h, g, hh = _chart_arrays(ref.spec.task, raw["e"])
        je, he = raw["je"], raw["he"]
        J = g @ je
        dJ = np.einsum("nabc,ncj,nbk->nakj", hh, je, je) + np.einsum("nab,nbkj->nakj", g, he)
        return h, J, dJ

    def measure(self, task: TaskSpec, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """(radius, angle, height) of pos - anchor."""
        i, j = PLANES[task.plane]
        d = pos - np.asarray(task.anchor)
        return np.array([math.hypot(d[i], d[j]), math.atan2(d[j], d[i]), d[NORMALS[task.plane]]])

    def environment(self, spec: RobotSpec) -> str:
        """Springs along the constrained radius and height."""
        return self.spring_environment(spec, ("radius", "height"))

    def spring_length(
        self,
        task: TaskSpec,
        name: str,
        d: np.ndarray,
        axes: list[np.ndarray],
        grad: np.ndarray,
    ) -> float:
        """The radius (gradient: the radial unit vector in the plane) or the height (the
        axis), of d - anchor."""
        c = d - sum(a * axis for a, axis in zip(task.anchor, axes, strict=True))
        if name == "height":
            axis = axes[NORMALS[task.plane]]
            grad[:] = axis
            return float(axis @ c)
        if name != "radius":
            raise ValueError(f"no cylindrical spring along '{name}'")
        ei, ej = axes[PLANES[task.plane][0]], axes[PLANES[task.plane][1]]
        ci, cj = float(ei @ c), float(ej @ c)
        rho = math.hypot(ci, cj)
        grad[:] = (ci / rho) * ei + (cj / rho) * ej if rho > 0.0 else 0.0
        return rho
