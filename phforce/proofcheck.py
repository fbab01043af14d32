"""Numerical checks of the passivity proof, and of the compiled C against the NumPy reference.

Every check samples states (q in the spec's workspace, qdot, the measured force, sigma and the
calibration offset d) with a fixed seed and reports its worst and median relative residual
against a tolerance. The compiled controller (what ships) provides T, C and the torques; the
NumPy/Pinocchio reference provides the plant and the independent values.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from phforce.binding import CController
from phforce.reference import Reference
from phforce.spec import RobotSpec

TOLERANCES = {
    "c_vs_numpy": 1e-8,
    "cskew_skew": 1e-9,
    "TT_minus_A": 1e-9,
    "xdot_minus_T_pi": 1e-9,
    "KE_minus_half_pi_sq": 1e-9,
    "closed_loop_residual": 1e-9,
    "max_eig_symQ": 1e-12,
}

DESCRIPTIONS = {
    "c_vs_numpy": "|tau_C - tau_ref| / |tau_ref| (robust and standard laws, sigma_dot)",
    "cskew_skew": "|C_skew + C_skew'| / |C_skew| (eq 7)",
    "TT_minus_A": "|T T - A| / |A| (eq 24)",
    "xdot_minus_T_pi": "|J qdot - T pi| / |J qdot| (eq 6)",
    "KE_minus_half_pi_sq": "|p'M^-1 p / 2 - pi.pi / 2| / KE (eq 25)",
    "closed_loop_residual": "|dchi/dt - Q dJcl/dchi'| / |Q dJcl/dchi'| (eq 35)",
    "max_eig_symQ": "largest eigenvalue of (Q + Q')/2 (absolute; eq 39)",
}


@dataclass(frozen=True)
class CheckResult:
    """One check: worst and median residual over the samples, its tolerance and the verdict."""

    name: str
    description: str
    worst: float
    median: float
    tolerance: float
    samples: int

    @property
    def passed(self) -> bool:
        """Whether the worst residual is within tolerance."""
        return bool(np.isfinite(self.worst) and self.worst <= self.tolerance)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {**asdict(self), "passed": self.passed}


@dataclass(frozen=True)
class State:
    """A sampled closed-loop state."""

    q: np.ndarray
    qdot: np.ndarray
    f: np.ndarray
    fdot: np.ndarray
    sigma: np.ndarray
    d: np.ndarray


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = float(np.linalg.norm(b))
    return float(np.linalg.norm(a - b)) / max(scale, 1e-300)


def spring_force(spec: RobotSpec, ref: Reference, q: np.ndarray, qdot: np.ndarray) -> tuple:
    """Chain force f = k (r - L0) and its true rate k rdot at (q, qdot) (spec's environment)."""
    env = spec.environment
    k, rest = (env.stiffness, env.rest_length) if env else (300.0, 0.0)
    x, J, _ = ref.task(q)
    m = spec.m
    return k * (x[:m] - rest), k * (J @ qdot)[:m]


def sample_states(spec: RobotSpec, ref: Reference, samples: int, seed: int = 0) -> list[State]:
    """States with q uniform in the workspace, qdot ~ N(0, 1) rad/s, the chain's force and rate,
    sigma ~ N(0, 5) N and d ~ U(-5, 5) N."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    out = []
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        qdot = rng.normal(size=spec.n)
        f, fdot = spring_force(spec, ref, q, qdot)
        out.append(State(q, qdot, f, fdot, rng.normal(0, 5, spec.m), rng.uniform(-5, 5, spec.m)))
    return out


def closed_loop_rates(
    spec: RobotSpec, ref: Reference, ctrl: CController, s: State, params: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(dchi/dt from the plant plus the compiled controller, Q dJcl/dchi' from the formula).

    chi = [x; z; sigma] (eq 36). The plant (eq 4) is the reference's, with the chain force and
    the calibration offset d entering as J'[-f + d; 0]; T and C in Q are the compiled ones.
    """
    n, m = spec.n, spec.m
    kf, ks, kpi, ksigma = params[:4]
    t = ref.terms(s.q, s.qdot)
    tau, sigma_dot = ctrl.law(s.q, s.qdot, s.f, s.fdot, s.sigma)
    ext = np.concatenate([-s.f + s.d, np.zeros(n - m)])
    qddot = ref.joint_accel(s.q, s.qdot, tau + t.J.T @ ext)
    pdot = t.M @ qddot + np.einsum("abj,j,b->a", t.dM, s.qdot, s.qdot)
    xdot = t.J @ s.qdot
    pidot = t.dpi_dq @ s.qdot + t.T @ np.linalg.solve(t.J.T, pdot)
    du = ref.grad_u(t.x, s.f, params)
    zdot = pidot + kpi * np.concatenate([(kf + 1) * s.fdot, ks * xdot[m:]])
    dchi = np.concatenate([xdot, zdot, sigma_dot])

    c = ctrl.terms(s.q, s.qdot)
    T, C = c["T"], c["C_skew"] + c["C_sym"]
    Q = q_matrix(T, C, kpi, ksigma, m)
    z = t.pi + kpi * du
    grad = np.concatenate([du, z, (s.sigma - s.d) / ksigma])
    return dchi, Q @ grad


def q_matrix(T: np.ndarray, C: np.ndarray, kpi: float, ksigma: float, m: int) -> np.ndarray:
    """Q of eq 37 (with C evaluated at pi)."""
    n = T.shape[0]
    Q = np.zeros((2 * n + m, 2 * n + m))
    Q[:n, :n] = -kpi * T
    Q[:n, n : 2 * n] = T
    Q[n : 2 * n, :n] = -T
    Q[n : 2 * n, n : 2 * n] = -C
    Q[n : 2 * n, 2 * n :] = -ksigma * T[:, :m]
    Q[2 * n :, n : 2 * n] = ksigma * T[:, :m].T
    return Q


def run_checks(
    spec: RobotSpec,
    ctrl: CController,
    ref: Reference,
    samples: int = 1000,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
) -> dict[str, CheckResult]:
    """Run every check on ``samples`` states; ``ctrl`` must be a robust-mode controller."""
    params = np.array(spec.params_vector())
    kpi, ksigma = params[2], params[3]
    m = spec.m
    std = CController(ctrl.lib_path, spec.name, "standard")  # same library, standard law
    res: dict[str, list[float]] = {k: [] for k in TOLERANCES}
    for i, s in enumerate(sample_states(spec, ref, samples, seed)):
        t = ref.terms(s.q, s.qdot)
        tau_c, sd_c = ctrl.law(s.q, s.qdot, s.f, s.fdot, s.sigma)
        tau_r, sd_r = ref.law_robust(s.q, s.qdot, s.f, s.fdot, s.sigma, params, terms=t)
        tau_sc = std.law_standard(s.q, s.qdot, s.f)
        tau_sr = ref.law_standard(s.q, s.qdot, s.f, params)
        res["c_vs_numpy"].append(max(_rel(tau_c, tau_r), _rel(sd_c, sd_r), _rel(tau_sc, tau_sr)))

        c = ctrl.terms(s.q, s.qdot)
        T, Cs = c["T"], c["C_skew"]
        A = c["J"] @ np.linalg.solve(c["M"], c["J"].T)
        res["cskew_skew"].append(float(np.linalg.norm(Cs + Cs.T) / max(np.linalg.norm(Cs), 1e-300)))
        res["TT_minus_A"].append(_rel(T @ T, A))
        res["xdot_minus_T_pi"].append(_rel(T @ c["pi"], c["J"] @ s.qdot))
        ke = 0.5 * s.qdot @ c["M"] @ s.qdot
        res["KE_minus_half_pi_sq"].append(abs(ke - 0.5 * c["pi"] @ c["pi"]) / max(ke, 1e-300))
        dchi, qgrad = closed_loop_rates(spec, ref, ctrl, s, params)
        res["closed_loop_residual"].append(_rel(dchi, qgrad))
        Q = q_matrix(T, Cs + c["C_sym"], kpi, ksigma, m)
        res["max_eig_symQ"].append(float(np.linalg.eigvalsh(0.5 * (Q + Q.T)).max()))
        if progress is not None:
            progress(i + 1)
    return {
        k: CheckResult(
            k, DESCRIPTIONS[k], float(np.max(v)), float(np.median(v)), TOLERANCES[k], len(v)
        )
        for k, v in res.items()
    }
