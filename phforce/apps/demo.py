"""The built-in demo: the paper's planar elbow from spec to verified C in closed loop in MuJoCo.

Stages: derive, emit and compile the controller; compare the emitted C with generated/ (for a
shipped robot's spec; a user's spec has no checked-in C, and that goal is skipped); check the
compiled laws against the NumPy reference and the passivity proof numerically (and, for the
planar model, symbolically); check MuJoCo's model against Pinocchio's; simulate the standard and
the robust law with the calibration error and a push; report, plot and optionally write JSON.
"""

from __future__ import annotations

import functools
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.binding.controller import CController
from phforce.check.proofcheck import CheckResult, run_checks
from phforce.core.console import Console, Table
from phforce.core.paths import generated_dir
from phforce.core.schema import versioned
from phforce.core.spec import ROBOTS_DIR, RobotSpec, load_spec
from phforce.reference.model import Reference, target_configuration
from phforce.sim.metrics import (
    RunMetrics,
    force_unit,
    free_split,
    plot_force_error,
    progress_bar,
    run_metrics,
    simulate_law,
)
from phforce.sim.plant import Plant, SimResult, check_model_consistency
from phforce.toolchain.pipeline import build_robot, differing_files

if TYPE_CHECKING:
    from phforce.reference.workspace import WorkspaceReport

#: The goal that applies to shipped robots only.
GENERATED_GOAL = "emitted C equals generated/"


def is_shipped(spec: RobotSpec) -> bool:
    """Whether ``spec`` was loaded from a shipped robot's spec file (phforce/robots/<name>/)."""
    return spec.path.resolve() == (ROBOTS_DIR / spec.name / f"{spec.name}.toml").resolve()


@dataclass(frozen=True)
class GeneratedComparison:
    """The emitted C against the checked-in generated/<robot>: ``applies`` is False for a spec
    that is not a shipped robot's (``reason`` says why); ``diff`` lists the differing files."""

    applies: bool
    diff: tuple[str, ...] = ()
    reason: str = ""

    @property
    def matches(self) -> bool | None:
        """True or False when the goal applies, None when it is skipped."""
        return not self.diff if self.applies else None

    def message(self, shipped: Path) -> str:
        """One line for the demo's log."""
        if not self.applies:
            return f"generated/ goal: skipped ({self.reason})"
        if not self.diff:
            return f"emitted C matches {shipped}"
        return f"emitted C DIFFERS from {shipped}: {', '.join(self.diff)}"


def compare_with_generated(spec: RobotSpec, gen_dir: Path, shipped: Path) -> GeneratedComparison:
    """Compare the C emitted into ``gen_dir`` with ``shipped`` (generated/<robot>) when ``spec``
    is a shipped robot's spec; a missing ``shipped`` folder is a difference."""
    if not is_shipped(spec):
        return GeneratedComparison(False, reason=f"{spec.name} is not a shipped robot")
    diff = differing_files(gen_dir, shipped) if shipped.is_dir() else ["(missing)"]
    return GeneratedComparison(True, tuple(diff))


@functools.cache
def planar_identities() -> tuple[tuple[str, bool], ...]:
    """SymPy's verdict on each planar identity (all layers of one name together). They are the
    planar model's, not one spec's: proven once per process."""
    from phforce.derive.symbolic import prove_planar_identities

    out: dict[str, bool] = {}
    for proof in prove_planar_identities():  # one row per identity and layer
        out[proof.name] = out.get(proof.name, True) and proof.proven
    return tuple(out.items())


@dataclass
class DemoResult:
    """Everything the demo measured, computed once: the tables and ``--json`` both render it."""

    spec: RobotSpec
    samples: int
    checks: dict[str, CheckResult]
    symbolic: dict[str, bool]
    consistency: dict[str, float]
    workspace: WorkspaceReport
    metrics: dict[str, RunMetrics]
    generated: GeneratedComparison
    instructions: dict[str, int]
    goals: dict[str, bool]
    skipped: dict[str, str]
    plot_path: Path
    wall_s: float = 0.0

    @property
    def ratio(self) -> float:
        """Standard over robust final force error (the bias the integral action removes)."""
        std, rob = self.metrics["standard"], self.metrics["robust"]
        return std.force_error_final_N / max(rob.force_error_final_N, 1e-300)

    @property
    def passed(self) -> bool:
        """Whether every goal is met."""
        return all(self.goals.values())

    def as_dict(self) -> dict[str, Any]:
        """The ``--json`` document (without its schema version)."""
        checks = self.checks
        return {
            "robot": self.spec.name,
            "standard": self.metrics["standard"].as_dict(),
            "robust": self.metrics["robust"].as_dict(),
            "standard_over_robust_final_error": self.ratio,
            "c_vs_numpy_max_rel": checks["c_vs_numpy"].worst,
            "proof_checks": {k: c.worst for k, c in checks.items() if k != "c_vs_numpy"},
            "proof_checks_detail": {k: c.as_dict() for k, c in checks.items()},
            "symbolic_proofs": self.symbolic,
            "model_consistency_mujoco_vs_pinocchio": self.consistency,
            "workspace": self.workspace.as_dict(),
            "emitted_matches_generated": self.generated.matches,
            "instructions": self.instructions,
            "goals": self.goals,
            "goals_skipped": self.skipped,
            "plot": str(self.plot_path),
            "wall_s": self.wall_s,
        }


