"""Numerical checks of the passivity proof, and of the compiled C against the NumPy reference.

Every check samples states (q in the spec's workspace, qdot, the measured force, sigma and the
calibration offset d) with a fixed seed and reports its worst and median relative residual
against a tolerance. The compiled controller (what ships) provides T, C and the torques; the
NumPy/Pinocchio reference provides the plant and the independent values.

Tolerances of the residual checks scale with the conditioning of each state
(:data:`SCALED_TOLERANCES`): at state i the residual must be at most
``max(floor, c * cond(A_i) * eps)``, with A = J M^-1 J' (the reference's), cond its 2-norm
condition number and eps the machine epsilon. Why cond(A): the law and the terms go through
T = sqrtm(A) and solves with T (eqs 5, 24, 31). A backward-stable square root of A is exact for
A + E with |E| ~ eps |A|, so T is off by dT with T dT + dT T = E: |dT| / |T| <= eps
sqrt(cond(A)) / 2; a solve with T amplifies a relative error by cond(T) = sqrt(cond(A)): the
torque's relative error is of order cond(A) eps. The solves with J (J^-T p, J^-1 T) add cond(J),
which stays below 20 on the shipped robots while cond(A) ranges from 10 to 5.5e3 (cond(A) <=
cond(J)^2 cond(M)). The floor is the fixed tolerance these checks had before (it is what the
well-conditioned states get, unchanged), and c is sized so that over the sampled workspaces of
the shipped robots (cond(A) <= 5.5e3) the tolerance stays the floor; it grows only for worse
conditioned states. Reports give the margin: the worst ratio residual / tolerance over the
states (pass: <= 1) and the state where it occurs. The sign checks (T positive definite,
sym(Q) <= 0, dJcl/dt <= 0), T's symmetry and the C-vs-CasADi comparison (the same graph
evaluated twice) keep fixed tolerances.

Why one module of this size (about 1000 lines): each check's tolerance, description, equation,
residual and summary sit beside each other, for the demo (:func:`run_checks`) and verify
(:func:`evaluate_batch`, :func:`batch_residuals`, their process-pool form) alike; the vectorised
reference they compare with is phforce/reference/batch.py.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from phforce.binding.controller import CController, status_name
from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec
from phforce.reference.batch import (
    BatchTerms,
    _mv,
    _tr,
    reference_batch,
)
from phforce.reference.model import Reference

TOLERANCES = {
    "c_vs_numpy": 1e-8,
    "cskew_skew": 1e-9,
    "TT_minus_A": 1e-9,
    "xdot_minus_T_pi": 1e-9,
    "KE_minus_half_pi_sq": 1e-9,
    "closed_loop_residual": 1e-9,
    "max_eig_symQ": 1e-12,
}

#: Machine epsilon of float64.
EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class ScaledTolerance:
    """A per-state tolerance max(floor, c cond(A) eps) (module docstring)."""

    floor: float
    c: float

    def at(self, cond: np.ndarray | float) -> np.ndarray:
        """The tolerance at states of condition number ``cond`` (NaN: the floor)."""
        scaled = self.c * np.nan_to_num(np.asarray(cond, dtype=float), nan=0.0) * EPS
        return np.maximum(self.floor, scaled)

    def rule(self) -> str:
        """The rule in words, e.g. ``max(1e-08, 5000 cond(A) eps)``."""
        return f"max({self.floor:.0e}, {self.c:g} cond(A) eps)"


#: Checks whose tolerance scales with cond(A) at each state (module docstring). The law
#: comparison's c is the larger: the torque is a sum of terms that partly cancel and goes through
#: solves with T and J (measured worst residual / (cond(A) eps): 1.4e3 on jaco2's sigma_dot, 142
#: on ur5); the identities' measured ratios stay below 10.
SCALED_TOLERANCES: dict[str, ScaledTolerance] = {
    "c_vs_numpy": ScaledTolerance(TOLERANCES["c_vs_numpy"], 5e3),
    **{
        k: ScaledTolerance(1e-9, 100.0)
        for k in (
            "cskew_skew",
            "TT_minus_A",
            "xdot_minus_T_pi",
            "KE_minus_half_pi_sq",
            "closed_loop_residual",
            "eq43_residual",
            "energy_rate_residual",
        )
    },
}


def condition_number_spd(a: np.ndarray) -> np.ndarray:
    """2-norm condition number of symmetric positive definite matrices (..., n, n)."""
    lam = np.linalg.eigvalsh(0.5 * (a + np.swapaxes(a, -1, -2)))
    return lam[..., -1] / np.maximum(lam[..., 0], 1e-300)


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
    """One check: worst and median residual over the samples, its tolerance and the verdict.

    ``tolerance`` is the fixed tolerance, or for a check of :data:`SCALED_TOLERANCES` its floor
    (``rule`` gives the per-state rule). ``margin`` is the worst ratio residual / tolerance over
    the states (None for a sign check, whose residual may be negative), ``margin_index`` the
    state where it occurs, with ``margin_tolerance`` and ``margin_cond`` (cond(A)) there. A check
    passes when its margin is at most 1 (a sign check: when the worst value is at most the
    tolerance); NaN fails.
    """

    name: str
    description: str
    worst: float
    median: float
    tolerance: float
    samples: int
    margin: float | None = None
    margin_index: int | None = None
    margin_tolerance: float | None = None
    margin_cond: float | None = None
    rule: str = "fixed"
    worst_index: int | None = None

    @property
    def passed(self) -> bool:
        """Whether every state's residual is within its tolerance."""
        if self.margin is not None:
            return bool(np.isfinite(self.margin) and self.margin <= 1.0)
        return bool(np.isfinite(self.worst) and self.worst <= self.tolerance)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {**asdict(self), "passed": self.passed}


