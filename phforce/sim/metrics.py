"""Figures of a closed-loop run and the helpers that make one.

The errors the demo, ``simulate``, the envelope and the tests measure on a
:class:`phforce.sim.plant.SimResult` (|f - f*|, the free coordinates' angle, position and
self-motion errors, the recovery after a push: :class:`RunMetrics`), one run of a compiled law on
the MuJoCo plant (:func:`simulate_law`), the paper's Fig. 4 (:func:`plot_force_error`) and the
progress bar of long runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from phforce.binding.controller import CController
from phforce.core.console import Console, progress
from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec
from phforce.sim.plant import Plant, SimResult, simulate


@dataclass(frozen=True)
class RunMetrics:
    """Figures of one closed-loop run (servo-rate samples)."""

    force_error_final_N: float
    angle_error_final_deg: float
    recovery_time_s: float | None
    max_force_error_after_push_N: float
    #: |s - s*| of the free lengths (cartesian/pose tasks), mm; 0 when every s is an angle
    position_error_final_mm: float = 0.0
    #: |s - s*| of the self-motion coordinates (redundant arms), deg; 0 when there are none
    self_motion_error_final_deg: float = 0.0
    #: |f_i - f*_i| of each constrained coordinate (N for a length, N m for an orientation)
    force_errors_final: tuple[float, ...] = ()

    def as_dict(self) -> dict[str, float | tuple[float, ...] | None]:
        """JSON-ready form."""
        return dict(self.__dict__)


def force_error(spec: RobotSpec, sim: SimResult) -> np.ndarray:
    """|f - f*| at every servo sample (the norm over the m constrained coordinates)."""
    return np.linalg.norm(sim.f - np.array(spec.f_star), axis=1)


def force_errors(spec: RobotSpec, sim: SimResult) -> np.ndarray:
    """|f_i - f*_i| at every servo sample, shape (samples, m): one column per constrained
    coordinate (N for a length, N m for an orientation coordinate)."""
    return np.abs(sim.f - np.array(spec.f_star))


def force_unit(name: str) -> str:
    """The unit of f for the constrained coordinate ``name``: N m for an angle, else N."""
    from phforce.core.spec import is_angular

    return "N m" if is_angular(name) else "N"


def free_split(spec: RobotSpec) -> tuple[list[int], list[int]]:
    """Indices into s of the task's free angles and of its free lengths (the self-motion
    coordinates are neither: :func:`_self_motion_indices`)."""
    from phforce.core.self_motion import is_self_motion
    from phforce.core.spec import is_angular

    free = spec.task.names[spec.m :]
    own = [i for i, c in enumerate(free) if not is_self_motion(c)]
    angles = [i for i in own if is_angular(free[i])]
    return angles, [i for i in own if i not in angles]


def _self_motion_indices(spec: RobotSpec) -> list[int]:
    """Indices into s of the self-motion coordinates (the last ones)."""
    k = len(spec.task.self_motion)
    free = len(spec.task.names) - spec.m
    return list(range(free - k, free))


def _angle_norm_deg(spec: RobotSpec, sim: SimResult, idx: list[int]) -> np.ndarray:
    ds = sim.x[:, spec.m :][:, idx] - np.array(spec.s_star)[idx]
    ds = (ds + math.pi) % (2 * math.pi) - math.pi
    return np.degrees(np.linalg.norm(ds, axis=1))


def angle_error_deg(spec: RobotSpec, sim: SimResult) -> np.ndarray:
    """|s - s*| over the task's free angles in degrees, wrapped to (-180, 180] (pose: the
    rotation vector error, i.e. the angle between R and R_ref when s* = 0); zeros when no free
    coordinate is one. Self-motion coordinates: :func:`self_motion_error_deg`."""
    return _angle_norm_deg(spec, sim, free_split(spec)[0])


def self_motion_error_deg(spec: RobotSpec, sim: SimResult) -> np.ndarray:
    """|s - s*| over the self-motion coordinates in degrees (wrapped); zeros when none."""
    return _angle_norm_deg(spec, sim, _self_motion_indices(spec))


def position_error_mm(spec: RobotSpec, sim: SimResult) -> np.ndarray:
    """|s - s*| over the free lengths (cartesian/pose positions), mm; zeros when there are none."""
    _, lengths = free_split(spec)
    ds = sim.x[:, spec.m :][:, lengths] - np.array(spec.s_star)[lengths]
    return 1e3 * np.linalg.norm(ds, axis=1)


def run_metrics(spec: RobotSpec, sim: SimResult, band: float = 0.01) -> RunMetrics:
    """Final errors (mean over the last second) and the recovery time after the push.

    The recovery time runs from the start of the push until |f - f*| stays within ``band`` f*
    for the rest of the run; None when it never settles.
    """
    err = force_error(spec, sim)
    ang = angle_error_deg(spec, sim)
    last = sim.t >= sim.t[-1] - 1.0
    after = sim.t >= sim.push_time_s
    threshold = band * float(np.linalg.norm(spec.f_star))
    outside = np.nonzero(after & (err > threshold))[0]
    if outside.size == 0:
        recovery: float | None = 0.0
    elif outside[-1] == len(err) - 1:
        recovery = None
    else:
        recovery = float(sim.t[outside[-1] + 1] - sim.push_time_s)
    return RunMetrics(
        force_error_final_N=float(err[last].mean()),
        angle_error_final_deg=float(ang[last].mean()),
        recovery_time_s=recovery,
        max_force_error_after_push_N=float(err[after].max()) if after.any() else 0.0,
        position_error_final_mm=float(position_error_mm(spec, sim)[last].mean()),
        self_motion_error_final_deg=float(self_motion_error_deg(spec, sim)[last].mean()),
        force_errors_final=tuple(float(v) for v in force_errors(spec, sim)[last].mean(axis=0)),
    )


def simulate_law(
    spec: RobotSpec, lib: Path, mode: str, q0: np.ndarray, progress: Any = None
) -> SimResult:
    """Closed loop in MuJoCo with the compiled ``mode`` law at the servo period."""
    sim_spec = spec.simulation
    if sim_spec is None:
        raise PhforceError(f"spec {spec.name} has no [simulation]; the demo needs one")
    ctrl = CController(lib, spec.name, mode)
    plant = Plant(spec)
    period = spec.period_s

    def controller(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        return ctrl.step(q, qdot, f, period)

    task = None
    if progress is not None:
        task = progress.add_task(f"MuJoCo, {mode} law ({sim_spec.duration_s:g} s)", total=1.0)

    def tick(fraction: float) -> None:
        if progress is not None and task is not None:
            progress.update(task, completed=fraction)

    return simulate(plant, controller, q0, sim_spec.duration_s, period, progress=tick)


def plot_force_error(spec: RobotSpec, runs: dict[str, SimResult], path: Path) -> None:
    """Fig. 4 of the paper: |f - f*| against time, standard (top) and robust (bottom)."""
    from phforce.core.extras import pyplot

    plt = pyplot("the demo's plot")

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    band = 0.01 * float(np.linalg.norm(spec.f_star))
    for ax, (mode, sim) in zip(axes[:2], runs.items(), strict=True):
        ax.plot(sim.t, force_error(spec, sim), lw=1.0, color="C0" if mode == "standard" else "C3")
        ax.axhline(band, color="k", ls=":", lw=0.8, label="1 % of f*")
        ax.axvspan(sim.push_time_s, sim.push_end_s, color="0.85", label="push")
        ax.set_yscale("log")
        ax.set_ylabel("|f - f*| (N)")
        ax.set_title(
            f"{mode} energy shaping"
            + (" (eq 16)" if mode == "standard" else " with integral action (eqs 31-34)")
        )
        ax.legend(loc="upper right", fontsize=8)
    lengths = bool(free_split(spec)[1])
    for mode, sim in runs.items():
        axes[2].plot(sim.t, angle_error_deg(spec, sim), lw=1.0, label=f"{mode}, angle (deg)")
        if lengths:
            axes[2].plot(
                sim.t, position_error_mm(spec, sim), lw=1.0, ls="--", label=f"{mode}, position (mm)"
            )
        if spec.task.self_motion:
            axes[2].plot(sim.t, self_motion_error_deg(spec, sim), lw=1.0, ls=":",
                         label=f"{mode}, self-motion (deg)")  # fmt: skip
    axes[2].set_ylabel("|s - s*| (deg, mm)" if lengths else "|s - s*| (deg)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="upper right", fontsize=8)
    axes[2].set_yscale("log")
    assert spec.simulation is not None  # the runs were simulated with it
    d = ", ".join(f"{v:g}" for v in spec.simulation.force_offset)
    fig.suptitle(
        f"{spec.name}: calibration error d = {d} N, "
        f"servo period {spec.period_s * 1e3:g} ms (C backend, MuJoCo)"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def progress_bar(console: Console) -> Any:
    """The transient progress bar of the demo's long steps (description, bar, time left)."""
    return progress(console, time_left=True)
