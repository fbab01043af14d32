"""The canonical change of coordinates, the closed-loop matrices and the control laws, as CasADi SX.

Quantities (equation numbers are the paper's, Navarro-Alarcon et al., IEEE TCST 2014):
  J = dx/dq, A = J M^-1 J', T = sqrt(A) (eq 24), pi = T J^-T p (eq 5),
  C_skew = T J^-T (dpi/dq)' - (dpi/dq) J^-1 T (eq 7, dpi/dq at fixed p), C_sym = T J^-T B J^-1 T
  (eq 8), dU/dx' = [K ft; ks st] (eq 26), the standard law (eq 16), the robust law (eqs 27-34,
  with C evaluated at pi, not at z as eqs 28/37 print), sigma_dot (eq 34), Q (eq 37) and Jcl (38).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec
from phforce.derive.model import FUNCTION_OPTIONS, RigidBodyModel, build_rigid_body_model
from phforce.derive.task import task_coordinates

#: Names of the entries of the runtime parameter vector, in order (then f*, then s*).
PARAM_NAMES = ("kf", "ks", "kpi", "ksigma")


def split_params(params: cs.SX, n: int, m: int) -> tuple[cs.SX, cs.SX, cs.SX]:
    """(f*, s*, ks_s) of the parameter vector [kf, ks, kpi, ksigma, f* (m), s* (n - m),
    w (n - m)]: ks_s = ks w, the diagonal of the free coordinates' spring (eq 26)."""
    k = len(PARAM_NAMES)
    f_star = params[k : k + m]
    s_star = params[k + m : k + n]
    return f_star, s_star, params[1] * params[k + n : k + 2 * n - m]


#: Variants of the robust law (eq 31) for testing the verifier: "exact" is what ships; every other
#: one changes only the matrix C used in eq 31 (the terms function and the standard law are
#: unchanged), so ``phforce verify`` must name the check that catches it.
LAW_VARIANTS = {
    "exact": "C = C_skew (eq 7) + C_sym (eq 8), evaluated at pi",
    "cskew_flipped": "C = -C_skew + C_sym (sign of the gyroscopic term flipped)",
    "csym_dropped": "C = C_skew (C_sym of eq 8 dropped)",
    "eq45": "C_skew from Appendix B (eq 45) with E = (1/2 d(M^-1 p)/dq)' (the reading of eq 44 "
    "for which E p = dKE/dq')",
    "eq45_untransposed": "C_skew from eq 45 with E = 1/2 d(M^-1 p)/dq (Jacobian layout)",
    "c_at_z": "C(x, z) instead of C(x, pi), as eqs 28/37 print",
}


def sqrtm_spd_2x2(a: cs.SX) -> cs.SX:
    """Closed-form SPD square root of a 2x2 SPD matrix (eq 24).

    By Cayley-Hamilton, T = (A + sqrt(det A) I) / sqrt(tr A + 2 sqrt(det A)) satisfies T T = A.
    """
    sdet = cs.sqrt(a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0])
    return (a + sdet * cs.SX.eye(2)) / cs.sqrt(a[0, 0] + a[1, 1] + 2 * sdet)


def inv_2x2(a: cs.SX) -> cs.SX:
    """Explicit inverse of a 2x2 matrix (adjugate over determinant)."""
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    adj = cs.vertcat(cs.horzcat(a[1, 1], -a[0, 1]), cs.horzcat(-a[1, 0], a[0, 0]))
    return adj / det


@dataclass
class Derivation:
    """All symbols and expressions of the method for one robot spec."""

    spec: RobotSpec
    rb: RigidBodyModel
    q: cs.SX
    qdot: cs.SX
    f: cs.SX
    fdot: cs.SX
    sigma: cs.SX
    params: cs.SX
    x: cs.SX
    J: cs.SX
    M: cs.SX
    A: cs.SX
    T: cs.SX
    pi: cs.SX
    C_skew: cs.SX
    C_sym: cs.SX
    dU: cs.SX
    z: cs.SX
    tau_standard: cs.SX
    tau_robust: cs.SX
    sigma_dot: cs.SX
    variant: str = "exact"

    def functions(self) -> dict[str, cs.Function]:
        """The CasADi functions that are emitted as C, named ``<robot>_<what>``.

        law(q, qdot, f, fdot, sigma, params) -> (tau, sigma_dot): robust law, eqs 27-34 and 9.
        law_standard(q, qdot, f, params) -> tau: standard energy shaping, eqs 16 and 9.
        terms(q, qdot) -> (x, J, M, T, pi, C_skew, C_sym): the model, for checks.
        """
        name = self.spec.name
        ins = [self.q, self.qdot, self.f, self.fdot, self.sigma, self.params]
        opts = FUNCTION_OPTIONS
        law = cs.Function(
            f"{name}_law",
            ins,
            [self.tau_robust, self.sigma_dot],
            ["q", "qdot", "f", "fdot", "sigma", "params"],
            ["tau", "sigma_dot"],
            opts,
        )
        std = cs.Function(
            f"{name}_law_standard",
            [self.q, self.qdot, self.f, self.params],
            [self.tau_standard],
            ["q", "qdot", "f", "params"],
            ["tau"],
            opts,
        )
        terms = cs.Function(
            f"{name}_terms",
            [self.q, self.qdot],
            [self.x, self.J, self.M, self.T, self.pi, self.C_skew, self.C_sym],
            ["q", "qdot"],
            ["x", "J", "M", "T", "pi", "C_skew", "C_sym"],
            opts,
        )
        return {"law": law, "law_standard": std, "terms": terms}