def check_result(
    name: str,
    description: str,
    values: np.ndarray,
    tolerance: float,
    cond: np.ndarray | None = None,
    scaled: ScaledTolerance | None = None,
) -> CheckResult:
    """Summarise one check's per-state residuals ``values``: worst, median and the margin
    (worst residual / tolerance) against ``scaled`` at each state's ``cond`` (cond(A)), else
    against the fixed ``tolerance`` (no margin when a value is negative: a sign check). NaN
    counts as the worst."""
    v = np.asarray(values, dtype=float)
    nan = bool(np.any(np.isnan(v)))
    worst = float("nan") if nan else float(np.max(v))
    worst_i = int(np.argmax(np.where(np.isnan(v), np.inf, v)))
    median = float(np.median(v))
    if scaled is not None:
        tol = scaled.at(cond) if cond is not None else np.full(v.shape, scaled.floor)
        tol = np.broadcast_to(tol, v.shape)
        ratio = np.where(np.isnan(v), np.inf, v / tol)
        i = int(np.argmax(ratio))
        return CheckResult(
            name,
            description,
            worst,
            median,
            scaled.floor,
            len(v),
            margin=float("nan") if nan else float(ratio[i]),
            margin_index=i,
            margin_tolerance=float(tol[i]),
            margin_cond=float(cond[i]) if cond is not None else None,
            rule=scaled.rule() if cond is not None else f"{scaled.floor:.0e} (cond(A) not given)",
            worst_index=worst_i,
        )
    margin = None
    if tolerance > 0 and (nan or float(np.min(v)) >= 0.0):
        margin = float("nan") if nan else worst / tolerance
    return CheckResult(
        name,
        description,
        worst,
        median,
        tolerance,
        len(v),
        margin=margin,
        margin_index=worst_i if margin is not None else None,
        margin_tolerance=tolerance if margin is not None else None,
        margin_cond=float(cond[worst_i]) if cond is not None and margin is not None else None,
        worst_index=worst_i,
    )


