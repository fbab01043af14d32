"""Safety inside phf_step and the passivity monitor, on the compiled planar_elbow.

Each fault gives its documented status and the safe torque (-D qdot, clamped); the limits come
from the spec's [safety] table through the generated descriptor; within the limits phf_step is
the plain law; the online Jcl and its passive output match a NumPy evaluation of eqs 27 and 38;
the monitor stays quiet in the calibrated closed loop and flags a push.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.core.errors import SpecError
from phforce.core.spec import load_spec
from phforce.reference.model import target_configuration
from phforce.sim.plant import Plant, simulate
from tests.test_spec import write_variant

OK, LIMIT_TAU, LIMIT_RATE, LIMIT_SIGMA = 0, 1, 2, 4
NONFINITE, FORCE_RANGE, SINGULAR = -3, -5, -6


@pytest.fixture
def ctl(lib, spec) -> CController:
    return CController(lib, spec.name, "robust")


@pytest.fixture
def q_star(spec, ref) -> np.ndarray:
    return target_configuration(spec, ref)


def safe_torque(spec, qdot) -> np.ndarray:
    qd = np.asarray(qdot, dtype=float)
    tau = -np.array(spec.safety.damping) * np.where(np.isfinite(qd), qd, 0.0)
    return np.clip(tau, -np.array(spec.safety.tau_max), spec.safety.tau_max)


def test_descriptor_carries_the_spec_limits(ctl, spec):
    lim, s = ctl.limits, spec.safety
    assert lim.cond_J_max == s.cond_J_max
    assert list(lim.force_range[: spec.m]) == list(s.force_range)
    assert list(lim.sigma_max[: spec.m]) == list(s.sigma_max)
    assert list(lim.tau_max[: spec.n]) == list(s.tau_max)
    assert list(lim.tau_rate_max[: spec.n]) == list(s.tau_rate_max)
    assert list(lim.damping[: spec.n]) == list(s.damping)


def test_within_the_limits_step_is_the_law(ctl, spec, q_star):
    pure = CController(ctl.lib_path, spec.name, "robust")
    qd = np.array([0.01, -0.02])
    sigma = np.zeros(1)
    for k in range(5):
        f = np.array([10.0 + 0.01 * k])
        status, tau = ctl.step_status(q_star, qd, f, spec.period_s)
        assert status == OK
        tau_pure, _ = pure.law(q_star, qd, f, ctl.fdot, sigma)
        np.testing.assert_allclose(tau, tau_pure, rtol=1e-14, atol=1e-14)
        sigma = ctl.sigma


@pytest.mark.parametrize(
    "q, qdot, f, dt, status",
    [
        ([np.nan, 1.6], [0.3, -0.2], [10.0], 0.004, NONFINITE),
        ([0.2, 1.6], [np.inf, -0.2], [10.0], 0.004, NONFINITE),
        ([0.2, 1.6], [0.3, -0.2], [10.0], 0.0, NONFINITE),
        ([0.2, 1.6], [0.3, -0.2], [10.0], -1e-3, NONFINITE),
        ([0.2, 1.6], [0.3, -0.2], [80.5], 0.004, FORCE_RANGE),
        ([0.2, 1.6], [0.3, -0.2], [-1e9], 0.004, FORCE_RANGE),
        ([0.2, 0.0], [0.3, -0.2], [10.0], 0.004, SINGULAR),  # straight elbow
        ([0.2, 0.05], [0.3, -0.2], [10.0], 0.004, SINGULAR),  # cond(J) about 230 > 100
        ([0.2, 1.6], [1e3, -1e3], [np.nan], 0.004, NONFINITE),  # safe torque clamped
    ],
)
def test_fault_gives_status_and_safe_torque(ctl, spec, q, qdot, f, dt, status):
    ctl.step([0.2, 1.6], [0.0, 0.0], [10.0], spec.period_s)  # some state to keep
    sigma = ctl.sigma
    got, tau = ctl.step_status(q, qdot, f, dt)
    assert got == status
    np.testing.assert_array_equal(tau, safe_torque(spec, qdot))
    np.testing.assert_array_equal(ctl.sigma, sigma)  # not integrated
    np.testing.assert_array_equal(ctl.fdot, 0.0)  # the estimator restarts


def test_cond_J_is_the_2_norm_condition_number(ctl, spec):
    for q in ([0.2, 1.6], [-0.5, 2.2], [0.2, 0.3]):
        ctl.step_status(q, [0.0, 0.0], [10.0], spec.period_s)
        J = ctl.terms(q, [0.0, 0.0])["J"]
        assert ctl.cond_J == pytest.approx(np.linalg.cond(J), rel=1e-10)


def _law_torque(ctl, spec, q, qd, f) -> np.ndarray:
    """The law's torque at ctl's sigma and fdot after a step from the same state."""
    pure = CController(ctl.lib_path, spec.name, "robust")
    pure.unlimited()
    return pure.step(q, qd, f, spec.period_s)


def test_torque_bound_scales_the_whole_vector_and_sigma_s_rate(ctl, spec, q_star):
    qd, f = np.array([0.3, -0.2]), np.array([30.0])
    law = _law_torque(ctl, spec, q_star, qd, f)
    _, sigma_dot = CController(ctl.lib_path, spec.name, "robust").law(
        q_star, qd, f, np.zeros(1), np.zeros(1)
    )  # the first step's fdot is 0 (no previous sample) and sigma 0
    lim = ctl.limits
    tau_max = np.array([0.5, 0.2]) * np.abs(law)  # both joints over their bound, unequally
    lim.tau_max[0], lim.tau_max[1] = tau_max
    ctl.set_limits(lim)
    sigma = ctl.sigma
    status, tau = ctl.step_status(q_star, qd, f, spec.period_s)
    assert status & LIMIT_TAU and not status & LIMIT_RATE
    alpha = np.min(tau_max / np.abs(law))  # 0.2: the tighter joint sets the scale
    np.testing.assert_allclose(tau, alpha * law, rtol=1e-13)  # the law's direction
    assert np.all(np.abs(tau) <= tau_max)
    # sigma integrated at the same scale: sigma += alpha dt sigma_dot
    np.testing.assert_allclose(ctl.sigma, sigma + alpha * spec.period_s * sigma_dot, rtol=1e-12)
    assert abs(ctl.sigma[0] - sigma[0]) > 0


def test_no_rate_limit_by_default_and_the_optional_one(ctl, spec, q_star):
    assert spec.safety.tau_rate_max == (np.inf, np.inf)
    assert list(ctl.limits.tau_rate_max[: spec.n]) == [np.inf, np.inf]
    qd, f = np.array([0.3, -0.2]), np.array([30.0])
    law = _law_torque(ctl, spec, q_star, qd, f)
    lim = ctl.limits
    lim.tau_max[0] = lim.tau_max[1] = np.inf
    rate = 0.1 * np.abs(law) / spec.period_s  # from 0 after init: 10 % of the law's torque
    lim.tau_rate_max[0], lim.tau_rate_max[1] = rate
    ctl.set_limits(lim)
    sigma = ctl.sigma
    status, tau0 = ctl.step_status(q_star, qd, f, spec.period_s)
    assert status & LIMIT_RATE
    np.testing.assert_allclose(np.abs(tau0), rate * spec.period_s, rtol=1e-13)
    np.testing.assert_array_equal(ctl.sigma, sigma)  # not integrated while rate-limited


def test_windup_box(ctl, spec, q_star):
    lim = ctl.limits
    lim.sigma_max[0] = 1e-4
    ctl.set_limits(lim)
    for _ in range(3):
        status, _ = ctl.step_status(q_star, [0.1, 0.0], [12.0], spec.period_s)
    assert status & LIMIT_SIGMA and abs(ctl.sigma[0]) == 1e-4


def test_recovery_after_a_fault_is_rate_limited_from_the_safe_torque(ctl, spec, q_star):
    lim = ctl.limits
    lim.tau_rate_max[0] = lim.tau_rate_max[1] = 100.0
    ctl.set_limits(lim)
    ctl.step_status(q_star, [0.0, 0.0], [10.0], spec.period_s)
    status, safe = ctl.step_status(q_star, [0.5, 0.5], [np.nan], spec.period_s)
    assert status == NONFINITE
    status, tau = ctl.step_status(q_star, [0.0, 0.0], [60.0], spec.period_s)
    assert status & LIMIT_RATE
    assert np.all(np.abs(tau - safe) <= 100.0 * spec.period_s + 1e-12)


def test_energy_matches_numpy(ctl, spec):
    rng = np.random.default_rng(3)
    kf, ks, kpi, ksigma = spec.gains.kf, spec.gains.ks, spec.gains.kpi, spec.gains.ksigma
    for _ in range(20):
        q = rng.uniform(spec.q_min, spec.q_max)
        qd, f, sigma = rng.normal(size=2), rng.uniform(0, 20, 1), rng.normal(size=1)
        k_hat, d_hat = np.array([250.0]), np.array([3.0])
        jcl, parts, y = ctl.energy(q, qd, f, sigma, k_hat, d_hat)
        t = ctl.terms(q, qd)
        ft, st = f - spec.f_star, t["x"][1:] - spec.s_star
        z = t["pi"] + kpi * np.concatenate([(kf + 1) * ft, ks * st])
        expect = [
            0.5 * z @ z,
            0.5 * (kf + 1) * ft @ ft / k_hat[0] + 0.5 * ks * st @ st,
            (sigma - d_hat) @ (sigma - d_hat) / (2 * ksigma),
        ]
        np.testing.assert_allclose(parts, expect, rtol=1e-10)
        assert jcl == pytest.approx(sum(expect), rel=1e-12)
        np.testing.assert_allclose(y, np.linalg.solve(t["J"], t["T"] @ z), rtol=1e-9, atol=1e-12)


def _monitored_run(spec, lib, q0, push: bool) -> tuple[object, list[float]]:
    sim = dataclasses.replace(
        spec.simulation, push_time_s=0.5 if push else 0.0, push_duration_s=0.05 if push else 0.0
    )
    plant = Plant(spec.with_scenario(simulation=sim))
    c = CController(lib, spec.name, "robust")
    mon = c.monitor()
    mon.config.d_hat[0] = spec.simulation.force_offset[0]  # known in simulation
    jcl: list[float] = []

    def ctrl(t, q, qd, f):
        tau = c.step(q, qd, f, spec.period_s)
        c.monitor_update(mon, q, qd, f, tau, spec.period_s)
        jcl.append(mon.jcl)
        return tau

    simulate(plant, ctrl, q0, 1.0, spec.period_s)
    return mon, jcl


def test_monitor_is_quiet_in_the_closed_loop_and_flags_a_push(spec, lib, q_star):
    mon, jcl = _monitored_run(spec, lib, q_star, push=False)
    assert mon.updates == 250 and mon.flagged == 0
    assert jcl[-1] < 0.7 * jcl[0]  # the calibrated loop dissipates its initial sigma error
    assert max(np.diff(jcl)) <= spec.monitor.tol_abs
    mon, jcl = _monitored_run(spec, lib, q_star, push=True)
    assert mon.flagged > 0 and max(jcl) > 10 * jcl[0]


def test_safety_defaults_and_validation(tmp_path):
    path = write_variant(tmp_path, lambda t: t[: t.index("[safety]")])
    s = load_spec(path)
    assert s.safety.tau_max == (200.0, 200.0)  # the URDF's effort limits
    assert s.safety.tau_rate_max == (np.inf, np.inf)  # no rate limit
    assert s.safety.cond_J_max == 1e3 and s.safety.force_range == (1e3,)
    assert s.safety.sigma_max == s.safety.force_range and s.safety.damping == (2.0, 2.0)
    assert s.monitor.stiffness == (300.0,) and s.monitor.force_offset == (0.0,)
    for edit, field in (
        (lambda t: t.replace("cond_J_max = 100.0", "cond_J_max = 0.5"), "safety.cond_J_max"),
        (lambda t: t.replace("[safety]", "[safety]\ntau_max = [20.0]"), "safety.tau_max"),
        (lambda t: t.replace("[safety]", "[safety]\ntau_rate_max = [0.0, 1.0]"),
         "safety.tau_rate_max"),
        (lambda t: t.replace("force_range_N = [80.0]", "force_range_N = [-1.0]"),
         "safety.force_range_N"),
        (lambda t: t.replace("[safety]", "[safety]\nsafe_damping = [2.0, -1.0]"),
         "safety.safe_damping"),
        (lambda t: t.replace("[safety]", "[safety]\ntau_min = 1.0"), "safety.tau_min"),
        (lambda t: t.replace("stiffness = [300.0]  ", "stiffness = [0.0]  "), "monitor.stiffness"),
        (lambda t: t.replace("tol_abs = 1e-3", "tol_abs = -1.0"), "monitor.tol_abs"),
    ):  # fmt: skip
        with pytest.raises(SpecError) as info:
            load_spec(write_variant(tmp_path, edit))
        assert info.value.field == field
