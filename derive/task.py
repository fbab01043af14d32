"""Task coordinates x(q) = [r; s] (eq 2) as CasADi SX expressions of the tool pose.

The natural coordinates of each task type (phforce.spec.TASK_COORDINATES) are computed, then
reordered by ``task.order`` so that the m constrained coordinates r come first.
"""

from __future__ import annotations

import casadi as cs

from phforce.spec import PLANES, TaskSpec, rpy_matrix

#: Below this |v|^2 (v: the skew part of R_ref' R, |v| = sin(angle)) the rotation vector uses the
#: Taylor series of asin(|v|)/|v| in |v|^2: the exact formula is 0/0 at the reference orientation.
SERIES_S2 = 1e-3

# asin(s)/s = sum_k c_k s^(2k): (2k)! / (4^k (k!)^2 (2k + 1))
_ASIN_SERIES = (1.0, 1.0 / 6.0, 3.0 / 40.0, 5.0 / 112.0, 35.0 / 1152.0, 63.0 / 2816.0)


def rotation_vector(r: cs.SX) -> cs.SX:
    """phi = log(R) (|phi| < pi) of a rotation matrix, with a series branch near phi = 0.

    With v = vee(R - R')/2 = sin(theta) a and c = (tr R - 1)/2 = cos(theta),
    phi = theta/sin(theta) v and theta = atan2(|v|, c). For |v|^2 < SERIES_S2 and c > 0,
    theta/sin(theta) = asin(|v|)/|v| is its Taylor series in |v|^2 (smooth at v = 0, so J and
    dJ/dq are exact there too).
    """
    v = 0.5 * cs.vertcat(r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1])
    c = 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)
    s2 = cs.dot(v, v)
    small = cs.logic_and(s2 < SERIES_S2, c > 0)
    series = _ASIN_SERIES[-1]
    for coef in reversed(_ASIN_SERIES[:-1]):
        series = coef + s2 * series
    s_safe = cs.sqrt(cs.if_else(small, 1.0, s2))  # never 0 in the branch that is used
    exact = cs.atan2(s_safe, c) / s_safe
    return cs.if_else(small, series, exact) * v


def natural_coordinates(task: TaskSpec, tool: cs.SX, rotation: cs.SX | None = None) -> cs.SX:
    """The task type's coordinates in their natural order (TaskSpec.coordinates)."""
    if task.kind == "polar":
        i, j = PLANES[task.plane]
        dx = tool[i] - task.anchor[i]
        dy = tool[j] - task.anchor[j]
        r = cs.sqrt(dx * dx + dy * dy)
        s = cs.atan2(dy, dx)
        return cs.vertcat(r, s)
    if task.kind == "spherical":
        d = tool - cs.DM(task.anchor)
        rxy = cs.sqrt(d[0] * d[0] + d[1] * d[1])
        rho = cs.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        return cs.vertcat(rho, cs.atan2(d[1], d[0]), cs.atan2(d[2], rxy))
    if task.kind == "cartesian":
        return cs.vertcat(*[tool["xyz".index(a)] for a in task.coordinates])
    if task.kind == "pose":
        if rotation is None:
            raise ValueError("pose coordinates need the tool rotation")
        r_ref = cs.DM(rpy_matrix(task.reference_rpy))
        return cs.vertcat(tool, rotation_vector(r_ref.T @ rotation))
    raise ValueError(f"unsupported task type {task.kind!r}")


def task_coordinates(task: TaskSpec, tool: cs.SX, rotation: cs.SX | None = None) -> cs.SX:
    """x = [r; s] for ``task``: the natural coordinates reordered by ``task.order``.

    ``polar``: with d = tool - anchor in the task plane, r = |d| (constrained) and
    s = atan2(d_2, d_1) (free), the paper's choice for the planar elbow (section V).
    """
    xn = natural_coordinates(task, tool, rotation)
    if tuple(task.order) == tuple(range(task.dim)):
        return xn
    return cs.vertcat(*[xn[i] for i in task.order])