def demo_goals(
    spec: RobotSpec,
    checks: dict[str, CheckResult],
    symbolic: dict[str, bool],
    workspace: WorkspaceReport,
    metrics: dict[str, RunMetrics],
    generated: GeneratedComparison,
) -> tuple[dict[str, bool], dict[str, str]]:
    """The demo's goals (name -> met) and the skipped ones (name -> why)."""
    f_star = float(np.linalg.norm(spec.f_star))
    std, rob = metrics["standard"], metrics["robust"]
    ratio = std.force_error_final_N / max(rob.force_error_final_N, 1e-300)
    goals = {
        "C vs NumPy <= 1e-8": checks["c_vs_numpy"].passed,
        "proof checks within tolerance": all(c.passed for c in checks.values()),
        "SymPy identities proven": all(symbolic.values()) if symbolic else True,
        "robust |f - f*| <= 1 % f* (last second)": rob.force_error_final_N <= 0.01 * f_star,
        "standard error >= 10x robust": ratio >= 10,
        "robust recovers within 3 s of the push": rob.recovery_time_s is not None
        and rob.recovery_time_s < 3.0,
        "robust |s - s*| <= 1 deg": rob.angle_error_final_deg <= 1.0,
        "workspace cond(J) below safety.cond_J_max": workspace.passed,
    }
    if spec.m > 1:  # each constrained coordinate in its own unit
        for name, err, target in zip(
            spec.task.constrained, rob.force_errors_final, spec.f_star, strict=True
        ):
            goals[f"robust |f_{name} - f*_{name}| <= 1 % |f*_{name}| (last second)"] = (
                err <= 0.01 * abs(target)
            )
    if free_split(spec)[1]:
        goals["robust |s - s*| <= 1 mm (free positions)"] = rob.position_error_final_mm <= 1.0
    if spec.task.self_motion:
        goals["robust |s - s*| <= 1 deg (self-motion)"] = rob.self_motion_error_final_deg <= 1.0
    skipped: dict[str, str] = {}
    if generated.applies:
        goals[GENERATED_GOAL] = generated.matches is True
    else:
        skipped[GENERATED_GOAL] = generated.reason
    return goals, skipped


def compute_demo(robot: str, out_dir: Path, samples: int, console: Console) -> DemoResult:
    """Run every stage of the demo (module docstring), printing one progress line per stage,
    and return what it measured."""
    t_start = time.perf_counter()
    spec = load_spec(robot)
    console.rule(f"phforce demo: {spec.name}")
    build = build_robot(spec, out_dir, lambda m: console.print(f"[dim]·[/dim] {m}"))
    shipped = generated_dir() / spec.name
    generated = compare_with_generated(spec, build.gen_dir, shipped)
    console.print(f"[dim]·[/dim] {generated.message(shipped)}")

    ref = Reference(spec)
    ctrl = CController(build.library, spec.name, "robust")
    with progress_bar(console) as progress:
        task = progress.add_task(f"proof checks on {samples} states", total=samples)
        checks = run_checks(
            spec, ctrl, ref, samples=samples, progress=lambda i: progress.update(task, completed=i)
        )
    console.print(f"[dim]·[/dim] numerical checks done on {samples} states")

    symbolic: dict[str, bool] = {}
    if spec.n == 2:
        t0 = time.perf_counter()
        symbolic = dict(planar_identities())
        console.print(
            f"[dim]·[/dim] SymPy identities ({time.perf_counter() - t0:.1f} s): "
            + ", ".join(f"{k} {'proven' if v else 'NOT proven'}" for k, v in symbolic.items())
        )

    consistency = check_model_consistency(spec, Plant(spec))
    console.print(
        "[dim]·[/dim] MuJoCo model matches Pinocchio: "
        + ", ".join(f"{k} {v:.1e}" for k, v in consistency.items())
    )
    from phforce.reference.workspace import scan_workspace

    workspace = scan_workspace(spec, samples=min(samples, 500))
    console.print(f"[dim]·[/dim] workspace {workspace.summary()}")

    q0 = target_configuration(spec, ref)
    runs: dict[str, SimResult] = {}
    with progress_bar(console) as progress:
        for mode in ("standard", "robust"):
            runs[mode] = simulate_law(spec, build.library, mode, q0, progress)
    metrics = {mode: run_metrics(spec, sim) for mode, sim in runs.items()}
    plot_path = out_dir / f"{spec.name}_force_error.png"
    plot_force_error(spec, runs, plot_path)
    goals, skipped = demo_goals(spec, checks, symbolic, workspace, metrics, generated)
    return DemoResult(
        spec=spec,
        samples=samples,
        checks=checks,
        symbolic=symbolic,
        consistency=dict(consistency),
        workspace=workspace,
        metrics=metrics,
        generated=generated,
        instructions=dict(build.emitted.instructions),
        goals=goals,
        skipped=skipped,
        plot_path=plot_path,
        wall_s=time.perf_counter() - t_start,
    )


