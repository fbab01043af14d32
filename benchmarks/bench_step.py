"""Step-time benchmark of the compiled controllers, for `phforce bench` (part "step").

For each robot (default: ur5, planar_elbow and panda) it

1. derives, emits and compiles the controller from its spec in a fresh folder, timing the three
   stages (``<robot>.derive_emit_compile_s``; ``_derive_s``, ``_emit_s``, ``_compile_s``), and
   records the generated C's size (``<robot>.c_bytes``: the .c and .h files) and the SX
   instruction counts of the emitted functions (``<robot>.sx_instructions``);
2. compiles ``benchmarks/interleave_timer.c`` (a C harness, clock_gettime) against the generated
   code and the runtime, with the same compiler and -O2, and times, each call on its own, in
   alternating passes (law, step, step_cold, step_fallback) repeated ``--repetitions`` times in
   one process, over a periodic joint path one servo period per state (``write_trajectory``:
   amplitude 0.1 rad about the workspace centre, one cycle per 1000 states, up to 0.63 rad/s at
   1 ms) and, for step_fallback, over independent workspace states:
   * ``<robot>.step_ns_median``: phf_step, the whole servo step (force-rate estimate, the input
     and conditioning checks of phforce.h's "Safety", the robust law, the limits, sigma), as a
     servo loop runs it: its eigensolver warm-started from the previous step's;
   * ``<robot>.step_cold_ns_median``: phf_step with the previous eigenbases dropped before each
     call (the cold fixed-sweep solve every call);
   * ``<robot>.step_fallback_ns_median``: phf_step over independent states (the warm start
     refused, then the cold solve: its longest path);
   * ``<robot>.law_ns_median``: phf_law, the robust law alone (eqs 27-34; always cold);
   each the median of the repetitions' medians, with ``_ns_spread`` (largest minus smallest
   repetition median) and ``_ns_by_repetition``; the ratios per repetition
   ``<robot>.step_over_law_by_repetition`` and ``_step_cold_over_step_by_repetition``; and
   ``<robot>.step_warm_fraction``, the share of the path's steps that kept the warm result;
3. compiles ``benchmarks/step_timer.c`` the same way and times one function per pass over the
   independent states: ``<robot>.step_alone_ns_median`` / ``_p99``,
   ``<robot>.law_alone_ns_median`` / ``_p99``, ``<robot>.law_standard_ns_median``; kernels-path
   robots also ``<robot>.k0_ns_median`` and ``<robot>.kda_ns_median`` (the CasADi kernels alone)
   and the eigensolver's off-line convergence over the workspace (``<robot>.jacobi_sweeps``,
   ``_sweeps_needed``, ``_worst_residual``);
4. with ``--callgrind`` (valgrind installed), counts the instructions of one call under
   ``valgrind --tool=callgrind --toggle-collect=<function>`` in step_timer over 1000 calls
   (``<robot>.step_instructions``: phf_step along the path, warm; ``_step_fallback_instructions``:
   phf_step over the independent states; ``_law_instructions``: phf_law over them; exact and
   reproducible, unlike the times on a shared machine);
5. writes one flat JSON object (``--json FILE``), plus ``step.cpu``, ``step.loadavg`` (the machine
   is shared: compare numbers from one run only) and ``step.cc``.

The Pinocchio C++ baseline (``pinocchio.<robot>.crba_jacobians_ns_median``) is bench_pinocchio.py;
``phforce bench`` merges both, so ratios come from one run.

Usage: python benchmarks/bench_step.py [--robots ur5 planar_elbow] [--iterations N]
       [--repetitions R] [--callgrind] [--cflags="-DPHF_NO_CLONES"] [--json FILE] [--keep DIR]
       (--cflags with "=": its value starts with -)
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
HARNESS = HERE / "step_timer.c"
INTERLEAVED = HERE / "interleave_timer.c"

# run from a checkout without installing: the repository root first on the path
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from phforce.codegen.build import STRICT_FLAGS, compiler, runtime_sources  # noqa: E402
from phforce.core.paths import runtime_dir  # noqa: E402
from phforce.core.schema import dump  # noqa: E402
from phforce.core.spec import RobotSpec, load_spec  # noqa: E402
from phforce.toolchain.pipeline import build_robot  # noqa: E402

sys.path.insert(0, str(HERE))
import flops  # noqa: E402


def _state_row(spec: RobotSpec, q: np.ndarray, qdot: np.ndarray, rng: np.random.Generator) -> str:
    """One line of a states file: q, qdot, then f ~ f* + N(0, 2), fdot ~ N(0, 5) and
    sigma ~ N(0, 2) drawn from ``rng`` (in that order)."""
    m = spec.m
    f = np.array(spec.f_star) + rng.normal(0, 2, m)
    v = np.concatenate([q, qdot, f, rng.normal(0, 5, m), rng.normal(0, 2, m)])
    return " ".join(repr(float(x)) for x in v)


def write_states(spec: RobotSpec, path: Path, count: int = 1000, seed: int = 0) -> None:
    """q uniform in the workspace, qdot ~ N(0, 1), f near f*, fdot ~ N(0, 5), sigma ~ N(0, 2)."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(count):
        q = rng.uniform(spec.q_min, spec.q_max)
        rows.append(_state_row(spec, q, rng.normal(size=spec.n), rng))
    path.write_text(f"{spec.n} {spec.m} {count}\n" + "\n".join(rows) + "\n")


