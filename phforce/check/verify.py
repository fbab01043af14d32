"""``phforce verify``: the passivity proof of the shipped controller, checked on one robot.

Sections (each can be skipped):

* ``generated``: the compiled descriptor's gains, targets, period, limits, monitor and estimator
  settings against the spec, and every function the generated C exports (the ``jacobian`` kernel
  and the singularity guard it feeds, the model terms, both laws, the online energy, eq 40's
  torque terms) against the NumPy/Pinocchio reference on a few hundred states
  (:mod:`phforce.check.generated`);
* ``checks``: on N sampled states (:func:`phforce.check.proofcheck.sample_batch`) every identity
  of the proof, evaluated on the compiled C with the NumPy/Pinocchio reference as the independent
  side (:data:`phforce.check.proofcheck.VERIFY_TOLERANCES`, the residual checks' tolerances scaled
  per state with cond(A) by :data:`phforce.check.proofcheck.SCALED_TOLERANCES`; each check reports
  its margin, the worst residual / tolerance, and that state: T symmetric positive definite and T T
  = A (eq 24), xdot = T pi (eq 6), KE = pi.pi/2 (eq 25), C_skew skew (eq 7), eq 43, the closed loop
  dchi/dt = Q dJcl/dchi' from the reference plant driven by the compiled law (eqs 35-38),
  sym(Q) <= 0 and the energy rate of eq 39), the C against the reference laws, and
* ``casadi``: the compiled C against derive's CasADi graph evaluated in Python (second opinion);
* ``symbolic``: for n = 2, the SymPy proofs of the planar identities (proven / not proven);
* ``audit``: the paper's Appendix B (eqs 44-45), the literal C(x, z) of eqs 28/37 and eq 40,
  measured (:mod:`phforce.check.audit`; these are findings about the paper, not pass/fail checks);
* ``discrete``: the sampled loop (:mod:`phforce.check.discrete`) with ``phf_step`` as shipped (the
  spec's limits on): energy balance per step at the spec's period and the largest period at
  which the closed-loop energy still decreases; the law alone (limits off) at the spec's period;
* ``envelope``: the robustness sweep (:mod:`phforce.check.envelope`: stiffness, noise, delay,
  d, push and damping) with ``phf_step`` as shipped and the law alone, as a table and a plot.

The verdict fails when a descriptor value differs from the spec, a generated function from the
reference, a check exceeds its tolerance, a SymPy identity is not proven, the robust
law's energy does not decrease at the spec's own servo period, or a case that is stable (the
sampled-data study) or converges (the envelope) with the law alone is not with the limits on.
The result is one JSON document (schema in docs/verify.md) and optionally a Markdown
report.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from phforce.core.console import Console, progress
from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec

SCHEMA = "phforce-verify/1"
SECTIONS = ("generated", "checks", "casadi", "symbolic", "audit", "discrete", "envelope")
#: From this many states on (and with more than one worker) the checks run on a process pool.
PARALLEL_MIN_SAMPLES = 20_000
#: States of the audit when the checks ran on a process pool (the first of the same sample).
AUDIT_SAMPLES = 10_000


@dataclass
class VerifyOptions:
    """What ``phforce verify`` runs (see the module docstring)."""

    samples: int = 10_000
    seed: int = 0
    skip: frozenset[str] = field(default_factory=frozenset)
    lib: Path | None = None
    generated: Path | None = None
    out_dir: Path | None = None
    workers: int = 2
    executor: str = "process"
    address: str | None = None
    discrete_horizon_s: float = 2.0
    envelope_duration_s: float = 10.0
    envelope_scenarios: list[Any] | None = None

    def runs(self, section: str) -> bool:
        """Whether ``section`` is to be run."""
        return section not in self.skip


def _progress(console: Console) -> Any:
    return progress(console)


def default_out_dir(spec: RobotSpec, opts: VerifyOptions) -> Path:
    """--out, or phforce-out/verify/<robot>."""
    return opts.out_dir if opts.out_dir is not None else Path("phforce-out") / "verify" / spec.name


def is_shipped(spec: RobotSpec) -> bool:
    """Whether ``spec`` is the spec file of the shipped robot of its name."""
    from phforce.core.spec import ROBOTS_DIR

    own = ROBOTS_DIR / spec.name / f"{spec.name}.toml"
    return own.is_file() and own.resolve() == Path(spec.path).resolve()


def resolve_library(spec: RobotSpec, opts: VerifyOptions, log: Callable[[str], None]) -> dict:
    """The compiled controller to verify: ``--lib``; else ``--generated DIR`` compiled; else the
    checked-in generated/<robot> compiled (the shipped robot's spec, or a spec whose digest its
    manifest records); else built from the spec. A generated folder must match its manifest and
    be stamped with the spec's digest (IntegrityError naming the file otherwise). Every path
    reuses the library already in the output folder while it is current
    (pipeline.cached_compile, pipeline.cached_build)."""
    from phforce.codegen.manifest import MANIFEST_NAME, check_generated, read_manifest

    out = default_out_dir(spec, opts)
    if opts.lib is not None and opts.generated is not None:
        raise PhforceError("--lib and --generated: give one of them")
    if opts.lib is not None:
        lib = Path(opts.lib)
        if not lib.is_file():
            raise PhforceError(f"--lib {lib}: no such file")
        return {"path": str(lib.resolve()), "source": "given (--lib)"}
    from phforce.core.paths import generated_dir
    from phforce.toolchain.pipeline import cached_build, cached_compile

    if opts.generated is not None:
        gen = Path(opts.generated)
        if not gen.is_dir():
            raise PhforceError(f"--generated {gen}: no such folder")
        check_generated(gen, spec.digest())
        lib = cached_compile(gen, out / f"lib{spec.name}.so", log)
        return {"path": str(lib.resolve()), "source": f"{gen} (given, --generated)"}
    gen = generated_dir() / spec.name
    if (gen / MANIFEST_NAME).is_file() and (
        is_shipped(spec) or read_manifest(gen).get("spec_sha256") == spec.digest()
    ):
        check_generated(gen, spec.digest(), robot=spec.name)
        lib = cached_compile(gen, out / f"lib{spec.name}.so", log)
        return {"path": str(lib.resolve()), "source": f"generated/{spec.name} (checked in)"}
    build = cached_build(spec, out, log)
    return {"path": str(build.library.resolve()), "source": "derived, emitted, compiled from spec"}


def _state_dict(states: Any, fdot: np.ndarray, i: int) -> dict[str, list[float]]:
    return {
        "index": i,
        "q": states.q[i].tolist(),
        "qdot": states.qdot[i].tolist(),
        "f": states.f[i].tolist(),
        "fdot": fdot[i].tolist(),
        "sigma": states.sigma[i].tolist(),
        "d": states.d[i].tolist(),
        "stiffness": states.stiffness[i].tolist(),
    }


def _check_entry(res: Any, equations: str, worst_state: dict, margin_state: dict | None) -> dict:
    """One check's JSON: the residuals, the tolerance (floor of a scaled one) and its rule, and
    the margin (worst residual / per-state tolerance) with its state, tolerance and cond(A)."""
    return {
        "description": res.description,
        "equations": equations,
        "worst": res.worst,
        "median": res.median,
        "tolerance": res.tolerance,
        "tolerance_rule": res.rule,
        "margin": res.margin,
        "margin_tolerance": res.margin_tolerance,
        "margin_cond_A": res.margin_cond,
        "margin_state": margin_state,
        "samples": res.samples,
        "passed": res.passed,
        "worst_state": worst_state,
    }


def run_checks_section(
    spec: RobotSpec, lib: Path, opts: VerifyOptions, console: Console
) -> tuple[dict, Any]:
    """The ``checks`` (and ``casadi``) sections: returns (JSON part, a BatchEvaluation for the
    audit). From PARALLEL_MIN_SAMPLES states on (and workers > 1) the residuals are computed on a
    process pool and the audit uses the first AUDIT_SAMPLES of the same states."""
    from phforce.binding.controller import CController
    from phforce.check.proofcheck import (
        VERIFY_EQUATIONS,
        batch_residuals,
        casadi_residuals,
        closed_loop_sums,
        diagnosis_from_sums,
        evaluate_batch,
        parallel_residuals,
        sample_batch,
        summarise,
    )
    from phforce.reference.model import Reference

    ref = Reference(spec)
    try:
        ctrl = CController(lib, spec.name, "robust")
    except (AttributeError, OSError) as exc:
        raise PhforceError(f"cannot load the controller of {spec.name} from {lib}: {exc}") from None
    states = sample_batch(spec, opts.samples, opts.seed)
    want_casadi = opts.runs("casadi") and opts.runs("checks")
    parallel = opts.workers > 1 and len(states) >= PARALLEL_MIN_SAMPLES and opts.runs("checks")
    t0 = time.perf_counter()
    casadi_note = "skipped"
    ev = None
    if parallel:
        with _progress(console) as progress:
            task = progress.add_task(f"checks on {opts.workers} processes", total=len(states))
            out = parallel_residuals(
                spec,
                lib,
                states,
                workers=opts.workers,
                casadi=want_casadi,
                progress=lambda done: progress.update(task, completed=done),
            )
        residuals, fdot, sums = out["residuals"], out["fdot"], out["sums"]
        cond = out["cond_A"]
        if want_casadi:
            casadi_note = (
                f"run (in the {opts.workers} worker processes)"
                if "c_vs_casadi" in residuals
                else "not available for this spec (derive cannot build its CasADi graph)"
            )
        seconds = time.perf_counter() - t0
        mode = f"{opts.workers} processes"
    else:
        with _progress(console) as progress:
            tasks = {
                "reference": progress.add_task("reference model (Pinocchio)", total=len(states)),
                "plant": progress.add_task("plant + compiled law (ABA)", total=len(states)),
            }
            ev = evaluate_batch(
                spec, ctrl, ref, states, lambda st, i: progress.update(tasks[st], completed=i)
            )
        residuals = batch_residuals(ev)
        seconds = time.perf_counter() - t0
        fdot, sums, cond = ev.fdot, closed_loop_sums(ev), ev.ref.cond_A
        mode = "1 process"
        if want_casadi:
            t1 = time.perf_counter()
            try:
                from phforce.derive.law import derive

                residuals["c_vs_casadi"] = casadi_residuals(ev, derive(spec).functions())
            except (NotImplementedError, KeyError, AssertionError, RuntimeError) as exc:
                casadi_note = f"not available for this spec: {type(exc).__name__}: {exc}"
            else:
                casadi_note = f"run ({time.perf_counter() - t1:.2f} s)"
    checks: dict[str, dict] = {}
    for name, values in residuals.items():
        res = summarise(name, values, cond=cond)
        worst = int(np.nanargmax(values)) if not np.all(np.isnan(values)) else 0
        at = res.margin_index
        checks[name] = _check_entry(
            res,
            VERIFY_EQUATIONS[name],
            _state_dict(states, fdot, worst),
            _state_dict(states, fdot, at) if at is not None else None,
        )
    diagnosis = None
    if not checks["closed_loop_residual"]["passed"]:
        diagnosis = diagnosis_from_sums(sums)
    if ev is None and opts.runs("audit"):
        ev = evaluate_batch(spec, ctrl, ref, states.take(slice(0, AUDIT_SAMPLES)))
    part = {
        "checks": checks,
        "casadi": casadi_note,
        "closed_loop_diagnosis": diagnosis,
        "checks_seconds": seconds,
        "checks_mode": mode,
        "throughput_states_per_s": len(states) / seconds if seconds > 0 else None,
        "audit_samples": len(ev) if ev is not None else 0,
        "stage_seconds": ev.seconds if ev is not None else {},
    }
    return part, ev


def run_symbolic_section(spec: RobotSpec, console: Console) -> dict:
    """SymPy proofs of the planar identities (n = 2 only)."""
    if spec.n != 2:
        return {"status": f"not applicable (n = {spec.n}; the SymPy proofs are planar)"}
    try:
        from phforce.derive.symbolic import prove_planar_identities
    except ImportError as exc:
        return {"status": f"unavailable: {exc}"}
    with console.status("SymPy proofs of the planar identities"):
        t0 = time.perf_counter()
        results = prove_planar_identities()
    return {
        "status": "run",
        "seconds": time.perf_counter() - t0,
        "results": [r.as_dict() for r in results],
    }


def run_audit_section(ev: Any, spec: RobotSpec, opts: VerifyOptions, console: Console) -> dict:
    """The paper audit (numerical on the sampled states; exact SymPy check for n = 2)."""
    from phforce.check.audit import audit_batch, symbolic_appendix_b

    items = audit_batch(ev)
    sym: Any = "skipped"
    if spec.n == 2 and opts.runs("symbolic"):
        with console.status("SymPy check of Appendix B (eqs 44-45)"):
            sym = symbolic_appendix_b()
    return {"items": [it.as_dict() for it in items], "symbolic_appendix_b": sym}


def run_discrete_section(spec: RobotSpec, lib: Path, opts: VerifyOptions, console: Console) -> dict:
    """Energy balance at the spec's period and the largest stable period of each law."""
    from phforce.check.discrete import discrete_study

    with console.status("sampled-data study (MuJoCo)") as status:
        return discrete_study(
            spec,
            lib,
            horizon_s=opts.discrete_horizon_s,
            progress=lambda msg: status.update(f"sampled-data study: {msg}"),
        )


