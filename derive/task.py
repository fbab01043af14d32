"""Task coordinates x(q) = [r; s] (eq 2) as CasADi SX expressions of the tool position."""

from __future__ import annotations

import casadi as cs

from phforce.spec import PLANES, TaskSpec


def task_coordinates(task: TaskSpec, tool: cs.SX) -> cs.SX:
    """x = [r; s] for ``task``.

    ``polar``: with d = tool - anchor in the task plane, r = |d| (constrained) and
    s = atan2(d_2, d_1) (free), the paper's choice for the planar elbow (section V).
    """
    if task.kind == "polar":
        i, j = PLANES[task.plane]
        dx = tool[i] - task.anchor[i]
        dy = tool[j] - task.anchor[j]
        r = cs.sqrt(dx * dx + dy * dy)
        s = cs.atan2(dy, dx)
        return cs.vertcat(r, s)
    raise ValueError(f"unsupported task type {task.kind!r}")
