"""Sampled-data behaviour of the shipped controller: energy balance per servo step and the largest
servo period at which the closed-loop energy still decreases.

The proof (eqs 35-39) is a continuous-time argument; the real loop is sampled: the torque is held
(zero-order hold) for one servo period, sigma is integrated by the runtime (``phf_step``, explicit
Euler, eq 34) and the force rate is the runtime's low-pass filtered secant (eq 46). This module
simulates that loop with the MuJoCo plant (:class:`phforce.sim.plant.Plant`, the spec's elastic
chain and calibration error d, no push) and the compiled controller, and evaluates along the
trajectory, at every servo sample t_k:

* the robust law's closed-loop energy Jcl = 1/2 z.z + U + 1/(2 ksigma) |sigma - d|^2 (eq 38), with
  z = pi + kpi dU/dx' (eq 27), U = K/(2k) |f - f*|^2 + ks/2 |s - s*|^2 (eqs 20, 26, for the
  chain's V = k/2 (r - L0)^2; f = k (r - L0) the true chain force), pi from the compiled terms;
* the standard law's storage S = 1/2 pi.pi + U - d.(r - r*) + |d|^2 / (2 K k) (eqs 17, 22, 25: with
  the constant disturbance d, dS/dt = -pi' C_sym pi <= 0 and S = 0 at the biased equilibrium of
  eq 23);
* the continuous-time dissipation rate P the proof predicts (eq 39: kpi |dJ/dx|_T^2 +
  |dJ/dz|_Csym^2; standard: pi' C_sym pi).

Per step, the energy balance compares the actual change J_{k+1} - J_k with the predicted
-h (P_k + P_{k+1}) / 2: the excess is the energy the sampling (hold, Euler integration of sigma,
estimator lag) injects. "Jcl still decreases" (:func:`decreasing`) is judged on the trajectory's
quarters: the largest J in each quarter must not exceed the one before (unless below 1e-9 J(0)),
and the last quarter's must be at most half of J(0). :func:`largest_stable_period` brackets the
largest such period by doubling/halving from the spec's period and then bisection.

By default the controller is ``phf_step`` as shipped, with the spec's ``[safety]`` limits (the
torque bound, sigma's anti-windup, the guards; a fault ends the run as diverged); ``limits=False``
switches every limit off, which studies the law alone. :func:`discrete_study` reports both at the
spec's period and flags a law that is stable alone but not as shipped.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from phforce.binding.controller import CController, status_name
from phforce.check.proofcheck import _CBatch
from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec, is_angular
from phforce.reference.model import Reference
from phforce.sim.plant import Plant, simulate

LAWS = ("standard", "robust")

#: The criterion of :func:`decreasing`, in words (for reports).
CRITERION = (
    "from x* + [0.3 f*/k; 5 deg] at rest with sigma = 0 and the spec's calibration error d, "
    "simulated for the horizon: no divergence, the largest J in each quarter of the run at most "
    "the previous quarter's (or below 1e-9 J(0)), and the last quarter's at most J(0)/2"
)


@dataclass
class Trajectory:
    """A sampled-data run: storage J, predicted dissipation rate P (both at the servo samples)."""

    law: str
    period_s: float
    physics_dt_s: float
    t: np.ndarray
    J: np.ndarray
    P: np.ndarray
    diverged: bool = False
    message: str = ""

    @property
    def steps(self) -> int:
        """Number of servo samples."""
        return len(self.t)


@dataclass(frozen=True)
class EnergyBalance:
    """Energy balance of a run, per servo step (see the module docstring)."""

    period_s: float
    steps: int
    J0: float
    J_end: float
    actual_change: float  # J_end - J0
    predicted_change: float  # sum of -h (P_k + P_k+1) / 2
    injected: float  # sum of the positive per-step excess (actual - predicted)
    worst_step_excess_rel: float  # largest per-step excess / J0
    fraction_steps_increasing: float  # share of steps with J_k+1 > J_k

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready form."""
        return dataclasses.asdict(self)


@dataclass
class StabilityResult:
    """Outcome of :func:`largest_stable_period` for one law."""

    law: str
    largest_stable_s: float | None  # the largest period found stable (None: none found)
    smallest_unstable_s: float | None  # the smallest period above it found unstable
    evaluations: list[dict[str, float | bool | str]] = field(default_factory=list)
    horizon_s: float = 0.0

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return dataclasses.asdict(self)


def _physics_dt(period_s: float, max_physics_dt_s: float) -> float:
    return period_s / math.ceil(period_s / max_physics_dt_s - 1e-9)


