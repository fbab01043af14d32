"""A peer of phf_law in C++ (Pinocchio + Eigen), for `phforce bench peer` (optional part).

``benchmarks/peer/ur5_peer.cpp`` computes the same function as the generated ``phf_law`` of ur5
(the robust law, eqs 27-34 with C at pi, plus g(q); the pose task of phforce/reference/model.py) in
two variants, "tuned" (one kinematics pass and one crba, dM/dq from the world-frame composite
inertias, the tool Hessian by cross products, only the product C(x, pi) w) and "textbook"
(computeJointJacobiansTimeVariation per joint, computeRNEADerivatives per column, the full C
matrices), linked in ONE executable with the generated ur5 C and the runtime. That executable

1. evaluates phf_law and both peers on every benchmark state (the trajectory and the random
   states of bench_step.py) and REFUSES to time (exit 3, ``"refused": true``) when a relative
   difference |peer - phf_law| / max(|phf_law|, 1) of tau or sigma_dot exceeds ``--tolerance``
   (1e-8);
2. times, in alternating passes (each call on its own, CLOCK_MONOTONIC), ``--repetitions``
   times: peer_tuned, peer_textbook, phf_law, phf_step (warm, along the trajectory) and crba +
   computeJointJacobians, all over the trajectory.

Keys (flat JSON): ``peer.ur5.tuned_ns_median``, ``peer.ur5.textbook_ns_median``,
``peer.ur5.law_ns_median``, ``peer.ur5.step_ns_median``, ``peer.ur5.crba_jacobians_ns_median``
(medians of the repetitions' medians), ``..._ns_spread`` and ``..._ns_by_repetition``;
``peer.ur5.max_rel_diff`` (the larger of the two variants', and ``_tuned`` / ``_textbook``),
``peer.ur5.states_checked``; ratios (medians of the per-repetition ratios):
``ratio.ur5.peer_tuned_over_step``, ``ratio.ur5.peer_textbook_over_step``,
``ratio.ur5.peer_tuned_over_law``; ``peer.build_s`` (0 when the cached build was reused),
``peer.cxx``, ``peer.flags``, ``peer.cpu``, ``peer.loadavg``. With valgrind (not with
``--no-flops``), the measured flops and instructions per call of each timed function
(``peer.ur5.<fn>_flops``, ``_instructions``: :func:`peer_flops`, benchmarks/flops.py) and the
distance of its median from the machine's flop bound (``peer.ur5.<fn>_flop_bound_ns``,
``_over_flop_bound``); without valgrind ``peer.flops_skipped`` says why.

The C++ side needs the same headers as bench_pinocchio.py (``pip install -e ".[bench]"``). The
build (about a minute) is cached in ``--build-dir`` by a hash of the sources, the flags and the
Pinocchio version.

Usage: ``python benchmarks/bench_peer.py [--iterations N] [--repetitions R] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
SOURCE = HERE / "peer" / "ur5_peer.cpp"
ROBOT = "ur5"
TOLERANCE = 1e-8

if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


class BenchError(RuntimeError):
    """The peer cannot be built or run, or it disagrees with phf_law."""


def _bench_module(name: str) -> ModuleType:
    """A sibling benchmark script as a module (bench_pinocchio: the cmeel build configuration;
    bench_step: the states files), loaded once."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    if spec is None or spec.loader is None:
        raise BenchError(f"cannot load benchmarks/{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def check_agreement(res: dict[str, object], tolerance: float = TOLERANCE) -> float:
    """The harness's agreement figures: the worst relative difference of the two variants, or
    BenchError when the harness refused or a difference exceeds ``tolerance``."""
    diffs = [res.get("max_rel_diff_tuned"), res.get("max_rel_diff_textbook")]
    if res.get("refused", True) or not all(isinstance(d, int | float) for d in diffs):
        raise BenchError(
            f"the peer disagrees with phf_law (tuned {diffs[0]}, textbook {diffs[1]}, "
            f"tolerance {tolerance:g}): not timed"
        )
    worst = max(float(d) for d in diffs)  # type: ignore[arg-type]
    if not worst <= tolerance:
        raise BenchError(f"the peer differs from phf_law by {worst:.3e} > {tolerance:g}: not timed")
    return worst


def build(build_dir: Path, rebuild: bool = False) -> tuple[Path, float, list[str]]:
    """Build (or reuse) the peer harness with the shipped generated ur5 C and the runtime."""
    import pinocchio

    from phforce.codegen.build import compiler, runtime_sources
    from phforce.core.paths import runtime_dir

    bp = _bench_module("bench_pinocchio")
    try:
        prefix = bp.cmeel_prefix()
        defs = bp.compile_definitions(prefix)
        incs = bp.include_dirs(prefix)
    except bp.BenchError as exc:
        raise BenchError(str(exc)) from None
    gen = REPO / "generated" / ROBOT
    c_sources = [*sorted(gen.glob("*.c")), *runtime_sources()]
    cxx = os.environ.get("CXX", "g++")
    cc = compiler()
    lib = prefix / "lib"
    rt_inc = runtime_dir() / "include"
    cflags = ["-O2", "-I", str(rt_inc), "-I", str(gen)]
    cxxflags = ["-std=c++17", "-O3", "-DNDEBUG", *defs]
    key_src = b"".join(p.read_bytes() for p in [SOURCE, *c_sources, rt_inc / "phforce.h"])
    key = hashlib.sha256(
        key_src + " ".join([cc, cxx, *cflags, *cxxflags]).encode() + pinocchio.__version__.encode()
    ).hexdigest()[:16]
    build_dir.mkdir(parents=True, exist_ok=True)
    exe = build_dir / f"ur5_peer-{key}"
    link = [
        cxx,
        *cxxflags,
        *[a for d in incs for a in ("-isystem", str(d))],
        "-I",
        str(rt_inc),
        str(SOURCE),
        "<objects>",
        "-o",
        str(exe),
        f"-L{lib}",
        f"-Wl,-rpath,{lib}",
        "-lpinocchio_default",
        "-lpinocchio_parsers",
        "-lurdfdom_model",
        "-lm",
    ]
    if exe.is_file() and not rebuild:
        return exe, 0.0, link
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="phforce-peer-") as tmp:
        objs = []
        for src in c_sources:
            obj = Path(tmp) / f"{src.stem}.o"
            proc = subprocess.run(
                [cc, *cflags, "-c", str(src), "-o", str(obj)], capture_output=True, text=True
            )
            if proc.returncode != 0:
                raise BenchError(f"compiling {src.name} failed:\n{proc.stderr.strip()}")
            objs.append(str(obj))
        i = link.index("<objects>")
        cmd = link[:i] + objs + link[i + 1 :]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = "\n".join(proc.stderr.strip().splitlines()[-20:])
            raise BenchError(f"building the peer failed:\n{tail}")
    return exe, time.perf_counter() - t0, link


