"""Helpers shared by several test modules (not a test module itself)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from phforce.binding.controller import CController
from phforce.codegen.build import compile_sanitized_executable, compile_shared
from phforce.codegen.emit import emit_robot
from phforce.core.paths import runtime_dir
from phforce.derive.law import derive
from phforce.derive.model import build_rigid_body_model


class RateLimited(CController):
    """phf_step with a torque-rate limit of 1 N m/s (until unlimited() switches it off)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        lim = self.limits
        for i in range(self.n):
            lim.tau_rate_max[i] = 1.0
        self.set_limits(lim)


def assert_task_derivatives_match_finite_differences(spec, ref, seed: int = 5) -> None:
    """J = dx/dq and dJ/dq of ``ref.task`` equal central differences (h = 1e-6) at 3 states."""
    rng = np.random.default_rng(seed)
    h = 1e-6
    for _ in range(3):
        q = rng.uniform(spec.q_min, spec.q_max)
        _, J, dJ = ref.task(q)
        for j in range(spec.n):
            e = np.eye(spec.n)[j] * h
            (xp, Jp, _), (xm, Jm, _) = ref.task(q + e), ref.task(q - e)
            np.testing.assert_allclose(J[:, j], (xp - xm) / (2 * h), atol=1e-8)
            np.testing.assert_allclose(dJ[:, :, j], (Jp - Jm) / (2 * h), atol=1e-8)


def run_runtime_c_test(name: str, tmp_path: Path) -> str:
    """Compile runtime/tests/<name>.c with the runtime under ASan/UBSan and strict warnings, run
    it and assert it reports no failure; returns its output."""
    rt = runtime_dir()
    exe = compile_sanitized_executable(
        [rt / "tests" / f"{name}.c", *sorted((rt / "src").glob("*.c"))],
        tmp_path / name,
        [rt / "include"],
    )
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert " 0 failed" in proc.stdout
    return proc.stdout


def variant_libraries(spec, variants, tmp_path_factory) -> dict[str, Path]:
    """The spec's controller derived with each of derive's ``variants`` (a wrong C, the paper's
    printed forms), emitted and compiled at -O0: variant -> shared library."""
    rb = build_rigid_body_model(spec)
    out = {}
    for variant in variants:
        root = tmp_path_factory.mktemp(variant)
        emit_robot(spec, derive(spec, rb, variant=variant), root / "gen")
        out[variant] = compile_shared(root / "gen", root / f"lib{spec.name}.so", opt="-O0")
    return out
