"""An independent NumPy + Pinocchio reference of the model and of both control laws.

It shares no code with the CasADi path (phforce.derive): M(q) and its exact derivatives come from
Pinocchio's CRBA and RNEA derivatives, the gravity torque g(q) from Pinocchio's generalized
gravity, the tool Jacobians (linear and angular) and their exact derivatives from Pinocchio's
frame Jacobian and its time variation, T from a symmetric eigendecomposition (not the closed
form), dT/dq from the Sylvester identity in the eigenbasis (method notes), and C_skew from eq 7.

Task coordinates (any n; x reordered so that the constrained r come first): each task kind's
NumPy chart (``reference_chart`` in phforce/tasks/<kind>.py), an implementation of its own
beside the kind's CasADi chart, on the Pinocchio kinematics here (:meth:`Reference.kinematics`)
and, for charts of the tool position x = h(e), the second-order forward-mode "jet" (:class:`Jet`)
and :meth:`Reference.compose`; the pose kind's rotation vector phi = log(R_ref' R) uses
:func:`so3_log` and :func:`so3_jl_inv` (phi' = Jl^-1(phi) omega, with the exact derivative of
Jl^-1, each with its own series branch near phi = 0; the CasADi path uses a different formula:
asin(|v|)/|v| v of the skew part v of R_ref' R);
* self-motion coordinates (phforce/core/self_motion.py) after them: a joint angle (unit row), and
  the swivel angle from the normalised shoulder-wrist axis u = w/|w| and the projections
  a - (a.u) u, d - (d.u) u (the CasADi path uses an unnormalised, division-free form), with
  jets over the three link origins composed with their Pinocchio Jacobians and Hessians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from phforce import tasks
from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec

#: Below this rotation angle (rad) the chart's coefficients use their Taylor series.
SERIES_ANGLE = 0.05


class Jet:
    """A scalar with its exact gradient and Hessian in k inputs (second-order forward mode)."""

    __slots__ = ("v", "g", "h")

    def __init__(self, v: float, g: np.ndarray, h: np.ndarray) -> None:
        self.v, self.g, self.h = float(v), g, h

    @staticmethod
    def inputs(values: np.ndarray) -> list[Jet]:
        """Independent variables: one jet per entry of ``values``."""
        k = len(values)
        return [Jet(v, np.eye(k)[i], np.zeros((k, k))) for i, v in enumerate(values)]

    def _lift(self, o: Jet | float) -> Jet:
        if isinstance(o, Jet):
            return o
        return Jet(o, np.zeros_like(self.g), np.zeros_like(self.h))

    def __add__(self, o: Jet | float) -> Jet:
        o = self._lift(o)
        return Jet(self.v + o.v, self.g + o.g, self.h + o.h)

    def __sub__(self, o: Jet | float) -> Jet:
        o = self._lift(o)
        return Jet(self.v - o.v, self.g - o.g, self.h - o.h)

    def __mul__(self, o: Jet | float) -> Jet:
        o = self._lift(o)
        gg = np.outer(self.g, o.g)
        return Jet(
            self.v * o.v, self.v * o.g + o.v * self.g, self.v * o.h + o.v * self.h + gg + gg.T
        )

    def _unary(self, f: float, d1: float, d2: float) -> Jet:
        return Jet(f, d1 * self.g, d1 * self.h + d2 * np.outer(self.g, self.g))

    def inv(self) -> Jet:
        """1 / self."""
        return self._unary(1.0 / self.v, -1.0 / self.v**2, 2.0 / self.v**3)

    def sqrt(self) -> Jet:
        """sqrt(self)."""
        r = np.sqrt(self.v)
        return self._unary(r, 0.5 / r, -0.25 / (r * self.v))

    @staticmethod
    def atan2(y: Jet, x: Jet) -> Jet:
        """atan2(y, x) with exact first and second derivatives."""
        r2 = x.v * x.v + y.v * y.v
        fy, fx = x.v / r2, -y.v / r2
        fyy, fxx, fxy = -2 * x.v * y.v / r2**2, 2 * x.v * y.v / r2**2, (y.v**2 - x.v**2) / r2**2
        xy = np.outer(x.g, y.g)
        h = (
            fy * y.h
            + fx * x.h
            + fyy * np.outer(y.g, y.g)
            + fxx * np.outer(x.g, x.g)
            + fxy * (xy + xy.T)
        )
        return Jet(np.arctan2(y.v, x.v), fy * y.g + fx * x.g, h)


def _dot(a: list[Jet], b: list[Jet]) -> Jet:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: list[Jet], b: list[Jet]) -> list[Jet]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def swivel_jet(points: np.ndarray, reference: np.ndarray) -> Jet:
    """The swivel angle of the link origins ``points`` = [S; E; W] (9), with its exact gradient
    and Hessian in them: with u = (W - S)/|W - S|, the angle from a - (a.u) u to
    d - (d.u) u (d = E - S, a the unit reference axis) about u."""
    p = Jet.inputs(np.asarray(points, dtype=float))
    s, e, w = p[0:3], p[3:6], p[6:9]
    axis = [wi - si for wi, si in zip(w, s, strict=True)]
    inv_len = _dot(axis, axis).sqrt().inv()
    u = [c * inv_len for c in axis]
    d = [ei - si for ei, si in zip(e, s, strict=True)]
    a = [Jet(float(v), np.zeros(9), np.zeros((9, 9))) for v in reference]
    au, du = _dot(a, u), _dot(d, u)
    a_perp = [ai - au * ui for ai, ui in zip(a, u, strict=True)]
    d_perp = [di - du * ui for di, ui in zip(d, u, strict=True)]
    return Jet.atan2(_dot(u, _cross(a_perp, d_perp)), _dot(a_perp, d_perp))


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x, the cross-product matrix."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def so3_log(r: np.ndarray) -> np.ndarray:
    """The rotation vector phi of a rotation matrix (|phi| < pi), series branch near 0."""
    c = np.clip(0.5 * (np.trace(r) - 1.0), -1.0, 1.0)
    w = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    sn = np.linalg.norm(w)
    theta = np.arctan2(sn, c)
    if theta < SERIES_ANGLE:
        t2 = theta * theta
        k = 1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0 + 31.0 * t2**3 / 15120.0  # theta / sin(theta)
    else:
        k = theta / sn
    return k * w


def so3_jl_inv(phi: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Jl^-1(phi) = I - [phi]x / 2 + beta [phi]x^2 (phi' = Jl^-1 omega for R' R^T = [omega]x),
    with beta(theta) = 1/theta^2 - (1 + cos theta) / (2 theta sin theta) and beta'(theta)/theta."""
    theta = float(np.linalg.norm(phi))
    t2 = theta * theta
    if theta < SERIES_ANGLE:
        beta = 1 / 12 + t2 / 720 + t2**2 / 30240 + t2**3 / 1209600
        dbeta = 1 / 360 + t2 / 7560 + t2**2 / 201600 + t2**3 / 5987520  # beta'(theta) / theta
    else:
        sn, cs_ = np.sin(theta), np.cos(theta)
        beta = 1 / t2 - (1 + cs_) / (2 * theta * sn)
        # d/dtheta of (1 + c) / (2 theta s) is (-theta s^2 - (1 + c)(s + theta c)) / (2 theta^2 s^2)
        dq = (-sn * theta * sn - (1 + cs_) * (sn + theta * cs_)) / (2 * t2 * sn * sn)
        dbeta = (-2 / (t2 * theta) - dq) / theta
    p = skew(phi)
    return np.eye(3) - 0.5 * p + beta * p @ p, beta, dbeta