def harness_args(tmp: Path, count: int = 1000) -> list[str]:
    """The harness's robot arguments (URDF, frames, gravity flag, task order, R_ref, B) and
    states files of ``count`` states each (written in ``tmp``, as bench_step.py writes them)."""
    import pinocchio as pin

    from phforce.core.spec import load_spec

    spec = load_spec(ROBOT)
    if spec.task.kind != "pose" or spec.task.self_motion:
        raise BenchError(f"the peer implements a pose task without self-motion ({ROBOT})")
    bs = _bench_module("bench_step")
    traj, states = tmp / "trajectory.txt", tmp / "states.txt"
    bs.write_trajectory(spec, traj, count)
    bs.write_states(spec, states, count)
    r_ref = pin.rpy.rpyToMatrix(*spec.task.reference_rpy)
    frame = spec.task.frame or spec.base_frame
    args = [str(spec.urdf), spec.ee_frame, frame, "1" if spec.gravity_compensation else "0"]
    args += [str(i) for i in spec.task.order]
    args += [repr(float(v)) for v in np.asarray(r_ref).ravel()]
    args += [repr(float(v)) for v in np.asarray(spec.damping, dtype=float).ravel()]
    return [*args, str(traj), str(states)]


def summarise(res: dict[str, object], tolerance: float = TOLERANCE) -> dict[str, object]:
    """The flat JSON of one harness run (``res``: its JSON object); BenchError when the harness
    refused or a difference exceeds ``tolerance``."""
    worst = check_agreement(res, tolerance)
    doc: dict[str, object] = {
        f"peer.{ROBOT}.max_rel_diff": worst,
        f"peer.{ROBOT}.max_rel_diff_tuned": res["max_rel_diff_tuned"],
        f"peer.{ROBOT}.max_rel_diff_textbook": res["max_rel_diff_textbook"],
        f"peer.{ROBOT}.states_checked": res["states_checked"],
        f"peer.{ROBOT}.tolerance": tolerance,
        f"peer.{ROBOT}.iterations": res["iterations"],
        f"peer.{ROBOT}.repetitions": res["repetitions"],
    }
    meds: dict[str, np.ndarray] = {}
    for key, label in (
        ("peer_tuned", "tuned"),
        ("peer_textbook", "textbook"),
        ("law", "law"),
        ("step", "step"),
        ("crba_jacobians", "crba_jacobians"),
        ("clock_overhead", "clock_overhead"),
    ):
        by_rep = [float(v) for v in res[key]]  # type: ignore[attr-defined]
        med = np.array(by_rep)
        meds[label] = med
        doc[f"peer.{ROBOT}.{label}_ns_median"] = float(np.median(med))
        doc[f"peer.{ROBOT}.{label}_ns_spread"] = float(med.max() - med.min())
        doc[f"peer.{ROBOT}.{label}_ns_by_repetition"] = by_rep
    for num, den in (("tuned", "step"), ("textbook", "step"), ("tuned", "law")):
        ratio = meds[num] / meds[den]
        doc[f"ratio.{ROBOT}.peer_{num}_over_{den}"] = round(float(np.median(ratio)), 3)
        doc[f"ratio.{ROBOT}.peer_{num}_over_{den}_by_repetition"] = [
            round(float(x), 3) for x in ratio
        ]
    return doc


