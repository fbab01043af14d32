"""UR5 in closed loop in MuJoCo with the compiled general-n law: the calibration error, the
standard law's bias (eq 23) and the robust law's regulation (eqs 27-34), with gravity on.

A shortened version of `phforce demo --robot ur5` (7 s, the push at 1 s) on the checked-in
generated/ur5.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from phforce.codegen.build import compile_shared
from phforce.core.paths import generated_dir
from phforce.core.spec import load_spec
from phforce.reference.model import Reference, target_configuration
from phforce.sim.metrics import run_metrics, simulate_law


@pytest.fixture(scope="module")
def ur5():
    spec = load_spec("ur5")
    sim = dataclasses.replace(spec.simulation, duration_s=7.0, push_time_s=1.0)
    return spec.with_scenario(simulation=sim)


@pytest.fixture(scope="module")
def ur5_lib(tmp_path_factory: pytest.TempPathFactory) -> Path:
    gen = generated_dir() / "ur5"
    if not gen.is_dir():
        pytest.skip("generated/ur5 is missing: run `phforce regenerate ur5`")
    return compile_shared(gen, tmp_path_factory.mktemp("ur5") / "libur5.so")


@pytest.fixture(scope="module")
def runs(ur5, ur5_lib):
    q0 = target_configuration(ur5, Reference(ur5))
    return {mode: simulate_law(ur5, ur5_lib, mode, q0) for mode in ("standard", "robust")}


def test_robust_law_regulates_the_force_despite_the_offset(ur5, runs):
    rob = run_metrics(ur5, runs["robust"])
    f_star = ur5.f_star[0]
    assert rob.force_error_final_N <= 0.01 * f_star
    assert rob.recovery_time_s is not None and rob.recovery_time_s < 1.0
    assert rob.angle_error_final_deg < 0.05 and rob.position_error_final_mm < 1.0
    assert np.all(np.isfinite(runs["robust"].tau))


def test_standard_law_keeps_the_bias_of_eq_23(ur5, runs):
    std = run_metrics(ur5, runs["standard"])
    d, kf = ur5.simulation.force_offset[0], ur5.gains.kf
    assert std.force_error_final_N == pytest.approx(d / (kf + 1), rel=0.05)
    assert std.angle_error_final_deg < 0.5 and std.position_error_final_mm < 5.0


def test_gravity_is_compensated_not_switched_off(ur5, runs):
    """The plant has gravity; the held torque carries g(q) (UR5 shoulder: about 20 N m)."""
    tau = runs["robust"].tau
    q = runs["robust"].q
    g = Reference(ur5).gravity(q[-1])
    assert np.linalg.norm(g) > 10
    np.testing.assert_allclose(tau[-1], g, atol=0.2 * np.linalg.norm(g))
