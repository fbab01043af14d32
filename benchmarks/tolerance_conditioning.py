"""The conditioning behind the scaled tolerances of the proof checks (a script, not a test).

For each shipped robot (default: all) it compiles the checked-in generated/ C into a temporary
folder, evaluates ``phforce verify``'s checks on ``--samples`` states (seed ``--seed``) and
prints, per residual check of ``phforce.check.proofcheck.SCALED_TOLERANCES``: the worst residual,
the worst ratio residual / (cond(A) eps) and cond(A) at that state, the worst ratio to cond(J) eps,
and the margin against the per-state tolerance max(floor, c cond(A) eps); and the ranges of
cond(A) and cond(J) over the states. ``c`` of a rule is sized from these ratios.

Usage: python benchmarks/tolerance_conditioning.py [ROBOT ...] [--samples N] [--seed S]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import phforce
from phforce.check import proofcheck as pc
from phforce.core.spec import shipped_robots
from phforce.reference.model import Reference


def report(robot: str, samples: int, seed: int, tmp: Path) -> None:
    """Print the table of one robot."""
    spec = phforce.load_spec(robot)
    ev = pc.evaluate_batch(
        spec,
        phforce.Controller.shipped(robot, out_dir=tmp),  # the checked-in C, compiled
        Reference(spec),
        pc.sample_batch(spec, samples, seed),
    )
    res = pc.batch_residuals(ev)
    cond_a = ev.ref.cond_A
    sv = np.linalg.svd(ev.ref.J, compute_uv=False)
    cond_j = sv[:, 0] / sv[:, -1]
    print(
        f"{robot} ({samples} states, seed {seed}): cond(A) {cond_a.min():.3g}-{cond_a.max():.3g} "
        f"(median {np.median(cond_a):.3g}), cond(J) {cond_j.min():.3g}-{cond_j.max():.3g}"
    )
    print(
        f"  {'check':22s} {'worst':>9s} {'r_A':>9s} {'at cond(A)':>10s} {'r_J':>9s} {'margin':>9s}"
    )
    for name in pc.SCALED_TOLERANCES:
        v = res[name]
        r_a = v / (pc.EPS * cond_a)
        r_j = v / (pc.EPS * cond_j)
        i = int(np.argmax(r_a))
        margin = pc.summarise(name, v, cond=cond_a).margin
        print(
            f"  {name:22s} {v.max():9.2e} {r_a[i]:9.3g} {cond_a[i]:10.3g} {r_j.max():9.3g} "
            f"{margin:9.2e}"
        )


def main() -> None:
    """Command line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="*", help="shipped robots (default: all)")
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for robot in args.robots or shipped_robots():
            report(robot, args.samples, args.seed, Path(d))


if __name__ == "__main__":
    main()
