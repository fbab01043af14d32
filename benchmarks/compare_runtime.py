"""Before/after comparison of the C runtime: a git revision's against the working tree's.

For each robot, the checkout's generated C is compiled twice into shared libraries (strict flags,
-O2, -fPIC, hidden visibility, -Wl,-Bsymbolic: as phforce builds them), once with the runtime of
``--base`` (``git archive REV runtime``) and once with the working tree's. Then

1. ``benchmarks/ab_timer.c`` loads both into one process (dlopen, RTLD_LOCAL), checks that their
   phf_law and phf_step agree on the path (``max_rel_diff_law``, ``_step``), and times phf_step
   (warm, along bench_step.py's trajectory) and phf_law of both in alternating passes,
   ``--repetitions`` times: ``<robot>.step_base_ns_median``, ``step_new_ns_median``,
   ``law_base_ns_median``, ``law_new_ns_median`` (medians of the repetitions' medians), their
   ``_by_repetition`` lists and ``<robot>.step_new_over_base`` (the median of the per-repetition
   ratios; ``_by_repetition``), the same for the law;
2. with valgrind (not with ``--no-count``), ``benchmarks/step_timer.c`` built against each
   runtime is counted under callgrind (1000 calls along the path):
   ``<robot>.step_instructions_base`` / ``_new``, ``law_instructions_base`` / ``_new``, and the
   flops per call (benchmarks/flops.py): ``<robot>.step_flops_base`` / ``_new``.

Usage: python benchmarks/compare_runtime.py --base REV [--robots ur5 planar_elbow]
       [--iterations N] [--repetitions R] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
sys.path.insert(0, str(HERE))

import bench_step  # noqa: E402
import flops  # noqa: E402

from phforce.codegen.build import (  # noqa: E402
    SHARED_LINK_FLAGS,
    STRICT_FLAGS,
    VISIBILITY_FLAGS,
    compiler,
)
from phforce.core.spec import load_spec  # noqa: E402


def base_runtime(rev: str, dest: Path) -> Path:
    """The runtime/ folder of git revision ``rev``, extracted under ``dest``."""
    archive = subprocess.run(
        ["git", "-C", str(REPO), "archive", rev, "runtime"], capture_output=True, check=False
    )
    if archive.returncode != 0:
        raise SystemExit(f"git archive {rev} runtime failed: {archive.stderr.decode().strip()}")
    dest.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest / "runtime"


def _compile(
    robot: str, runtime: Path, out: Path, flags: list[str], extra: list[str], link: list[str]
) -> Path:
    """``out`` from the robot's generated C (the checkout's), ``runtime``'s sources and ``extra``
    sources, compiled with the strict flags, -O2 and ``flags``, linked with ``link``."""
    gen = REPO / "generated" / robot
    cmd = [
        compiler(),
        *STRICT_FLAGS,
        "-O2",
        *flags,
        "-I",
        str(runtime / "include"),
        "-I",
        str(gen),
        *extra,
        *map(str, sorted(gen.glob("*.c"))),
        *map(str, sorted((runtime / "src").glob("*.c"))),
        *link,
        "-o",
        str(out),
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"building {out.name} failed:\n{proc.stderr.strip()}")
    return out


def build_library(robot: str, runtime: Path, out: Path) -> Path:
    """The robot's generated C (the checkout's) with ``runtime``'s sources, as a shared library."""
    return _compile(robot, runtime, out, ["-fPIC", *VISIBILITY_FLAGS], [], [*SHARED_LINK_FLAGS])


def build_counter(robot: str, runtime: Path, out: Path) -> Path:
    """step_timer.c with the robot's generated C and ``runtime`` (for callgrind)."""
    defs = [f"-DPHF_MODEL={robot}_model"]
    if load_spec(robot).law == "kernels":
        defs.append(f"-DPHF_KERNELS={robot}_kernels")
    return _compile(robot, runtime, out, defs, [str(HERE / "step_timer.c")], [])


