"""The torque decomposition of eq 40 (tau_1 .. tau_5), corrected so that the terms sum to the
robust law's torque (eq 31 with eq 9), as a CasADi function emitted with the closed-form laws.

Eq 40 as printed falls short twice (method notes): tau_1 lacks the measured-force feed-forward
J'[f; 0] (v = -(dU/dx' - [f; 0]) in eq 16), and tau_3 has the opposite sign to eq 31. With
J_T = T^-1 J (so J_T^-1 = J^-1 T and J_T' = J' T^-1):
  tau_1 = -J' dU/dx' + J' [f; 0]              (potential shaping, eq 16)
  tau_2 = -B J_T^-1 kpi dU/dx'                (damping-like, from C_sym)
  tau_3 = -J_T' C_skew kpi dU/dx'             (gyroscopic, from C_skew)
  tau_4 = -J_T' kpi d2U/dx2 xdot              (the force-rate term, from the estimator)
  tau_5 = -J' [sigma; 0]                      (integral action, eqs 32-34)
and the robust torque is tau_1 + ... + tau_5 + g(q) (gravity compensation, zero for a planar
arm with vertical axes).
"""

from __future__ import annotations

import casadi as cs

from phforce.derive.law import Derivation, split_params
from phforce.derive.model import FUNCTION_OPTIONS


def torque_terms(d: Derivation) -> cs.SX:
    """The n x 5 matrix [tau_1 ... tau_5] of the corrected eq 40."""
    spec = d.spec
    n, m = spec.n, spec.m
    kf, kpi = d.params[0], d.params[2]
    ks = split_params(d.params, n, m)[2]
    J, T = d.J, d.T
    B = cs.DM(spec.damping)
    f_full = cs.vertcat(d.f, cs.SX.zeros(n - m))
    sigma_full = cs.vertcat(d.sigma, cs.SX.zeros(n - m))
    xdot = J @ d.qdot
    d2u_xdot = cs.vertcat((kf + 1) * d.fdot, ks * xdot[m:])
    jt_t = cs.solve(T, J).T  # J_T' = J' T^-1 (T symmetric)
    jt_inv = cs.solve(J, T)  # J_T^-1 = J^-1 T
    tau1 = -J.T @ d.dU + J.T @ f_full
    tau2 = -B @ jt_inv @ (kpi * d.dU)
    tau3 = -jt_t @ d.C_skew @ (kpi * d.dU)
    tau4 = -jt_t @ (kpi * d2u_xdot)
    tau5 = -J.T @ sigma_full
    return cs.horzcat(tau1, tau2, tau3, tau4, tau5)


def torque_functions(d: Derivation) -> dict[str, cs.Function]:
    """``<robot>_torque_terms(q, qdot, f, fdot, sigma, params) -> (terms, gravity)``: the five
    columns of the corrected eq 40 and g(q); their sum is the robust law's torque."""
    g = d.rb.gravity if d.rb.gravity is not None else cs.SX.zeros(d.spec.n)
    ins = [d.q, d.qdot, d.f, d.fdot, d.sigma, d.params]
    return {
        "torque_terms": cs.Function(
            f"{d.spec.name}_torque_terms",
            ins,
            [torque_terms(d), g],
            ["q", "qdot", "f", "fdot", "sigma", "params"],
            ["terms", "gravity"],
            FUNCTION_OPTIONS,
        )
    }