def write_trajectory(
    spec: RobotSpec, path: Path, count: int = 1000, amplitude: float = 0.1, seed: int = 0
) -> None:
    """A periodic joint path one servo period per state, as a closed loop moves: q = q_c +
    amplitude sin(2 pi k / count + phase_i) about the workspace centre (one cycle of
    count * period; at 1 ms, 1 s and at most 0.63 rad/s), qdot its derivative, f, fdot and sigma
    drawn as in write_states. Periodic, so state 0 follows state count - 1."""
    rng = np.random.default_rng(seed)
    n, m = spec.n, spec.m
    centre = (np.array(spec.q_min) + np.array(spec.q_max)) / 2
    phase = rng.uniform(0, 2 * np.pi, n)
    omega = 2 * np.pi / (count * spec.period_s)
    rows = []
    for k in range(count):
        arg = omega * k * spec.period_s + phase
        q, qdot = centre + amplitude * np.sin(arg), amplitude * omega * np.cos(arg)
        rows.append(_state_row(spec, q, qdot, rng))
    path.write_text(f"{n} {m} {count}\n" + "\n".join(rows) + "\n")


def build_harness(
    spec: RobotSpec,
    gen_dir: Path,
    exe: Path,
    kernels: bool,
    cflags: tuple[str, ...] = (),
    harness: Path = HARNESS,
) -> None:
    """Compile step_timer.c (or ``harness``) with the robot's generated C and the runtime (strict
    flags, -O2, then ``cflags``: e.g. -DPHF_NO_CLONES for the kernels' baseline build only)."""
    defs = [f"-DPHF_MODEL={spec.name}_model", *cflags]
    if kernels and harness == HARNESS:
        defs.append(f"-DPHF_KERNELS={spec.name}_kernels")
    cmd = [
        compiler(),
        *STRICT_FLAGS,
        "-O2",
        *defs,
        "-I",
        str(runtime_dir() / "include"),
        "-I",
        str(gen_dir),
        str(harness),
        *map(str, sorted(gen_dir.glob("*.c"))),
        *map(str, runtime_sources()),
        "-o",
        str(exe),
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"building the step harness failed:\n{proc.stderr.strip()}")