@dataclass
class Terms:
    """Model terms at one state (q, qdot); see the method notes for definitions."""

    x: np.ndarray  # [r; s]
    J: np.ndarray  # dx/dq
    dJ: np.ndarray  # dJ/dq_j in dJ[:, :, j]
    M: np.ndarray
    dM: np.ndarray  # dM/dq_j in dM[:, :, j]
    A: np.ndarray  # J M^-1 J'
    T: np.ndarray  # sqrt(A) (eq 24)
    dT: np.ndarray  # dT/dq_j in dT[:, :, j]
    p: np.ndarray  # M qdot
    pi: np.ndarray  # T J^-T p (eq 5)
    dpi_dq: np.ndarray  # partial of pi in q at fixed p
    C_skew: np.ndarray  # eq 7
    C_sym: np.ndarray  # eq 8


def sqrtm_spd(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SPD square root by eigendecomposition (eq 42): returns (T, eigenvalues, eigenvectors)."""
    lam, vec = np.linalg.eigh(0.5 * (a + a.T))
    if lam[0] <= 0:
        raise PhforceError(f"A is not positive definite (smallest eigenvalue {lam[0]:.3g})")
    return (vec * np.sqrt(lam)) @ vec.T, lam, vec


def dsqrtm_spd(lam: np.ndarray, vec: np.ndarray, da: np.ndarray) -> np.ndarray:
    """Derivative of sqrt(A) along dA: solves T X + X T = dA in A's eigenbasis (method notes)."""
    s = np.sqrt(lam)
    return vec @ ((vec.T @ da @ vec) / (s[:, None] + s[None, :])) @ vec.T


class Reference:
    """The reference model of ``spec``'s robot, and its standard and robust laws."""

    def __init__(self, spec: RobotSpec) -> None:
        self.spec = spec
        self.model = pin.buildModelFromUrdf(str(spec.urdf))
        # the plant (joint_accel) and g(q) use the spec's gravity; M and its derivatives come from
        # a gravity-free copy, so that RNEA derivatives are those of M(q) a alone
        self.model.gravity.linear[:] = np.array(spec.gravity)
        self.data = self.model.createData()
        self.model0 = pin.buildModelFromUrdf(str(spec.urdf))
        self.model0.gravity.linear[:] = 0.0
        self.data0 = self.model0.createData()
        self.n, self.m = spec.n, spec.m
        if self.model.nv != self.n:
            raise PhforceError(
                f"the reference expects the URDF to move only the spec's {self.n} joints "
                f"(it has {self.model.nv})"
            )
        self.idx = [self.model.joints[self.model.getJointId(j)].idx_v for j in spec.joints]
        self.ee = self.model.getFrameId(spec.ee_frame, pin.FrameType.BODY)
        self.base = self.model.getFrameId(spec.base_frame, pin.FrameType.BODY)
        self.frame = self.model.getFrameId(spec.task.frame or spec.base_frame, pin.FrameType.BODY)
        self.B = np.array(spec.damping)
        self.kind = tasks.get(spec.task.kind)  # its NumPy chart (phforce/tasks/)
        self.order = list(spec.task.order)
        self.r_ref = pin.rpy.rpyToMatrix(*spec.task.reference_rpy)
        self.links = {
            link: self.model.getFrameId(link, pin.FrameType.BODY)
            for sm in spec.task.self_motion
            for link in sm.frames
            if link
        }

    # --- kinematics -------------------------------------------------------------------------
    def _full(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.idx] = v
        return out

    def kinematics(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """The tool frame in the task frame: position ``e`` (3), rotation ``R`` (3 x 3), linear and
        angular Jacobians ``je``, ``jw`` (3 x n, angular: R' R^T = [jw qdot]x) and their exact
        derivatives ``hess``, ``dw`` (3 x n x n, d/dq_j in [:, :, j])."""
        model, data, n = self.model, self.data, self.n
        qf = self._full(q)
        pin.computeJointJacobians(model, data, qf)
        pin.updateFramePlacements(model, data)
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for fid, key in ((self.base, "base_frame"), (self.frame, "task.frame")):
            jb = pin.getFrameJacobian(model, data, fid, frame)
            if np.abs(jb).max() > 0:
                raise PhforceError(f"{key} '{model.frames[fid].name}' moves with the joints")
        rb = data.oMf[self.frame].rotation
        e = rb.T @ (data.oMf[self.ee].translation - data.oMf[self.frame].translation)
        rot = rb.T @ data.oMf[self.ee].rotation
        jac = pin.getFrameJacobian(model, data, self.ee, frame)[:, self.idx]
        je, jw = rb.T @ jac[:3], rb.T @ jac[3:]
        hess = np.zeros((3, n, n))
        dw = np.zeros((3, n, n))
        for j in range(n):
            # dJ/dt with qdot = e_j is exactly dJ/dq_j (world-aligned frame, both parts)
            pin.computeJointJacobiansTimeVariation(model, data, qf, self._full(np.eye(n)[j]))
            djdt = pin.getFrameJacobianTimeVariation(model, data, self.ee, frame)[:, self.idx]
            hess[:, :, j] = rb.T @ djdt[:3]
            dw[:, :, j] = rb.T @ djdt[3:]
        return {"e": e, "R": rot, "je": je, "jw": jw, "hess": hess, "dw": dw}

    def tool_kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool position e (3), its Jacobian de/dq (3 x n) and d2e/dq dq (3 x n x n), task frame."""
        k = self.kinematics(q)
        return k["e"], k["je"], k["hess"]

    def task(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x = [r; s], J = dx/dq and dJ/dq_j in dJ[:, :, j]: the natural coordinates of the task
        type, reordered so that the constrained ones come first (``spec.task.order``)."""
        x, J, dJ = self.kind.reference_chart(self, q)
        o = self.order
        x, J, dJ = x[o], J[o], dJ[o]
        if not self.spec.task.self_motion:
            return x, J, dJ
        xs, js, djs = self.self_motion(q)
        return np.concatenate([x, xs]), np.vstack([J, js]), np.concatenate([dJ, djs])

    def link_kinematics(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, ...]]:
        """Origin (3), linear Jacobian (3 x n) and its derivatives (3 x n x n, d/dq_j in
        [:, :, j]) in the task frame of each link a self-motion coordinate reads."""
        model, data, n = self.model, self.data, self.n
        qf = self._full(q)
        pin.computeJointJacobians(model, data, qf)
        pin.updateFramePlacements(model, data)
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        rb, pb = data.oMf[self.frame].rotation, data.oMf[self.frame].translation
        out: dict[str, tuple[np.ndarray, ...]] = {}
        for link, fid in self.links.items():
            jac = pin.getFrameJacobian(model, data, fid, frame)[:3, self.idx]
            out[link] = (rb.T @ (data.oMf[fid].translation - pb), rb.T @ jac, np.zeros((3, n, n)))
        for j in range(n):
            pin.computeJointJacobiansTimeVariation(model, data, qf, self._full(np.eye(n)[j]))
            for link, fid in self.links.items():
                djdt = pin.getFrameJacobianTimeVariation(model, data, fid, frame)
                out[link][2][:, :, j] = rb.T @ djdt[:3, self.idx]
        return out

    def self_motion(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The self-motion coordinates (phforce/core/self_motion.py), their J rows and dJ/dq_j."""
        entries = self.spec.task.self_motion
        n, k = self.n, len(entries)
        x, J, dJ = np.zeros(k), np.zeros((k, n)), np.zeros((k, n, n))
        links = self.link_kinematics(q) if self.links else {}
        for row, sm in enumerate(entries):
            if sm.kind == "joint":
                x[row], J[row, sm.index] = q[sm.index], 1.0
                continue
            p = np.concatenate([links[f][0] for f in sm.frames])
            lin = np.vstack([links[f][1] for f in sm.frames])  # 9 x n
            hess = np.concatenate([links[f][2] for f in sm.frames])  # 9 x n x n
            psi = swivel_jet(p, np.array(sm.reference))
            x[row], J[row] = psi.v, psi.g @ lin
            for j in range(n):
                dJ[row, :, j] = (psi.h @ lin[:, j]) @ lin + psi.g @ hess[:, :, j]
        return x, J, dJ

    def compose(
        self, hs: list[Jet], je: np.ndarray, hess: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x = h(e(q)): J = h_e je, dJ_j = (h_ee je_j) je + h_e hess_j."""
        x = np.array([h.v for h in hs])
        grad = np.array([h.g for h in hs])
        J = grad @ je
        dJ = np.zeros((len(hs), self.n, self.n))
        for j in range(self.n):
            dJ[:, :, j] = np.array([h.h @ je[:, j] for h in hs]) @ je + grad @ hess[:, :, j]
        return x, J, dJ

    def mass(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M(q) (CRBA) and dM/dq_j in dM[:, :, j] (RNEA derivatives at v = 0, a = e_k)."""
        model, data, n = self.model0, self.data0, self.n
        qf = self._full(q)
        M = pin.crba(model, data, qf)
        M = np.triu(M) + np.triu(M, 1).T
        M = M[np.ix_(self.idx, self.idx)]
        dM = np.zeros((n, n, n))
        zero = np.zeros(model.nv)
        for k in range(n):
            dtau_dq, _, _ = pin.computeRNEADerivatives(
                model, data, qf, zero, self._full(np.eye(n)[k])
            )
            dM[:, k, :] = np.asarray(dtau_dq)[np.ix_(self.idx, self.idx)]
        return M, dM

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (Pinocchio's generalized gravity with the spec's gravity vector), or zeros when the
        spec turns gravity compensation off."""
        if not self.spec.gravity_compensation:
            return np.zeros(self.n)
        g = pin.computeGeneralizedGravity(self.model, self.data, self._full(q))
        return np.asarray(g)[self.idx]

    def terms(self, q: np.ndarray, qdot: np.ndarray) -> Terms:
        """Every model term of the method at (q, qdot)."""
        n = self.n
        x, J, dJ = self.task(q)
        M, dM = self.mass(q)
        Minv = np.linalg.inv(M)
        A = J @ Minv @ J.T
        T, lam, vec = sqrtm_spd(A)
        dT = np.zeros((n, n, n))
        for j in range(n):
            dMinv = -Minv @ dM[:, :, j] @ Minv
            dA = dJ[:, :, j] @ Minv @ J.T + J @ dMinv @ J.T + J @ Minv @ dJ[:, :, j].T
            dT[:, :, j] = dsqrtm_spd(lam, vec, dA)
        Jinv_t = np.linalg.inv(J).T
        p = M @ qdot
        w = Jinv_t @ p
        pi = T @ w
        dpi = np.zeros((n, n))
        for j in range(n):
            dpi[:, j] = dT[:, :, j] @ w - T @ Jinv_t @ dJ[:, :, j].T @ w
        TJt = T @ Jinv_t
        C_skew = TJt @ dpi.T - dpi @ Jinv_t.T @ T
        C_sym = TJt @ self.B @ Jinv_t.T @ T
        return Terms(x, J, dJ, M, dM, A, T, dT, p, pi, dpi, C_skew, C_sym)

    # --- control laws -----------------------------------------------------------------------
    def _split(
        self, params: np.ndarray
    ) -> tuple[float, np.ndarray, float, float, np.ndarray, np.ndarray]:
        """kf, ks_s, kpi, ksigma, f*, s* of [kf, ks, kpi, ksigma, f* (m), s* (n - m),
        w (n - m)]; ks_s = ks w, the free coordinates' springs (eq 26)."""
        n, m = self.n, self.m
        kf, ks, kpi, ksigma = params[:4]
        ks_s = ks * np.asarray(params[4 + n : 4 + 2 * n - m], dtype=float)
        return kf, ks_s, kpi, ksigma, params[4 : 4 + m], params[4 + m : 4 + n]

    def grad_u(self, x: np.ndarray, f: np.ndarray, params: np.ndarray) -> np.ndarray:
        """dU/dx' = [K (f - f*); ks (s - s*)] (eq 26)."""
        kf, ks, _, _, f_star, s_star = self._split(params)
        return np.concatenate([(kf + 1) * (f - f_star), ks * (x[self.m :] - s_star)])

    def law_standard(
        self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, params: np.ndarray
    ) -> np.ndarray:
        """Standard energy shaping, u = J' v + g with v = -[kf ft - f*; ks st] (eqs 16, 9)."""
        kf, ks, _, _, f_star, s_star = self._split(params)
        x, J, _ = self.task(q)
        v = -np.concatenate([kf * (f - f_star) - f_star, ks * (x[self.m :] - s_star)])
        return J.T @ v + self.gravity(q)

    def law_robust(
        self,
        q: np.ndarray,
        qdot: np.ndarray,
        f: np.ndarray,
        fdot: np.ndarray,
        sigma: np.ndarray,
        params: np.ndarray,
        terms: Terms | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Robust law (eqs 27-34, C at pi), plus g(q): returns (tau, sigma_dot)."""
        kf, ks, kpi, ksigma, f_star, s_star = self._split(params)
        m, n = self.m, self.n
        t = terms if terms is not None else self.terms(q, qdot)
        xdot = t.J @ qdot
        du = self.grad_u(t.x, f, params)
        d2u_xdot = np.concatenate([(kf + 1) * fdot, ks * xdot[m:]])
        v_std = -np.concatenate([kf * (f - f_star) - f_star, ks * (t.x[m:] - s_star)])
        C = t.C_skew + t.C_sym
        mu = np.concatenate([-sigma, np.zeros(n - m)])
        v_ext = -np.linalg.solve(t.T, C @ (kpi * du) + kpi * d2u_xdot) + mu
        z = t.pi + kpi * du
        sigma_dot = ksigma * t.T[:, :m].T @ z
        return t.J.T @ (v_std + v_ext) + self.gravity(q), sigma_dot

    # --- wrist force/torque sensor ------------------------------------------------------------
    def sensor_gravity(self, q: np.ndarray, mount_rotation: np.ndarray | None = None) -> np.ndarray:
        """The spec's gravity vector (world frame) in the sensor frame at q: R_s' R_ee' g, with
        R_ee the end-effector frame's world orientation (Pinocchio) and R_s the mount rotation
        (sensor axes in the end-effector frame; identity by default)."""
        pin.framesForwardKinematics(self.model, self.data, self._full(q))
        r_s = np.eye(3) if mount_rotation is None else np.asarray(mount_rotation, dtype=float)
        r_ee = self.data.oMf[self.ee].rotation
        return r_s.T @ (r_ee.T @ np.asarray(self.spec.gravity, dtype=float))

    def wrench_force(
        self,
        q: np.ndarray,
        force: np.ndarray,
        torque: np.ndarray,
        mount_position: np.ndarray | None = None,
        mount_rotation: np.ndarray | None = None,
        mass: float = 0.0,
        com: np.ndarray | None = None,
        bias_force: np.ndarray | None = None,
        bias_torque: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(f, w): the force conjugate to the constrained r (eqs 12-13) from a raw sensor wrench.

        ``force``, ``torque``: the wrench the arm side exerts on the tool side, sensor frame,
        about the sensor origin. Compensated by the bias and the payload's weight, whose
        reading at rest is F_p = -mass g_s, com x F_p (g_s: :meth:`sensor_gravity`); moved to the
        end-effector origin (lever ``mount_position``) and into the task frame: w = [F; tau].
        Then J' f_x = Jg' w (virtual work: Jg' w is the joint torque of w), with J = dx/dq from
        :meth:`task` and Jg the frame Jacobian (Pinocchio, LOCAL_WORLD_ALIGNED, rotated into
        the task frame); f = f_x[:m].
        """
        z3 = np.zeros(3)
        p_s = z3 if mount_position is None else np.asarray(mount_position, dtype=float)
        r_s = np.eye(3) if mount_rotation is None else np.asarray(mount_rotation, dtype=float)
        c = z3 if com is None else np.asarray(com, dtype=float)
        bf = z3 if bias_force is None else np.asarray(bias_force, dtype=float)
        bt = z3 if bias_torque is None else np.asarray(bias_torque, dtype=float)
        g_s = self.sensor_gravity(q, r_s)
        f_p = -mass * g_s
        f_c = np.asarray(force, dtype=float) - bf - f_p
        t_c = np.asarray(torque, dtype=float) - bt - np.cross(c, f_p)
        k = self.kinematics(q)
        rot = k["R"]
        f_ee = r_s @ f_c
        t_ee = r_s @ t_c + np.cross(p_s, f_ee)
        w = np.concatenate([rot @ f_ee, rot @ t_ee])
        jg = np.vstack([k["je"], k["jw"]])
        _, J, _ = self.task(q)
        f_x = np.linalg.solve(J.T, jg.T @ w)
        return f_x[: self.m], w

    # --- plant ------------------------------------------------------------------------------
    def joint_accel(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qddot of the plant (eq 4) for total joint torque ``tau`` (damping -B qdot added here)."""
        qf, vf = self._full(q), self._full(qdot)
        tf = self._full(tau - self.B @ qdot)
        return pin.aba(self.model, self.data, qf, vf, tf)[self.idx]

    def inverse_task(self, x: np.ndarray, seed: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """q with x(q) = x, by Newton's method from ``seed``."""
        q = np.array(seed, dtype=float)
        for _ in range(100):
            xq, J, _ = self.task(q)
            err = x - xq
            if np.linalg.norm(err) < tol:
                return q
            q = q + np.linalg.solve(J, err)
        raise PhforceError(f"no configuration reaches x = {x} from the seed {seed}")


def target_configuration(spec: RobotSpec, ref: Reference) -> np.ndarray:
    """q at the target x* = [r0 + f*/k; s*] (r0 and k each constrained coordinate's rest value
    and stiffness: L0 and k, or theta0 and k_r): zero initial force and angle errors (section V).
    """
    env = spec.environment
    if env is None:
        raise PhforceError(f"spec {spec.name} has no [environment]; the demo needs one")
    constrained = spec.task.constrained
    r_star = np.array(env.rest_vector(constrained)) + np.array(spec.f_star) / np.array(
        env.stiffness_vector(constrained)
    )
    return ref.inverse_task(np.concatenate([r_star, spec.s_star]), np.array(spec.q_seed))
