"""The ``phforce`` command line: derive, regenerate, demo.

Exit codes: 0 success, 1 a check failed, 2 bad input (spec, arguments) or a build error.

Why one module of this size: it is the argparse table of every subcommand and one thin handler
each (the work is in the modules they import, lazily, so that ``phforce --help`` stays fast);
split, the subcommands' shared option helpers would have to be imported back.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from phforce import tasks
from phforce.core.console import Console, Table, escape
from phforce.core.errors import BuildError, CheckFailed, PhforceError, cut
from phforce.core.extras import require_all

if TYPE_CHECKING:
    from phforce.core.spec import RobotSpec

console = Console(stderr=False, highlight=False, soft_wrap=True)
err_console = Console(stderr=True, highlight=False)


#: Longest error line printed (longer messages are cut).
ERROR_LINE_MAX = 1000


def _log(msg: str) -> None:
    console.print(f"[dim]·[/dim] {escape(msg)}")


def _arg_path(value: str | None, option: str) -> Path | None:
    """``value`` as a path (None stays None); PhforceError for a NUL character."""
    if value is None:
        return None
    if "\0" in value:
        raise PhforceError(f"{option} {cut(repr(value))}: a path cannot contain a NUL character")
    return Path(value)


def _writable_file(value: str | None, option: str) -> Path | None:
    """The output file of ``option``, checked before the run: not a folder, and its nearest
    existing folder writable (the file's folders are created when it is written)."""
    path = _arg_path(value, option)
    if path is None:
        return None
    shown = cut(str(path))
    try:
        if path.is_dir() or str(value).endswith(os.sep):
            raise PhforceError(f"{option} {shown}: is a folder; give a file name")
        if path.exists() and not os.access(path, os.W_OK):
            raise PhforceError(f"{option} {shown}: the file is not writable")
        probe = path.parent
        while not probe.exists():
            probe = probe.parent
        if not probe.is_dir():
            raise PhforceError(f"{option} {shown}: {cut(str(probe))} is not a folder")
        if not os.access(probe, os.W_OK | os.X_OK):
            raise PhforceError(f"{option} {shown}: {cut(str(probe))} is not writable")
    except OSError as exc:
        raise PhforceError(f"{option} {shown}: {exc.strerror}") from None
    return path


def _out_dir(value: str | None, default: Path, option: str = "--out") -> Path:
    """The output folder of ``option`` (``default`` when not given), checked before the run."""
    from phforce.toolchain.pipeline import check_out_dir

    path = _arg_path(value, option) or default
    try:
        check_out_dir(path)
    except OSError as exc:
        raise PhforceError(f"{option} {cut(str(path))}: {exc.strerror}") from None
    return path


def _at_least(value: int, least: int, option: str) -> int:
    if value < least:
        raise PhforceError(f"{option} must be >= {least}, got {value}")
    return value


def _load_checked(spec_arg: str) -> RobotSpec:
    """The spec, with the checks `derive` runs before it builds (pipeline.validate_for_build)."""
    from phforce.core.spec import load_spec
    from phforce.toolchain.pipeline import validate_for_build

    spec = load_spec(spec_arg)
    validate_for_build(spec)
    return spec


def cmd_derive(args: argparse.Namespace) -> int:
    """Derive, emit and compile one spec into --out (with --reuse: unless that build is current)."""
    from phforce.core.spec import load_spec
    from phforce.toolchain.pipeline import build_robot, cached_build

    spec = load_spec(args.spec)
    out = _out_dir(args.out, Path("phforce-out") / spec.name)
    result = (cached_build if args.reuse else build_robot)(spec, out, _log)
    console.print(
        f"[bold green]ok[/bold green] {spec.name}: {escape(str(result.gen_dir))} and "
        f"{escape(str(result.library))}"
    )
    return 0


def cmd_new(args: argparse.Namespace) -> int:
    """Write a spec and a vendored URDF for a robot phforce does not ship (phforce/apps/new.py)."""
    from phforce.apps.new import new_robot

    if args.tune:
        require_all(("mujoco",), "phforce new --tune")
    lock = {}
    for item in args.lock or ():
        joint, sep, value = item.partition("=")
        try:
            lock[joint.strip()] = float(value) if sep else float("nan")
        except ValueError:
            lock[joint.strip()] = float("nan")
        if not sep or not np.isfinite(lock[joint.strip()]):
            raise PhforceError(f"--lock {item!r}: give JOINT=VALUE with a finite value (rad or m)")
    out = _out_dir(args.out, Path(args.name))
    result = new_robot(
        _arg_path(args.urdf, "URDF") or Path(args.urdf),
        args.name,
        args.ee,
        base=args.base,
        joints=args.joints,
        lock=lock,
        tool_offset=tuple(args.tool_offset) if args.tool_offset else (0.0, 0.0, 0.0),
        task=args.task,
        constrained=args.constrained,
        period_s=args.period,
        out_dir=out,
    )
    table = Table(title=f"phforce new {args.name}: what was chosen", show_lines=False)
    for col in ("what", "value", "why"):
        table.add_column(col, overflow="fold")
    for what, value, why in result.choices:
        table.add_row(escape(what), escape(value), escape(why))
    console.print(table)
    console.print(f"[bold green]ok[/bold green] wrote {result.spec_path} and {result.urdf_path}")
    if args.tune:
        tune_args = argparse.Namespace(
            spec=str(result.spec_path), period=None, write=True, max_steps=args.tune_steps,
            json=None, out=str(result.spec_path.parent / "build"),
        )  # fmt: skip
        cmd_tune(tune_args)
    console.print(f"next: phforce verify {result.spec_path}; phforce simulate {result.spec_path}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """Search gains for the largest sampled-data stability margin (phforce/apps/tune.py)."""
    import json

    require_all(("mujoco",), "phforce tune")
    from phforce.apps.tune import MARGIN_TARGET, Trial, ks_short, tune, with_gains, write_spec
    from phforce.core.schema import versioned
    from phforce.toolchain.pipeline import cached_build

    spec = _load_checked(args.spec)
    out = _out_dir(args.out, Path("phforce-out") / "tune" / spec.name)
    json_path = _writable_file(args.json, "--json")
    if args.period is not None and not (np.isfinite(args.period) and args.period > 0):
        raise PhforceError(f"--period must be a finite number > 0, got {args.period}")
    _at_least(args.max_steps, 0, "--max-steps")
    lib = cached_build(spec, out, _log).library
    period = args.period if args.period is not None else spec.period_s
    console.print(
        f"{spec.name}: searching gains for both laws stable up to {MARGIN_TARGET:g} x the "
        f"{1e3 * period:g} ms period (sampled-data study, MuJoCo plant, compiled phf_step)"
    )

    def ms(v: float | None) -> str:
        return "unstable" if v is None else f"{1e3 * v:.3g} ms"

    def show(t: Trial) -> None:
        g, ks = t.gains, ks_short(t.gains, spec.task.free)
        console.print(
            f"  {t.move:<13} kf {g.kf:<8.4g} ks {ks:<12} kpi {g.kpi:<6.3g} "
            f"ksigma {g.ksigma:<6.3g} largest stable: standard {ms(t.standard_s)}, "
            f"robust {ms(t.robust_s)}; margin {t.margin:.2f}"
        )

    result = tune(spec, lib, period_s=period, max_steps=args.max_steps, log=show)
    chosen = result.chosen
    assert chosen is not None
    err = result.force_error_final_N
    table = Table(title=f"phforce tune {spec.name} at {1e3 * period:g} ms: {len(result.trials)} "
                  "trials")  # fmt: skip
    for col in ("move", "kf", "ks (pos/rot)", "kpi", "ksigma", "standard", "robust", "margin"):
        table.add_column(col, justify="left" if col == "move" else "right")
    for t in result.trials:
        g = t.gains
        mark = " *" if t is chosen else ""
        gains = (f"{g.kf:.4g}", ks_short(g, spec.task.free), f"{g.kpi:.3g}", f"{g.ksigma:.3g}")
        table.add_row(t.move + mark, *gains, ms(t.standard_s), ms(t.robust_s), f"{t.margin:.2f}")
    console.print(table)
    console.print(
        f"chosen (*): margin {chosen.margin:.2f}; robust law in closed loop: final |f - f*| "
        f"{err:.4g} N ({'within' if result.force_goal_met else 'NOT within'} 1 % of f*)"
    )
    if json_path is not None:
        doc = {"robot": spec.name, "period_s": period, "margin_target": MARGIN_TARGET,
               "trials": [t.as_dict() for t in result.trials], "chosen": chosen.as_dict(),
               "force_error_final_N": err, "force_goal_met": result.force_goal_met}  # fmt: skip
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(versioned(doc), indent=2) + "\n")
        console.print(f"json: {escape(str(json_path))}")
    if args.write:
        write_spec(spec.path, with_gains(spec, chosen.gains, period))
        console.print(f"[bold green]wrote[/bold green] the gains and period into {spec.path}")
    if not result.margin_goal_met:
        raise CheckFailed(f"no gains tried keep both laws stable at {1e3 * period:g} ms")
    if not result.force_goal_met:
        raise CheckFailed("the robust law misses 1 % of f* in closed loop with the chosen gains")
    return 0


def cmd_regenerate(args: argparse.Namespace) -> int:
    """Re-emit generated/ for the shipped robots (or the named ones)."""
    from phforce.toolchain.pipeline import regenerate

    for path in regenerate(args.robots or None, log=_log):
        console.print(f"[bold green]ok[/bold green] regenerated {path}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The built-in demo: one spec (planar_elbow by default) end to end with the C backend."""
    require_all(("mujoco", "matplotlib"), "phforce demo")
    from phforce.apps.demo import run_demo

    json_path = _writable_file(args.json, "--json")
    ok = run_demo(
        robot=args.robot,
        out_dir=_out_dir(args.out, Path("phforce-out/demo")),
        json_path=json_path,
        samples=_at_least(args.samples, 1, "--samples"),
        console=console,
    )
    return 0 if ok else 1


def cmd_simulate(args: argparse.Namespace) -> int:
    """One closed-loop MuJoCo run; plot and JSON on request. Exit 1 when phf_step faulted."""
    require_all(("mujoco", "matplotlib") if args.plot else ("mujoco",), "phforce simulate")
    from phforce.core.spec import SIMULATION_STEPS_MAX
    from phforce.sim.metrics import run_metrics
    from phforce.sim.simulate import fault_summary, plot_run, run, write_json

    spec = _load_checked(args.spec)
    out = _out_dir(args.out, Path("phforce-out") / "simulate" / spec.name)
    plot, json_path = _writable_file(args.plot, "--plot"), _writable_file(args.json, "--json")
    if args.duration is not None:
        dt = spec.simulation.physics_dt_s if spec.simulation is not None else spec.period_s
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise PhforceError(f"--duration must be > 0 and finite (got {args.duration})")
        if not args.duration / dt <= SIMULATION_STEPS_MAX:
            raise PhforceError(
                f"--duration {args.duration:g} s is {args.duration / dt:.3g} physics steps of "
                f"{dt:g} s (at most {SIMULATION_STEPS_MAX:g})"
            )
    sim = run(
        spec,
        args.controller,
        args.backend,
        out,
        args.duration,
        not args.no_limits,
        console,
        log=_log,
    )
    met = run_metrics(spec, sim)
    faults = fault_summary(sim)
    rec = "never" if met.recovery_time_s is None else f"{met.recovery_time_s:.2f} s"
    if not (np.isfinite(sim.push_time_s) and sim.push_time_s < sim.t[-1]):
        rec = "n/a (no push in the run)"
    console.print(
        f"{spec.name}, {args.controller} law, {args.backend} backend, {sim.t[-1]:.3g} s: "
        f"final |f - f*| {met.force_error_final_N:.4g} N, |s - s*| "
        f"{met.angle_error_final_deg:.4g} deg (means over the last second), recovery after the "
        f"push {rec}"
    )
    if faults["faults"]:
        counts = ", ".join(f"{k} {v}" for k, v in faults["counts"].items())
        console.print(
            f"goal missed: phf_step faulted on {faults['faults']} steps ({counts}), the first "
            f"({faults['first_fault_status']}) at t = {faults['first_fault_time_s']:.4f} s; "
            "the loop went on with the safe torque"
        )
    else:
        console.print("goal met: no phf_step fault")
    title = f"{spec.name}: {args.controller} law, {args.backend} backend"
    if plot is not None:
        plot_run(spec, sim, title, plot)
        console.print(f"plot: {escape(str(plot))}")
    if json_path is not None:
        meta = {
            "robot": spec.name,
            "controller": args.controller,
            "backend": args.backend,
            "limits": not args.no_limits,
            "period_s": spec.period_s,
            "passed": not faults["faults"],
        }
        write_json(spec, sim, meta, json_path)
        console.print(f"json: {escape(str(json_path))}")
    return 0 if not faults["faults"] else 1


def cmd_estimators(args: argparse.Namespace) -> int:
    """The force-rate estimator experiment (Appendix C, Figs. 8-9) and the closed loop with each."""
    require_all(("mujoco", "matplotlib"), "phforce estimators")
    from phforce.apps.estimators_study import run_command

    json_path, plot_path = _writable_file(args.json, "--json"), _writable_file(args.plot, "--plot")
    ok = run_command(
        args.spec,
        out_dir=_out_dir(args.out, Path("phforce-out/estimators")),
        json_path=json_path,
        plot_path=plot_path,
        console=console,
    )
    return 0 if ok else 1


def cmd_export_plant(args: argparse.Namespace) -> int:
    """Write the spec's MuJoCo plant as MJCF (for C programs: examples/rt_loop)."""
    require_all(("mujoco",), "phforce export-plant")
    from phforce.sim.export import export_plant_xml

    spec = _load_checked(args.spec)
    target = _writable_file(args.file, "file")
    assert target is not None
    path = export_plant_xml(spec, target)
    console.print(f"[bold green]ok[/bold green] wrote {escape(str(path))}")
    return 0


def cmd_workspace(args: argparse.Namespace) -> int:
    """Scan the spec's declared joint region for singularities (cond(J), sigma_min(J))."""
    import json

    from phforce.core.schema import versioned
    from phforce.reference.workspace import scan_workspace

    spec = _load_checked(args.spec)
    json_path = _writable_file(args.json, "--json")
    if args.self_motion_candidates:
        return _self_motion_table(spec, args, json_path)
    report = scan_workspace(
        spec,
        samples=_at_least(args.samples, 1, "--samples"),
        seed=_at_least(args.seed, 0, "--seed"),
    )
    console.print(report.summary())
    q = ", ".join(f"{v:.3f}" for v in report.q_cond_J_max)
    console.print(f"largest cond(J) at q = [{q}]")
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(versioned(report.as_dict()), indent=2) + "\n")
    if not report.passed:
        raise CheckFailed(
            f"cond(J) reaches {report.cond_J_max:.3g} in the workspace, above safety.cond_J_max "
            f"= {report.cond_J_limit:.3g}"
        )
    return 0


def _self_motion_table(spec: RobotSpec, args: argparse.Namespace, json_path: Path | None) -> int:
    """``phforce workspace --self-motion-candidates``: the comparison table (and JSON)."""
    import json

    from phforce.core.schema import versioned
    from phforce.reference.workspace import self_motion_candidates

    rows = self_motion_candidates(
        spec,
        samples=_at_least(args.samples, 1, "--samples"),
        seed=_at_least(args.seed, 0, "--seed"),
    )
    name = getattr(spec, "name", "")
    table = Table(title=f"{name}: candidates for the last self-motion coordinate")
    table.add_column("candidate", no_wrap=True)
    for col in ("cond(J) median", "cond(J) max", "cond(J) / own rows, max", "cond(A) max"):
        table.add_column(col, justify="right")
    for name, r in rows:
        table.add_row(name, f"{r.cond_J_median:.3g}", f"{r.cond_J_max:.3g}",
                      f"{r.algorithmic_ratio_max:.3g}", f"{r.cond_A_max:.3g}")  # fmt: skip
    console.print(table)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        doc = {"candidates": [{"name": n, **r.as_dict()} for n, r in rows]}
        json_path.write_text(json.dumps(versioned(doc), indent=2) + "\n")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Run benchmarks/bench_*.py (phforce step time, Pinocchio C++ baseline); merge the JSON."""
    import json

    from phforce.apps.bench import run_bench

    doc = run_bench(args.parts or None, Path(args.json), log=_log)
    console.print_json(json.dumps(doc))
    console.print(f"[bold green]ok[/bold green] wrote {args.json}")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    """Check the passivity proof of the compiled controller on one spec; report (verify.py)."""
    from phforce.check.envelope import ENVELOPES
    from phforce.check.report import print_summary, write_json, write_report
    from phforce.check.verify import VerifyOptions, run_verify

    spec = _load_checked(args.spec)
    json_path = _writable_file(args.json, "--json")
    report = _writable_file(args.report, "--report")
    opts = VerifyOptions(
        samples=_at_least(args.samples, 1, "--samples"),
        seed=_at_least(args.seed, 0, "--seed"),
        skip=frozenset(args.skip or ()),
        lib=_arg_path(args.lib, "--lib"),
        generated=_arg_path(args.generated, "--generated"),
        out_dir=_out_dir(args.out, Path(".")) if args.out else None,
        workers=_at_least(args.workers, 1, "--workers"),
        executor=args.executor,
        address=args.address,
        envelope_scenarios=ENVELOPES[args.envelope](spec),
    )
    doc = run_verify(spec, opts, console)
    print_summary(doc, console)
    if json_path is not None:
        write_json(doc, json_path)
        console.print(f"json: {escape(str(json_path))}")
    if report is not None:
        write_report(doc, report)
        console.print(f"report: {escape(str(report))}")
    return 0 if doc["passed"] else 1


def package_version() -> str:
    """The installed distribution's version (importlib.metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("phforce")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``phforce``."""
    p = argparse.ArgumentParser(
        prog="phforce",
        description="Robot description -> verified, real-time-ready port-Hamiltonian force "
        "controller (Navarro-Alarcon et al., IEEE TCST 2014).",
    )
    p.add_argument("--version", action="version", version=f"phforce {package_version()}")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("derive", help="derive, emit and compile the controller of one spec")
    d.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    d.add_argument("--out", help="output folder (default phforce-out/<robot>)")
    d.add_argument(
        "--reuse",
        action="store_true",
        help="keep the build in --out when its spec hash, library versions, generated C, runtime "
        "and generator are unchanged (as simulate and verify do)",
    )
    d.set_defaults(func=cmd_derive)
    nw = sub.add_parser("new", help="write a spec and a vendored URDF for your own robot")
    nw.add_argument("urdf", help="the robot's URDF (raw: meshes, transmissions, grippers are fine)")
    nw.add_argument("--name", required=True, help="robot name (a C identifier)")
    nw.add_argument("--ee", required=True, help="the link to regulate force at")
    nw.add_argument("--base", help="base link (default: the URDF's root link)")
    nw.add_argument("--joints", nargs="+", help="joints used (default: the path base -> ee)")
    nw.add_argument(
        "--lock",
        action="append",
        metavar="JOINT=VALUE",
        help="hold a joint at VALUE (rad or m); other unused joints lock at 0",
    )
    nw.add_argument(
        "--tool-offset",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        help="tool frame offset from the ee link's origin, m (ee link frame)",
    )
    defaults = ", ".join(f"{k} for {n}" for k, n in tasks.default_joint_counts().items())
    nw.add_argument(
        "--task",
        choices=tasks.authorable_kinds(),
        help=f"task coordinates (default by the number of joints: {defaults})",
    )
    nw.add_argument(
        "--constrained", nargs="+", help="constrained coordinates (default: the task's own)"
    )
    nw.add_argument("--period", type=float, default=1e-3, help="servo period, s (default 1e-3)")
    nw.add_argument("--out", help="folder to write NAME.toml and NAME.urdf (default ./NAME)")
    nw.add_argument(
        "--tune",
        action="store_true",
        help="then run `phforce tune --write` on the new spec (minutes)",
    )
    nw.add_argument("--tune-steps", type=int, default=3, help="tune's greedy steps (default 3)")
    nw.set_defaults(func=cmd_new)
    tn = sub.add_parser("tune", help="gains for the largest sampled-data stability margin")
    tn.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    tn.add_argument("--period", type=float, help="servo period to tune for, s (default: spec's)")
    tn.add_argument("--write", action="store_true", help="write the chosen gains into the spec")
    tn.add_argument("--max-steps", type=int, default=5, help="greedy steps (default 5)")
    tn.add_argument("--json", help="write the trials as JSON to this file")
    tn.add_argument("--out", help="build folder (default phforce-out/tune/<robot>)")
    tn.set_defaults(func=cmd_tune)
    r = sub.add_parser("regenerate", help="re-emit generated/ from the current code")
    r.add_argument("robots", nargs="*", help="shipped robots (default: all)")
    r.set_defaults(func=cmd_regenerate)
    m = sub.add_parser(
        "demo", help="derive, emit, compile, check and simulate a spec (default planar_elbow)"
    )
    m.add_argument(
        "--robot",
        default="planar_elbow",
        help="spec file (TOML) or the name of a shipped robot (default planar_elbow)",
    )
    m.add_argument("--out", default="phforce-out/demo", help="output folder")
    m.add_argument("--json", help="write the results as JSON to this file")
    m.add_argument("--samples", type=int, default=1000, help="states sampled by the checks")
    m.set_defaults(func=cmd_demo)
    sm = sub.add_parser("simulate", help="one closed-loop MuJoCo run of a spec")
    sm.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    sm.add_argument("--controller", choices=("standard", "robust"), default="robust")
    sm.add_argument(
        "--backend",
        choices=("c", "numpy"),
        default="c",
        help="compiled C (phf_step) or the NumPy/Pinocchio reference law",
    )
    sm.add_argument("--duration", type=float, help="seconds (default: the spec's duration_s)")
    sm.add_argument(
        "--no-limits",
        action="store_true",
        help="C backend without the [safety] limits (as the numpy backend)",
    )
    sm.add_argument("--plot", help="write a plot (PNG) of the run")
    sm.add_argument("--json", help="write the run's metrics as JSON")
    sm.add_argument(
        "--out",
        help="build folder for the C backend, reused while current "
        "(default phforce-out/simulate/<robot>)",
    )
    sm.set_defaults(func=cmd_simulate)
    e = sub.add_parser(
        "estimators",
        help="compare the force-rate estimators (Appendix C, Figs. 8-9) and close the loop",
    )
    e.add_argument("spec", nargs="?", default="planar_elbow", help="spec (default planar_elbow)")
    e.add_argument("--out", default="phforce-out/estimators", help="output folder")
    e.add_argument("--json", help="write the results as JSON to this file")
    e.add_argument("--plot", help="PNG to write (default <out>/<robot>_estimators.png)")
    e.set_defaults(func=cmd_estimators)
    x = sub.add_parser("export-plant", help="write the spec's MuJoCo plant as MJCF (for C)")
    x.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    x.add_argument("file", help="MJCF file to write (e.g. build/planar_elbow_plant.xml)")
    x.set_defaults(func=cmd_export_plant)
    w = sub.add_parser("workspace", help="scan the spec's joint region: cond(J), sigma_min(J)")
    w.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    w.add_argument("--samples", type=int, default=2000, help="configurations sampled")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--json", help="write the report as JSON to this file")
    w.add_argument(
        "--self-motion-candidates",
        action="store_true",
        help="redundant arms: scan the workspace with each candidate for the last self-motion "
        "coordinate (every joint's angle, the spec's swivel) and print the comparison",
    )
    w.set_defaults(func=cmd_workspace)
    b = sub.add_parser("bench", help="step-time benchmark and the Pinocchio C++ baseline")
    b.add_argument(
        "parts",
        nargs="*",
        help="step, pinocchio (default: both); only when named: verify, peer (the C++ peer of "
        "ur5's phf_law)",
    )
    b.add_argument("--json", default="phforce-out/bench/bench.json", help="JSON file to write")
    b.set_defaults(func=cmd_bench)
    v = sub.add_parser("verify", help="check the passivity proof on the compiled controller")
    v.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    v.add_argument("--samples", type=int, default=10_000, help="states sampled (default 10000)")
    v.add_argument("--seed", type=int, default=0, help="seed of the sampled states")
    v.add_argument("--json", help="write the results as JSON to this file")
    v.add_argument("--report", help="write the Markdown report to this file")
    v.add_argument("--out", help="folder for the library and plots (phforce-out/verify/<robot>)")
    v.add_argument("--lib", help="verify this compiled library instead of the spec's")
    v.add_argument(
        "--generated",
        help="verify the C of this generated folder (compiled into --out) instead of the spec's",
    )
    v.add_argument(
        "--skip",
        action="append",
        choices=("generated", "checks", "casadi", "symbolic", "audit", "discrete", "envelope"),
        help="skip a section (repeatable)",
    )
    v.add_argument("--workers", type=int, default=2, help="envelope workers (default 2)")
    v.add_argument(
        "--executor",
        default="process",
        choices=("process", "serial", "dask", "ray"),
        help="envelope executor (dask, ray: optional extras)",
    )
    v.add_argument("--address", help="dask scheduler / ray cluster address")
    v.add_argument(
        "--envelope",
        default="default",
        choices=("default", "full"),
        help="envelope grid: default (120 runs) or full (200 runs, every case compared with the "
        "law alone; phforce/check/envelope.py)",
    )
    v.set_defaults(func=cmd_verify)
    return p


def _one_line(exc: Exception) -> str:
    """The error's message as printed: its first line, cut to ERROR_LINE_MAX characters (a
    BuildError keeps the compiler's output below it), with Rich markup escaped (a message may
    quote brackets, e.g. ``phforce[dask]``)."""
    text = str(exc).strip()
    if isinstance(exc, BuildError):  # the compiler's output follows the first line: keep it
        return escape(cut(text, 50 * ERROR_LINE_MAX))
    first, _, rest = text.partition("\n")
    if rest.strip():  # e.g. a compiler's output: the first line, and how much more there was
        first = f"{first} (+{len(rest.splitlines())} more lines)"
    return escape(cut(first, ERROR_LINE_MAX))


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except CheckFailed as exc:
        err_console.print(f"[bold red]check failed:[/bold red] {_one_line(exc)}", soft_wrap=True)
        return 1
    except PhforceError as exc:
        err_console.print(f"[bold red]error:[/bold red] {_one_line(exc)}", soft_wrap=True)
        return 2
    except OSError as exc:  # an output the checks above could not foresee (disk full, ...)
        where = f" {cut(str(exc.filename))}" if exc.filename else ""
        err_console.print(
            f"[bold red]error:[/bold red] cannot write or read{escape(where)}: "
            f"{escape(exc.strerror or str(exc))}",
            soft_wrap=True,
        )
        return 2
    except KeyboardInterrupt:
        err_console.print("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
