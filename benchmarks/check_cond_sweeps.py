"""How tight phf_step's conditioning bound is with its fixed sweep count (a script, not a test).

phf_step reports cond_J, an upper bound on cond_2(J) from a fixed number of Jacobi sweeps on
G = J'J (runtime/src/controller.c, PHF_COND_SWEEPS). This samples poses in the whole +-pi joint
box (every other one with the elbow q3 driven towards its singularity, 1e-4 .. 0.3 rad) with
cond(J) <= --max-cond, compares the reported value with numpy.linalg.cond and prints:

* the worst relative overestimate, as a fraction of the accuracy tests/test_cond_general.py asks
  for (max(1e-10, 5e-16 cond^2)): below 1 means the test's promise holds over the whole box;
* the worst relative overestimate among poses with cond(J) <= the spec's cond_J_max;
* that the value was never below the exact one beyond the rounding of J'J (else it exits 1).

Usage: python benchmarks/check_cond_sweeps.py [--spec ur5] [--poses N] [--max-cond C] [--seed S]
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np

import phforce
from phforce.core.errors import PhforceError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="ur5")
    ap.add_argument("--poses", type=int, default=20000, help="poses drawn (default 20000)")
    ap.add_argument("--max-cond", type=float, default=2e3, help="skip poses above (default 2e3)")
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args(argv)
    spec = phforce.load_spec(args.spec)
    with tempfile.TemporaryDirectory() as tmp:
        ctl = phforce.Controller.shipped(spec.name, out_dir=tmp)  # the checked-in C, compiled
        ctl.unlimited()  # every pose reaches the check and reports its bound
        rng = np.random.default_rng(args.seed)
        worst = worst_cond = worst_in_limit = 0.0
        used = 0
        zeros, f_star = np.zeros(spec.n), np.array(spec.f_star)
        for k in range(args.poses):
            q = rng.uniform(-np.pi, np.pi, spec.n)
            if k % 2 and spec.n >= 3:
                q[2] = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-4.0, -0.5)
            ctl.step_status(q, zeros, f_star, spec.period_s)
            try:
                J = ctl.terms(q, zeros)["J"]
            except PhforceError:  # the law's own refusal very near the singularity
                continue
            exact = float(np.linalg.cond(J))
            if exact > args.max_cond:
                continue
            rel = (ctl.cond_J - exact) / exact
            if not rel >= -1e-12 - 2.3e-16 * exact**2:  # NaN fails too
                print(f"FAIL: reported {ctl.cond_J!r} below cond_2(J) = {exact!r} at q = {q}")
                return 1
            ratio = rel / max(1e-10, 5e-16 * exact**2)
            if ratio > worst:
                worst, worst_cond = ratio, exact
            if exact <= spec.safety.cond_J_max:
                worst_in_limit = float(np.maximum(worst_in_limit, rel))  # NaN propagates
            used += 1
    print(
        f"{spec.name}: {used} poses with cond(J) <= {args.max_cond:g}; worst overestimate "
        f"{worst:.3g} x the tested accuracy (at cond {worst_cond:.4g}); worst relative "
        f"overestimate where cond(J) <= cond_J_max = {spec.safety.cond_J_max:g}: "
        f"{worst_in_limit:.3g}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
