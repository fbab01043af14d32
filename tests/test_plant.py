"""Tests of the MuJoCo validation plant (phforce.sim.plant) on the shipped planar_elbow."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

import phforce.sim.plant as plant_module
from phforce.core.errors import ModelMismatchError, PhforceError
from phforce.core.spec import load_spec
from phforce.sim.plant import Plant, SimResult, check_model_consistency, simulate

Q_STRETCHED = np.array([0.3, 1.6])  # r = 0.380 m > L0 = 0.25 m
Q_COMPRESSED = np.array([-0.3, 2.2])  # r = 0.209 m < L0


@pytest.fixture(scope="module")
def spec():
    return load_spec("planar_elbow")


def quiet(spec) -> Plant:
    """A plant with neither calibration offset nor push."""
    return Plant(spec, force_offset=np.zeros(spec.m), push=False)


def planar_tool(q: np.ndarray) -> np.ndarray:
    """Tool position of planar_elbow by hand: links of 0.29 m and 0.31 m, vertical axes."""
    a = q[0]
    b = q[0] + q[1]
    return np.array(
        [0.29 * math.cos(a) + 0.31 * math.cos(b), 0.29 * math.sin(a) + 0.31 * math.sin(b)]
    )


def test_plain_import_pulls_no_casadi():
    code = "import sys, phforce.sim.plant; assert 'casadi' not in sys.modules, 'casadi imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_model_settings(spec):
    p = Plant(spec)
    m = p.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert names == list(spec.joints)
    assert m.nq == m.nv == spec.n
    np.testing.assert_array_equal(m.dof_damping, np.diag(np.array(spec.damping)))
    np.testing.assert_array_equal(m.dof_armature, 0.0)
    np.testing.assert_array_equal(m.dof_frictionloss, 0.0)
    assert m.opt.timestep == spec.simulation.physics_dt_s
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert np.linalg.norm(m.opt.gravity) == pytest.approx(9.81)
    assert m.tendon_stiffness[0] == spec.environment.stiffness
    np.testing.assert_array_equal(m.tendon_lengthspring[0], [spec.environment.rest_length] * 2)
    assert m.tendon_damping[0] == 0.0
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, p.tool_body) == spec.ee_frame
    np.testing.assert_array_equal(p.force_offset, spec.simulation.force_offset)


def test_model_consistency_with_pinocchio(spec):
    errors = check_model_consistency(spec, Plant(spec))
    assert set(errors) == {
        "mass_matrix",
        "gravity_torque",
        "tool_position",
        "tool_orientation",
        "tool_jacobian",
        "tool_jacobian_rotational",
    }
    assert max(errors.values()) < 1e-9


def test_model_consistency_detects_a_moved_inertia(spec):
    p = Plant(spec)
    link2 = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_BODY, "link2")
    p.model.body_ipos[link2, 0] += 0.01  # move link2's centre of mass by 1 cm
    with pytest.raises(ModelMismatchError, match="mass matrix"):
        check_model_consistency(spec, p, samples=3)


def test_tension_in_static_equilibrium_is_k_stretch(spec):
    p = quiet(spec)
    k, l0 = spec.environment.stiffness, spec.environment.rest_length
    for q in (Q_STRETCHED, Q_COMPRESSED):
        p.reset(q)
        hold = p.data.qfrc_bias - p.data.qfrc_passive  # the torque that keeps the arm at rest
        p.step(hold, 0)
        np.testing.assert_allclose(p.data.qacc, 0.0, atol=1e-9)
        r = p.task_coordinates()[0]
        _, _, f = p.sensors()
        assert f.shape == (1,)
        assert f[0] == pytest.approx(k * (r - l0), rel=1e-9)
    assert p.sensors()[2][0] < 0  # the last pose compresses the chain


def test_tension_without_torque(spec):
    """No torque: f = k (r - L0) plus the 1 g tool's inertia m a.u, exactly; the latter is tiny."""
    p = quiet(spec)
    k, l0 = spec.environment.stiffness, spec.environment.rest_length
    tool_mass = p.model.body_mass[p.tool_body]
    p.reset(Q_STRETCHED)
    r = p.task_coordinates()[0]
    f = p.sensors()[2][0]
    assert f > 0
    jac = np.zeros((3, p.model.nv))
    mujoco.mj_jacSite(p.model, p.data, jac, None, p.tool_site)
    accel = jac @ p.data.qacc  # qdot = 0: no velocity-product term
    tool = p.data.site_xpos[p.tool_site]
    anchor = p.data.site_xpos[p.anchor_site]
    u = (tool - anchor) / np.linalg.norm(tool - anchor)
    assert f == pytest.approx(k * (r - l0) + tool_mass * accel @ u, rel=1e-9)
    assert f == pytest.approx(k * (r - l0), rel=1e-3)


