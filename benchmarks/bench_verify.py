"""Throughput of ``phforce verify``'s proof checks (a benchmark, not a test).

For each robot: compile its checked-in generated/ C, then time, over ``--runs`` runs after one
warm-up, the checks section on ``--samples`` states: sampling, the batched NumPy/Pinocchio
reference, the compiled C per sample, the plant (ABA) and every residual of
``phforce.check.proofcheck.VERIFY_TOLERANCES`` (the CasADi second opinion is timed separately).
Prints a table and writes one flat JSON object (``--json``; keys ``verify.<robot>.*``), the median
of the runs. Goal: 1e5 UR5 states in <= 10 s.

    .venv/bin/python benchmarks/bench_verify.py --json phforce-out/bench/verify.json
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from phforce.core.schema import dump

GOAL = {"robot": "ur5", "states": 100_000, "seconds": 10.0}


def bench_robot(robot: str, samples: int, runs: int, workers: int, tmp: Path) -> dict[str, object]:
    """Time the checks of one robot; raises when the robot cannot be verified."""
    import phforce
    from phforce.check import proofcheck as pc
    from phforce.reference.model import Reference

    spec = phforce.load_spec(robot)
    ctrl = phforce.Controller.shipped(robot, out_dir=tmp)  # the checked-in C, compiled
    lib = ctrl.lib_path
    ref = Reference(spec)
    functions = None
    try:
        from phforce.derive.law import derive

        functions = derive(spec).functions()
    except Exception as exc:  # the CasADi second opinion is optional for a robot
        print(f"{robot}: no CasADi second opinion ({type(exc).__name__}: {exc})", file=sys.stderr)

    def serial() -> tuple[float, float, float, bool]:
        w0, c0 = time.perf_counter(), time.process_time()
        states = pc.sample_batch(spec, samples, seed=0)
        ev = pc.evaluate_batch(spec, ctrl, ref, states)
        res = pc.batch_residuals(ev)
        ok = all(pc.summarise(k, v, cond=ev.ref.cond_A).passed for k, v in res.items())
        w1, c1 = time.perf_counter(), time.process_time()
        if functions is not None:
            ok &= pc.summarise("c_vs_casadi", pc.casadi_residuals(ev, functions)).passed
        return w1 - w0, c1 - c0, time.perf_counter() - w1, ok

    def parallel() -> tuple[float, bool]:
        w0 = time.perf_counter()
        states = pc.sample_batch(spec, samples, seed=0)
        out = pc.parallel_residuals(spec, lib, states, workers=workers, casadi=False)
        cond = out["cond_A"]
        ok = all(pc.summarise(k, v, cond=cond).passed for k, v in out["residuals"].items())  # type: ignore[union-attr,arg-type]
        return time.perf_counter() - w0, ok

    serial()  # warm-up (imports, first-touch allocations)
    wall, cpu, casadi, par, passed = [], [], [], [], True
    for _ in range(runs):
        a, b, c, ok = serial()
        wall.append(a)
        cpu.append(b)
        casadi.append(c)
        passed &= ok
    if workers > 1:
        for _ in range(runs):
            t, ok = parallel()
            par.append(t)
            passed &= ok
    k = f"verify.{robot}"
    med = statistics.median(wall)
    out: dict[str, object] = {
        f"{k}.n": spec.n,
        f"{k}.task": spec.task.kind,
        f"{k}.states": samples,
        f"{k}.runs": runs,
        f"{k}.checks_s_median": round(med, 3),
        f"{k}.checks_cpu_s_median": round(statistics.median(cpu), 3),
        f"{k}.states_per_s_median": round(samples / med, 1),
        f"{k}.casadi_s_median": round(statistics.median(casadi), 3)
        if functions is not None
        else None,
        f"{k}.all_checks_passed": bool(passed),
    }
    best = med
    if par:
        out[f"{k}.parallel_workers"] = workers
        out[f"{k}.parallel_checks_s_median"] = round(statistics.median(par), 3)
        out[f"{k}.parallel_states_per_s_median"] = round(samples / statistics.median(par), 1)
        best = min(med, statistics.median(par))
    # the headline: the faster of one process and the pool (medians of the runs)
    out[f"{k}.seconds"] = round(best, 3)
    out[f"{k}.states_per_s"] = round(samples / best, 1)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; return the exit code (0 even when a robot cannot be measured)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="*", default=["planar_elbow", "ur5"])
    p.add_argument("--samples", type=int, default=100_000)
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--workers", type=int, default=2, help="processes of the parallel runs")
    p.add_argument("--json", help="write the flat JSON object here")
    args = p.parse_args(argv)
    doc: dict[str, object] = {
        "verify.host": platform.node(),
        "verify.python": platform.python_version(),
        "verify.goal": f"{GOAL['states']} {GOAL['robot']} states in <= {GOAL['seconds']} s",
        "verify.cpus": os.cpu_count(),
        "verify.load_average_1min_at_start": round(os.getloadavg()[0], 2),
    }
    with tempfile.TemporaryDirectory(prefix="phforce-bench-verify-") as tmp:
        for robot in args.robots:
            try:
                part = bench_robot(robot, args.samples, args.runs, args.workers, Path(tmp))
            except Exception as exc:  # report and go on: a robot may not be verifiable yet
                doc[f"verify.{robot}.status"] = f"not measured: {type(exc).__name__}: {exc}"
                print(f"{robot}: not measured ({type(exc).__name__}: {exc})")
                continue
            doc.update(part)
            doc[f"verify.{robot}.status"] = "measured"
            k = f"verify.{robot}"
            line = (
                f"{robot}: {args.samples} states: 1 process {part[f'{k}.checks_s_median']} s wall, "
                f"{part[f'{k}.checks_cpu_s_median']} s CPU ({part[f'{k}.states_per_s_median']} "
                f"states/s)"
            )
            if f"{k}.parallel_checks_s_median" in part:
                line += (
                    f"; {args.workers} processes {part[f'{k}.parallel_checks_s_median']} s wall "
                    f"({part[f'{k}.parallel_states_per_s_median']} states/s)"
                )
            line += (
                f"; CasADi second opinion {part[f'{k}.casadi_s_median']} s; all checks "
                f"passed: {part[f'{k}.all_checks_passed']} (median of {args.runs})"
            )
            print(line)
    k = f"verify.{GOAL['robot']}"
    if f"{k}.checks_s_median" in doc:
        best = min(
            float(doc[f"{k}.checks_s_median"]),  # type: ignore[arg-type]
            float(doc.get(f"{k}.parallel_checks_s_median", float("inf"))),  # type: ignore[arg-type]
        )
        scaled = best * GOAL["states"] / args.samples
        doc["verify.goal_seconds_measured"] = round(scaled, 3)
        doc["verify.goal_met"] = scaled <= GOAL["seconds"]
        verdict = "met" if doc["verify.goal_met"] else "NOT met"
        print(f"goal: {doc['verify.goal']}: {scaled:.2f} s (best wall time) -> {verdict}")
    else:
        doc["verify.goal_met"] = None
        print(f"goal: {doc['verify.goal']}: cannot be measured ({GOAL['robot']} not verifiable)")
    if args.json:
        dump(doc, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