def peer_flops(exe: Path, tmp: Path, count: int = 100, iterations: int = 100) -> dict[str, float]:
    """Measured flops per call (benchmarks/flops.py: callgrind's executed instructions weighted by
    flops.RULE) of both peers, phf_law, phf_step and crba + computeJointJacobians, one harness run
    under callgrind per function on ``count`` states per file and ``iterations`` timed calls of
    one repetition: the peers and phf_law run 2 count (the agreement check) + iterations times,
    phf_step and the yardstick ``iterations`` times. Raises flops.FlopError without valgrind."""
    sys.path.insert(0, str(HERE))
    import flops

    cmd = [str(exe), *harness_args(tmp, count), str(iterations), "0", "1", repr(TOLERANCE)]
    checked = 2 * count + iterations
    doc: dict[str, float] = {}
    for key, pattern, calls in (
        ("tuned", "*Peer::tuned*", checked),
        ("textbook", "*Peer::textbook*", checked),
        ("law", "phf_law", checked),
        ("step", "phf_step", iterations),
        ("crba_jacobians", "*crba_jacobians*", iterations),
    ):
        c = flops.count_flops(cmd, pattern, calls, tmp)
        doc[f"peer.{ROBOT}.{key}_flops"] = round(c.flops_per_call, 1)
        doc[f"peer.{ROBOT}.{key}_instructions"] = round(c.instructions_per_call, 1)
    return doc


def run(
    iterations: int = 20000,
    warmup: int = 2000,
    repetitions: int = 5,
    build_dir: Path | None = None,
    rebuild: bool = False,
    tolerance: float = TOLERANCE,
    count_flops: bool = True,
) -> dict[str, object]:
    """Build, check and time (and count the flops per call with valgrind: peer_flops); return
    the flat JSON document (BenchError on a refusal)."""
    exe, build_s, cmd = build(build_dir or REPO / "phforce-out" / "bench", rebuild)
    with tempfile.TemporaryDirectory(prefix="phforce-peer-states-") as tmp:
        args = [str(exe), *harness_args(Path(tmp))]
        args += [str(iterations), str(warmup), str(repetitions), repr(tolerance)]
        proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode not in (0, 3) or not proc.stdout.strip():
        raise BenchError(f"the peer harness failed (exit {proc.returncode}): {proc.stderr.strip()}")
    res = json.loads(proc.stdout)
    doc = summarise(res, tolerance)
    if count_flops:
        sys.path.insert(0, str(HERE))
        import flops

        try:
            bound = flops.flop_bound()
            with tempfile.TemporaryDirectory(prefix="phforce-peer-flops-") as tmp:
                doc.update(peer_flops(exe, Path(tmp)))
        except flops.FlopError as exc:
            doc["peer.flops_skipped"] = str(exc)
            print(f"flops: {exc}", file=sys.stderr)
        else:
            for key in ("tuned", "textbook", "law", "step", "crba_jacobians"):
                bound_ns = bound.time_ns(float(doc[f"peer.{ROBOT}.{key}_flops"]))  # type: ignore[arg-type]
                doc[f"peer.{ROBOT}.{key}_flop_bound_ns"] = round(bound_ns, 1)
                median = doc[f"peer.{ROBOT}.{key}_ns_median"]
                doc[f"peer.{ROBOT}.{key}_over_flop_bound"] = round(float(median) / bound_ns, 2)  # type: ignore[arg-type]
            doc["flops.flops_per_cycle"] = bound.flops_per_cycle
            doc["flops.clock_ghz"] = bound.clock_ghz
    bs = _bench_module("bench_step")
    doc.update(
        {
            "peer.build_s": round(build_s, 2),
            "peer.cxx": cmd[0],
            "peer.flags": " ".join(a for a in cmd[1:] if a.startswith(("-O", "-std"))),
            "peer.cpu": bs._cpu(),
            "peer.loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        }
    )
    return doc


def main(argv: list[str] | None = None) -> int:
    """Command line: build, check, time, print and optionally write the JSON."""
    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--iterations", type=int, default=20000)
    p.add_argument("--warmup", type=int, default=2000)
    p.add_argument("--repetitions", type=int, default=5)
    p.add_argument("--tolerance", type=float, default=TOLERANCE)
    harness = _bench_module("bench_pinocchio")
    harness.add_build_options(p)
    p.add_argument("--no-flops", action="store_true", help="do not count flops under valgrind")
    args = p.parse_args(argv)
    return int(harness.report(
        lambda: run(args.iterations, args.warmup, args.repetitions, args.build_dir, args.rebuild,
                    args.tolerance, not args.no_flops),
        args.json,
        (BenchError, harness.BenchError),
    ))  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