def callgrind_instructions(exe: Path, states: Path, function: str, calls: int = 1000) -> float:
    """Instructions per call of `function` (inclusive) in the harness, counted by callgrind."""
    out = exe.parent / f"{exe.name}.{function}.callgrind"
    proc = subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out}",
            f"--toggle-collect={function}",
            str(exe),
            str(states),
            str(calls),
            "0",
        ],
        capture_output=True,
        text=True,
    )
    for line in proc.stderr.splitlines():
        if "Collected :" in line:
            return int(line.rsplit(":", 1)[1].strip()) / calls
    raise SystemExit(f"callgrind on {exe.name} gave no count:\n{proc.stderr.strip()}")


def flop_figures(
    name: str, exe: Path, traj: Path, tmp: Path, times: dict[str, object], calls: int = 1000
) -> dict[str, object]:
    """The measured flops per call of phf_step and phf_law along the path (benchmarks/flops.py:
    callgrind's executed instructions weighted by flops.RULE) and the distance of the
    interleaved medians in ``times`` from the machine's flop bound. Raises flops.FlopError when
    they cannot be counted (valgrind missing)."""
    bound = flops.flop_bound()
    doc: dict[str, object] = {}
    for key, function in (("step", "phf_step"), ("law", "phf_law")):
        c = flops.count_flops([str(exe), str(traj), str(calls), "0"], function, calls, tmp)
        bound_ns = bound.time_ns(c.flops_per_call)
        doc[f"{name}.flops_per_{key}"] = round(c.flops_per_call, 1)
        doc[f"{name}.flops_per_{key}_by_kind"] = c.by_kind
        doc[f"{name}.{key}_flop_bound_ns"] = round(bound_ns, 1)
        median = times.get(f"{name}.{key}_ns_median")
        if isinstance(median, int | float) and bound_ns > 0:
            doc[f"{name}.{key}_over_flop_bound"] = round(float(median) / bound_ns, 2)
    return doc


