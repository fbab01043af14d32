"""Task coordinates x(q) = [r; s] (eq 2) as CasADi SX expressions of the tool pose.

The natural coordinates of each task type (its chart in phforce/tasks/<kind>.py, which builds
them with the helpers here: the rotation vector, the SO(3) left Jacobian) are computed, then
reordered by ``task.order`` so that the m constrained coordinates r come first; a redundant arm's
self-motion coordinates (phforce/core/self_motion.py) follow them.
"""

from __future__ import annotations

import casadi as cs

from phforce import tasks
from phforce.core.self_motion import SelfMotion
from phforce.core.spec import TaskSpec

#: A self-motion coordinate's inputs: the joint vector q and, for each link it reads, the link
#: origin (3) and its linear velocity Jacobian (3 x n) in the task frame (derive/model.py).
Points = dict[str, tuple[cs.SX, cs.SX]]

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
    series: float | cs.SX = _ASIN_SERIES[-1]
    for coef in reversed(_ASIN_SERIES[:-1]):
        series = coef + s2 * series
    s_safe = cs.sqrt(cs.if_else(small, 1.0, s2))  # never 0 in the branch that is used
    exact = cs.atan2(s_safe, c) / s_safe
    return cs.if_else(small, series, exact) * v


#: Below this theta^2 = |phi|^2 the left-Jacobian factor kappa(theta) is its Taylor series: the
#: exact form cancels (1 - (theta/2) cot(theta/2) ~ theta^2/12). At the switch (theta = 0.32) the
#: exact form loses about 1e-14 and the series' first dropped term is 6e-17 of kappa.
KAPPA_SERIES_TH2 = 0.1

# kappa(theta) = (1 - (theta/2) cot(theta/2)) / theta^2 = sum_k c_k theta^(2k) (from x cot x)
_KAPPA_SERIES = (1.0 / 12.0, 1.0 / 720.0, 1.0 / 30240.0, 1.0 / 1209600.0, 1.0 / 47900160.0)


def so3_left_jacobian_inverse(phi: cs.SX) -> cs.SX:
    """Jl(phi)^-1 = I - [phi]x / 2 + kappa(|phi|) [phi]x^2, with a series branch near phi = 0.

    phi_dot = Jl^-1 omega for R = exp([phi]x) and R_dot = [omega]x R (omega in the fixed frame).
    """
    th2 = cs.dot(phi, phi)
    small = th2 < KAPPA_SERIES_TH2
    safe = cs.if_else(small, 1.0, th2)  # the exact branch is never evaluated near 0
    th = cs.sqrt(safe)
    exact = (1.0 - 0.5 * th * cs.sin(th) / (1.0 - cs.cos(th))) / safe
    series: float | cs.SX = _KAPPA_SERIES[-1]
    for coef in reversed(_KAPPA_SERIES[:-1]):
        series = coef + th2 * series
    kappa = cs.if_else(small, series, exact)
    skew = cs.skew(phi)
    return cs.SX.eye(3) - 0.5 * skew + kappa * (skew @ skew)


def natural_coordinates(task: TaskSpec, tool: cs.SX, rotation: cs.SX | None = None) -> cs.SX:
    """The task type's coordinates in their natural order (TaskSpec.coordinates): the kind's
    CasADi chart (phforce/tasks/)."""
    return tasks.get(task.kind).casadi_coordinates(task, tool, rotation)


def natural_jacobian(
    task: TaskSpec, tool: cs.SX, rotation: cs.SX | None, velocity_jacobian: cs.SX
) -> cs.SX:
    """dx/dq of the natural coordinates from the geometric Jacobian [v; omega] (task frame): the
    kind's (phforce/tasks/; for a chart of the tool position alone, the chart's exact 3-vector
    Jacobian times the linear rows)."""
    return tasks.get(task.kind).casadi_jacobian(task, tool, rotation, velocity_jacobian)


def swivel_angle(sm: SelfMotion, shoulder: cs.SX, elbow: cs.SX, wrist: cs.SX) -> cs.SX:
    """The elbow's swivel angle about the shoulder-wrist line (phforce/core/self_motion.py):
    psi = atan2(|w| w . (a x d), |w|^2 a . d - (a . w)(d . w)), w = W - S, d = E - S."""
    a = cs.DM(sm.reference)
    w, d = wrist - shoulder, elbow - shoulder
    ww = cs.dot(w, w)
    num = cs.sqrt(ww) * cs.dot(w, cs.cross(a, d))
    return cs.atan2(num, ww * cs.dot(a, d) - cs.dot(a, w) * cs.dot(d, w))


def self_motion_coordinates(task: TaskSpec, q: cs.SX, points: Points) -> cs.SX:
    """The self-motion coordinates of ``task`` (empty for a non-redundant arm)."""
    rows = []
    for sm in task.self_motion:
        if sm.kind == "joint":
            rows.append(q[sm.index])
        else:
            rows.append(swivel_angle(sm, *(points[f][0] for f in sm.frames)))
    return cs.vertcat(*rows) if rows else cs.SX(0, 1)


def self_motion_jacobian(task: TaskSpec, q: cs.SX, points: Points) -> cs.SX:
    """d/dq of :func:`self_motion_coordinates`: the unit row of a joint angle; the swivel
    chart's exact gradient in the three origins times their stacked linear Jacobians."""
    n = q.shape[0]
    rows = []
    for sm in task.self_motion:
        if sm.kind == "joint":
            row = cs.SX.zeros(1, n)
            row[sm.index] = 1.0
            rows.append(row)
            continue
        p = cs.SX.sym("p", 9)
        grad = cs.jacobian(swivel_angle(sm, p[0:3], p[3:6], p[6:9]), p)
        at = cs.vertcat(*(points[f][0] for f in sm.frames))
        lin = cs.vertcat(*(points[f][1] for f in sm.frames))
        rows.append(cs.substitute(grad, p, at) @ lin)
    return cs.vertcat(*rows) if rows else cs.SX(0, n)


def task_jacobian(
    task: TaskSpec,
    tool: cs.SX,
    rotation: cs.SX | None,
    velocity_jacobian: cs.SX,
    q: cs.SX | None = None,
    points: Points | None = None,
) -> cs.SX:
    """J = dx/dq of :func:`task_coordinates`, its rows in the same order."""
    jn = natural_jacobian(task, tool, rotation, velocity_jacobian)
    if tuple(task.order) != tuple(range(len(task.coordinates))):
        jn = cs.vertcat(*[jn[i, :] for i in task.order])
    if not task.self_motion:
        return jn
    if q is None:
        raise ValueError("self-motion coordinates need the joint vector")
    return cs.vertcat(jn, self_motion_jacobian(task, q, points or {}))


def task_coordinates(
    task: TaskSpec,
    tool: cs.SX,
    rotation: cs.SX | None = None,
    q: cs.SX | None = None,
    points: Points | None = None,
) -> cs.SX:
    """x = [r; s] for ``task``: the natural coordinates reordered by ``task.order``, then the
    self-motion coordinates (which need ``q`` and the ``points`` they read).

    ``polar``: with d = tool - anchor in the task plane, r = |d| (constrained) and
    s = atan2(d_2, d_1) (free), the paper's choice for the planar elbow (section V).
    """
    xn = natural_coordinates(task, tool, rotation)
    if tuple(task.order) != tuple(range(len(task.coordinates))):
        xn = cs.vertcat(*[xn[i] for i in task.order])
    if not task.self_motion:
        return xn
    if q is None:
        raise ValueError("self-motion coordinates need the joint vector")
    return cs.vertcat(xn, self_motion_coordinates(task, q, points or {}))
