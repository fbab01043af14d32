"""Benchmark of examples/rt_loop: the generated controller in a real-time C loop against MuJoCo.

Builds the example (its Makefile, -O2) for each robot, runs it in real time for --duration
seconds (default 10) at each period (default 1 ms and 4 ms) and writes one JSON document with
the step latency (median, p99, max), the monitor's latency, the wake-up lateness and the period
jitter of every run, plus the machine it ran on. Not a test: run it by hand.

    .venv/bin/python benchmarks/bench_rt_loop.py [--robot ur5] [--robots planar_elbow ...]
                                                 [--periods 0.001 0.004] [--duration 10]
                                                 [--mode robust|standard] [--json FILE]
                                                 [--fifo PRIO]

Robots: planar_elbow (the elastic chain) and the 6-DOF arms ur5 and jaco2 (the axis spring,
applied by the C program as a wrench at the tool). A run whose control fails (a phf_step fault
or a diverging force: rt_loop exits 1, e.g. jaco2 beyond 1 ms) is kept, with
``"exit_code": 1``; the benchmark's own exit code is then 1.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "rt_loop"


def exportable_robots() -> list[str]:
    """Shipped robots with generated C whose plant the example can load (m = 1: the elastic
    chain or an axis spring)."""
    from phforce import tasks
    from phforce.core.spec import load_spec, shipped_robots

    out = []
    for name in shipped_robots():
        if not (REPO / "generated" / name / f"{name}_model.c").is_file():
            continue
        spec = load_spec(name)
        if tasks.get(spec.task.kind).exports_c and spec.m == 1 and spec.environment is not None:
            out.append(name)
    return out


def build(robot: str, folder: Path) -> tuple[Path, Path]:
    """make the example for ``robot`` into ``folder``; return (program, plant xml)."""
    import mujoco

    cmd = [
        "make",
        "-s",
        f"-j{os.cpu_count() or 1}",
        "-C",
        str(EXAMPLE),
        f"ROBOT={robot}",
        f"BUILD={folder}",
        f"PHFORCE={REPO}",
        f"PYTHON={sys.executable}",
        f"MUJOCO_DIR={Path(mujoco.__file__).parent}",
    ]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return folder / "rt_loop", folder / f"{robot}_plant.xml"


def run(
    prog: Path, xml: Path, period: float, duration: float, fifo: int, mode: str = "robust"
) -> dict:
    """One real-time run; the program's JSON (with its exit code) and its printed summary."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.json"
        cmd = [str(prog), str(xml), "--period", repr(period), "--duration", repr(duration)]
        cmd += ["--mode", mode, "--json", str(out)] + (["--fifo", str(fifo)] if fifo else [])
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode not in (0, 1) or not out.is_file():
            raise SystemExit(f"rt_loop failed ({proc.returncode}):\n{proc.stdout}{proc.stderr}")
        print(proc.stdout, end="", flush=True)
        if proc.returncode == 1:
            print(f"  (exit code 1: the control failed at {period * 1e3:g} ms)", flush=True)
        return {**json.loads(out.read_text()), "exit_code": proc.returncode}


def main(argv: list[str] | None = None) -> int:
    """Build, run every (robot, period) and write the JSON; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--robots", nargs="*", help="default: every exportable robot with generated C")
    p.add_argument(
        "--robot", action="append", default=[], help="a robot to run (repeatable; adds to --robots)"
    )
    p.add_argument("--mode", choices=("robust", "standard"), default="robust")
    p.add_argument("--periods", nargs="*", type=float, default=[0.001, 0.004])
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--json", default=str(REPO / "benchmarks" / "results" / "rt_loop.json"))
    p.add_argument("--fifo", type=int, default=0, help="SCHED_FIFO priority (0: normal policy)")
    args = p.parse_args(argv)
    robots = [*(args.robots or []), *args.robot] or exportable_robots()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for robot in robots:
            prog, xml = build(robot, Path(tmp) / robot)
            for period in args.periods:
                runs.append(run(prog, xml, period, args.duration, args.fifo, args.mode))
    doc = {
        "benchmark": "examples/rt_loop",
        "command": " ".join(["benchmarks/bench_rt_loop.py", *(argv or sys.argv[1:])]),
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
        },
        "runs": runs,
    }
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out}")
    return 1 if any(r["exit_code"] != 0 for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
