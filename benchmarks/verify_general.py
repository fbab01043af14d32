"""Verification of the general-n (kernels) path at scale (a script, not a test: minutes).

For each spec (default: the shipped ur5, the UR5 test spec tests/specs/ur5_pose.toml, and
planar_elbow through the general path) it builds the controller in a temporary folder and reports:

* ``c_vs_numpy``: the worst relative difference of the compiled laws (robust tau and sigma_dot,
  standard tau) and terms (x, J, M, T, pi, C_skew, C_sym) against the NumPy/Pinocchio reference
  over ``--states`` states in the spec's workspace (default 2000);
* the proof checks of phforce.check.proofcheck.run_checks (skew, TT = A, xdot = T pi, KE,
closed-loop
  residual, max eig sym(Q), C vs NumPy) over ``--proof-states`` states (default 10000);
* the eigensolver's off-line convergence over ``--states`` workspace samples.

Usage: python benchmarks/verify_general.py [--specs ...] [--states N] [--proof-states N]
       [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import phforce
from phforce.binding.kernels import check_jacobi_convergence
from phforce.check.proofcheck import compare_laws_and_terms, run_checks
from phforce.core.spec import ROBOTS_DIR, RobotSpec
from phforce.reference.model import Reference

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def planar_kernels_spec(tmp: Path) -> Path:
    """planar_elbow with [derive] law = "kernels"."""
    shutil.copy(ROBOTS_DIR / "planar_elbow" / "planar_elbow.urdf", tmp / "planar_elbow.urdf")
    text = (ROBOTS_DIR / "planar_elbow" / "planar_elbow.toml").read_text()
    text = text.replace('name = "planar_elbow"', 'name = "planar_elbow_kernels"')
    out = tmp / "planar_elbow_kernels.toml"
    out.write_text(text + '\n[derive]\nlaw = "kernels"\n')
    return out


def c_vs_numpy(spec: RobotSpec, lib: Path, states: int, seed: int = 0) -> dict[str, float]:
    """The compiled C against the reference (phforce.check.proofcheck.compare_laws_and_terms)."""
    return compare_laws_and_terms(spec, lib, states, seed)


def main(argv: list[str] | None = None) -> int:
    """Run the verification; print a summary; exit 1 if a check fails."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--specs", nargs="*")
    p.add_argument("--states", type=int, default=2000)
    p.add_argument("--proof-states", type=int, default=10000)
    p.add_argument("--json")
    args = p.parse_args(argv)
    doc: dict[str, object] = {}
    ok = True
    with tempfile.TemporaryDirectory(prefix="phforce-verify-general-") as tmp_s:
        tmp = Path(tmp_s)
        specs = args.specs or [
            "ur5",
            str(REPO / "tests" / "specs" / "ur5_pose.toml"),
            str(planar_kernels_spec(tmp)),
        ]
        for s in specs:
            spec = phforce.load_spec(s)
            t0 = time.perf_counter()
            built = phforce.build(spec, tmp / spec.name)  # an empty folder: derived anew
            entry: dict[str, object] = {"law": spec.law, "build_s": time.perf_counter() - t0}
            t0 = time.perf_counter()
            worst = c_vs_numpy(spec, built.library, args.states)
            entry["c_vs_numpy_states"] = args.states
            entry["c_vs_numpy"] = worst
            entry["c_vs_numpy_max"] = max(worst.values())
            entry["c_vs_numpy_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            ctrl = phforce.Controller(built.library, spec.name, "robust")
            checks = run_checks(spec, ctrl, Reference(spec), samples=args.proof_states, seed=7)
            entry["proof_checks"] = {k: c.as_dict() for k, c in checks.items()}
            entry["proof_checks_s"] = time.perf_counter() - t0
            conv = check_jacobi_convergence(spec, built.library, samples=args.states)
            entry["jacobi"] = conv.as_dict()
            passed = (
                entry["c_vs_numpy_max"] <= 1e-8
                and all(c.passed for c in checks.values())
                and conv.passed
            )
            entry["passed"] = passed
            ok &= passed
            doc[spec.name] = entry
            print(
                f"{spec.name} ({spec.law}): c_vs_numpy {entry['c_vs_numpy_max']:.2e} over "
                f"{args.states} states; proof checks over {args.proof_states}: "
                + ", ".join(f"{k} {c.worst:.1e}" for k, c in checks.items())
                + f"; jacobi {conv.sweeps} sweeps (needed {conv.sweeps_needed}, worst residual "
                f"{conv.worst_residual:.1e}); {'PASS' if passed else 'FAIL'}",
                flush=True,
            )
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