def render_demo(result: DemoResult, console: Console) -> None:
    """Print the demo's three tables (results, checks, goals) and the plot's path."""
    spec, checks = result.spec, result.checks
    std, rob = result.metrics["standard"], result.metrics["robust"]
    table = Table(title=f"{spec.name}: results")
    table.add_column("quantity")
    table.add_column("standard", justify="right")
    table.add_column("robust", justify="right")
    rec = "never" if rob.recovery_time_s is None else f"{rob.recovery_time_s:.2f} s"
    srec = "never" if std.recovery_time_s is None else f"{std.recovery_time_s:.2f} s"
    table.add_row(
        "final force error (mean, last 1 s)",
        f"{std.force_error_final_N:.4g} N",
        f"{rob.force_error_final_N:.4g} N",
    )
    if spec.m > 1:
        for i, name in enumerate(spec.task.constrained):
            unit = force_unit(name)
            table.add_row(
                f"final |f_{name} - f*_{name}| (mean, last 1 s; f* = {spec.f_star[i]:g} {unit})",
                f"{std.force_errors_final[i]:.4g} {unit}",
                f"{rob.force_errors_final[i]:.4g} {unit}",
            )
    table.add_row(
        "final angle error (mean, last 1 s)",
        f"{std.angle_error_final_deg:.4g} deg",
        f"{rob.angle_error_final_deg:.4g} deg",
    )
    if free_split(spec)[1]:
        table.add_row(
            "final position error (mean, last 1 s)",
            f"{std.position_error_final_mm:.4g} mm",
            f"{rob.position_error_final_mm:.4g} mm",
        )
    if spec.task.self_motion:
        table.add_row(
            "final self-motion error (mean, last 1 s)",
            f"{std.self_motion_error_final_deg:.4g} deg",
            f"{rob.self_motion_error_final_deg:.4g} deg",
        )
    table.add_row("recovery after push (to 1 % of f*)", srec, rec)
    table.add_row(
        "peak force error after push",
        f"{std.max_force_error_after_push_N:.3g} N",
        f"{rob.max_force_error_after_push_N:.3g} N",
    )
    console.print(table)

    ctab = Table(title=f"checks on {result.samples} states (compiled C, NumPy/Pinocchio reference)")
    for col in ("check", "worst", "median", "tolerance", "margin", "at state", ""):
        ctab.add_column(col, justify="right" if col not in ("check", "") else "left")
    for c in checks.values():
        ctab.add_row(
            c.description,
            f"{c.worst:.2e}",
            f"{c.median:.2e}",
            f"{c.tolerance:.0e}" if c.rule == "fixed" else c.rule,
            "-" if c.margin is None else f"{c.margin:.2e}",
            "-"
            if c.margin_index is None
            else f"#{c.margin_index}"
            + ("" if c.margin_cond is None else f", cond(A) {c.margin_cond:.2g}"),
            "[green]ok[/green]" if c.passed else "[red]FAIL[/red]",
        )
    console.print(ctab)
    console.print(
        "tolerance: fixed, or per state max(floor, c cond(A) eps), A = J M^-1 J'; "
        "margin: worst residual / its state's tolerance (pass <= 1)"
    )

    gtab = Table(title="goals")
    gtab.add_column("goal")
    gtab.add_column("", justify="left")
    for g, ok in result.goals.items():
        gtab.add_row(g, "[green]met[/green]" if ok else "[red]NOT met[/red]")
    for g, why in result.skipped.items():
        gtab.add_row(g, f"[yellow]skipped[/yellow] ({why})")
    console.print(gtab)
    console.print(f"plot: {result.plot_path}\nwall time: {result.wall_s:.1f} s")


def run_demo(
    robot: str, out_dir: Path, json_path: Path | None, samples: int, console: Console
) -> bool:
    """Run the demo (:func:`compute_demo`), print its tables (:func:`render_demo`), write the
    same result as JSON when ``json_path`` is given; return True when every goal is met."""
    result = compute_demo(robot, out_dir, samples, console)
    render_demo(result, console)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(versioned(result.as_dict()), indent=2) + "\n")
        console.print(f"json: {json_path}")
    return result.passed
