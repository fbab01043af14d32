"""Pinocchio C++ baseline for `phforce bench`: crba + computeJointJacobians on ur5 and panda.

Builds ``benchmarks/pinocchio_harness/ur5_crba.cpp`` against the headers and libraries of the
installed ``pin`` wheel (its ``cmeel.prefix``), with the compile definitions that Pinocchio's
CMake config exports, runs it on the model URDF of each robot's spec (its locked joints fixed,
e.g. the Panda's fingers: the joints the controller moves), with configurations drawn in the
spec's ``[workspace]`` region, and writes JSON (flat keys):

* ``pinocchio.<robot>.crba_jacobians_ns_median`` and ``..._ns_p99``: one crba followed by one
  computeJointJacobians, each iteration timed alone with std::chrono::steady_clock;
* ``..._ns_mean``, ``..._ns_min``, ``..._clock_overhead_ns``, ``..._iterations``;
* ``pinocchio.harness_build_s`` (0 when a cached build was reused), ``pinocchio.version``,
  ``pinocchio.cxx``, ``pinocchio.flags``.

The C++ side needs headers that the ``pin`` wheel does not ship: Eigen, urdfdom's headers and
Boost's (``pip install -e ".[bench]"`` installs cmeel-eigen, cmeel-urdfdom-headers and
cmeel-boost into the same prefix). The build takes about a minute and is cached in
``--build-dir`` by a hash of the source, the flags and the Pinocchio version.

Usage: ``python benchmarks/bench_pinocchio.py [--robots ur5 panda] [--iterations N] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from phforce.core.schema import dump

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
SOURCE = HERE / "pinocchio_harness" / "ur5_crba.cpp"
# the targets whose compile definitions the harness needs (no collision: it uses none)
TARGETS = ("pinocchio_headers", "pinocchio_default", "pinocchio_parsers")


class BenchError(RuntimeError):
    """The harness cannot be built or run; the message says what is missing."""


def cmeel_prefix() -> Path:
    """The ``cmeel.prefix`` folder of the installed pin wheel."""
    try:
        import cmeel  # noqa: F401  (the cmeel wheels' common prefix)
        import pinocchio
    except ImportError as exc:
        raise BenchError(f"the pin wheel is not importable: {exc}") from None
    for parent in Path(pinocchio.__file__).resolve().parents:
        if parent.name == "cmeel.prefix":
            return parent
    raise BenchError(f"pinocchio at {pinocchio.__file__} is not inside a cmeel.prefix")


def compile_definitions(prefix: Path) -> list[str]:
    """-D flags of Pinocchio's exported CMake targets (``pinocchioTargets.cmake``)."""
    targets = prefix / "lib" / "cmake" / "pinocchio" / "pinocchioTargets.cmake"
    if not targets.is_file():
        raise BenchError(f"no Pinocchio CMake config at {targets}")
    text = targets.read_text()
    defs: list[str] = []
    for target in TARGETS:
        block = re.search(
            rf"set_target_properties\(pinocchio::{target} PROPERTIES(.*?)\n\)", text, re.S
        )
        if block is None:
            raise BenchError(f"{targets.name} has no target pinocchio::{target}")
        m = re.search(r'INTERFACE_COMPILE_DEFINITIONS "([^"]*)"', block.group(1))
        if m is None:
            continue
        for d in m.group(1).split(";"):
            if d and "$<" not in d and d not in defs:
                defs.append(d)
    return [f"-D{d}" for d in defs]


def include_dirs(prefix: Path) -> list[Path]:
    """Include folders: the prefix, Eigen, urdfdom (+ headers), Pinocchio's deprecated folder."""
    inc = prefix / "include"
    need = {
        "Eigen (pip install cmeel-eigen)": inc / "eigen3" / "Eigen" / "Core",
        "urdfdom headers (pip install cmeel-urdfdom-headers)": inc
        / "urdfdom_headers"
        / "urdf_model"
        / "model.h",
        "Boost headers (pip install cmeel-boost)": inc / "boost" / "version.hpp",
        "Pinocchio headers (pip install pin)": inc / "pinocchio" / "algorithm" / "crba.hpp",
    }
    missing = [what for what, path in need.items() if not path.is_file()]
    if missing:
        raise BenchError(
            "the C++ harness needs " + ", ".join(missing) + ' (pip install -e ".[bench]")'
        )
    return [
        inc,
        inc / "eigen3",
        inc / "urdfdom_headers",
        inc / "urdfdom",
        inc / "pinocchio" / "deprecated",
    ]


