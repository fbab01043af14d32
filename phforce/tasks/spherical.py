"""``spherical``: distance, azimuth and elevation of the tool about an anchor."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.tasks.base import Chart, TaskKind, parse_anchor, register

if TYPE_CHECKING:
    import casadi as cs

    from phforce.core.spec import RobotSpec, TaskSpec
    from phforce.reference.model import Reference


@register
class Spherical(TaskKind):
    """With d = tool - anchor: |d|, atan2(d_y, d_x) and atan2(d_z, |d_xy|)."""

    name = "spherical"
    coordinates = ("distance", "azimuth", "elevation")
    angular = ("azimuth", "elevation")
    keys = {"anchor": list}
    summary = "`distance` to `anchor`, `azimuth` about z and `elevation` from the xy plane"
    key_docs = "`anchor` (m, required)"
    environment_docs = (
        'an elastic chain (a spatial tendon) from the anchor, constrained = `["distance"]`'
    )
    exports_c = True

    def parse(self, t: dict[str, Any], where: str) -> dict[str, Any]:
        """The anchor (required)."""
        return {"coordinates": self.coordinates, "anchor": parse_anchor(t, self.name, where)}

    def casadi_coordinates(self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None) -> cs.SX:
        """(|d|, atan2(d_y, d_x), atan2(d_z, |d_xy|)) of d = tool - anchor."""
        import casadi as cs

        d = tool - cs.DM(task.anchor)
        rxy = cs.sqrt(d[0] * d[0] + d[1] * d[1])
        rho = cs.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        return cs.vertcat(rho, cs.atan2(d[1], d[0]), cs.atan2(d[2], rxy))

    def reference_chart(self, ref: Reference, q: np.ndarray) -> Chart:
        """x = h(e) via second-order jets of h (reference.Jet)."""
        from phforce.reference.model import Jet

        e, je, hess = ref.tool_kinematics(q)
        anchor = np.array(ref.spec.task.anchor)
        d = [v - a for v, a in zip(Jet.inputs(e), anchor, strict=True)]
        rxy2 = d[0] * d[0] + d[1] * d[1]
        rho = (rxy2 + d[2] * d[2]).sqrt()
        hs = [rho, Jet.atan2(d[1], d[0]), Jet.atan2(d[2], rxy2.sqrt())]
        return ref.compose(hs, je, hess)

    def measure(self, task: TaskSpec, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """(distance, azimuth about z, elevation from the xy plane) of pos - anchor."""
        d = pos - np.asarray(task.anchor)
        horizontal = math.hypot(d[0], d[1])
        return np.array(
            [
                math.sqrt(horizontal**2 + d[2] ** 2),
                math.atan2(d[1], d[0]),
                math.atan2(d[2], horizontal),
            ]
        )

    def environment(self, spec: RobotSpec) -> str:
        """An elastic chain along the distance."""
        return self.chain_environment(spec)

    def chain_length(
        self, task: TaskSpec, d: np.ndarray, axes: list[np.ndarray], grad: np.ndarray
    ) -> float:
        """The 3-D distance."""
        dist = math.sqrt(float(d @ d))
        grad[:] = d / dist if dist > 0.0 else 0.0
        return dist

    def chain_dims(self, task: TaskSpec) -> list[int]:
        """All three axes."""
        return [0, 1, 2]