def bench_robot(
    name: str,
    tmp: Path,
    iterations: int,
    warmup: int,
    callgrind: bool = False,
    cflags: tuple[str, ...] = (),
    repetitions: int = 5,
    with_flops: bool = False,
) -> dict[str, object]:
    """Every figure of one robot (flat keys prefixed with its name)."""
    spec = load_spec(name)
    out = tmp / name
    t0 = time.perf_counter()
    result = build_robot(spec, out)
    total = time.perf_counter() - t0
    gen = result.gen_dir
    kernels = spec.law == "kernels"
    c_bytes = sum(p.stat().st_size for p in gen.iterdir() if p.suffix in (".c", ".h"))
    doc: dict[str, object] = {
        f"{name}.law_path": spec.law,
        f"{name}.n": spec.n,
        f"{name}.derive_emit_compile_s": round(total, 3),
        f"{name}.derive_s": round(result.seconds.get("derive", 0.0), 3),
        f"{name}.emit_s": round(result.seconds.get("emit", 0.0), 3),
        f"{name}.compile_s": round(result.seconds.get("compile", 0.0), 3),
        f"{name}.c_bytes": c_bytes,
        f"{name}.sx_instructions": int(sum(result.emitted.instructions.values())),
        f"{name}.sx_instructions_by_function": dict(result.emitted.instructions),
    }
    states = tmp / f"{name}_states.txt"
    write_states(spec, states)
    exe = tmp / f"{name}_step_timer"
    build_harness(spec, gen, exe, kernels, cflags)
    if cflags:
        doc[f"{name}.harness_cflags"] = list(cflags)
    proc = subprocess.run(
        [str(exe), str(states), str(iterations), str(warmup)], capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise SystemExit(f"{exe.name} failed: {proc.stderr.strip()}")
    t = json.loads(proc.stdout)
    for key, label in (("step", "step"), ("law", "law"), ("law_standard", "law_standard")):
        doc[f"{name}.{label}_ns_median"] = t[key]["median_ns"]
        doc[f"{name}.{label}_ns_p99"] = t[key]["p99_ns"]
    doc[f"{name}.clock_overhead_ns"] = t["clock_overhead"]["median_ns"]
    doc[f"{name}.timing_iterations"] = iterations
    # the one-function-per-pass harness's figures keep their own keys (random states: its
    # phf_step is the fallback path); the interleaved harness below gives step_ns_* and law_ns_*
    for key in ("step", "law"):
        doc[f"{name}.{key}_alone_ns_median"] = doc.pop(f"{name}.{key}_ns_median")
        doc[f"{name}.{key}_alone_ns_p99"] = doc.pop(f"{name}.{key}_ns_p99")
    traj = tmp / f"{name}_trajectory.txt"
    write_trajectory(spec, traj)
    exe_i = tmp / f"{name}_interleave_timer"
    build_harness(spec, gen, exe_i, kernels, cflags, INTERLEAVED)
    proc = subprocess.run(
        [str(exe_i), str(traj), str(states), str(iterations), str(warmup), str(repetitions)],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise SystemExit(f"{exe_i.name} failed: {proc.stderr.strip()}")
    ti = json.loads(proc.stdout)
    doc[f"{name}.repetitions"] = repetitions
    for key in ("law", "step", "step_cold", "step_fallback"):
        med = np.array(ti[key])
        doc[f"{name}.{key}_ns_median"] = float(np.median(med))
        doc[f"{name}.{key}_ns_spread"] = float(med.max() - med.min())
        doc[f"{name}.{key}_ns_by_repetition"] = ti[key]
    law = np.array(ti["law"])
    doc[f"{name}.step_over_law_by_repetition"] = [
        round(float(x), 4) for x in np.array(ti["step"]) / law
    ]
    doc[f"{name}.step_cold_over_step_by_repetition"] = [
        round(float(x), 4) for x in np.array(ti["step_cold"]) / np.array(ti["step"])
    ]
    doc[f"{name}.step_warm_fraction"] = ti["warm_steps"] / ti["steps"]
    if callgrind:
        for key, function, st in (
            ("step", "phf_step", traj),
            ("step_fallback", "phf_step", states),
            ("law", "phf_law", states),
        ):
            doc[f"{name}.{key}_instructions"] = callgrind_instructions(exe, st, function)
    if with_flops:
        doc.update(flop_figures(name, exe, traj, tmp, doc))
    if kernels:
        from phforce.binding.kernels import check_jacobi_convergence

        for key in ("k0", "kda"):
            doc[f"{name}.{key}_ns_median"] = t[key]["median_ns"]
        conv = check_jacobi_convergence(spec, result.library, samples=1000)
        doc[f"{name}.jacobi_sweeps"] = conv.sweeps
        doc[f"{name}.jacobi_sweeps_needed"] = conv.sweeps_needed
        doc[f"{name}.jacobi_worst_residual"] = conv.worst_residual
        doc[f"{name}.jacobi_tolerance"] = conv.tolerance
        doc[f"{name}.jacobi_failures"] = conv.failures
    return doc


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a summary; write --json."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="*", default=["ur5", "planar_elbow", "panda"])
    p.add_argument("--iterations", type=int, default=20000)
    p.add_argument("--warmup", type=int, default=2000)
    p.add_argument(
        "--repetitions",
        type=int,
        default=5,
        help="repetitions of the interleaved law/step passes (interleave_timer.c)",
    )
    p.add_argument(
        "--callgrind",
        action="store_true",
        help="also count phf_step's and phf_law's instructions under valgrind's callgrind",
    )
    p.add_argument(
        "--cflags",
        default="",
        help='extra compiler flags of the timing harness, e.g. "-DPHF_NO_CLONES" (the kernels\' '
        'baseline build only) or "-mavx2 -mfma" (everything, the runtime too)',
    )
    p.add_argument("--json", help="write the flat JSON object here")
    p.add_argument(
        "--keep",
        help="build in this folder and keep it (the harness <robot>_step_timer and its states "
        "file, e.g. for callgrind_annotate) instead of a temporary one",
    )
    p.add_argument(
        "--no-flops",
        action="store_true",
        help="do not count the flops per call under valgrind (benchmarks/flops.py)",
    )
    args = p.parse_args(argv)
    cflags = tuple(args.cflags.split())
    doc: dict[str, object] = {
        "step.cpu": _cpu(),
        "step.cores": os.cpu_count(),
        "step.loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "step.cc": shutil.which(compiler()) or compiler(),
    }
    with_flops = not args.no_flops
    if with_flops:
        try:
            bound = flops.flop_bound()
            if shutil.which("valgrind") is None:
                raise flops.FlopError("valgrind not found: flops not counted")
        except flops.FlopError as exc:
            with_flops = False
            doc["flops.skipped"] = str(exc)
            print(f"flops: {exc}")
        else:
            doc.update(
                {
                    "flops.rule": flops.RULE,
                    "flops.isa": bound.isa,
                    "flops.flops_per_cycle": bound.flops_per_cycle,
                    "flops.clock_ghz": bound.clock_ghz,
                    "flops.clock_source": bound.clock_source,
                    "flops.peak_gflops": round(bound.gflops, 2),
                }
            )
    if args.keep:
        Path(args.keep).mkdir(parents=True, exist_ok=True)
    with (
        contextlib.nullcontext(args.keep)
        if args.keep
        else tempfile.TemporaryDirectory(prefix="phforce-bench-step-")
    ) as tmp:
        for name in args.robots:
            if args.callgrind and shutil.which("valgrind") is None:
                raise SystemExit("--callgrind needs valgrind on the PATH")
            doc.update(
                bench_robot(
                    name,
                    Path(tmp),
                    args.iterations,
                    args.warmup,
                    args.callgrind,
                    cflags,
                    args.repetitions,
                    with_flops,
                )
            )
    for name in args.robots:
        line = (
            f"{name}: derive+emit+compile {doc[f'{name}.derive_emit_compile_s']:.1f} s, "
            f"C {doc[f'{name}.c_bytes'] / 1000:.0f} kB, "
            f"interleaved medians (spread over {doc[f'{name}.repetitions']}): "
            + ", ".join(
                f"{key} {doc[f'{name}.{key}_ns_median'] / 1000:.2f} us "
                f"({doc[f'{name}.{key}_ns_spread'] / 1000:.2f})"
                for key in ("law", "step", "step_cold", "step_fallback")
            )
            + f"; step/law {doc[f'{name}.step_over_law_by_repetition']}"
            + f", step_cold/step {doc[f'{name}.step_cold_over_step_by_repetition']}"
            + f", warm {doc[f'{name}.step_warm_fraction']:.3f}"
        )
        if f"{name}.step_instructions" in doc:
            line += (
                f"; instructions: step {doc[f'{name}.step_instructions']:.0f}, "
                f"step_fallback {doc[f'{name}.step_fallback_instructions']:.0f}, "
                f"law {doc[f'{name}.law_instructions']:.0f}"
            )
        print(line)
        if f"{name}.flops_per_step" in doc:
            print(
                f"{name}: flops per call (callgrind, flops.RULE): "
                f"step {doc[f'{name}.flops_per_step']:.0f}, "
                f"law {doc[f'{name}.flops_per_law']:.0f}; "
                f"at {doc['flops.flops_per_cycle']} flops/cycle ({doc['flops.isa']}) x "
                f"{doc['flops.clock_ghz']} GHz ({doc['flops.clock_source']}) the step's bound is "
                f"{doc[f'{name}.step_flop_bound_ns']:.0f} ns, its median "
                f"{doc.get(f'{name}.step_over_flop_bound', float('nan'))} x that"
            )
    if args.json:
        dump(doc, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
