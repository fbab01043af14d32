"""Fuzzing phf_step: whatever the sensors say, a finite torque within tau_max, never a crash.

Two complements: a C driver (runtime/tests/fuzz_step.c) under ASan/UBSan feeding 1e6 random
inputs (NaN, +-inf, huge, denormal, raw bit patterns, bad dt; fixed seed) to each generated robot,
and Hypothesis through the ctypes binding on planar_elbow (shrinks a failure to a small case).
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phforce.binding.controller import CController
from phforce.codegen.build import compile_sanitized_executable
from phforce.core.paths import generated_dir, runtime_dir

FUZZ_ITERATIONS = 1_000_000
STATUSES = {0, 1, 2, 3, 4, 5, 6, 7, -1, -3, -4, -5, -6}


def robots_with_generated_c() -> list[str]:
    return sorted(p.parent.name for p in generated_dir().glob("*/*_model.c"))


@pytest.mark.parametrize("robot", robots_with_generated_c())
def test_c_fuzz_driver_under_sanitizers(robot, tmp_path):
    rt = runtime_dir()
    gen = generated_dir() / robot
    exe = compile_sanitized_executable(
        [rt / "tests" / "fuzz_step.c", *sorted((rt / "src").glob("*.c")), *sorted(gen.glob("*.c"))],
        tmp_path / "fuzz_step",
        [rt / "include", gen],
        (f'-DPHF_ROBOT_MODEL_H="{robot}_model.h"', f"-DPHF_ROBOT_MODEL_FN={robot}_model"),
    )
    proc = subprocess.run([str(exe), str(FUZZ_ITERATIONS), "20240611"], capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr[-4000:]
    assert f"{FUZZ_ITERATIONS} passed, 0 failed" in proc.stdout
    assert "runtime error" not in proc.stderr
    # kernels-path robots: phf_step's two-stage robust law against the one-stage twin
    twin = f"twin: {FUZZ_ITERATIONS // 2} compared, 0 differed"
    assert (twin if "kernels" in (gen / f"{robot}_model.c").read_text() else "twin: 0") in (
        proc.stdout
    ), proc.stdout


_any = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)


@pytest.fixture(scope="module")
def controllers(lib, spec) -> dict[str, CController]:
    return {mode: CController(lib, spec.name, mode) for mode in ("robust", "standard")}


@settings(
    max_examples=3000,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    q=st.lists(_any, min_size=2, max_size=2),
    qdot=st.lists(_any, min_size=2, max_size=2),
    f=st.lists(_any, min_size=1, max_size=1),
    dt=st.one_of(st.just(0.004), _any),
    mode=st.sampled_from(["robust", "standard"]),
)
def test_hypothesis_step_never_outputs_garbage(controllers, spec, q, qdot, f, dt, mode):
    c = controllers[mode]
    status, tau = c.step_status(np.array(q), np.array(qdot), np.array(f), dt)
    assert status in STATUSES
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= np.array(spec.safety.tau_max))
    assert np.all(np.abs(c.sigma) <= np.array(spec.safety.sigma_max))
    if status < 0:  # a fault: the safe torque -D qdot (0 where qdot is not finite), clamped
        qd = np.array(qdot)
        with np.errstate(over="ignore", invalid="ignore"):
            safe = -np.array(spec.safety.damping) * np.where(np.isfinite(qd), qd, 0.0)
        tau_max = np.array(spec.safety.tau_max)
        assert np.array_equal(tau, np.clip(safe, -tau_max, tau_max))
