"""What the conditioning check's eigensolver costs in lockstep with the law's (a script).

Builds ``benchmarks/eig_timer.c`` against a kernels-path robot's generated kernels and times,
on its A = J M^-1 J' and G = J'J at uniform workspace states, the law's eigendecomposition of A
alone, the eigenvalue-only sweeps on G alone, and the two in lockstep
(``phf_la_jacobi_pair_i``, what phf_step's step_factor runs), each call on its own. Prints the
medians and writes them as JSON with ``--json``.

Usage: python benchmarks/bench_eig.py [--robot ur5] [--iterations N] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import phforce
from phforce.codegen.build import STRICT_FLAGS, compiler, generated_sources, runtime_sources
from phforce.core.paths import generated_dir, runtime_dir

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    """Build, run, print; write --json."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ur5")
    ap.add_argument("--iterations", type=int, default=20000)
    ap.add_argument("--warmup", type=int, default=2000)
    ap.add_argument("--json", help="write the result here")
    args = ap.parse_args(argv)
    spec = phforce.load_spec(args.robot)
    if spec.law != "kernels":
        raise SystemExit(f"{spec.name} is not a kernels-path robot")
    gen = generated_dir() / spec.name
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory(prefix="phforce-bench-eig-") as tmp:
        states = Path(tmp) / "states.txt"
        qs = rng.uniform(spec.q_min, spec.q_max, size=(1000, spec.n))
        states.write_text(
            f"{spec.n} {len(qs)}\n" + "\n".join(" ".join(repr(float(v)) for v in q) for q in qs)
        )
        exe = Path(tmp) / "eig_timer"
        cmd = [
            compiler(), *STRICT_FLAGS, "-O2", f"-DPHF_KERNELS={spec.name}_kernels",
            f"-DPHF_N={spec.n}", "-I", str(runtime_dir() / "include"), "-I", str(gen),
            str(HERE / "eig_timer.c"), *map(str, generated_sources(gen)),
            *map(str, runtime_sources()), "-o", str(exe), "-lm",
        ]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"building eig_timer failed:\n{proc.stderr.strip()}")
        run = subprocess.run(
            [str(exe), str(states), str(args.iterations), str(args.warmup)],
            capture_output=True,
            text=True,
        )
        if run.returncode != 0:
            raise SystemExit(f"eig_timer failed: {run.stderr.strip()}")
    doc = json.loads(run.stdout)
    a, g, pair = (doc[k]["median_ns"] for k in ("a", "g", "pair"))
    print(
        f"{spec.name}: A alone {a / 1000:.2f} us, G alone {g / 1000:.2f} us, both in lockstep "
        f"{pair / 1000:.2f} us (separately {(a + g) / 1000:.2f} us)"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