# ----------------------------------------------------------------------------------------------
# One state at a time: the per-state form of the closed loop, kept as the independent oracle
# that the tests compare the batched engine below with (and for ad-hoc studies of one state).
# ----------------------------------------------------------------------------------------------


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
    """Environment force f = k (r - r0) and its true rate k rdot at (q, qdot) (spec's
    environment: k and r0 per constrained coordinate, a length's or a rotational spring's)."""
    env = spec.environment
    names = spec.task.constrained
    k, rest = (
        (np.array(env.stiffness_vector(names)), np.array(env.rest_vector(names)))
        if env
        else (300.0, 0.0)
    )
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
    kf, _, kpi, ksigma = params[:4]
    ks = params[1] * np.asarray(params[4 + n : 4 + 2 * n - m])  # ks w (eq 26)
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
    """The demo's proof checks (the keys of :data:`TOLERANCES`) on ``samples`` states drawn by
    :func:`sample_batch`, computed by the engine of ``phforce verify``: :func:`evaluate_batch`
    and :func:`batch_residuals`, judged by :func:`summarise` against each state's cond(A)
    (:data:`SCALED_TOLERANCES`). ``ctrl`` must be a robust-mode controller; ``progress(i)``
    counts up to ``samples`` (the reference's half, then the plant's)."""

    def stage(name: str, i: int) -> None:
        if progress is not None:
            progress((i if name == "reference" else samples + i) // 2)

    ev = evaluate_batch(spec, ctrl, ref, sample_batch(spec, samples, seed), stage)
    res = batch_residuals(ev)
    return {k: summarise(k, res[k], cond=ev.ref.cond_A) for k in TOLERANCES}


# ==============================================================================================
# Batched checks for `phforce verify`: the NumPy/Pinocchio reference vectorised over the samples,
# the compiled C called once per sample, every identity of the proof evaluated on arrays.
# ==============================================================================================

#: The checks of ``phforce verify`` in report order, with their tolerances.
VERIFY_TOLERANCES: dict[str, float] = {
    "T_symmetric": 1e-12,
    "T_posdef": 0.0,
    "TT_minus_A": TOLERANCES["TT_minus_A"],
    "xdot_minus_T_pi": TOLERANCES["xdot_minus_T_pi"],
    "KE_minus_half_pi_sq": TOLERANCES["KE_minus_half_pi_sq"],
    "cskew_skew": TOLERANCES["cskew_skew"],
    "eq43_residual": 1e-9,
    "closed_loop_residual": TOLERANCES["closed_loop_residual"],
    "max_eig_symQ": TOLERANCES["max_eig_symQ"],
    "energy_rate_residual": 1e-9,
    "energy_rate_max": 1e-12,
    "c_vs_numpy": TOLERANCES["c_vs_numpy"],
    "c_vs_casadi": 1e-12,
}

VERIFY_DESCRIPTIONS: dict[str, str] = {
    "T_symmetric": "|T - T'| / |T| (T of eq 24, compiled C)",
    "T_posdef": "-lambda_min(T) / lambda_max(T) (T positive definite: must be < 0; eq 24)",
    "TT_minus_A": DESCRIPTIONS["TT_minus_A"],
    "xdot_minus_T_pi": DESCRIPTIONS["xdot_minus_T_pi"],
    "KE_minus_half_pi_sq": DESCRIPTIONS["KE_minus_half_pi_sq"],
    "cskew_skew": DESCRIPTIONS["cskew_skew"],
    "eq43_residual": "|-C_skew pi - ((dpi/dq) qdot - T J^-T dKE/dq')| / |rhs| (eq 43; C_skew, pi "
    "from the C, the right side from the reference's exact derivatives)",
    "closed_loop_residual": "|dchi/dt - Q dJcl/dchi'| / |Q dJcl/dchi'| (eqs 35-38; dchi/dt from "
    "the reference plant (ABA) driven by the compiled law, Q from the compiled T and C)",
    "max_eig_symQ": DESCRIPTIONS["max_eig_symQ"],
    "energy_rate_residual": "|dJcl/dt + kpi |dJ/dx|_T^2 + |dJ/dz|_Csym^2| / (|dJcl/dchi| "
    "|dchi/dt|) (eq 39; dJcl/dt = dJcl/dchi . dchi/dt of the true closed loop)",
    "energy_rate_max": "largest dJcl/dt / (|dJcl/dchi| |dchi/dt|) of the true closed loop "
    "(eq 39: dJcl/dt <= 0)",
    "c_vs_numpy": DESCRIPTIONS["c_vs_numpy"],
    "c_vs_casadi": "largest relative difference between the compiled C and the CasADi graph "
    "evaluated in Python (law, law_standard, terms)",
}

#: The paper's equations behind each check.
VERIFY_EQUATIONS: dict[str, str] = {
    "T_symmetric": "eq 24",
    "T_posdef": "eq 24",
    "TT_minus_A": "eq 24",
    "xdot_minus_T_pi": "eqs 5-6",
    "KE_minus_half_pi_sq": "eqs 10-11, 25",
    "cskew_skew": "eq 7",
    "eq43_residual": "eqs 7, 43",
    "closed_loop_residual": "eqs 35-38",
    "max_eig_symQ": "eqs 37, 39",
    "energy_rate_residual": "eq 39",
    "energy_rate_max": "eq 39",
    "c_vs_numpy": "eqs 9, 16, 27-34",
    "c_vs_casadi": "(code generation)",
}


@dataclass(frozen=True)
class BatchStates:
    """N sampled states, one per row: q, qdot (N, n); f, sigma, d and the environment's local
    stiffness d2V/dr2 (N, m). The force rate follows as fdot = stiffness * rdot."""

    q: np.ndarray
    qdot: np.ndarray
    f: np.ndarray
    sigma: np.ndarray
    d: np.ndarray
    stiffness: np.ndarray

    def __len__(self) -> int:
        return len(self.q)

    def take(self, rows: slice | np.ndarray) -> BatchStates:
        """The states at ``rows``."""
        return BatchStates(
            *(getattr(self, f)[rows] for f in ("q", "qdot", "f", "sigma", "d", "stiffness"))
        )


def sample_batch(spec: RobotSpec, samples: int, seed: int = 0) -> BatchStates:
    """States for the verifier, drawn with ``seed``.

    q uniform in [q_min, q_max]; qdot ~ N(0, 1) rad/s (so p = M qdot); f uniform in f* +- s;
    the local stiffness d2V/dr2 log-uniform in [0.1, 10] x the spec's (per constrained
    coordinate, N/m or N m/rad; 300 N/m without an [environment]); sigma ~ N(0, s/2); d uniform
    in +- s/2, with s = max(1, max |f*|). Drawing
    f and the stiffness independently of r samples every lossless environment (Assumption 1):
    the proof only uses f = dV/dr' and fdot = d2V/dr2 rdot at the state.
    """
    rng = np.random.default_rng(seed)
    n, m = spec.n, spec.m
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    f_star = np.array(spec.f_star)
    scale = max(1.0, float(np.max(np.abs(f_star))))
    env = spec.environment
    k_nom = np.array(env.stiffness_vector(spec.task.constrained)) if env is not None else 300.0
    return BatchStates(
        q=rng.uniform(lo, hi, (samples, n)),
        qdot=rng.normal(size=(samples, n)),
        f=f_star + scale * rng.uniform(-1.0, 1.0, (samples, m)),
        sigma=rng.normal(0.0, 0.5 * scale, (samples, m)),
        d=rng.uniform(-0.5 * scale, 0.5 * scale, (samples, m)),
        stiffness=k_nom * 10.0 ** rng.uniform(-1.0, 1.0, (samples, m)),
    )


class _CBatch:
    """The compiled controller's pure functions (phf_law, phf_law_standard, phf_terms) called
    once per row of NumPy arrays, through fresh ctypes handles taking raw addresses."""

    def __init__(self, ctrl: CController) -> None:
        import ctypes

        self.ctrl = ctrl
        self.handle = ctypes.addressof(ctrl._ctrl)
        self.fns = {}
        for name, nargs in (("phf_law", 8), ("phf_law_standard", 5), ("phf_terms", 10)):
            fn = ctrl.lib[name]  # a new function object: its argtypes do not touch the binding's
            fn.argtypes = [ctypes.c_void_p] * nargs
            fn.restype = ctypes.c_int
            self.fns[name] = fn

    def _run(self, name: str, arrays: list[np.ndarray], strict: bool = True) -> np.ndarray:
        """Call ``name`` on every row; returns the status per row. ``strict``: PhforceError at
        the first row whose status is not PHF_OK."""
        fn = self.fns[name]
        N = len(arrays[0])
        bases = np.array([a.ctypes.data for a in arrays], dtype=np.int64)
        strides = np.array([a.strides[0] for a in arrays], dtype=np.int64)
        h = self.handle
        # every row's addresses up front (the handle first), so the loop is one call per row
        rows = np.empty((N, len(arrays) + 1), dtype=np.int64)
        rows[:, 0] = h
        rows[:, 1:] = bases + np.arange(N, dtype=np.int64)[:, None] * strides
        statuses = np.zeros(N, dtype=np.int64)
        for i, row in enumerate(rows.tolist()):
            status = fn(*row)
            if status != 0:
                if strict:
                    raise PhforceError(f"{name} returned {status_name(status)} at sample {i}")
                statuses[i] = status
        return statuses

    def law(
        self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, fdot: np.ndarray, sigma: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Robust law (tau (N, n), sigma_dot (N, m))."""
        ins = [np.ascontiguousarray(a, dtype=np.float64) for a in (q, qdot, f, fdot, sigma)]
        tau = np.zeros_like(ins[0])
        sdot = np.zeros_like(ins[2])
        self._run("phf_law", [*ins, tau, sdot])
        return tau, sdot

    def law_standard(self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Standard law tau (N, n)."""
        ins = [np.ascontiguousarray(a, dtype=np.float64) for a in (q, qdot, f)]
        tau = np.zeros_like(ins[0])
        self._run("phf_law_standard", [*ins, tau])
        return tau

    def terms(self, q: np.ndarray, qdot: np.ndarray) -> dict[str, np.ndarray]:
        """x, J, M, T, pi, C_skew, C_sym at every row (matrices (N, n, n)); PhforceError when
        phf_terms fails at a row."""
        return self.terms_status(q, qdot, strict=True)[0]

    def terms_status(
        self, q: np.ndarray, qdot: np.ndarray, strict: bool = False
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """:meth:`terms` and phf_terms's status per row (N,); rows whose status is not PHF_OK
        are NaN (with ``strict``, PhforceError at the first such row instead)."""
        ins = [np.ascontiguousarray(a, dtype=np.float64) for a in (q, qdot)]
        N, n = ins[0].shape
        out = {k: np.zeros((N, n)) for k in ("x", "pi")}
        out.update({k: np.zeros((N, n, n)) for k in ("J", "M", "T", "C_skew", "C_sym")})
        order = ("x", "J", "M", "T", "pi", "C_skew", "C_sym")
        status = self._run("phf_terms", [*ins, *(out[k] for k in order)], strict=strict)
        for k in ("J", "M", "T", "C_skew", "C_sym"):  # column-major per sample
            out[k] = np.ascontiguousarray(_tr(out[k]))
        failed = status != 0
        if np.any(failed):
            for v in out.values():
                v[failed] = np.nan
        return out, status


@dataclass
class BatchEvaluation:
    """Everything the verifier computes at N states (see :func:`evaluate_batch`)."""

    spec: RobotSpec
    params: np.ndarray
    states: BatchStates
    ref: BatchTerms
    c: dict[str, np.ndarray]  # the compiled terms (x, J, M, T, pi, C_skew, C_sym)
    fdot: np.ndarray  # (N, m): stiffness * rdot
    tau_c: np.ndarray  # robust law, compiled
    sdot_c: np.ndarray
    tau_std_c: np.ndarray
    tau_ref: np.ndarray  # robust law, reference
    sdot_ref: np.ndarray
    tau_std_ref: np.ndarray
    du: np.ndarray  # dU/dx' (eq 26)
    d2u_xdot: np.ndarray  # d2U/dx2 xdot
    z: np.ndarray  # eq 27 (reference pi)
    grad: np.ndarray  # dJcl/dchi' (N, 2n + m)
    dchi: np.ndarray  # dchi/dt of the true closed loop (reference plant + compiled law)
    Qg: np.ndarray  # Q dJcl/dchi' with the compiled T and C
    seconds: dict[str, float]

    def __len__(self) -> int:
        return len(self.states)


def q_matrix_batch(T: np.ndarray, C: np.ndarray, kpi: float, ksigma: float, m: int) -> np.ndarray:
    """Q of eq 37 (C evaluated at pi) at every sample: (N, 2n + m, 2n + m)."""
    N, n = T.shape[:2]
    Q = np.zeros((N, 2 * n + m, 2 * n + m))
    Q[:, :n, :n] = -kpi * T
    Q[:, :n, n : 2 * n] = T
    Q[:, n : 2 * n, :n] = -T
    Q[:, n : 2 * n, n : 2 * n] = -C
    Q[:, n : 2 * n, 2 * n :] = -ksigma * T[:, :, :m]
    Q[:, 2 * n :, n : 2 * n] = ksigma * _tr(T[:, :, :m])
    return Q


def reference_laws(
    spec: RobotSpec, bt: BatchTerms, S: BatchStates, fdot: np.ndarray, params: np.ndarray
) -> tuple[np.ndarray, ...]:
    """The reference laws at every state (Reference.law_standard / law_robust, vectorised):
    (dU/dx', d2U/dx2 xdot, z, the robust tau and sigma_dot, the standard tau)."""
    n, m = spec.n, spec.m
    kf, kpi, ksigma = params[0], params[2], params[3]
    f_star, s_star = params[4 : 4 + m], params[4 + m : 4 + n]
    ks = params[1] * params[4 + n : 4 + 2 * n - m]  # ks w (eq 26)
    big_k = kf + 1
    xdot = _mv(bt.J, S.qdot)
    du = np.concatenate([big_k * (S.f - f_star), ks * (bt.x[:, m:] - s_star)], axis=1)
    d2u_xdot = np.concatenate([big_k * fdot, ks * xdot[:, m:]], axis=1)
    v_std = -np.concatenate([kf * (S.f - f_star) - f_star, ks * (bt.x[:, m:] - s_star)], axis=1)
    C_ref = bt.C_skew + bt.C_sym
    mu = np.concatenate([-S.sigma, np.zeros((len(S), n - m))], axis=1)
    v_ext = -np.linalg.solve(bt.T, (_mv(C_ref, kpi * du) + kpi * d2u_xdot)[..., None])[..., 0] + mu
    z = bt.pi + kpi * du
    g = bt.g if bt.g is not None else 0.0  # gravity compensation u += g(q) (Reference laws)
    tau_ref = _mv(_tr(bt.J), v_std + v_ext) + g
    sdot_ref = ksigma * np.einsum("nab,na->nb", bt.T[:, :, :m], z)
    tau_std_ref = _mv(_tr(bt.J), v_std) + g
    return du, d2u_xdot, z, tau_ref, sdot_ref, tau_std_ref


def evaluate_batch(
    spec: RobotSpec,
    ctrl: CController,
    ref: Reference,
    states: BatchStates,
    progress: Callable[[str, int], None] | None = None,
) -> BatchEvaluation:
    """Evaluate the reference, the compiled laws and the closed loop at every sampled state.

    The closed loop: the reference plant (eq 4; Pinocchio's ABA, chain force f and calibration
    offset d entering as J'[-f + d; 0]) driven by the compiled robust law gives the true
    dchi/dt = [xdot; zdot; sigma_dot] (eq 36); Q dJcl/dchi' (eqs 35, 37-38) uses the compiled T
    and C. ``progress(stage, i)`` reports "reference" and "plant" sample counts.
    """
    import time

    import pinocchio as pin

    seconds: dict[str, float] = {}
    n, m = spec.n, spec.m
    params = np.array(spec.params_vector())
    kpi, ksigma = params[2], params[3]
    S = states

    def tick(stage: str) -> Callable[[int], None] | None:
        return None if progress is None else (lambda i: progress(stage, i))

    t0 = time.perf_counter()
    bt = reference_batch(ref, S.q, S.qdot, tick("reference"))
    seconds["reference"] = time.perf_counter() - t0

    xdot = _mv(bt.J, S.qdot)
    fdot = S.stiffness * xdot[:, :m]

    t0 = time.perf_counter()
    cb = _CBatch(ctrl)
    tau_c, sdot_c = cb.law(S.q, S.qdot, S.f, fdot, S.sigma)
    c = cb.terms(S.q, S.qdot)
    std = CController(ctrl.lib_path, spec.name, "standard")
    tau_std_c = _CBatch(std).law_standard(S.q, S.qdot, S.f)
    seconds["compiled"] = time.perf_counter() - t0

    # reference laws (Reference.law_standard / law_robust, vectorised)
    t0 = time.perf_counter()
    du, d2u_xdot, z, tau_ref, sdot_ref, tau_std_ref = reference_laws(spec, bt, S, fdot, params)

    # the plant: ABA at every sample with the compiled torque, the chain force and the offset
    ext = np.concatenate([-S.f + S.d, np.zeros((len(S), n - m))], axis=1)
    tau_joint = tau_c + _mv(_tr(bt.J), ext) - _mv(ref.B, S.qdot)
    model, data = ref.model, ref.data
    idx = np.array(ref.idx)
    qf, vf, tf = np.zeros(model.nv), np.zeros(model.nv), np.zeros(model.nv)
    qddot = np.empty((len(S), n))
    every = max(1, len(S) // 100)
    for i in range(len(S)):
        qf[idx], vf[idx], tf[idx] = S.q[i], S.qdot[i], tau_joint[i]
        qddot[i] = pin.aba(model, data, qf, vf, tf)[idx]
        if progress is not None and (i + 1) % every == 0:
            progress("plant", i + 1)
    mdot = np.einsum("nabj,nj->nab", bt.dM, S.qdot)
    pdot = _mv(bt.M, qddot) + _mv(mdot, S.qdot)
    pidot = _mv(bt.dpi_dq, S.qdot) + _mv(bt.T, np.linalg.solve(_tr(bt.J), pdot[..., None])[..., 0])
    zdot = pidot + kpi * d2u_xdot
    dchi = np.concatenate([xdot, zdot, sdot_c], axis=1)
    grad = np.concatenate([du, z, (S.sigma - S.d) / ksigma], axis=1)
    Q = q_matrix_batch(c["T"], c["C_skew"] + c["C_sym"], kpi, ksigma, m)
    Qg = _mv(Q, grad)
    seconds["plant"] = time.perf_counter() - t0
    return BatchEvaluation(
        spec=spec,
        params=params,
        states=S,
        ref=bt,
        c=c,
        fdot=fdot,
        tau_c=tau_c,
        sdot_c=sdot_c,
        tau_std_c=tau_std_c,
        tau_ref=tau_ref,
        sdot_ref=sdot_ref,
        tau_std_ref=tau_std_ref,
        du=du,
        d2u_xdot=d2u_xdot,
        z=z,
        grad=grad,
        dchi=dchi,
        Qg=Qg,
        seconds=seconds,
    )


def _rel_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-sample |a - b| / |b| (Frobenius over the trailing axes)."""
    axes = tuple(range(1, a.ndim))
    num = np.sqrt(np.sum((a - b) ** 2, axis=axes))
    den = np.sqrt(np.sum(b**2, axis=axes))
    return num / np.maximum(den, 1e-300)


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched a^-1 b for vectors b."""
    return np.linalg.solve(a, b[..., None])[..., 0]


def eq43_rhs(bt: BatchTerms, qdot: np.ndarray) -> np.ndarray:
    """The right side of eq 43, (dpi/dq) qdot - T J^-T dKE/dq' (reference terms)."""
    return _mv(bt.dpi_dq, qdot) - _mv(bt.T, _solve(_tr(bt.J), bt.dKE_dq))


def batch_residuals(ev: BatchEvaluation) -> dict[str, np.ndarray]:
    """Per-sample residual of every check of VERIFY_TOLERANCES except c_vs_casadi."""
    c, bt, S = ev.c, ev.ref, ev.states
    m = ev.spec.m
    kpi, ksigma = ev.params[2], ev.params[3]
    T, Cs, Cy = c["T"], c["C_skew"], c["C_sym"]
    res: dict[str, np.ndarray] = {}
    res["T_symmetric"] = _rel_rows(T, _tr(T))
    eig_t = np.linalg.eigvalsh(0.5 * (T + _tr(T)))
    res["T_posdef"] = -eig_t[:, 0] / np.maximum(np.abs(eig_t[:, -1]), 1e-300)
    A = c["J"] @ np.linalg.solve(c["M"], _tr(c["J"]))
    res["TT_minus_A"] = _rel_rows(T @ T, A)
    res["xdot_minus_T_pi"] = _rel_rows(_mv(T, c["pi"]), _mv(c["J"], S.qdot))
    ke = 0.5 * np.einsum("ni,nij,nj->n", S.qdot, c["M"], S.qdot)
    res["KE_minus_half_pi_sq"] = np.abs(ke - 0.5 * np.einsum("ni,ni->n", c["pi"], c["pi"])) / (
        np.maximum(ke, 1e-300)
    )
    res["cskew_skew"] = _rel_rows(Cs, -_tr(Cs))
    rhs43 = eq43_rhs(bt, S.qdot)
    res["eq43_residual"] = _rel_rows(-_mv(Cs, c["pi"]), rhs43)
    res["closed_loop_residual"] = _rel_rows(ev.dchi, ev.Qg)
    Q = q_matrix_batch(T, Cs + Cy, kpi, ksigma, m)
    res["max_eig_symQ"] = np.linalg.eigvalsh(0.5 * (Q + _tr(Q)))[:, -1]
    n = ev.spec.n
    gx, gz = ev.grad[:, :n], ev.grad[:, n : 2 * n]
    rate = np.einsum("ni,ni->n", ev.grad, ev.dchi)
    predicted = -kpi * np.einsum("ni,nij,nj->n", gx, T, gx) - np.einsum("ni,nij,nj->n", gz, Cy, gz)
    scale = np.linalg.norm(ev.grad, axis=1) * np.linalg.norm(ev.dchi, axis=1)
    scale = np.maximum(scale, 1e-300)
    res["energy_rate_residual"] = np.abs(rate - predicted) / scale
    res["energy_rate_max"] = rate / scale
    res["c_vs_numpy"] = np.maximum.reduce(
        [
            _rel_rows(ev.tau_c, ev.tau_ref),
            _rel_rows(ev.sdot_c, ev.sdot_ref),
            _rel_rows(ev.tau_std_c, ev.tau_std_ref),
        ]
    )
    return res


def summarise(
    name: str,
    values: np.ndarray,
    tolerance: float | None = None,
    cond: np.ndarray | None = None,
) -> CheckResult:
    """Worst, median and margin of one check's per-sample residuals (NaN counts as the worst).

    With ``cond`` (cond(A) per state, e.g. ``BatchEvaluation.ref.cond_A``) a check of
    :data:`SCALED_TOLERANCES` is judged state by state against max(floor, c cond(A) eps);
    without it against its floor (the stricter). A given ``tolerance`` is a fixed one."""
    tol = VERIFY_TOLERANCES[name] if tolerance is None else tolerance
    scaled = SCALED_TOLERANCES.get(name) if tolerance is None else None
    return check_result(name, VERIFY_DESCRIPTIONS.get(name, name), values, tol, cond, scaled)


def casadi_residuals(ev: BatchEvaluation, functions: Mapping[str, object]) -> np.ndarray:
    """Per-sample largest relative difference between the compiled C and derive's CasADi
    functions (``Derivation.functions()``), evaluated in Python with ``Function.map``."""
    import casadi as cs

    S = ev.states
    N, n = S.q.shape
    law, std, terms = functions["law"], functions["law_standard"], functions["terms"]
    assert isinstance(law, cs.Function) and isinstance(std, cs.Function)
    assert isinstance(terms, cs.Function)
    P = np.repeat(ev.params[:, None], N, axis=1)
    tau, sdot = (
        np.asarray(v).T for v in law.map(N)(S.q.T, S.qdot.T, S.f.T, ev.fdot.T, S.sigma.T, P)
    )
    tau_std = np.asarray(std.map(N)(S.q.T, S.qdot.T, S.f.T, P)).T
    out = terms.map(N)(S.q.T, S.qdot.T)
    names = ("x", "J", "M", "T", "pi", "C_skew", "C_sym")
    rows = [_rel_rows(ev.tau_c, tau), _rel_rows(ev.sdot_c, sdot), _rel_rows(ev.tau_std_c, tau_std)]
    for name, val in zip(names, out, strict=True):
        a = np.asarray(val)
        if a.shape == (n, N):
            b = a.T
        else:  # n x (n N): block i is columns i n .. (i + 1) n
            b = a.reshape(n, N, n).transpose(1, 0, 2)
        rows.append(_rel_rows(ev.c[name], b))
    return np.maximum.reduce(rows)


#: Terms that a wrong robust law could have added to (or dropped from) zdot, for the diagnosis.
def closed_loop_sums(ev: BatchEvaluation) -> dict[str, Any]:
    """Sums over the samples for :func:`diagnosis_from_sums` (they add up across chunks): the
    squared norm of the closed-loop residual e = dchi/dt - Q dJcl/dchi' in its x, z and sigma
    rows, and for each candidate term t of the z rows, sum e_z.t and sum t.t."""
    n, m = ev.spec.n, ev.spec.m
    kpi = ev.params[2]
    e = ev.dchi - ev.Qg
    ez = e[:, n : 2 * n]
    T = ev.c["T"]
    zeros = np.zeros((len(ev), n - m))
    cands = {
        "C_skew kpi dU/dx'": _mv(ev.c["C_skew"], kpi * ev.du),
        "C_sym kpi dU/dx'": _mv(ev.c["C_sym"], kpi * ev.du),
        "kpi d2U/dx2 xdot": kpi * ev.d2u_xdot,
        "T [sigma; 0]": _mv(T, np.concatenate([ev.states.sigma, zeros], axis=1)),
        "T [d; 0]": _mv(T, np.concatenate([ev.states.d, zeros], axis=1)),
    }
    return {
        "blocks": {
            "x": float(np.sum(e[:, :n] ** 2)),
            "z": float(np.sum(ez**2)),
            "sigma": float(np.sum(e[:, 2 * n :] ** 2)),
        },
        "zt": {k: float(np.sum(ez * t)) for k, t in cands.items()},
        "tt": {k: float(np.sum(t * t)) for k, t in cands.items()},
    }


def add_sums(a: dict[str, Any] | None, b: dict[str, Any]) -> dict[str, Any]:
    """The sums of two chunks (``a`` may be None)."""
    if a is None:
        return b
    return {key: {k: a[key][k] + v for k, v in b[key].items()} for key in ("blocks", "zt", "tt")}


def diagnosis_from_sums(sums: dict[str, Any]) -> dict[str, Any]:
    """The diagnosis of :func:`diagnose_closed_loop` from :func:`closed_loop_sums`."""
    blocks_sq: dict[str, float] = sums["blocks"]
    zt: dict[str, float] = sums["zt"]
    tt: dict[str, float] = sums["tt"]
    zz = blocks_sq["z"]
    fits = {}
    for name in zt:
        a = zt[name] / tt[name] if tt[name] > 0 else 0.0
        rest = max(zz - 2 * a * zt[name] + a * a * tt[name], 0.0)
        fits[name] = {"coefficient": a, "misfit": float(np.sqrt(rest / zz)) if zz > 0 else 0.0}
    best = min(fits, key=lambda k: fits[k]["misfit"]) if zz > 0 else None
    explained = best is not None and fits[best]["misfit"] < 1e-6
    return {
        "residual_norm": float(np.sqrt(sum(blocks_sq.values()))),
        "blocks": {k: float(np.sqrt(v)) for k, v in blocks_sq.items()},
        "fits": fits,
        "explanation": (
            f"zdot differs from eq 35 by {fits[best]['coefficient']:+.6g} x {best}"
            if explained and best is not None
            else None
        ),
    }


def diagnose_closed_loop(ev: BatchEvaluation) -> dict[str, object]:
    """Where the closed-loop residual dchi/dt - Q dJcl/dchi' sits, and what explains it.

    Returns the residual's norm in the x, z and sigma rows, and for each candidate term t
    (C_skew kpi dU/dx', C_sym kpi dU/dx', kpi d2U/dx2 xdot, T [sigma; 0], T [d; 0]) the
    least-squares coefficient a over all samples of e_z ~ a t and the relative misfit
    |e_z - a t| / |e_z|: a misfit near 0 means the compiled law differs from eq 31 by a t.
    """
    return diagnosis_from_sums(closed_loop_sums(ev))


# ---------------------------------------------------------------------------- process pool
#: Per worker process: (spec, Reference, CController, CasADi functions or None) by
#: (spec path, library path).
_WORKER_CACHE: dict[tuple[str, str, bool], tuple] = {}


def chunk_residuals(
    spec_path: str, lib_path: str, states: BatchStates, casadi: bool = True
) -> dict[str, Any]:
    """Every per-sample residual (and c_vs_casadi when ``casadi`` and derive supports the spec),
    the force rates and :func:`closed_loop_sums` of one chunk of states; a top-level function
    for process-pool workers, which keep the loaded spec, reference and library."""
    from phforce.core.spec import load_spec

    key = (spec_path, lib_path, casadi)
    if key not in _WORKER_CACHE:
        spec = load_spec(spec_path)
        ref = Reference(spec)
        ctrl = CController(Path(lib_path), spec.name, "robust")
        functions = None
        if casadi:
            try:
                from phforce.derive.law import derive

                functions = derive(spec).functions()
            except (NotImplementedError, KeyError, RuntimeError):
                functions = None
        _WORKER_CACHE[key] = (spec, ref, ctrl, functions)
    spec, ref, ctrl, functions = _WORKER_CACHE[key]
    ev = evaluate_batch(spec, ctrl, ref, states)
    res = batch_residuals(ev)
    if functions is not None:
        res["c_vs_casadi"] = casadi_residuals(ev, functions)
    return {
        "residuals": res,
        "fdot": ev.fdot,
        "cond_A": ev.ref.cond_A,
        "sums": closed_loop_sums(ev),
        "seconds": ev.seconds,
    }


def parallel_residuals(
    spec: RobotSpec,
    lib: Path,
    states: BatchStates,
    *,
    workers: int = 2,
    casadi: bool = True,
    chunks: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """:func:`chunk_residuals` over ``chunks`` (default 4 x workers) slices of ``states`` on a
    ProcessPoolExecutor (spawn) with ``workers`` processes; the results (residuals, fdot,
    cond_A) concatenated in order.
    ``progress(done_samples)`` after each chunk."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    N = len(states)
    k = max(1, min(N, chunks if chunks is not None else 4 * workers))
    bounds = np.linspace(0, N, k + 1).astype(int)
    parts = [states.take(slice(a, b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    ctx = multiprocessing.get_context("spawn")
    out_res: dict[str, list[np.ndarray]] = {}
    fdot: list[np.ndarray] = []
    cond: list[np.ndarray] = []
    sums = None
    done = 0
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [
            pool.submit(chunk_residuals, str(spec.path), str(Path(lib).resolve()), part, casadi)
            for part in parts
        ]
        for part, fut in zip(parts, futures, strict=True):
            r = fut.result()
            for name, values in r["residuals"].items():
                out_res.setdefault(name, []).append(values)
            fdot.append(r["fdot"])
            cond.append(r["cond_A"])
            sums = add_sums(sums, r["sums"])
            done += len(part)
            if progress is not None:
                progress(done)
    return {
        "residuals": {name: np.concatenate(v) for name, v in out_res.items()},
        "fdot": np.concatenate(fdot),
        "cond_A": np.concatenate(cond),
        "sums": sums,
    }


@dataclass(frozen=True)
class LawComparison:
    """The compiled C against the reference over sampled states (:func:`law_comparison`)."""

    worst: dict[str, float]  # worst relative error per output
    margin: float  # worst ratio error / max(floor, c cond(A) eps) (c_vs_numpy's rule)
    margin_output: str  # the output where it occurs
    margin_index: int  # and the state
    margin_cond: float  # cond(A) there
    cond_max: float  # the largest cond(A) over the states
    rule: str  # the tolerance rule

    @property
    def passed(self) -> bool:
        """Whether every output is within its per-state tolerance at every state."""
        return bool(np.isfinite(self.margin) and self.margin <= 1.0)


def law_comparison(spec: RobotSpec, lib: Path, samples: int, seed: int = 0) -> LawComparison:
    """Relative error of the compiled laws (robust, standard, sigma_dot) and of the model terms
    (x, J, M, T, pi, C_skew, C_sym) against the NumPy/Pinocchio reference, over ``samples``
    states (q in the workspace, qdot ~ N(0, 1), f ~ f* + N(0, 3), fdot, sigma ~ N(0, 5)): the
    worst per output, and the margin against c_vs_numpy's per-state tolerance
    max(floor, c cond(A) eps) (:data:`SCALED_TOLERANCES`)."""
    ref = Reference(spec)
    rob, std = CController(lib, spec.name, "robust"), CController(lib, spec.name, "standard")
    params = np.array(spec.params_vector())
    rule = SCALED_TOLERANCES["c_vs_numpy"]
    rng = np.random.default_rng(seed)
    worst: dict[str, float] = {}
    margin, where, cond_max = -1.0, ("", 0, float("nan")), 0.0
    for i in range(samples):
        q = rng.uniform(spec.q_min, spec.q_max)
        qd = rng.normal(size=spec.n)
        f = np.array(spec.f_star) + rng.normal(0, 3, spec.m)
        fd, sg = rng.normal(0, 5, spec.m), rng.normal(0, 5, spec.m)
        t = ref.terms(q, qd)
        cond = float(condition_number_spd(t.A))
        cond_max = float(np.maximum(cond_max, cond))  # NaN propagates
        tol = float(rule.at(cond))
        tau, sd = rob.law(q, qd, f, fd, sg)
        tau_r, sd_r = ref.law_robust(q, qd, f, fd, sg, params, terms=t)
        errs = {
            "tau": _rel(tau, tau_r),
            "sigma_dot": _rel(sd, sd_r),
            "tau_standard": _rel(std.law_standard(q, qd, f), ref.law_standard(q, qd, f, params)),
        }
        c = rob.terms(q, qd)
        for k in ("x", "J", "M", "T", "pi", "C_skew", "C_sym"):
            errs[k] = _rel(c[k], getattr(t, k))
        for k, v in errs.items():
            worst[k] = float(np.maximum(worst.get(k, 0.0), v))  # NaN propagates
            ratio = v / tol if np.isfinite(v) else float("inf")
            if ratio > margin:
                margin, where = ratio, (k, i, cond)
    return LawComparison(worst, margin, where[0], where[1], where[2], cond_max, rule.rule())


def compare_laws_and_terms(
    spec: RobotSpec, lib: Path, samples: int, seed: int = 0
) -> dict[str, float]:
    """Worst relative error of the compiled laws (robust, standard, sigma_dot) and of the model
    terms (x, J, M, T, pi, C_skew, C_sym) against the NumPy/Pinocchio reference, over
    ``samples`` states (:func:`law_comparison`, which also gives the margin against the
    per-state tolerance)."""
    return law_comparison(spec, lib, samples, seed).worst
