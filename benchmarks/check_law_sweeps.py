"""How many Jacobi sweeps the kernels law needs wherever phf_step accepts a pose (a script).

`phforce.binding.kernels.check_jacobi_convergence` samples the spec's declared workspace. phf_step
runs the law at any pose whose cond_2(J) is within the spec's cond_J_max, so this samples the whole
+-pi joint box, keeps the poses with cond(J) <= cond_J_max, and prints the worst relative
off-diagonal residual of the law's eigensolver (runtime/src/law_general.c) after each sweep
count: the shipped count must stay below the tolerance (else the law refuses the pose).

Usage: python benchmarks/check_law_sweeps.py [--spec ur5] [--poses N] [--sweeps 4 5 6] [--seed S]
"""

from __future__ import annotations

import argparse
import tempfile

import casadi as cs
import numpy as np

import phforce
from phforce.binding.kernels import KernelsHandle
from phforce.derive.general import derive_kernels


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="ur5")
    ap.add_argument("--poses", type=int, default=20000)
    ap.add_argument("--sweeps", type=int, nargs="*", default=[4, 5, 6])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    spec = phforce.load_spec(args.spec)
    kd = derive_kernels(spec)
    jac = cs.Function("J", [kd.q], [kd.J])
    bound = spec.safety.cond_J_max
    with tempfile.TemporaryDirectory() as tmp:
        lib = phforce.Controller.shipped(spec.name, out_dir=tmp).lib_path
        h = KernelsHandle(lib, spec.name)
        rng = np.random.default_rng(args.seed)
        worst = dict.fromkeys(args.sweeps, 0.0)
        used = 0
        for _ in range(args.poses):
            q = rng.uniform(-np.pi, np.pi, spec.n)
            if np.linalg.cond(np.array(jac(q))) > bound:
                continue
            used += 1
            for s in args.sweeps:
                worst[s] = float(np.maximum(worst[s], h.residual(q, s)[1]))  # NaN propagates
        text = ", ".join(f"{s} sweeps {worst[s]:.2g}" for s in args.sweeps)
        print(
            f"{spec.name}: {used} poses of the +-pi box with cond(J) <= {bound:g}; worst "
            f"residual: {text} (tolerance {h.tol:g}; shipped {h.sweeps} sweeps)"
        )
        return 0 if worst.get(h.sweeps, 0.0) <= h.tol else 1


if __name__ == "__main__":
    raise SystemExit(main())