def build_command(prefix: Path, out: Path) -> list[str]:
    """The g++ command line that builds the harness into ``out``."""
    cxx = os.environ.get("CXX", "g++")
    if shutil.which(cxx) is None:
        raise BenchError(f"C++ compiler '{cxx}' not found (set CXX or install g++)")
    lib = prefix / "lib"
    cmd = [cxx, "-std=c++17", "-O3", "-DNDEBUG", *compile_definitions(prefix)]
    for d in include_dirs(prefix):
        cmd += ["-isystem", str(d)]
    cmd += [
        str(SOURCE),
        "-o",
        str(out),
        f"-L{lib}",
        f"-Wl,-rpath,{lib}",
        "-lpinocchio_default",
        "-lpinocchio_parsers",
        "-lurdfdom_model",
    ]
    return cmd


def build(build_dir: Path, rebuild: bool = False) -> tuple[Path, float, list[str]]:
    """Build (or reuse) the harness; return (executable, build seconds, command)."""
    import pinocchio

    prefix = cmeel_prefix()
    build_dir.mkdir(parents=True, exist_ok=True)
    probe = build_command(prefix, build_dir / "x")
    key = hashlib.sha256(
        SOURCE.read_bytes() + " ".join(probe).encode() + pinocchio.__version__.encode()
    ).hexdigest()[:16]
    exe = build_dir / f"ur5_crba-{key}"
    cmd = build_command(prefix, exe)
    if exe.is_file() and not rebuild:
        return exe, 0.0, cmd
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-15:])
        raise BenchError(f"building the Pinocchio harness failed:\n{tail}")
    return exe, time.perf_counter() - t0, cmd


def robot_setup(robot: str) -> tuple[Path, list[float], list[float], list[str]]:
    """Model URDF (locked joints fixed: the joints phforce's controller moves), workspace bounds
    and joint names of a shipped robot, from its spec."""
    from phforce.core.errors import PhforceError
    from phforce.core.spec import load_spec

    try:
        spec = load_spec(robot)
    except PhforceError as exc:
        raise BenchError(str(exc)) from None
    return spec.urdf, list(spec.q_min), list(spec.q_max), list(spec.joints)


def run(
    robot: str = "ur5",
    iterations: int = 200_000,
    warmup: int = 20_000,
    seed: int = 1,
    build_dir: Path | None = None,
    rebuild: bool = False,
) -> dict[str, object]:
    """Build and run the harness; return the flat JSON document."""
    import pinocchio as pin

    urdf, q_min, q_max, joints = robot_setup(robot)
    model = pin.buildModelFromUrdf(str(urdf))
    if list(model.names[1:]) != list(joints):
        raise BenchError(
            f"{urdf.name} moves joints {list(model.names[1:])}, the spec lists {joints}: the "
            "harness times the whole model, so they must be the same"
        )
    exe, build_s, cmd = build(build_dir or REPO / "phforce-out" / "bench", rebuild)
    args = [str(exe), str(urdf), str(iterations), str(warmup), str(seed)]
    args += [repr(float(v)) for v in (*q_min, *q_max)]
    proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BenchError(f"the harness failed: {proc.stderr.strip()}")
    res = json.loads(proc.stdout)
    base = f"pinocchio.{robot}.crba_jacobians"
    return {
        f"{base}_ns_median": res["median_ns"],
        f"{base}_ns_p99": res["p99_ns"],
        f"{base}_ns_mean": res["mean_ns"],
        f"{base}_ns_min": res["min_ns"],
        f"{base}_clock_overhead_ns": res["clock_overhead_ns"],
        f"{base}_iterations": res["iterations"],
        "pinocchio.harness_build_s": round(build_s, 2),
        "pinocchio.version": pin.__version__,
        "pinocchio.cxx": cmd[0],
        "pinocchio.flags": " ".join(a for a in cmd[1:] if a.startswith(("-O", "-D", "-std"))),
    }


def add_build_options(p: argparse.ArgumentParser) -> None:
    """The options of a benchmark that builds a C++ harness: --build-dir, --rebuild, --json
    (bench_peer.py's too)."""
    p.add_argument("--build-dir", type=Path, default=None)
    p.add_argument("--rebuild", action="store_true", help="ignore a cached build")
    p.add_argument("--json", type=Path, help="write the results to this file")


def report(
    run: Callable[[], dict[str, object]],
    json_path: Path | None,
    errors: tuple[type[Exception], ...] = (BenchError,),
) -> int:
    """The exit code of a benchmark's main: ``run()``'s document printed (and written to
    ``json_path``), 0; one of ``errors``: its message on stderr, 2."""
    try:
        doc = run()
    except errors as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(dump(doc, json_path))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Command line: build, run, print and optionally write the JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="*", default=["ur5", "panda"])
    p.add_argument("--iterations", type=int, default=200_000)
    p.add_argument("--warmup", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=1)
    add_build_options(p)
    args = p.parse_args(argv)

    def every_robot() -> dict[str, object]:
        doc: dict[str, object] = {}
        for robot in args.robots:
            doc.update(
                run(robot, args.iterations, args.warmup, args.seed, args.build_dir, args.rebuild)
            )
        return doc

    return report(every_robot, args.json)


if __name__ == "__main__":
    sys.exit(main())
