"""``spherical``: distance, azimuth and elevation of the tool about an anchor."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.tasks.base import AnchorAuthoring, Chart, TaskKind, parse_anchor, register, toml_list

if TYPE_CHECKING:
    import casadi as cs

    from phforce.core.spec import RobotSpec, TaskSpec
    from phforce.reference.model import Reference


@register
class Spherical(AnchorAuthoring, TaskKind):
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
    authorable = True
    default_constrained = ("distance",)
    constrainable = ("distance",)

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

    # ``phforce new`` writes the anchor on the tool's -x -z side
    def authoring_rows(self, jg: np.ndarray) -> np.ndarray:
        """The linear rows Jv."""
        return jg[:3]

    def authoring_direction(self, constrained: str) -> np.ndarray:
        """(x + z) / sqrt 2: the anchor lies below the tool, on its -x side."""
        away = np.array([1.0, 0.0, 1.0])
        return away / np.linalg.norm(away)

    def authoring_jacobian(
        self, pos: np.ndarray, jg: np.ndarray, anchor: np.ndarray | None
    ) -> np.ndarray:
        """d(distance, azimuth, elevation)/dp of d = pos - anchor, times Jv."""
        if anchor is None:
            raise ValueError("spherical coordinates need an anchor")
        d = pos - anchor
        rho, rxy = float(np.linalg.norm(d)), float(np.hypot(d[0], d[1]))
        rows = np.array(
            [
                d / rho,
                np.array([-d[1], d[0], 0.0]) / rxy**2,
                np.array([-d[0] * d[2], -d[1] * d[2], rxy**2]) / (rho**2 * rxy),
            ]
        )
        return rows @ jg[:3]

    def authoring_values(self, pos: np.ndarray, anchor: np.ndarray | None) -> dict[str, float]:
        """The distance, azimuth and elevation of pos - anchor."""
        if anchor is None:
            raise ValueError("spherical coordinates need an anchor")
        d = pos - anchor
        rho = float(np.linalg.norm(pos - anchor))
        return {
            "distance": rho,
            "azimuth": math.atan2(d[1], d[0]),
            "elevation": math.atan2(d[2], math.hypot(d[0], d[1])),
        }

    def authoring_task_lines(self, anchor: np.ndarray | None, rot: np.ndarray) -> list[str]:
        """The anchor."""
        if anchor is None:
            raise ValueError("spherical coordinates need an anchor")
        return [f"anchor = {toml_list(anchor)}"]