def compare_robot(
    robot: str,
    base: Path,
    tmp: Path,
    iterations: int,
    warmup: int,
    repetitions: int,
    count: bool = True,
) -> dict[str, object]:
    """Every figure of one robot (flat keys prefixed with its name)."""
    new = REPO / "runtime"
    lib_a = build_library(robot, base, tmp / f"lib{robot}_base.so")
    lib_b = build_library(robot, new, tmp / f"lib{robot}_new.so")
    traj = tmp / f"{robot}_trajectory.txt"
    bench_step.write_trajectory(load_spec(robot), traj)
    exe = tmp / "ab_timer"
    if not exe.is_file():
        proc = subprocess.run(
            [compiler(), *STRICT_FLAGS, "-O2", "-I", str(new / "include"), str(HERE / "ab_timer.c"),
             "-o", str(exe), "-ldl", "-lm"],
            capture_output=True, text=True,
        )  # fmt: skip
        if proc.returncode != 0:
            raise SystemExit(f"building ab_timer failed:\n{proc.stderr.strip()}")
    proc = subprocess.run(
        [str(exe), str(lib_a), str(lib_b), f"{robot}_model", str(traj), str(iterations),
         str(warmup), str(repetitions)],
        capture_output=True, text=True,
    )  # fmt: skip
    if proc.returncode != 0:
        raise SystemExit(f"ab_timer failed: {proc.stderr.strip()}")
    res = json.loads(proc.stdout)
    doc: dict[str, object] = {
        f"{robot}.max_rel_diff_law": res["max_rel_diff_law"],
        f"{robot}.max_rel_diff_step": res["max_rel_diff_step"],
        f"{robot}.iterations": iterations,
        f"{robot}.repetitions": repetitions,
    }
    for key in ("step", "law"):
        a, b = np.array(res[f"{key}_a"]), np.array(res[f"{key}_b"])
        doc[f"{robot}.{key}_base_ns_median"] = float(np.median(a))
        doc[f"{robot}.{key}_new_ns_median"] = float(np.median(b))
        doc[f"{robot}.{key}_base_ns_by_repetition"] = res[f"{key}_a"]
        doc[f"{robot}.{key}_new_ns_by_repetition"] = res[f"{key}_b"]
        ratio = b / a
        doc[f"{robot}.{key}_new_over_base"] = round(float(np.median(ratio)), 4)
        doc[f"{robot}.{key}_new_over_base_by_repetition"] = [round(float(x), 4) for x in ratio]
    if count and shutil.which("valgrind") is not None:
        for tag, runtime in (("base", base), ("new", new)):
            counter = build_counter(robot, runtime, tmp / f"{robot}_step_timer_{tag}")
            cmd = [str(counter), str(traj), "1000", "0"]
            for key, function in (("step", "phf_step"), ("law", "phf_law")):
                c = flops.count_flops(cmd, function, 1000, tmp)
                doc[f"{robot}.{key}_instructions_{tag}"] = c.instructions_per_call
                doc[f"{robot}.{key}_flops_{tag}"] = c.flops_per_call
    return doc


def main(argv: list[str] | None = None) -> int:
    """Build, check, time, count; print one line per robot; write --json."""
    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--base", required=True, help="git revision of the base runtime")
    p.add_argument("--robots", nargs="*", default=["ur5", "planar_elbow"])
    p.add_argument("--iterations", type=int, default=20000)
    p.add_argument("--warmup", type=int, default=2000)
    p.add_argument("--repetitions", type=int, default=5)
    p.add_argument("--json", type=Path)
    p.add_argument("--no-count", action="store_true", help="no callgrind counts (times only)")
    args = p.parse_args(argv)
    doc: dict[str, object] = {"compare.base": args.base, "compare.cpu": bench_step._cpu()}
    with tempfile.TemporaryDirectory(prefix="phforce-compare-") as tmp:
        base = base_runtime(args.base, Path(tmp) / "base")
        for robot in args.robots:
            doc.update(
                compare_robot(
                    robot,
                    base,
                    Path(tmp),
                    args.iterations,
                    args.warmup,
                    args.repetitions,
                    not args.no_count,
                )
            )
    for robot in args.robots:
        line = (
            f"{robot}: phf_step base {doc[f'{robot}.step_base_ns_median']:.0f} ns, new "
            f"{doc[f'{robot}.step_new_ns_median']:.0f} ns, new/base "
            f"{doc[f'{robot}.step_new_over_base_by_repetition']}; phf_law new/base "
            f"{doc[f'{robot}.law_new_over_base_by_repetition']}; max rel diff step "
            f"{doc[f'{robot}.max_rel_diff_step']:.1e}"
        )
        if f"{robot}.step_instructions_base" in doc:
            line += (
                f"; instructions step {doc[f'{robot}.step_instructions_base']:.0f} -> "
                f"{doc[f'{robot}.step_instructions_new']:.0f}, law "
                f"{doc[f'{robot}.law_instructions_base']:.0f} -> "
                f"{doc[f'{robot}.law_instructions_new']:.0f}; flops step "
                f"{doc[f'{robot}.step_flops_base']:.0f} -> {doc[f'{robot}.step_flops_new']:.0f}"
            )
        print(line)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
