"""The two small functions the real-time runtime needs besides the laws: J and the online Jcl.

``<robot>_jacobian(q) -> (J, x)``: the task Jacobian and the task coordinates alone (the runtime's
conditioning check and the force-rate estimators' r = x[:m], rdot = (J qdot)[:m], Appendix C; the
``terms`` function has them too but evaluates the whole model).

``<robot>_energy(q, qdot, f, sigma, params, k_hat, d_hat) -> (Jcl, parts, y)``: the closed-loop
energy of eq 38 as far as it can be computed online, for the runtime passivity monitor:

    Jcl = 1/2 z.z + U + 1/(2 ksigma) |sigma - d|^2,   z = pi + kpi dU/dx'   (eqs 27, 38)

U (eq 26) contains the shaped environment potential V_d = K (V(r) - V(r*) - (r - r*) dV(r*)),
eq 20, which needs the unknown environment V. For a linear environment f = k (r - L0) it is exactly
V_d = K / (2 k) |f - f*|^2, written with the *measured* force; the monitor uses that form with a
stiffness estimate k_hat (one per constrained direction), so

    U_online = sum_i K / (2 k_hat_i) (f_i - f*_i)^2 + 1/2 ks |s - s*|^2.

It is exact for a linear environment with k_hat = k, and a second-order approximation about r*
otherwise. The calibration error d (eq 22) is unknown too: the monitor uses an estimate d_hat
(default 0; sigma converges to d, so a well-tuned loop's steady-state sigma is a good d_hat).
z uses the exact dU/dx' = [K (f - f*); ks (s - s*)] (no k_hat).

``parts`` = [1/2 z.z, U_online, 1/(2 ksigma) |sigma - d_hat|^2]. ``y = J^-1 T z`` is the passive
output: a joint torque perturbation dtau adds y'dtau to dJcl/dt (pidot gains T J^-T dtau), which is
what the runtime's discrete-time bound on the per-step increase uses (zero-order hold).
"""

from __future__ import annotations

import casadi as cs

from phforce.derive.law import Derivation, split_params
from phforce.derive.model import FUNCTION_OPTIONS


def jacobian_function(d: Derivation) -> cs.Function:
    """``<robot>_jacobian(q) -> (J, x)``: J (n x n, column-major in C) and x = [r; s] (n)."""
    return cs.Function(
        f"{d.spec.name}_jacobian", [d.q], [d.J, d.x], ["q"], ["J", "x"], FUNCTION_OPTIONS
    )


def energy_function(d: Derivation) -> cs.Function:
    """``<robot>_energy(q, qdot, f, sigma, params, k_hat, d_hat) -> (Jcl, parts, y)``."""
    spec = d.spec
    m = spec.m
    k_hat = cs.SX.sym("k_hat", m)
    d_hat = cs.SX.sym("d_hat", m)
    kf, ksigma = d.params[0], d.params[3]
    f_star, s_star, ks = split_params(d.params, spec.n, m)
    big_k = kf + 1
    f_err = d.f - f_star
    s_err = d.x[m:] - s_star
    kinetic = 0.5 * cs.dot(d.z, d.z)
    potential = 0.5 * big_k * cs.sum1(f_err * f_err / k_hat) + 0.5 * cs.dot(ks, s_err * s_err)
    integral = cs.dot(d.sigma - d_hat, d.sigma - d_hat) / (2 * ksigma)
    jcl = kinetic + potential + integral
    y = cs.solve(d.J, d.T @ d.z)
    return cs.Function(
        f"{spec.name}_energy",
        [d.q, d.qdot, d.f, d.sigma, d.params, k_hat, d_hat],
        [jcl, cs.vertcat(kinetic, potential, integral), y],
        ["q", "qdot", "f", "sigma", "params", "k_hat", "d_hat"],
        ["Jcl", "parts", "y"],
        FUNCTION_OPTIONS,
    )


def runtime_functions(d: Derivation) -> dict[str, cs.Function]:
    """The functions emitted for the runtime besides :meth:`Derivation.functions`."""
    return {"jacobian": jacobian_function(d), "energy": energy_function(d)}
