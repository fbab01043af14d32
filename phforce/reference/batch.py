"""The NumPy/Pinocchio reference vectorised over N states: every model term of
:meth:`phforce.reference.model.Reference.terms` (x, J and dJ/dq of the task, M and dM/dq, A = J M^-1
J', T = sqrtm(A) and dT/dq, p, pi, dpi/dq, C_skew, C_sym, g, cond(A)) as arrays with a leading axis
N, for ``phforce verify``'s batched checks (:mod:`phforce.check.proofcheck`). Like the per-state
reference it shares no code with the CasADi path: Pinocchio's kinematics per state (or a vectorised
tree pass), the task charts' batch forms (phforce/tasks/), everything else NumPy on stacked arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, cast

import numpy as np

from phforce import tasks
from phforce.core.errors import PhforceError
from phforce.reference.model import Reference
from phforce.tasks.base import skew_batch as _skew_batch


@dataclass
class BatchTerms:
    """The reference's model terms at N states (leading axis N; derivative index last)."""

    x: np.ndarray  # (N, n)
    J: np.ndarray  # (N, n, n)
    dJ: np.ndarray  # (N, n, n, n): dJ/dq_j in [..., j]
    M: np.ndarray
    dM: np.ndarray  # (N, n, n, n)
    Minv: np.ndarray
    A: np.ndarray
    T: np.ndarray
    dT: np.ndarray  # (N, n, n, n)
    p: np.ndarray  # (N, n)
    pi: np.ndarray
    dpi_dq: np.ndarray  # (N, n, n)
    dKE_dq: np.ndarray  # (N, n): dKE/dq at fixed p
    C_skew: np.ndarray
    C_sym: np.ndarray
    g: np.ndarray | None = None  # (N, n): the gravity torque the laws add (zeros: none)
    cond_A: np.ndarray | None = None  # (N,): cond(A), 2-norm (the scaled tolerances)