def test_task_coordinates_from_sites(spec):
    p = Plant(spec)
    rng = np.random.default_rng(1)
    anchor = np.array(spec.task.anchor)
    for _ in range(5):
        q = rng.uniform(spec.q_min, spec.q_max)
        p.reset(q)
        tool = p.data.site_xpos[p.tool_site]
        np.testing.assert_allclose(p.data.site_xpos[p.anchor_site], anchor, atol=1e-15)
        dx, dy = tool[0] - anchor[0], tool[1] - anchor[1]
        r, s = p.task_coordinates()
        assert r == pytest.approx(math.hypot(dx, dy), rel=1e-14)
        assert s == pytest.approx(math.atan2(dy, dx), abs=1e-14)
        np.testing.assert_allclose(tool[:2], planar_tool(q), atol=1e-12)
        assert p.data.ten_length[0] == pytest.approx(r, rel=1e-12)


def test_offset_torque_is_d_times_jr(spec):
    d = spec.simulation.force_offset[0]
    assert d != 0
    p = Plant(spec, push=False)
    probe = quiet(spec)
    h = 1e-6
    for q in (Q_STRETCHED, np.array([1.2, 1.0])):
        grad = np.zeros(2)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            probe.reset(q + e)
            rp = probe.task_coordinates()[0]
            probe.reset(q - e)
            rm = probe.task_coordinates()[0]
            grad[i] = (rp - rm) / (2 * h)
        p.reset(q)
        np.testing.assert_allclose(p.offset_torque(), d * grad, rtol=1e-7, atol=1e-9)


def test_step_applies_offset_every_substep(spec):
    with_offset = Plant(spec, push=False)
    without = quiet(spec)
    with_offset.reset(Q_STRETCHED)
    without.reset(Q_STRETCHED)
    # one substep: the offset is the torque at the initial q
    tau = with_offset.offset_torque()
    with_offset.step(np.zeros(2), 1)
    without.step(tau, 1)
    np.testing.assert_allclose(with_offset.data.qvel, without.data.qvel, rtol=1e-12, atol=1e-15)
    # several substeps: the offset follows q, a torque frozen at the initial q does not
    with_offset.step(np.zeros(2), 200)
    without.step(tau, 200)
    assert np.max(np.abs(with_offset.data.qpos - without.data.qpos)) > 1e-6
    # steady state: the offset balances the chain at f = d (eq 22 with zero commanded force)
    settle = simulate(with_offset, lambda t, q, qd, f: np.zeros(2), Q_STRETCHED, 8.0, 0.004)
    assert settle.f[-1, 0] == pytest.approx(spec.simulation.force_offset[0], rel=1e-3)


def test_push_only_inside_its_window(spec):
    sim = dataclasses.replace(spec.simulation, push_time_s=0.02, push_duration_s=0.01)
    short = spec.with_scenario(simulation=sim)
    pushed = Plant(short, force_offset=np.zeros(1))
    calm = Plant(short, force_offset=np.zeros(1), push=False)
    assert pushed.push_window == pytest.approx((0.02, 0.03))
    assert calm.push_window is None
    push = np.array(sim.push_force)
    pushed.reset(Q_STRETCHED)
    calm.reset(Q_STRETCHED)
    inside = []
    for _ in range(40):
        t = pushed.time
        active = 0.02 - 1e-9 < t < 0.03 - 1e-9
        inside.append(active)
        applied = pushed.data.xfrc_applied[pushed.tool_body]
        np.testing.assert_array_equal(applied[:3], push if active else 0.0)
        np.testing.assert_array_equal(applied[3:], 0.0)
        same = np.array_equal(pushed.data.qvel, calm.data.qvel)
        assert same == (t <= 0.02 + 1e-9), f"t = {t}"
        pushed.step(np.zeros(2), 1)
        calm.step(np.zeros(2), 1)
    assert sum(inside) == 10