def derive(
    spec: RobotSpec, rb: RigidBodyModel | None = None, *, variant: str = "exact"
) -> Derivation:
    """Derive every quantity of the method for ``spec`` (n = 2: closed-form square root).

    ``variant`` (see :data:`LAW_VARIANTS`) replaces the C of the robust law (eq 31) by a wrong
    one, to build deliberately broken controllers; ``"exact"`` (the default) is what ships.
    """
    if variant not in LAW_VARIANTS:
        raise PhforceError(f"unknown law variant {variant!r} (one of {', '.join(LAW_VARIANTS)})")
    rb = rb if rb is not None else build_rigid_body_model(spec)
    n, m = spec.n, spec.m
    if n != 2:
        raise NotImplementedError("the SX derivation handles n = 2 (closed-form square root)")
    q = rb.q
    qdot = cs.SX.sym("qdot", n)
    f = cs.SX.sym("f", m)
    fdot = cs.SX.sym("fdot", m)
    sigma = cs.SX.sym("sigma", m)
    params = cs.SX.sym("params", len(PARAM_NAMES) + n + (n - m))
    kf, _, kpi, ksigma = (params[i] for i in range(len(PARAM_NAMES)))
    f_star, s_star, ks = split_params(params, n, m)
    big_k = kf + 1

    M = rb.M
    x = task_coordinates(spec.task, rb.tool)
    J = cs.jacobian(x, q)
    Minv = inv_2x2(M)
    Jinv = inv_2x2(J)
    A = J @ Minv @ J.T
    A = 0.5 * (A + A.T)
    T = sqrtm_spd_2x2(A)
    B = cs.DM(spec.damping)

    # pi(q, p) = T J^-T p; its partial derivative in q at fixed p (eq 7 needs it)
    p_sym = cs.SX.sym("p", n)
    pi_qp = T @ Jinv.T @ p_sym
    dpi_dq = cs.substitute(cs.jacobian(pi_qp, q), p_sym, M @ qdot)
    p = M @ qdot
    pi = T @ Jinv.T @ p
    TJt = T @ Jinv.T
    C_skew = TJt @ dpi_dq.T - dpi_dq @ Jinv @ T
    C_sym = TJt @ B @ Jinv @ T
    C = C_skew + C_sym

    xdot = J @ qdot
    f_err = f - f_star
    s_err = x[m:] - s_star
    dU = cs.vertcat(big_k * f_err, ks * s_err)  # dU/dx' (eq 26)
    d2U_xdot = cs.vertcat(big_k * fdot, ks * xdot[m:])  # d2U/dx2 xdot
    v_std = -cs.vertcat(kf * f_err - f_star, ks * s_err)  # eq 16 with vext = 0
    mu = cs.vertcat(-sigma, cs.SX.zeros(n - m))  # eqs 32-33
    Tinv = inv_2x2(T)
    z = pi + kpi * dU  # eq 27
    if variant != "exact":  # a deliberately wrong C in eq 31 (tests of the verifier)
        C = _variant_c(variant, q, p_sym, pi_qp, M, qdot, J, Jinv, T, Tinv, C_skew, C_sym, z)
    v_ext = -Tinv @ (C @ (kpi * dU) + kpi * d2U_xdot) + mu  # eq 31, C at pi
    sigma_dot = ksigma * T[:, :m].T @ z  # eq 34
    # gravity compensation u += g(q) (structurally zero for planar_elbow: vertical joint axes)
    g = rb.gravity if rb.gravity is not None else cs.SX.zeros(n)
    tau_standard = J.T @ v_std + g  # eq 9
    tau_robust = J.T @ (v_std + v_ext) + g

    return Derivation(
        spec=spec,
        rb=rb,
        q=q,
        qdot=qdot,
        f=f,
        fdot=fdot,
        sigma=sigma,
        params=params,
        x=x,
        J=J,
        M=M,
        A=A,
        T=T,
        pi=pi,
        C_skew=C_skew,
        C_sym=C_sym,
        dU=dU,
        z=z,
        tau_standard=tau_standard,
        tau_robust=tau_robust,
        sigma_dot=sigma_dot,
        variant=variant,
    )


def _variant_c(
    variant: str,
    q: cs.SX,
    p_sym: cs.SX,
    pi_qp: cs.SX,
    M: cs.SX,
    qdot: cs.SX,
    J: cs.SX,
    Jinv: cs.SX,
    T: cs.SX,
    Tinv: cs.SX,
    C_skew: cs.SX,
    C_sym: cs.SX,
    z: cs.SX,
) -> cs.SX:
    """The wrong C of a :data:`LAW_VARIANTS` entry other than "exact"."""
    if variant == "cskew_flipped":
        return -C_skew + C_sym
    if variant == "csym_dropped":
        return C_skew
    TJt = T @ Jinv.T
    if variant in ("eq45", "eq45_untransposed"):
        # eq 44: E = 1/2 d(M^-1 p)/dq at fixed p; (d(M^-1 p)/dq)_ij = d(M^-1 p)_i / dq_j
        e_jac = 0.5 * cs.substitute(cs.jacobian(inv_2x2(M) @ p_sym, q), p_sym, M @ qdot)
        E = e_jac.T if variant == "eq45" else e_jac
        G = TJt @ E @ J.T @ Tinv
        return (G - G.T) + C_sym  # eq 45
    if variant == "c_at_z":
        # C_skew is linear in pi: C_skew(x, z) is eq 7 at the momentum p_z = J' T^-1 z behind z
        dpi_dz = cs.substitute(cs.jacobian(pi_qp, q), p_sym, J.T @ Tinv @ z)
        return TJt @ dpi_dz.T - dpi_dz @ Jinv @ T + C_sym
    raise PhforceError(f"unknown law variant {variant!r}")