def _tr(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def _mv(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product."""
    return np.einsum("...ij,...j->...i", a, v)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors on axis -2 (the other axes broadcast)."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-2)


def _motion_cross_matrices(s: np.ndarray) -> np.ndarray:
    """crm(s), the 6 x 6 matrix of s x (motion cross product, Pinocchio's [linear; angular]
    order), for every motion s on the last axis: (..., 6) -> (..., 6, 6)."""
    out = np.zeros((*s.shape[:-1], 6, 6))
    for blk, (r, c) in ((s[..., 3:], (0, 0)), (s[..., :3], (0, 3)), (s[..., 3:], (3, 3))):
        x, y, z = blk[..., 0], blk[..., 1], blk[..., 2]
        out[..., r + 0, c + 1], out[..., r + 0, c + 2] = -z, y
        out[..., r + 1, c + 0], out[..., r + 1, c + 2] = z, -x
        out[..., r + 2, c + 0], out[..., r + 2, c + 1] = -y, x
    return out


def _revolute_axis(joint: Any) -> np.ndarray | None:
    """The unit axis (joint frame) of a revolute Pinocchio joint model, else None."""
    name = joint.shortname()
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return np.eye(3)["XYZ".index(name[-1])]
    if name == "JointModelRevoluteUnaligned":
        axis = np.asarray(joint.extract().axis, dtype=float)
        return axis / np.linalg.norm(axis)
    return None


def _tree_kinematics(model: Any, qf: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """Forward kinematics of a tree of revolute joints on arrays (N configurations qf (N, nv)),
    from the model's constant joint placements and body inertias: per joint (velocity order)
    the world rotation (N, nv, 3, 3) and origin (N, nv, 3), the world-frame motion subspace
    S_k = [p_k x w_k; w_k] in column k (N, 6, nv) and the world-frame composite inertia Ic_k
    (N, nv, 6, 6, Pinocchio's Inertia.matrix() at the world origin). None when a joint is not
    revolute (the caller then asks Pinocchio per sample)."""
    m = model
    N, nv = qf.shape
    axes: list[np.ndarray | None] = [None]
    axes += [_revolute_axis(m.joints[j]) for j in range(1, m.njoints)]
    if any(a is None for a in axes[1:]) or m.nq != nv:
        return None
    rot = np.empty((N, m.njoints, 3, 3))
    org = np.empty((N, m.njoints, 3))
    rot[:, 0], org[:, 0] = np.eye(3), 0.0
    sub = np.empty((N, 6, nv))
    body = np.zeros((N, m.njoints, 6, 6))
    for j in range(1, m.njoints):
        par, xp, a = m.parents[j], m.jointPlacements[j], cast(np.ndarray, axes[j])
        th = qf[:, m.joints[j].idx_q]
        k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        motion = (
            np.eye(3) + np.sin(th)[:, None, None] * k + (1 - np.cos(th))[:, None, None] * (k @ k)
        )
        rot[:, j] = rot[:, par] @ (np.asarray(xp.rotation) @ motion)
        org[:, j] = org[:, par] + rot[:, par] @ np.asarray(xp.translation)
        w = rot[:, j] @ a
        v = np.cross(org[:, j], w)
        col = m.joints[j].idx_v
        sub[:, :3, col], sub[:, 3:, col] = v, w
        y = m.inertias[j]
        c = org[:, j] + rot[:, j] @ np.asarray(y.lever)
        cx = _skew_batch(c)
        mass = float(y.mass)
        eye = np.eye(3)
        body[:, j, :3, :3] = mass * eye
        body[:, j, :3, 3:] = -mass * cx
        body[:, j, 3:, :3] = mass * cx
        body[:, j, 3:, 3:] = rot[:, j] @ np.asarray(y.inertia) @ _tr(rot[:, j]) - mass * cx @ cx
    for j in range(m.njoints - 1, 0, -1):
        if m.parents[j] > 0:
            body[:, m.parents[j]] += body[:, j]
    order = np.empty(nv, dtype=int)
    for j in range(1, m.njoints):
        order[m.joints[j].idx_v] = j
    return rot[:, order], org[:, order], sub, body[:, order]


def _pinocchio_batch(
    ref: Reference, q: np.ndarray, progress: Callable[[int], None] | None = None
) -> dict[str, np.ndarray]:
    """Per sample, the Pinocchio quantities of Reference.kinematics, Reference.mass and
    Reference.gravity from one CRBA pass (world convention) and the tool frame's placement:
    M (N, n, n), the joints' world-frame motion subspaces S_k (``data.J``) and the world-frame
    composite inertias Ic_k (``data.oYcrb``). The derivatives follow on arrays from the spatial
    algebra of a kinematic tree (another algorithm than Reference.mass's RNEA derivatives and
    Reference.kinematics's Jacobian time variations; equal to them to rounding):

    * dS_k/dq_j = S_j x S_k for j an ancestor of k (else 0);
    * for a an ancestor (or a) of b, M_ab = S_a' Ic_b S_b and dM_ab/dq_k = S_a' (S_k x* Ic_b S_b)
      for k on the path after a up to b, S_a' (S_k x* Ic_k - Ic_k S_k x) S_b for k below b,
      else 0;
    * g_a = S_a' Ic_a [-gravity; 0] (the generalized gravity) when the spec compensates gravity.

    Returns M, dM/dq (N, n, n, n; d/dq_j last), g (N, n) and, for the task kinds whose chart
    is vectorised (TaskKind.vectorised), the tool position ``e`` (N, 3) and rotation ``R``
    (N, 3, 3), the linear and angular Jacobians ``je``, ``jw`` (N, 3, n; at the tool origin,
    axes of the task frame) and their derivatives ``he``, ``dw`` (N, 3, n, n; d/dq_j last)."""
    import pinocchio as pin

    model, n = ref.model, ref.n
    model0, data0 = getattr(ref, "model0", model), getattr(ref, "data0", ref.data)
    kin = tasks.get(ref.spec.task.kind).vectorised
    grav = bool(getattr(ref.spec, "gravity_compensation", False)) and hasattr(ref, "gravity")
    N = len(q)
    idx = np.array(ref.idx)
    nv = model.nv
    sel = slice(None) if np.array_equal(idx, np.arange(nv)) else idx  # the spec's joints
    # the joint of each velocity index, and anc[a, b]: joint a is b or an ancestor of b
    joint_of = [0] * nv
    for jid in range(1, model0.njoints):
        joint_of[model0.joints[jid].idx_v] = jid
    anc = np.zeros((nv, nv), dtype=bool)
    for jid in range(1, model0.njoints):
        a = jid
        while a > 0:
            anc[model0.joints[a].idx_v, model0.joints[jid].idx_v] = True
            a = model0.parents[a]
    ee = ref.ee
    pos = np.empty((N, 3))
    rot = np.empty((N, 3, 3))
    mass = np.empty((N, nv, nv))
    sub = np.empty((N, 6, nv))  # S_k in column k
    inertia = np.empty((N, nv, 6, 6))  # Ic_k
    qf = np.zeros(nv)
    every = max(1, N // 100)
    crba, place, world = pin.crba, pin.updateFramePlacement, pin.Convention.WORLD
    qfull = np.zeros((N, nv))
    qfull[:, idx] = q
    tree = _tree_kinematics(model0, qfull)
    if tree is not None:  # revolute joints: the same quantities on arrays
        jrot, jorg, sub, inertia = tree
        fr = model0.frames[ee]
        jv = model0.joints[fr.parentJoint].idx_v
        rot = jrot[:, jv] @ np.asarray(fr.placement.rotation)
        pos = jorg[:, jv] + jrot[:, jv] @ np.asarray(fr.placement.translation)
        if progress is not None:
            progress(N)
    for i in range(N if tree is None else 0):
        qf[idx] = q[i]
        mass[i] = crba(model0, data0, qf, world)
        sub[i] = data0.J
        yc = data0.oYcrb
        ic = inertia[i]
        for k in range(nv):
            ic[k] = yc[joint_of[k]].matrix()
        if kin:
            placement = place(model0, data0, ee)
            pos[i] = placement.translation
            rot[i] = placement.rotation
        if progress is not None and (i + 1) % every == 0:
            progress(i + 1)
    st = _tr(sub)  # (N, nv, 6): S_k in row k
    # cross[i, k, :, b] = S_k x S_b, and with S_a' (S_k x* f) = -(S_k x S_a)' f:
    # d2[i, k, a, b] = S_a' (S_k x* Ic_b S_b) = -(S_k x S_a)' Ic_b S_b and
    # d3[i, k, a, b] = S_a' (S_k x* Ic_k - Ic_k S_k x) S_b = -(P + P')[a, b],
    # P = (S_k x S_a)' Ic_k S_b
    cross = _motion_cross_matrices(st) @ sub[:, None]  # (N, k, 6, b)
    ics = inertia @ sub[:, None]  # (N, k, 6, b): Ic_k S_b
    momentum = np.einsum("nbxb->nxb", ics)  # (N, 6, b): Ic_b S_b
    d2 = -(_tr(cross) @ momentum[:, None])
    d3 = _tr(cross) @ ics
    d3 = -(d3 + _tr(d3))
    k_, a_, b_ = np.meshgrid(range(nv), range(nv), range(nv), indexing="ij")
    up = anc[a_, b_]  # a is b or its ancestor
    if tree is not None:  # M_ab = S_a' Ic_b S_b for a an ancestor of b (CRBA, on arrays)
        mass = (st @ momentum) * anc
    mass = np.triu(mass) + _tr(np.triu(mass, 1))
    on_path = up & anc[k_, b_] & ~anc[k_, a_]
    below = up & anc[b_, k_] & (k_ != b_)
    dm = d2 * on_path + d3 * below  # upper half (a ancestor of b), [i, k, a, b]
    dm = dm + _tr(dm) * (a_ != b_)  # the symmetric half (anc is a partial order: disjoint)
    out = {
        "M": mass[:, sel][:, :, sel],
        "dM": np.moveaxis(dm, 1, 3)[:, sel][:, :, sel][..., sel],  # [i, a, b, k] = dM_ab/dq_k
        "g": np.zeros((N, n)),
    }
    if grav:
        a0 = np.concatenate([-np.asarray(model.gravity.linear), np.zeros(3)])
        out["g"] = np.einsum("nkx,nkxy,y->nk", st, inertia, a0)[:, sel]
    if kin:
        sup = anc[:, model0.joints[model0.frames[ee].parentJoint].idx_v]  # joints moving the tool
        sm = sub * sup  # (N, 6, k): the tool's world-frame Jacobian
        pcol = pos[:, :, None]
        ang = sm[:, 3:]
        lin = sm[:, :3] - _cross_rows(pcol, ang)  # v + w x p
        # ds[i, j, :, k] = dS_k/dq_j = S_j x S_k (j an ancestor of k, both moving the tool)
        ds = cross * (anc & sup[None, :] & sup[:, None])[None, :, None, :]
        dang = ds[:, :, 3:]
        # d(v_k + w_k x p)/dq_j = dv_k + dw_k x p + w_k x dp/dq_j, dp/dq_j = lin_j
        dlin = (
            ds[:, :, :3]
            - _cross_rows(pcol[:, None], dang)
            + _cross_rows(ang[:, None], _tr(lin)[:, :, :, None])
        )
        # the task frame is fixed to the base (Reference checks it): its placement at any q
        pin.framesForwardKinematics(model, ref.data, qf)
        fid = getattr(ref, "frame", ref.base)
        rb, pb = ref.data.oMf[fid].rotation, ref.data.oMf[fid].translation
        out["e"] = (pos - pb) @ rb
        out["R"] = np.einsum("ba,nbc->nac", rb, rot)
        out["je"] = np.einsum("ba,nbj->naj", rb, lin[:, :, sel])
        out["jw"] = np.einsum("ba,nbj->naj", rb, ang[:, :, sel])
        he = np.moveaxis(dlin, 1, 3)[:, :, sel][..., sel]  # (N, 3, k, j)
        dw = np.moveaxis(dang, 1, 3)[:, :, sel][..., sel]
        out["he"] = np.einsum("ba,nbjk->najk", rb, he)
        out["dw"] = np.einsum("ba,nbjk->najk", rb, dw)
    return out


def _task_batch(
    ref: Reference, q: np.ndarray, raw: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, J, dJ at every sample, in the spec's order (r first): a vectorised kind's batch chart
    (TaskKind.batch_chart, phforce/tasks/) on arrays, any other by Reference.task per sample."""
    kind = tasks.get(ref.spec.task.kind)
    if not kind.vectorised:
        rows = [ref.task(qi) for qi in q]
        x, jac, djac = (np.array([r[k] for r in rows]) for k in range(3))
        return x, jac, djac
    x, J, dJ = kind.batch_chart(ref, raw)
    order = list(getattr(ref, "order", range(x.shape[1])))
    x, J, dJ = x[:, order], J[:, order], dJ[:, order]
    if not getattr(ref.spec.task, "self_motion", ()):
        return x, J, dJ
    rows = [ref.self_motion(qi) for qi in q]  # redundant arms: the self-motion rows per sample
    return (
        np.concatenate([x, np.array([r[0] for r in rows])], axis=1),
        np.concatenate([J, np.array([r[1] for r in rows])], axis=1),
        np.concatenate([dJ, np.array([r[2] for r in rows])], axis=1),
    )


def reference_batch(
    ref: Reference,
    q: np.ndarray,
    qdot: np.ndarray,
    progress: Callable[[int], None] | None = None,
) -> BatchTerms:
    """Every model term of Reference.terms at N states, vectorised: T by eigendecomposition
    (eq 42), dT/dq by the Sylvester identity, pi (eq 5), dpi/dq, C_skew (eq 7), C_sym (eq 8).
    Evaluated in blocks of REFERENCE_BLOCK states (the per-state arrays stay in cache)."""
    N = len(q)
    if N > REFERENCE_BLOCK:
        parts = []
        for a in range(0, N, REFERENCE_BLOCK):
            b = min(N, a + REFERENCE_BLOCK)
            step = None if progress is None else (lambda i, a=a: progress(a + i))
            parts.append(_reference_block(ref, q[a:b], qdot[a:b], step))
        return BatchTerms(
            *(  # type: ignore[arg-type]  # mypy cannot match a generator to the fields
                None
                if getattr(parts[0], f.name) is None
                else np.concatenate([getattr(t, f.name) for t in parts])
                for f in fields(BatchTerms)
            )
        )
    return _reference_block(ref, q, qdot, progress)


#: States per block of :func:`reference_batch`.
REFERENCE_BLOCK = 2048


def _reference_block(
    ref: Reference,
    q: np.ndarray,
    qdot: np.ndarray,
    progress: Callable[[int], None] | None = None,
) -> BatchTerms:
    """:func:`reference_batch` on one block of states."""
    raw = _pinocchio_batch(ref, q, progress)
    M, dM = raw["M"], raw["dM"]
    x, J, dJ = _task_batch(ref, q, raw)
    Minv = np.linalg.inv(M)
    A = J @ Minv @ _tr(J)
    A = 0.5 * (A + _tr(A))
    lam, vec = np.linalg.eigh(A)
    if np.any(lam[:, 0] <= 0):
        raise PhforceError("A = J M^-1 J' is not positive definite at a sampled state")
    s = np.sqrt(lam)
    T = (vec * s[:, None, :]) @ _tr(vec)
    denom = s[:, :, None] + s[:, None, :]
    # all j at once, (N, j, n, n): with K = M^-1 J', dA_j = dJ_j K + (dJ_j K)' - K' dM_j K
    K = (Minv @ _tr(J))[:, None]
    X = np.moveaxis(dJ, -1, 1) @ K
    dA = X + _tr(X) - _tr(K) @ np.moveaxis(dM, -1, 1) @ K
    V = vec[:, None]
    dT = np.moveaxis(V @ ((_tr(V) @ dA @ V) / denom[:, None]) @ _tr(V), 1, -1)
    Jinv = np.linalg.inv(J)
    Jinv_t = _tr(Jinv)
    p = _mv(M, qdot)
    w = _mv(Jinv_t, p)
    pi = _mv(T, w)
    TJt = T @ Jinv_t
    # dpi[:, :, j] = dT_j w - T J^-T dJ_j' w, all j at once
    wc = w[:, None, :, None]
    dpi = (np.moveaxis(dT, -1, 1) @ wc)[..., 0] - (
        TJt[:, None] @ (_tr(np.moveaxis(dJ, -1, 1)) @ wc)
    )[..., 0]
    dpi = _tr(dpi)
    C_skew = TJt @ _tr(dpi) - dpi @ Jinv @ T
    C_sym = TJt @ ref.B @ Jinv @ T
    dke = -0.5 * np.einsum("na,nabj,nb->nj", qdot, dM, qdot)
    cond_a = lam[:, -1] / lam[:, 0]
    return BatchTerms(
        x, J, dJ, M, dM, Minv, A, T, dT, p, pi, dpi, dke, C_skew, C_sym, raw["g"], cond_a
    )