def test_zero_torque_run_relaxes_toward_rest(spec):
    p = quiet(spec)
    l0 = spec.environment.rest_length
    energy = []

    def passive(t, q, qdot, f):
        energy.append(p.kinetic_energy() + p.potential_energy())
        return np.zeros(2)

    res = simulate(p, passive, Q_STRETCHED, 3.0, 0.004)
    energy = np.array(energy)
    assert isinstance(res, SimResult)
    for a in (res.t, res.q, res.qdot, res.f, res.x, res.tau):
        assert a.shape[0] == 750 and np.all(np.isfinite(a))
    assert res.q.shape == (750, 2) and res.f.shape == (750, 1) and res.x.shape == (750, 2)
    np.testing.assert_allclose(np.diff(res.t), 0.004, rtol=1e-9)
    assert math.isnan(res.push_time_s) and math.isnan(res.push_end_s)
    r0 = res.x[0, 0]
    assert res.x[1, 0] < r0  # starts moving toward the rest length
    assert abs(res.x[-1, 0] - l0) < 0.05 * (r0 - l0)
    assert energy[0] == pytest.approx(0.5 * spec.environment.stiffness * (r0 - l0) ** 2)
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])  # damping only removes energy
    assert energy[-1] < 0.01 * energy[0]
    np.testing.assert_allclose(
        res.f[:, 0], spec.environment.stiffness * (res.x[:, 0] - l0), rtol=2e-3, atol=2e-3
    )


def test_gravity_gives_no_joint_torque(spec):
    p = Plant(spec)
    assert np.linalg.norm(p.model.opt.gravity) > 9
    rng = np.random.default_rng(2)
    for _ in range(5):
        p.reset(rng.uniform(spec.q_min, spec.q_max))
        np.testing.assert_allclose(p.data.qfrc_bias, 0.0, atol=1e-12)


@pytest.mark.parametrize("torque", [np.nan, 1e12])
def test_simulate_reports_divergence(spec, torque):
    p = quiet(spec)

    def bad(t, q, qdot, f):
        return np.array([torque, 0.0]) if t >= 0.04 else np.zeros(2)

    with pytest.raises(PhforceError, match=r"non-finite or huge state at t = 0\.044.*QACC"):
        simulate(p, bad, Q_STRETCHED, 1.0, 0.004)
    # the handler outside the loop (no MUJOCO_LOG.TXT) is restored
    assert mujoco.get_mju_user_warning() == plant_module.MUJOCO_WARNINGS.append


def test_simulate_progress_and_push_window(spec):
    p = Plant(spec)
    seen = []
    zero = lambda t, q, qd, f: np.zeros(2)  # noqa: E731
    res = simulate(p, zero, Q_STRETCHED, 0.2, 0.004, progress=seen.append)
    assert seen[-1] == pytest.approx(1.0) and seen == sorted(seen)
    assert res.push_time_s == pytest.approx(spec.simulation.push_time_s)
    assert res.push_end_s == pytest.approx(
        spec.simulation.push_time_s + spec.simulation.push_duration_s
    )


def test_rejects_what_mujoco_cannot_model(spec):
    coupled = dataclasses.replace(spec, damping=((2.0, 0.1), (0.1, 2.0)))
    with pytest.raises(PhforceError, match="off-diagonal"):
        Plant(coupled)
    swapped = dataclasses.replace(spec, joints=("joint3", "joint2"))
    with pytest.raises(PhforceError, match="exactly the spec's joints"):
        Plant(swapped)
    two = dataclasses.replace(spec, task=dataclasses.replace(spec.task, m=2))
    with pytest.raises(PhforceError, match="m = 2"):
        Plant(two)
    with pytest.raises(PhforceError, match="force_offset"):
        Plant(spec, force_offset=np.zeros(3))
    with pytest.raises(PhforceError, match="multiple"):
        simulate(Plant(spec), lambda t, q, qd, f: np.zeros(2), Q_STRETCHED, 0.1, 0.0045)