def _with_period(spec: RobotSpec, period_s: float, physics_dt_s: float) -> RobotSpec:
    sim = spec.simulation
    if sim is None:
        raise PhforceError(
            f"spec {spec.name} has no [simulation]; the sampled-data study needs one"
        )
    return dataclasses.replace(spec, period_s=period_s).with_scenario(
        simulation=dataclasses.replace(sim, physics_dt_s=physics_dt_s)
    )


def initial_state(spec: RobotSpec, ref: Reference) -> np.ndarray:
    """q at x* + [0.3 f*/k; 5 deg] (1 cm for a free length): the start of the runs
    (x* = [r0 + f*/k; s*], r0 and k each constrained coordinate's rest value and stiffness)."""
    env = spec.environment
    if env is None:
        raise PhforceError(f"spec {spec.name} has no [environment] (needed here)")
    f_star = np.array(spec.f_star)
    k = np.array(env.stiffness_vector(spec.task.constrained))
    r_star = np.array(env.rest_vector(spec.task.constrained)) + f_star / k
    x0 = np.concatenate([r_star + 0.3 * f_star / k, np.array(spec.s_star)])
    # free coordinates: 5 deg for an angle, 1 cm for a length (pose, cartesian tasks)
    names = getattr(spec.task, "names", ("distance",) + ("angle",) * (len(x0) - 1))
    for i in range(spec.m, len(x0)):
        x0[i] += math.radians(5.0) if is_angular(names[i]) else 0.01
    q_star = ref.inverse_task(np.concatenate([r_star, spec.s_star]), np.array(spec.q_seed))
    return ref.inverse_task(x0, q_star)


