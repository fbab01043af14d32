"""Closed loop in MuJoCo with the compiled C: the paper's section V result on planar_elbow."""

from __future__ import annotations

import numpy as np
import pytest

from phforce.reference.model import target_configuration
from phforce.sim.metrics import run_metrics, simulate_law


@pytest.fixture(scope="module")
def runs(spec, ref, lib):
    q0 = target_configuration(spec, ref)
    return {mode: simulate_law(spec, lib, mode, q0) for mode in ("standard", "robust")}


def test_robust_removes_the_calibration_bias(spec, runs):
    rob = run_metrics(spec, runs["robust"])
    std = run_metrics(spec, runs["standard"])
    f_star = spec.f_star[0]
    assert rob.force_error_final_N <= 0.01 * f_star
    assert std.force_error_final_N >= 10 * rob.force_error_final_N
    assert rob.angle_error_final_deg <= 1.0


def test_standard_bias_is_eq23(spec, runs):
    """Standard shaping settles where K (f - f*) = d (eq 23), K = kf + 1."""
    std = run_metrics(spec, runs["standard"])
    d = spec.simulation.force_offset[0]
    assert std.force_error_final_N == pytest.approx(d / (spec.gains.kf + 1), rel=1e-3)


def test_robust_recovers_from_the_push(spec, runs):
    rob = run_metrics(spec, runs["robust"])
    assert rob.max_force_error_after_push_N > 0.1 * spec.f_star[0]  # the push is real
    assert rob.recovery_time_s is not None and rob.recovery_time_s < 3.0


def test_torques_finite_and_sampled_at_the_servo_period(spec, runs):
    sim = runs["robust"]
    assert np.all(np.isfinite(sim.tau))
    np.testing.assert_allclose(np.diff(sim.t), spec.period_s, rtol=1e-9)
