"""Payload identification (phforce/reference/payload.py) from the MuJoCo plant's raw sensor readings
and from synthetic readings, and its refusal of poses that cannot separate weight from bias."""

from __future__ import annotations

import numpy as np
import pytest

from phforce.core.errors import PhforceError
from phforce.core.spec import load_spec
from phforce.reference.model import Reference
from phforce.reference.payload import identify_payload, identify_payload_from_poses
from phforce.sim.plant import Plant


@pytest.fixture(scope="module")
def ur5():
    return load_spec("ur5")


def test_identifies_the_plants_tool_from_static_poses(ur5):
    """The plant's tool (0.8 kg at (1, -2, 6) cm), held still at 8 workspace poses: the raw
    readings (MuJoCo) give back its mass and centre of mass, and no bias."""
    mass, com = 0.8, np.array([0.01, -0.02, 0.06])
    plant = Plant(ur5, push=False, tool_payload=(mass, tuple(com)))
    rng = np.random.default_rng(2)
    qs = rng.uniform(ur5.q_min, ur5.q_max, size=(8, ur5.n))
    readings = [plant.static_raw_wrench(q) for q in qs]
    est = identify_payload_from_poses(
        ur5, qs, np.array([r[0] for r in readings]), np.array([r[1] for r in readings])
    )
    assert est.mass == pytest.approx(mass, rel=1e-8)
    np.testing.assert_allclose(est.com, com, atol=1e-8)
    np.testing.assert_allclose(est.bias_force, 0.0, atol=1e-7)
    np.testing.assert_allclose(est.bias_torque, 0.0, atol=1e-8)
    assert est.residual_force < 1e-8 and est.residual_torque < 1e-9


def test_synthetic_readings_with_bias_mount_and_noise(ur5):
    """Readings built from the model (Reference.sensor_gravity, a rotated mount, a bias): exact
    data is fitted to round-off, noisy data (0.05 N, 0.005 N m) to within its noise."""
    ref = Reference(ur5)
    rng = np.random.default_rng(7)
    angle = 0.7
    mount = np.array(
        [[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0, 0, 1.0]]
    )
    mass, com = 1.7, np.array([-0.03, 0.015, 0.08])
    bias_f, bias_t = np.array([2.0, -1.0, 0.5]), np.array([0.1, 0.05, -0.2])
    qs = rng.uniform(ur5.q_min, ur5.q_max, size=(20, ur5.n))
    g_s = np.array([ref.sensor_gravity(q, mount) for q in qs])
    force = bias_f - mass * g_s
    torque = bias_t + np.cross(com, -mass * g_s)
    est = identify_payload_from_poses(ur5, qs, force, torque, mount)
    assert est.mass == pytest.approx(mass, rel=1e-10)
    np.testing.assert_allclose(est.com, com, atol=1e-10)
    np.testing.assert_allclose(est.bias_force, bias_f, atol=1e-9)
    np.testing.assert_allclose(est.bias_torque, bias_t, atol=1e-10)
    noisy = identify_payload(
        g_s,
        force + rng.normal(0.0, 0.05, force.shape),
        torque + rng.normal(0.0, 0.005, torque.shape),
    )
    assert noisy.mass == pytest.approx(mass, rel=0.05)
    np.testing.assert_allclose(noisy.com, com, atol=0.01)
    assert 0.02 < noisy.residual_force < 0.08


def test_refuses_poses_that_do_not_vary_gravity():
    g = np.tile([0.0, 0.0, -9.81], (5, 1))
    force = np.tile([0.0, 0.0, 9.81], (5, 1))
    with pytest.raises(PhforceError, match="do not separate"):
        identify_payload(g, force, np.zeros((5, 3)))
    with pytest.raises(PhforceError, match="at least 3"):
        identify_payload(g[:2], force[:2], np.zeros((2, 3)))
    with pytest.raises(PhforceError, match=r"\(k, 3\)"):
        identify_payload(g, force[:4], np.zeros((5, 3)))
