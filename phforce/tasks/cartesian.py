"""``cartesian``: position components of the tool in the task frame."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.core.errors import SpecError
from phforce.tasks.base import AXES, AxisAuthoring, Chart, TaskKind, axis_length, register, shown

if TYPE_CHECKING:
    import casadi as cs

    from phforce.core.spec import RobotSpec, TaskSpec
    from phforce.reference.model import Reference


@register
class Cartesian(AxisAuthoring, TaskKind):
    """x = the tool position's components ``axes`` (TaskSpec.coordinates, in that order)."""

    name = "cartesian"
    coordinates = ("x", "y", "z")
    keys = {"axes": list}
    summary = "the position components `axes`"
    key_docs = '`axes` (distinct names among `x`, `y`, `z`; default `["x", "y", "z"]`)'
    environment_docs = "an ideal spring along each constrained axis"
    vectorised = True
    exports_c = True
    authorable = True
    default_joints = 3
    default_constrained = ("z",)
    constrainable = ("x", "y", "z")

    def parse(self, t: dict[str, Any], where: str) -> dict[str, Any]:
        """``axes``: the coordinates, in their natural order."""
        axes = t.get("axes", list(self.coordinates))
        if (
            not isinstance(axes, list)
            or not axes
            or not all(isinstance(a, str) and a in self.coordinates for a in axes)
            or len(set(axes)) != len(axes)
        ):
            raise SpecError(
                "task.axes", f"must be distinct names among x, y, z, got {shown(axes)}", where
            )
        return {"coordinates": tuple(axes)}

    def casadi_coordinates(self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None) -> cs.SX:
        """The tool position's components."""
        import casadi as cs

        return cs.vertcat(*[tool[AXES[a]] for a in task.coordinates])

    def casadi_jacobian(
        self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None, velocity_jacobian: cs.SX
    ) -> cs.SX:
        """The linear rows of the axes."""
        import casadi as cs

        return cs.vertcat(*[velocity_jacobian[AXES[a], :] for a in task.coordinates])

    def reference_chart(self, ref: Reference, q: np.ndarray) -> Chart:
        """x = e[axes] via jets (reference.Jet)."""
        from phforce.reference.model import Jet

        e, je, hess = ref.tool_kinematics(q)
        hs = [Jet.inputs(e)[AXES[a]] for a in ref.spec.task.coordinates]
        return ref.compose(hs, je, hess)

    def batch_chart(self, ref: Reference, raw: dict[str, np.ndarray]) -> Chart:
        """The axes' rows of the batched tool kinematics."""
        axes = [AXES[a] for a in ref.spec.task.coordinates]
        return raw["e"][:, axes], raw["je"][:, axes], raw["he"][:, axes]

    def measure(self, task: TaskSpec, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """pos[axes]."""
        return np.array([pos[AXES[a]] for a in task.coordinates])

    def environment(self, spec: RobotSpec) -> str:
        """Springs along the constrained axes."""
        return self.spring_environment(spec, self.coordinates)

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
        """The linear rows Jv."""
        return jg[:3]

    def authoring_jacobian(
        self, pos: np.ndarray, jg: np.ndarray, anchor: np.ndarray | None
    ) -> np.ndarray:
        """Jv (``phforce new`` writes all three axes)."""
        return jg[:3]

    def authoring_values(self, pos: np.ndarray, anchor: np.ndarray | None) -> dict[str, float]:
        """The tool position."""
        return {"x": pos[0], "y": pos[1], "z": pos[2]}

    def authoring_task_lines(self, anchor: np.ndarray | None, rot: np.ndarray) -> list[str]:
        """None: the default ``axes`` (all three)."""
        return []