def run_envelope_section(
    spec: RobotSpec, lib: Path, opts: VerifyOptions, out_dir: Path, console: Console
) -> dict:
    """The robustness sweep, its table rows and its plot."""
    from phforce.check.envelope import default_scenarios, make_executor, plot_envelope, run_envelope

    scenarios = opts.envelope_scenarios or default_scenarios(spec)
    own = opts.executor != "process"
    executor = make_executor(opts.executor, opts.workers, opts.address) if own else None
    with _progress(console) as progress:
        task = progress.add_task(
            f"robustness envelope ({opts.executor}, {opts.workers} workers)", total=len(scenarios)
        )
        env = run_envelope(
            spec,
            lib,
            scenarios,
            executor=executor,
            workers=opts.workers,
            duration_s=opts.envelope_duration_s,
            progress=lambda done, total: progress.update(task, completed=done),
        )
    if executor is not None and hasattr(executor, "shutdown"):
        executor.shutdown(wait=True)
    plot = plot_envelope(spec, env, out_dir / f"{spec.name}_envelope.png")
    return {**env.as_dict(), "plot": str(plot)}


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("phforce", "numpy", "pin", "mujoco", "casadi", "sympy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "?"
    return out


def verdict(doc: dict) -> list[str]:
    """The names of everything that failed (empty when verify passes)."""
    failed = [f"generated:{k}" for k in doc.get("generated", {}).get("failed", [])]
    failed += [k for k, c in doc.get("checks", {}).items() if not c["passed"]]
    sym = doc.get("symbolic", {})
    for r in sym.get("results", []):
        if not r["proven"]:
            failed.append(f"symbolic:{r['name']} ({r['scope'].split(':')[0].split(',')[0]})")
    disc = doc.get("discrete", {})
    rob = disc.get("laws", {}).get("robust") if isinstance(disc, dict) else None
    if rob is not None and not rob["stable_at_period"]:
        failed.append("discrete:robust_stable_at_period")
    if isinstance(disc, dict):
        for law in disc.get("limits_regressions", []):
            failed.append(f"discrete:{law}_destabilised_by_limits")
    env = doc.get("envelope", {})
    if isinstance(env, dict) and env.get("limits_regressions"):
        failed.append(f"envelope:destabilised_by_limits ({env['limits_regressions']} runs)")
    return failed


#: the sections that run the MuJoCo plant, and the one that also writes a plot
MUJOCO_SECTIONS = ("discrete", "envelope")
PLOT_SECTIONS = ("envelope",)


def check_extras(opts: VerifyOptions) -> None:
    """MissingExtra (before anything runs) when a section to run needs a module that is not
    installed: MuJoCo for MUJOCO_SECTIONS, matplotlib for PLOT_SECTIONS. The message names the
    extra and the ``--skip`` options that leave those sections out."""
    from phforce.core.extras import require_all

    for modules, sections in ((("mujoco",), MUJOCO_SECTIONS), (("matplotlib",), PLOT_SECTIONS)):
        wanted = [s for s in sections if opts.runs(s)]
        if wanted:
            require_all(
                modules,
                f"verify's section{'s' if len(wanted) > 1 else ''} {', '.join(wanted)}",
                "or leave "
                + ("them" if len(wanted) > 1 else "it")
                + " out with "
                + " ".join(f"--skip {s}" for s in wanted),
            )


def run_verify(spec: RobotSpec, opts: VerifyOptions, console: Console) -> dict:
    """Run every section not skipped; print the tables; return the JSON document."""
    t_start = time.perf_counter()
    bad = sorted(set(opts.skip) - set(SECTIONS))
    if bad:
        raise PhforceError(f"unknown section(s) {', '.join(bad)} (known: {', '.join(SECTIONS)})")
    if opts.samples < 1:
        raise PhforceError(f"--samples must be >= 1, got {opts.samples}")
    check_extras(opts)
    out_dir = (
        opts.out_dir if opts.out_dir is not None else Path("phforce-out") / "verify" / spec.name
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    console.rule(f"phforce verify: {spec.name}")

    def log(msg: str) -> None:
        console.print(f"[dim]·[/dim] {msg}")

    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    library = resolve_library(spec, opts, log)
    timing["library"] = time.perf_counter() - t0
    lib = Path(library["path"])
    doc: dict[str, Any] = {
        "schema": SCHEMA,
        "robot": spec.name,
        "spec": str(spec.path),
        "library": library,
        "samples": opts.samples,
        "seed": opts.seed,
        "sections": [s for s in SECTIONS if opts.runs(s)],
        "versions": _versions(),
    }
    if opts.runs("generated"):
        from phforce.check.generated import run_generated_checks

        t0 = time.perf_counter()
        with console.status("generated C: the descriptor and every function"):
            doc["generated"] = run_generated_checks(spec, lib, opts.samples, opts.seed)
        timing["generated"] = time.perf_counter() - t0
        log(
            f"generated C: {len(doc['generated']['descriptor'])} descriptor values and "
            f"{len(doc['generated']['functions'])} functions on {doc['generated']['samples']} "
            "states checked"
        )
    ev = None
    if opts.runs("checks") or opts.runs("audit"):
        t0 = time.perf_counter()
        part, ev = run_checks_section(spec, lib, opts, console)
        if opts.runs("checks"):
            doc.update(part)
            log(
                f"{opts.samples} states checked in {part['checks_seconds']:.2f} s on "
                f"{part['checks_mode']} ({part['throughput_states_per_s']:.0f} states/s); "
                f"CasADi: {part['casadi']}"
            )
        else:
            doc["stage_seconds"] = part["stage_seconds"]
        timing["checks"] = time.perf_counter() - t0
    if opts.runs("symbolic"):
        t0 = time.perf_counter()
        doc["symbolic"] = run_symbolic_section(spec, console)
        timing["symbolic"] = time.perf_counter() - t0
    if opts.runs("audit") and ev is not None:
        t0 = time.perf_counter()
        doc["audit"] = run_audit_section(ev, spec, opts, console)
        timing["audit"] = time.perf_counter() - t0
    if opts.runs("discrete"):
        t0 = time.perf_counter()
        doc["discrete"] = run_discrete_section(spec, lib, opts, console)
        timing["discrete"] = time.perf_counter() - t0
    if opts.runs("envelope"):
        t0 = time.perf_counter()
        doc["envelope"] = run_envelope_section(spec, lib, opts, out_dir, console)
        timing["envelope"] = time.perf_counter() - t0
    doc["failed"] = verdict(doc)
    doc["passed"] = not doc["failed"]
    timing["total"] = time.perf_counter() - t_start
    doc["timing_s"] = timing
    return doc