def storage(
    spec: RobotSpec,
    law: str,
    x: np.ndarray,
    pi: np.ndarray,
    T: np.ndarray,
    C_sym: np.ndarray,
    sigma: np.ndarray,
    d: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(J, P) at N samples: the law's storage and its predicted dissipation rate (module
    docstring; eqs 17, 22-27, 38-39). x, pi (N, n); T, C_sym (N, n, n); sigma (N, m)."""
    env = spec.environment
    if env is None:
        raise PhforceError(f"spec {spec.name} has no [environment]")
    m = spec.m
    g = spec.gains
    big_k = g.kf + 1.0
    k = np.array(env.stiffness_vector(spec.task.constrained))
    rest = np.array(env.rest_vector(spec.task.constrained))
    f_star, s_star = np.array(spec.f_star), np.array(spec.s_star)
    f = k * (x[:, :m] - rest)
    fe, se = f - f_star, x[:, m:] - s_star
    U = 0.5 * big_k * np.sum(fe**2 / k, axis=1) + 0.5 * g.ks * np.sum(se**2, axis=1)
    du = np.concatenate([big_k * fe, g.ks * se], axis=1)
    if law == "robust":
        z = pi + g.kpi * du
        J = 0.5 * np.sum(z**2, axis=1) + U + np.sum((sigma - d) ** 2, axis=1) / (2 * g.ksigma)
        P = g.kpi * np.einsum("ni,nij,nj->n", du, T, du) + np.einsum("ni,nij,nj->n", z, C_sym, z)
        return J, P
    r_star = rest + f_star / k
    J = (
        0.5 * np.sum(pi**2, axis=1)
        + U
        - (x[:, :m] - r_star) @ d
        + float(np.sum(d * d / k)) / (2 * big_k)
    )
    P = np.einsum("ni,nij,nj->n", pi, C_sym, pi)
    return J, P


def simulate_storage(
    spec: RobotSpec,
    lib: Path,
    law: str,
    period_s: float,
    duration_s: float = 2.0,
    *,
    ref: Reference | None = None,
    q0: np.ndarray | None = None,
    max_physics_dt_s: float = 1e-4,
    limits: bool = True,
) -> Trajectory:
    """Run the sampled-data loop (MuJoCo plant, compiled ``law`` via phf_step at ``period_s``)
    from :func:`initial_state` and evaluate the storage along it.

    A diverged run is a result, not an error: when MuJoCo reports the state non-finite or
    unstable, when ``phf_step`` faults, or when the compiled terms (``phf_terms``) or the
    storage are not finite at a sample, the run is returned with ``diverged=True``, the reason
    in ``message`` and the samples before the first bad one."""
    if law not in LAWS:
        raise PhforceError(f"unknown law {law!r} (standard or robust)")
    ref = ref if ref is not None else Reference(spec)
    q0 = q0 if q0 is not None else initial_state(spec, ref)
    dt = _physics_dt(period_s, max_physics_dt_s)
    sp = _with_period(spec, period_s, dt)
    plant = Plant(sp, push=False)
    ctrl = CController(lib, spec.name, law)
    ctrl.set_params(np.array(spec.params_vector()))  # the spec's gains, whatever lib was built with
    if not limits and hasattr(ctrl, "unlimited"):
        ctrl.unlimited()
    sigmas: list[np.ndarray] = []
    rows: dict[str, list[np.ndarray]] = {"q": [], "qdot": [], "x": []}

    def controller(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        sigmas.append(ctrl.sigma)
        rows["q"].append(q)
        rows["qdot"].append(qdot)
        rows["x"].append(plant.task_coordinates())
        return ctrl.step(q, qdot, f, period_s)

    diverged, message = False, ""
    try:
        simulate(plant, controller, q0, duration_s, period_s)
    except PhforceError as exc:  # MuJoCo's divergence, or phf_step's fault at a wild state
        diverged, message = True, str(exc).splitlines()[0]
    q = np.array(rows["q"]).reshape(-1, spec.n)
    qdot = np.array(rows["qdot"]).reshape(-1, spec.n)
    x = np.array(rows["x"], dtype=float).reshape(len(q), spec.task.dim)
    sigma = np.array(sigmas).reshape(len(q), spec.m)
    assert sp.simulation is not None  # _with_period required it
    d = np.asarray(sp.simulation.force_offset, dtype=float)
    # the trajectory ends at the first sample whose state, compiled terms or storage is not
    # finite (or at which phf_terms fails): a diverged run is a result, not an error
    finite = np.all(np.isfinite(np.concatenate([q, qdot, x, sigma], axis=1)), axis=1)
    keep = int(np.argmin(finite)) if not np.all(finite) else len(q)
    if keep < len(q):
        diverged = True
        message = message or f"non-finite state at t = {keep * period_s:.4f} s"
    q, qdot, x, sigma = q[:keep], qdot[:keep], x[:keep], sigma[:keep]
    terms, status = _CBatch(ctrl).terms_status(q, qdot)
    with np.errstate(over="ignore", invalid="ignore"):
        J, P = storage(spec, law, x, terms["pi"], terms["T"], terms["C_sym"], sigma, d)
    good = (status == 0) & np.isfinite(J) & np.isfinite(P)
    keep = int(np.argmin(good)) if not np.all(good) else len(J)
    if keep < len(J):
        why = (
            f"phf_terms returned {status_name(int(status[keep]))}"
            if status[keep] != 0
            else "non-finite storage"
        )
        diverged = True
        message = (message + "; " if message else "") + f"{why} at t = {keep * period_s:.4f} s"
        J, P = J[:keep], P[:keep]
    return Trajectory(
        law=law,
        period_s=period_s,
        physics_dt_s=dt,
        t=np.arange(len(J)) * period_s,
        J=J,
        P=P,
        diverged=diverged,
        message=message,
    )


def energy_balance(traj: Trajectory) -> EnergyBalance:
    """The per-step energy balance of a run (module docstring)."""
    J, P, h = traj.J, traj.P, traj.period_s
    dJ = np.diff(J)
    pred = -0.5 * h * (P[1:] + P[:-1])
    excess = dJ - pred
    j0 = float(J[0]) if len(J) else float("nan")
    return EnergyBalance(
        period_s=h,
        steps=len(dJ),
        J0=j0,
        J_end=float(J[-1]) if len(J) else float("nan"),
        actual_change=float(np.sum(dJ)),
        predicted_change=float(np.sum(pred)),
        injected=float(np.sum(np.maximum(excess, 0.0))),
        worst_step_excess_rel=float(np.max(excess) / j0) if len(dJ) else float("nan"),
        fraction_steps_increasing=float(np.mean(dJ > 0)) if len(dJ) else float("nan"),
    )


def decreasing(traj: Trajectory, floor_rel: float = 1e-9, final_ratio: float = 0.5) -> bool:
    """Whether the storage decreases along the run (:data:`CRITERION`)."""
    J = traj.J
    if traj.diverged or len(J) < 8 or not np.all(np.isfinite(J)):
        return False
    quarters = [float(np.max(part)) for part in np.array_split(J, 4)]
    floor = floor_rel * float(J[0])
    monotone = all(quarters[i + 1] <= quarters[i] or quarters[i + 1] <= floor for i in range(3))
    return monotone and quarters[3] <= final_ratio * float(J[0])


def largest_stable_period(
    spec: RobotSpec,
    lib: Path,
    law: str,
    *,
    start_s: float | None = None,
    horizon_s: float = 2.0,
    rel_tol: float = 0.02,
    min_period_s: float = 1e-4,
    max_period_s: float = 0.2,
    ref: Reference | None = None,
    limits: bool = False,
    max_physics_dt_s: float = 1e-4,
    progress: Callable[[str], None] | None = None,
) -> StabilityResult:
    """The largest servo period at which the storage still decreases (:func:`decreasing`).

    From ``start_s`` (default: the spec's period) the period is doubled while stable (halved
    while unstable) to bracket the boundary, which is then bisected until the bracket is within
    ``rel_tol`` of the stable end. Every run is recorded in ``evaluations``. ``limits`` defaults
    to off here (the law alone, as ``phforce tune`` searches it); :func:`discrete_study` passes
    its own ``limits`` (on by default).
    """
    ref = ref if ref is not None else Reference(spec)
    q0 = initial_state(spec, ref)
    result = StabilityResult(law, None, None, horizon_s=horizon_s)

    def stable(h: float) -> bool:
        traj = simulate_storage(
            spec,
            lib,
            law,
            h,
            horizon_s,
            ref=ref,
            q0=q0,
            limits=limits,
            max_physics_dt_s=max_physics_dt_s,
        )
        ok = decreasing(traj)
        j = traj.J
        result.evaluations.append(
            {
                "period_s": h,
                "stable": ok,
                "diverged": traj.diverged,
                "message": traj.message,
                "J_last_quarter_over_J0": float(np.max(np.array_split(j, 4)[-1]) / j[0])
                if len(j) >= 8
                else float("nan"),
            }
        )
        if progress is not None:
            progress(f"{law} law, period {h * 1e3:.3f} ms: {'stable' if ok else 'unstable'}")
        return ok

    h = start_s if start_s is not None else spec.period_s
    lo: float | None = None
    hi: float | None = None
    if stable(h):
        lo = h
        while hi is None:
            h *= 2.0
            if h > max_period_s:
                break
            if stable(h):
                lo = h
            else:
                hi = h
    else:
        hi = h
        while lo is None:
            h /= 2.0
            if h < min_period_s:
                break
            if stable(h):
                lo = h
            else:
                hi = h
    if lo is not None and hi is not None:
        while hi - lo > rel_tol * lo:
            mid = 0.5 * (lo + hi)
            if stable(mid):
                lo = mid
            else:
                hi = mid
    result.largest_stable_s = lo
    result.smallest_unstable_s = hi
    return result


def discrete_study(
    spec: RobotSpec,
    lib: Path,
    *,
    horizon_s: float = 2.0,
    rel_tol: float = 0.02,
    laws: tuple[str, ...] = LAWS,
    limits: bool = True,
    max_physics_dt_s: float = 1e-4,
    progress: Callable[[str], None] | None = None,
) -> dict[str, object]:
    """The discrete-time section of ``phforce verify``: at the spec's period, the energy balance
    and the stability verdict of each law run by ``phf_step`` with the spec's limits (``limits``,
    default on) and, in ``laws_without_limits``, of the law alone; the largest stable period of
    each law (with ``limits``). ``limits_regressions`` names the laws whose loop is stable at the
    period alone but not with the limits."""
    ref = Reference(spec)
    out: dict[str, Any] = {
        "plant": "MuJoCo (phforce.sim.plant.Plant: the spec's URDF, elastic chain and calibration "
        "error d, no push; physics step <= max_physics_dt_s dividing the period)",
        "controller": "compiled phf_step: zero-order hold, sigma integrated by the runtime, "
        "low-pass secant force rate (eq 46)"
        + ("; the spec's safety limits on" if limits else "; safety limits off"),
        "period_s": spec.period_s,
        "horizon_s": horizon_s,
        "max_physics_dt_s": max_physics_dt_s,
        "bisection_rel_tol": rel_tol,
        "criterion": CRITERION,
        "laws": {},
    }

    def at_period(law: str, with_limits: bool) -> dict[str, Any]:
        traj = simulate_storage(
            spec,
            lib,
            law,
            spec.period_s,
            horizon_s,
            ref=ref,
            limits=with_limits,
            max_physics_dt_s=max_physics_dt_s,
        )
        return {
            "stable_at_period": decreasing(traj),
            "diverged_at_period": traj.diverged,
            "message_at_period": traj.message,
            "energy_balance_at_period": energy_balance(traj).as_dict(),
        }

    for law in laws:
        entry = at_period(law, limits)
        res = largest_stable_period(
            spec,
            lib,
            law,
            horizon_s=horizon_s,
            rel_tol=rel_tol,
            ref=ref,
            limits=limits,
            max_physics_dt_s=max_physics_dt_s,
            progress=progress,
        )
        out["laws"][law] = {
            **entry,
            "largest_stable_period_s": res.largest_stable_s,
            "smallest_unstable_period_s": res.smallest_unstable_s,
            "evaluations": res.evaluations,
        }
    if limits:
        alone = {law: at_period(law, False) for law in laws}
        out["laws_without_limits"] = alone
        out["limits_regressions"] = [
            law
            for law in laws
            if alone[law]["stable_at_period"] and not out["laws"][law]["stable_at_period"]
        ]
    return out
