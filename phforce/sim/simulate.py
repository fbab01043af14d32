"""`phforce simulate`: one closed-loop MuJoCo run of a spec with either law on either backend.

Backends: ``c`` is the compiled controller (the spec derived and compiled into the output folder,
or the build already there while it is current: pipeline.cached_build), stepped by the runtime's
phf_step with its safety limits; ``numpy`` is the independent NumPy/Pinocchio reference law with
the NumPy reference of the spec's force-rate estimator (``[servo] fdot_estimator``, Appendix C)
and forward-Euler sigma (eq 34), without safety limits.
``--no-limits`` turns the C backend's limits off, so both backends can be compared like for like.

A ``phf_step`` fault is an outcome of the run, as in a real servo loop: the step outputs its safe
torque (-D qdot, phforce.h) and the loop goes on; :func:`fault_summary` says when the first one
happened and how many there were.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from phforce.binding.controller import CController, status_name
from phforce.core import estimator_kinds
from phforce.core.console import Console
from phforce.core.errors import PhforceError
from phforce.core.schema import versioned
from phforce.core.spec import RobotSpec
from phforce.reference.estimators import EstimatorConfig, config_of, make_estimator
from phforce.reference.model import Reference, target_configuration
from phforce.sim.metrics import angle_error_deg, force_error, progress_bar, run_metrics
from phforce.sim.plant import Plant, SimResult, simulate
from phforce.toolchain.pipeline import Log, cached_build

CONTROLLERS = ("standard", "robust")
BACKENDS = ("c", "numpy")


@dataclass
class NumpyController:
    """The reference servo step: the spec's force-rate estimator (its NumPy reference, fed as
    phf_step feeds the C one; the default kind at ``fdot_cutoff_hz`` for a spec without estimator
    settings), the law, sigma += dt sigma_dot."""

    spec: RobotSpec
    ref: Reference
    mode: str

    def __post_init__(self) -> None:
        m = self.spec.m
        self.params = np.array(self.spec.params_vector())
        self.sigma = np.zeros(m)
        es = self.spec.estimator
        cfg = (
            config_of(es, m)
            if es is not None
            else EstimatorConfig(
                kind=estimator_kinds.DEFAULT_KIND, m=m, cutoff_hz=self.spec.fdot_cutoff_hz
            )
        )
        self.estimator = make_estimator(cfg)
        self.uses_r = estimator_kinds.by_name(cfg.kind).uses_r

    def step(self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, dt: float) -> np.ndarray:
        """One servo period; returns tau."""
        m = self.spec.m
        if self.uses_r:  # r = x(q)[:m], rdot = (J(q) qdot)[:m], as phf_step
            x, J, _ = self.ref.task(q)
            r, rdot = x[:m], (J @ qdot)[:m]
        else:
            r = rdot = np.zeros(m)
        fdot = self.estimator.update(f, r, rdot, dt)
        if self.mode == "standard":
            return self.ref.law_standard(q, qdot, f, self.params)
        tau, sigma_dot = self.ref.law_robust(q, qdot, f, fdot, self.sigma, self.params)
        self.sigma = self.sigma + dt * sigma_dot
        return tau


def run(
    spec: RobotSpec,
    controller: str,
    backend: str,
    out_dir: Path,
    duration_s: float | None = None,
    limits: bool = True,
    console: Console | None = None,
    log: Log | None = None,
    library: Path | None = None,
) -> SimResult:
    """Simulate ``spec`` in MuJoCo with ``controller`` on ``backend``; returns the run.

    The C backend runs ``library`` when given (a compiled controller of ``spec``), else builds
    into ``out_dir`` or reuses the build there (:func:`cached_build`); ``log`` receives its
    messages.
    """
    if controller not in CONTROLLERS:
        raise PhforceError(f"--controller must be one of {', '.join(CONTROLLERS)}")
    if backend not in BACKENDS:
        raise PhforceError(f"--backend must be one of {', '.join(BACKENDS)}")
    if spec.simulation is None or spec.environment is None:
        raise PhforceError(f"spec {spec.name} needs [simulation] and [environment] to simulate")
    duration = spec.simulation.duration_s if duration_s is None else float(duration_s)
    if not duration > 0:
        raise PhforceError(f"--duration must be > 0 (got {duration})")
    ref = Reference(spec)
    period = spec.period_s
    if backend == "c":
        lib = library or cached_build(spec, out_dir, log or (lambda _: None)).library
        c = CController(lib, spec.name, controller)
        if not limits:
            c.unlimited()
        c_statuses: list[int] = []
        statuses: list[int] | None = c_statuses

        def step(q: np.ndarray, qdot: np.ndarray, f: np.ndarray, dt: float) -> np.ndarray:
            status, tau = c.step_status(q, qdot, f, dt)  # a fault: the safe torque, go on
            c_statuses.append(status)
            return tau

    else:
        statuses = None
        step = NumpyController(spec, ref, controller).step

    def law(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        return step(q, qdot, f, period)

    q0 = target_configuration(spec, ref)
    with progress_bar(console or Console()) as progress:
        task = progress.add_task(
            f"{spec.name}: {controller} law, {backend} backend, {duration:g} s", total=1.0
        )
        sim = simulate(
            Plant(spec),
            law,
            q0,
            duration,
            period,
            progress=lambda frac: progress.update(task, completed=frac),
        )
    if statuses is not None:
        sim.status = np.array(statuses, dtype=int)
    return sim


def fault_summary(sim: SimResult) -> dict[str, Any]:
    """The run's phf_step faults (negative statuses): ``faults`` (how many steps), ``counts``
    (status name -> steps), ``first_fault_time_s`` and ``first_fault_status`` (None without a
    fault); an empty summary (0 faults) for a run without statuses (the numpy backend)."""
    st = sim.status if sim.status is not None else np.zeros(0, dtype=int)
    bad = np.nonzero(st < 0)[0]
    codes, counts = np.unique(st[bad], return_counts=True)
    first = int(bad[0]) if bad.size else None
    return {
        "faults": int(bad.size),
        "counts": {status_name(int(k)): int(v) for k, v in zip(codes, counts, strict=True)},
        "first_fault_time_s": None if first is None else float(sim.t[first]),
        "first_fault_status": None if first is None else status_name(int(st[first])),
    }


def plot_run(spec: RobotSpec, sim: SimResult, title: str, path: Path) -> None:
    """Force error, free-coordinate error and joint torques against time."""
    from phforce.core.extras import pyplot

    plt = pyplot("simulate's plot")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].semilogy(sim.t, np.maximum(force_error(spec, sim), 1e-12))
    axes[0].axhline(
        0.01 * float(np.linalg.norm(spec.f_star)), color="k", ls=":", lw=0.8, label="1 % of f*"
    )
    axes[0].set_ylabel("|f - f*| (N)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].semilogy(sim.t, np.maximum(angle_error_deg(spec, sim), 1e-12))
    axes[1].set_ylabel("|s - s*| (deg)")
    for j in range(sim.tau.shape[1]):
        axes[2].plot(sim.t, sim.tau[:, j], lw=0.8, label=spec.joints[j])
    axes[2].set_ylabel("tau (N m)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="upper right", fontsize=7, ncol=3)
    if np.isfinite(sim.push_time_s):
        for ax in axes:
            ax.axvspan(sim.push_time_s, sim.push_end_s, color="0.85")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_json(spec: RobotSpec, sim: SimResult, meta: dict[str, object], path: Path) -> None:
    """The run's metrics (as the demo computes them) and its final state, as JSON."""
    doc = {
        **meta,
        "metrics": run_metrics(spec, sim).as_dict(),
        "faults": fault_summary(sim),
        "samples": int(sim.t.size),
        "final": {
            "t": float(sim.t[-1]),
            "q": sim.q[-1].tolist(),
            "f": sim.f[-1].tolist(),
            "x": sim.x[-1].tolist(),
            "tau": sim.tau[-1].tolist(),
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(versioned(doc), indent=2) + "\n")
