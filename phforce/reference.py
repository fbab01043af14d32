"""An independent NumPy + Pinocchio reference of the model and of both control laws.

It shares no code with the CasADi path (phforce.derive): M(q) and its exact derivatives come from
Pinocchio's CRBA and RNEA derivatives, the tool Jacobian and its exact derivative from Pinocchio's
frame Jacobian and its time variation, T from a symmetric eigendecomposition (not the closed
form), dT/dq from the Sylvester identity in the eigenbasis (method notes), and C_skew from eq 7.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from phforce.errors import PhforceError
from phforce.spec import PLANES, RobotSpec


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
        self.model.gravity.linear[:] = 0.0  # the paper's model has no gravity potential
        self.data = self.model.createData()
        self.n, self.m = spec.n, spec.m
        if self.model.nv != self.n:
            raise PhforceError(
                f"the reference expects the URDF to move only the spec's {self.n} joints "
                f"(it has {self.model.nv})"
            )
        self.idx = [self.model.joints[self.model.getJointId(j)].idx_v for j in spec.joints]
        self.ee = self.model.getFrameId(spec.ee_frame)
        self.base = self.model.getFrameId(spec.base_frame)
        self.B = np.array(spec.damping)
        self.plane = PLANES[spec.task.plane]
        self.anchor = np.array(spec.task.anchor)

    # --- kinematics -------------------------------------------------------------------------
    def _full(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.idx] = v
        return out

    def tool_kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool position e (3), its Jacobian de/dq (3 x n) and d2e/dq dq (3 x n x n), base frame."""
        model, data, n = self.model, self.data, self.n
        qf = self._full(q)
        pin.computeJointJacobians(model, data, qf)
        pin.updateFramePlacements(model, data)
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        jb = pin.getFrameJacobian(model, data, self.base, frame)
        if np.abs(jb).max() > 0:
            raise PhforceError(f"base frame '{self.spec.base_frame}' moves with the joints")
        rb = data.oMf[self.base].rotation
        e = rb.T @ (data.oMf[self.ee].translation - data.oMf[self.base].translation)
        je = rb.T @ pin.getFrameJacobian(model, data, self.ee, frame)[:3][:, self.idx]
        hess = np.zeros((3, n, n))
        for j in range(n):
            # dJ/dt with qdot = e_j is exactly dJ/dq_j (linear part, world-aligned frame)
            pin.computeJointJacobiansTimeVariation(model, data, qf, self._full(np.eye(n)[j]))
            djdt = pin.getFrameJacobianTimeVariation(model, data, self.ee, frame)
            hess[:, :, j] = rb.T @ djdt[:3][:, self.idx]
        return e, je, hess

    def task(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x = [r; s] (polar about the anchor), J = dx/dq and dJ/dq_j in dJ[:, :, j]."""
        e, je, hess = self.tool_kinematics(q)
        i0, i1 = self.plane
        d = np.array([e[i0] - self.anchor[i0], e[i1] - self.anchor[i1]])
        jp = je[[i0, i1]]  # 2 x n
        hp = hess[[i0, i1]]  # 2 x n x n
        r2 = d @ d
        r = np.sqrt(r2)
        x = np.array([r, np.arctan2(d[1], d[0])])
        g = np.array([[d[0] / r, d[1] / r], [-d[1] / r2, d[0] / r2]])  # dx/dd
        # dg/dd_k
        dg = np.zeros((2, 2, 2))
        for k in range(2):
            dk = np.eye(2)[k]
            dg[0, :, k] = dk / r - d * d[k] / r**3
            dg[1, 0, k] = -dk[1] / r2 + 2 * d[1] * d[k] / r2**2
            dg[1, 1, k] = dk[0] / r2 - 2 * d[0] * d[k] / r2**2
        J = g @ jp
        dJ = np.zeros((2, self.n, self.n))
        for j in range(self.n):
            dd = jp[:, j]
            dJ[:, :, j] = np.einsum("abk,k->ab", dg, dd) @ jp + g @ hp[:, :, j]
        return x, J, dJ

    def mass(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M(q) (CRBA) and dM/dq_j in dM[:, :, j] (RNEA derivatives at v = 0, a = e_k)."""
        model, data, n = self.model, self.data, self.n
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
    ) -> tuple[float, float, float, float, np.ndarray, np.ndarray]:
        m = self.m
        kf, ks, kpi, ksigma = params[:4]
        return kf, ks, kpi, ksigma, params[4 : 4 + m], params[4 + m :]

    def grad_u(self, x: np.ndarray, f: np.ndarray, params: np.ndarray) -> np.ndarray:
        """dU/dx' = [K (f - f*); ks (s - s*)] (eq 26)."""
        kf, ks, _, _, f_star, s_star = self._split(params)
        return np.concatenate([(kf + 1) * (f - f_star), ks * (x[self.m :] - s_star)])

    def law_standard(
        self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, params: np.ndarray
    ) -> np.ndarray:
        """Standard energy shaping, u = J' v with v = -[kf ft - f*; ks st] (eqs 16, 9)."""
        kf, ks, _, _, f_star, s_star = self._split(params)
        x, J, _ = self.task(q)
        v = -np.concatenate([kf * (f - f_star) - f_star, ks * (x[self.m :] - s_star)])
        return J.T @ v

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
        """Robust law (eqs 27-34, C at pi): returns (tau, sigma_dot)."""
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
        return t.J.T @ (v_std + v_ext), sigma_dot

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
