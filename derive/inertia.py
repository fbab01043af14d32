"""M(q) and g(q) from world-frame composite inertias (the CRBA in one frame), as CasADi SX.

Every quantity is expressed in the world (base) frame, spatial vectors angular part first:

* joint j's motion axis S_j = (z_j, o_j x z_j) for a revolute joint (axis z_j through the
  point o_j), (0, z_j) for a prismatic one;
* link b's inertia about the world origin as (m_b, h_b, K_b): mass, first moment m_b c_b
  (c_b its centre of mass) and second moment K_b = I_b - m_b [c_b]x^2 (I_b its rotational
  inertia about c_b), so that the spatial momentum of a twist (w, v) is
  (K w + h x v, m v - h x w);
* joint j's composite (m_j, h_j, K_j): the plain sums over the links the joint moves (no
  transforms: all are in one frame), and F_j = Ic_j S_j.

Then M_ij = S_i . F_j for joint i an ancestor of (or equal to) joint j, M_ji = M_ij, and
M_ij = 0 for joints on different branches; the gravity torque is
g_j = -g . (w_j x h_j + m_j v_j) with S_j = (w_j, v_j), the derivative of -sum_b m_b g . c_b
along q_j. The result equals adam-robotics' CRBA and RNEA gravity term (tests/test_inertia.py,
and Pinocchio's at derive time: derive/model.py, crosscheck_with_pinocchio).

kda needs dM[u] and grad_q <GM, M>; both are written out over these composites
(WorldDynamics.directional and .gradient, checked against CasADi's forward and reverse mode of
the same M in tests/test_inertia.py) rather than left to AD, which makes the emitted kda smaller
than adam's CRBA differentiated by CasADi (`python benchmarks/kernel_ops.py` counts both; the
generated files' stamps give the current counts). Used for the kernels path only: the closed
form (n = 2) simplifies better from adam's CRBA (derive/model.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as cs
import numpy as np


@dataclass
class WorldDynamics:
    """M(q) (n x n) and g(q) (n) of the composite-inertia form, SX of whatever the transforms
    were built from (here q with cos q, sin q as symbols: derive/model.py, TrigForm), and what
    their derivatives are built from: the axes S_j = (w_j, v_j), the composites (m_j, h_j, K_j),
    F_j and the tree of the actuated joints (``parent[j]``: the nearest actuated joint above j,
    or -1; ``ancestors[j]``: all of them)."""

    M: cs.SX
    gravity: cs.SX
    axes: list[tuple[cs.SX, cs.SX]]
    composites: list[tuple[cs.SX, cs.SX, cs.SX]]
    forces: list[tuple[cs.SX, cs.SX]]
    parent: list[int]
    ancestors: list[set[int]]
    _crosses: dict[tuple[int, int], tuple[cs.SX, cs.SX]] = field(default_factory=dict, repr=False)

    def _children(self, j: int) -> list[int]:
        return [k for k, p in enumerate(self.parent) if p == j]

    def _inertia_times(self, j: int, w: cs.SX, v: cs.SX) -> tuple[cs.SX, cs.SX]:
        return _momentum(*self.composites[j], w, v)

    def _axis_cross(self, i: int, k: int) -> tuple[cs.SX, cs.SX]:
        """S_i x S_k (motion cross product), built once for directional and gradient alike."""
        key = (i, k)
        if key not in self._crosses:
            wi, vi = self.axes[i]
            wk, vk = self.axes[k]
            self._crosses[key] = (cs.cross(wi, wk), cs.cross(wi, vk) + cs.cross(vi, wk))
        return self._crosses[key]

    def _composite_rate(self, c: int) -> tuple[cs.SX, cs.SX]:
        """The rate (h', K') of joint c's composite under its own twist S_c = (w, v) (per unit
        q_c rate): h' = w x h + m v, K' = P + P' + 2 (h . v) 1 - v h' - h v' with P = [w]x K
        (K' is symmetric: its upper triangle is built and mirrored)."""
        m, h, k = self.composites[c]
        w, v = self.axes[c]
        pm = cs.skew(w) @ k
        hv = 2 * cs.dot(h, v)
        rate = cs.SX.zeros(3, 3)
        for a in range(3):
            for b in range(a, 3):
                e = pm[a, b] + pm[b, a] - v[a] * h[b] - h[a] * v[b] + (hv if a == b else 0.0)
                rate[a, b] = e
                rate[b, a] = e
        return cs.cross(w, h) + m * v, rate

    def directional(self, u: cs.SX) -> cs.SX:
        """dM[u] = sum_k u_k dM/dq_k: for joint i above or equal to j, with T_i(j) the sum of
        u_k (S_i x S_k) over the joints k below i down to j (= S_i x (V_j - V_i), V the sums of
        u_k S_k) and B_j the sum over the joints c below j of u_c times the rate of c's
        composite under S_c (_composite_rate),
        dM[u]_ij = T_i(j) . F_j + S_i . (B_j S_j)."""
        n = len(self.axes)
        z3 = cs.SX.zeros(3, 1)
        order = _topological(self.parent)
        b_h: list[cs.SX] = [z3] * n
        b_k: list[cs.SX] = [cs.SX.zeros(3, 3)] * n
        for j in reversed(order):
            for c in self._children(j):
                h_rate, k_rate = self._composite_rate(c)
                b_h[j] = b_h[j] + b_h[c] + u[c] * h_rate
                b_k[j] = b_k[j] + b_k[c] + u[c] * k_rate
        out = cs.SX.zeros(n, n)
        for i in range(n):
            rel: dict[int, tuple[cs.SX, cs.SX]] = {i: (z3, z3)}
            for j in order:  # T_i(j) = T_i(parent j) + u_j (S_i x S_j), j below i
                if i in self.ancestors[j]:
                    cw, cv = self._axis_cross(i, j)
                    pw, pv = rel[self.parent[j]]
                    rel[j] = (pw + u[j] * cw, pv + u[j] * cv)
            wi, vi = self.axes[i]
            for j, (tw, tv) in rel.items():
                w, v = self.axes[j]
                bw = b_k[j] @ w + cs.cross(b_h[j], v)
                bv = -cs.cross(b_h[j], w)
                e = cs.dot(wi, bw) + cs.dot(vi, bv)
                if j != i:
                    e += cs.dot(tw, self.forces[j][0]) + cs.dot(tv, self.forces[j][1])
                out[i, j] = e
                out[j, i] = e
        return out

    def gradient(self, gm: cs.SX) -> cs.SX:
        """grad_q <GM, M> (GM taken symmetric, (GM + GM')/2): with R_i(k) = sum of GM_ij F_j over
        j at or below k and P_i(k) = sum of GM_ij S_j over j above k,
        grad_k = 2 sum over i above k of (S_i x S_k) . (R_i(k) + Ic_k P_i(k))."""
        n = len(self.axes)
        gs = 0.5 * (gm + gm.T)
        z3 = cs.SX.zeros(3, 1)
        order = _topological(self.parent)
        grad = []
        below: dict[tuple[int, int], tuple[cs.SX, cs.SX]] = {}
        above: dict[tuple[int, int], tuple[cs.SX, cs.SX]] = {}
        for i in range(n):
            for k in reversed(order):  # R_i(k) = GM_ik F_k + sum over k's children c of R_i(c)
                fa, fl = self.forces[k]
                ra, rl = gs[i, k] * fa, gs[i, k] * fl
                for c in self._children(k):
                    ra, rl = ra + below[i, c][0], rl + below[i, c][1]
                below[i, k] = (ra, rl)
            for k in order:  # P_i(k) = P_i(parent) + GM_i,parent S_parent
                p = self.parent[k]
                if p < 0:
                    above[i, k] = (z3, z3)
                else:
                    w, v = self.axes[p]
                    above[i, k] = (above[i, p][0] + gs[i, p] * w, above[i, p][1] + gs[i, p] * v)
        for k in range(n):
            total = cs.SX(0.0)
            for i in sorted(self.ancestors[k]):
                ia, il = self._inertia_times(k, *above[i, k])
                cw, cv = self._axis_cross(i, k)
                total += cs.dot(cw, below[i, k][0] + ia) + cs.dot(cv, below[i, k][1] + il)
            grad.append(2 * total)
        return cs.vertcat(*grad)


def _topological(parent: list[int]) -> list[int]:
    """The joints, each after its parent."""
    order: list[int] = []
    todo = [j for j, p in enumerate(parent) if p < 0]
    while todo:
        j = todo.pop(0)
        order.append(j)
        todo.extend(k for k, p in enumerate(parent) if p == j)
    return order


def _momentum(m: cs.SX, h: cs.SX, k: cs.SX, w: cs.SX, v: cs.SX) -> tuple[cs.SX, cs.SX]:
    """Ic S for the inertia (m, h, K) and the twist S = (w, v): (K w + h x v, m v - h x w)."""
    return k @ w + cs.cross(h, v), m * v - cs.cross(h, w)


def _arr(x: Any) -> Any:
    return x.array if hasattr(x, "array") else x


def joint_axis(joint: Any) -> cs.SX:
    """An adam joint's axis (in its own frame) as a 3 x 1 SX."""
    axis = _arr(joint.axis)
    return cs.reshape(axis if isinstance(axis, cs.SX) else cs.SX(axis), 3, 1)


def _link_inertial(link: Any) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(mass, centre of mass, rotational inertia about it) in the link's frame, from adam's 6 x 6
    spatial inertia at the link origin ([m 1, m Sc'; m Sc, I + m Sc Sc'], linear part first);
    None for a massless link."""
    i6 = np.array(cs.DM(_arr(link.spatial_inertia())))
    mass = float(i6[0, 0])
    if mass == 0.0:
        return None
    m_sc = i6[3:, :3]
    com = np.array([m_sc[2, 1], m_sc[0, 2], m_sc[1, 0]]) / mass
    sc = np.array([[0.0, -com[2], com[1]], [com[2], 0.0, -com[0]], [-com[1], com[0], 0.0]])
    return mass, com, i6[3:, 3:] + mass * sc @ sc


def world_dynamics(kd: Any, q: cs.SX, gravity: tuple[float, ...]) -> WorldDynamics:
    """M(q) (the CRBA) and g(q) of adam's model ``kd`` for the actuated joints q (module doc).

    Walks adam's joint tree from the root: every link's homogeneous transform (joints not in
    the spec's list held at 0, as adam does), each actuated joint's world axis, and the actuated
    joints above each link.
    """
    algos = kd.rbdalgos
    model = algos.model
    n = q.shape[0]
    _, qa = algos._convert_to_arraylike(cs.SX.eye(4), q)
    children: dict[str, list[Any]] = {}
    for joint in model.joints.values():
        children.setdefault(joint.parent, []).append(joint)
    pose: dict[str, cs.SX] = {algos.root_link: cs.SX.eye(4)}
    above: dict[str, list[int]] = {algos.root_link: []}
    axes: dict[int, tuple[cs.SX, cs.SX]] = {}
    todo = [algos.root_link]
    while todo:
        parent = todo.pop()
        for joint in children.get(parent, []):
            qj = qa[..., joint.idx] if joint.idx is not None else algos.math.zeros_like(qa[..., 0])
            h = pose[parent] @ _arr(joint.homogeneous(q=qj))
            pose[joint.child] = h
            chain = above[parent]
            if joint.idx is not None:
                z = h[:3, :3] @ joint_axis(joint)
                if joint.type == "prismatic":
                    axes[joint.idx] = (cs.SX.zeros(3, 1), z)
                else:  # revolute, continuous
                    axes[joint.idx] = (z, cs.cross(h[:3, 3], z))
                chain = [*chain, joint.idx]
            above[joint.child] = chain
            todo.append(joint.child)
    mass = [cs.SX(0.0) for _ in range(n)]
    first = [cs.SX.zeros(3, 1) for _ in range(n)]
    second = [cs.SX.zeros(3, 3) for _ in range(n)]
    for name, link in model.links.items():
        inertial = _link_inertial(link) if name in pose else None
        if inertial is None or not above[name]:
            continue
        m, com, rot_inertia = inertial
        rot, origin = pose[name][:3, :3], pose[name][:3, 3]
        c_w = origin + rot @ cs.DM(com)
        sc = cs.skew(c_w)
        k = rot @ cs.DM(rot_inertia) @ rot.T - m * (sc @ sc)
        for j in above[name]:
            mass[j] += m
            first[j] += m * c_w
            second[j] += k
    ancestors: dict[int, set[int]] = {j: set() for j in range(n)}
    for chain in above.values():
        for pos, j in enumerate(chain):
            ancestors[j].update(chain[:pos])
    if set(axes) != set(range(n)):
        raise ValueError(f"joints {sorted(set(range(n)) - set(axes))} are not in adam's tree")
    parent = [-1] * n
    for chain in above.values():
        for pos, j in enumerate(chain):
            parent[j] = chain[pos - 1] if pos > 0 else -1
    mm = cs.SX.zeros(n, n)
    grav = cs.DM(list(gravity))
    g, forces = [], []
    for j in range(n):
        w, v = axes[j]
        f_ang, f_lin = _momentum(mass[j], first[j], second[j], w, v)
        forces.append((f_ang, f_lin))
        for i in sorted(ancestors[j] | {j}):
            wi, vi = axes[i]
            mm[i, j] = cs.dot(wi, f_ang) + cs.dot(vi, f_lin)
            mm[j, i] = mm[i, j]
        g.append(-cs.dot(grav, cs.cross(w, first[j]) + mass[j] * v))
    return WorldDynamics(
        M=mm,
        gravity=cs.vertcat(*g),
        axes=[axes[j] for j in range(n)],
        composites=list(zip(mass, first, second, strict=True)),
        forces=forces,
        parent=parent,
        ancestors=[ancestors[j] for j in range(n)],
    )
