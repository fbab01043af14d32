"""The shipped 6-DOF arms (ur5, jaco2): vendored URDFs, specs, and their MuJoCo plants."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from phforce.core.errors import PhforceError
from phforce.core.spec import ROBOTS_DIR, check_against_urdf, load_spec
from phforce.core.urdf_vendor import ROBOTS, vendor_text
from phforce.reference.model import Reference
from phforce.sim.plant import Plant, environment_kind, rotation_vector, simulate

ARMS = ("ur5", "jaco2")


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    spec = load_spec(request.param)
    return spec, Reference(spec)


def static_torque(plant: Plant, ref: Reference, q: np.ndarray) -> np.ndarray:
    """The torque that holds q at rest against gravity and the spring: g(q) - J_pos' F_spring."""
    env = plant.spec.environment
    z = plant.task_coordinates()[0]
    jac = np.zeros((3, plant.model.nv))
    mujoco.mj_jacSite(plant.model, plant.data, jac, None, plant.tool_site)
    spring = np.array([0.0, 0.0, -env.stiffness * (z - env.rest_length)])
    return ref.gravity(q) - jac.T @ spring


# ---------------------------------------------------------------- vendored URDFs and specs
@pytest.mark.parametrize("name", ARMS)
def test_vendored_urdf_is_self_contained(name):
    text = (ROBOTS_DIR / name / f"{name}.urdf").read_text()
    assert "example-robot-data" in text and "license: BSD" in text
    assert 'fusestatic="false"' in text and 'balanceinertia="false"' in text
    for gone in ("<mesh", "<visual", "<collision", "<gazebo", "<transmission", "package://"):
        assert gone not in text
    assert 'type="continuous"' not in text
    assert (ROBOTS_DIR / name / "README.md").is_file()


def test_vendor_transformation_keeps_numbers():
    upstream = """<?xml version="1.0"?>
<robot name="toy"><!-- a comment -->
  <material name="red"><color rgba="1 0 0 1"/></material>
  <link name="a"><visual><geometry><mesh filename="package://x/a.dae"/></geometry></visual>
    <inertial><mass value="1.25"/><origin xyz="0 0 0.1"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial></link>
  <joint name="j" type="continuous"><parent link="a"/><child link="b"/>
    <limit lower="-6.28" upper="6.28" effort="1" velocity="1"/></joint>
  <link name="b"><collision><geometry><box size="1 1 1"/></geometry></collision></link>
  <transmission name="t"/><gazebo reference="a"/>
</robot>"""
    robot = dataclasses.replace(ROBOTS[1], upstream="toy.urdf")
    out = vendor_text(upstream, robot)
    assert out.startswith('<?xml version="1.0" encoding="utf-8"?>\n<!--')
    for kept in ('value="1.25"', 'xyz="0 0 0.1"', 'izz="0.3"', 'lower="-6.28"', 'type="revolute"'):
        assert kept in out
    for gone in ("<material", "<visual", "<collision", "<transmission", "<gazebo", 'continuous"'):
        assert gone not in out
    with pytest.raises(PhforceError, match="no lower/upper limit"):
        vendor_text(upstream.replace('lower="-6.28" upper="6.28" ', ""), robot)


def _example_robot_data() -> Path | None:
    env = os.environ.get("PHFORCE_EXAMPLE_ROBOT_DATA")
    if env:
        return Path(env)
    try:
        from phforce.core.urdf_vendor import find_source

        return find_source()
    except PhforceError:
        return None


@pytest.mark.skipif(_example_robot_data() is None, reason="example-robot-data not installed")
def test_revendoring_reproduces_the_shipped_urdfs(tmp_path):
    from phforce.core.urdf_vendor import vendor

    for path in vendor(_example_robot_data(), tmp_path):
        shipped = ROBOTS_DIR / path.parent.name / path.name
        assert path.read_text() == shipped.read_text(), f"re-vendor {path.parent.name}"


def test_specs_are_valid_and_square(arm):
    spec, _ = arm
    check_against_urdf(spec)
    assert spec.n == 6 and spec.task.kind == "pose" and spec.task.names[0] == "z"
    assert spec.m == 1 and len(spec.s_star) == 5
    assert environment_kind(spec) == "axis"
    assert spec.gravity_compensation and np.linalg.norm(spec.gravity) > 9


def test_target_pose_is_inside_the_workspace(arm):
    """x* = [L0 + f*/k; s*] has a configuration near q_seed inside [q_min, q_max]."""
    spec, ref = arm
    from phforce.reference.model import target_configuration
    from phforce.reference.workspace import in_workspace

    q = target_configuration(spec, ref)
    x, _, _ = ref.task(q)
    env = spec.environment
    np.testing.assert_allclose(x[0], env.rest_length + spec.f_star[0] / env.stiffness, atol=1e-9)
    np.testing.assert_allclose(x[1:], spec.s_star, atol=1e-9)
    assert in_workspace(spec, q, margin=0.1)


# ---------------------------------------------------------------- plants
def test_plant_settings(arm):
    spec, _ = arm
    p = Plant(spec)
    m = p.model
    assert m.nq == m.nv == 6
    np.testing.assert_array_equal(m.dof_damping, np.diag(np.array(spec.damping)))
    np.testing.assert_array_equal(m.dof_armature, 0.0)
    np.testing.assert_array_equal(m.opt.gravity, spec.gravity)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert m.ntendon == 0 and p.anchor_site == -1  # the axis spring is not a tendon
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, p.tool_body) == spec.ee_frame
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(m.nsensor)] == [
        "phf_force",
        "phf_torque",
    ]


def test_task_coordinates_match_the_reference(arm):
    """The plant's pose chart (MuJoCo site, quaternion log) equals the reference's (Pinocchio)."""
    spec, ref = arm
    p = Plant(spec, check=False)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(spec.q_min, spec.q_max)
        p.reset(q)
        np.testing.assert_allclose(p.task_coordinates(), ref.task(q)[0], atol=1e-12)


def test_rotation_vector_near_identity_and_pi():
    for phi in (np.array([1e-9, -2e-9, 3e-9]), np.array([0.3, -0.2, 0.1]), np.array([0, 3.1, 0])):
        angle = np.linalg.norm(phi)
        axis = phi / angle
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
        np.testing.assert_allclose(rotation_vector(rot), phi, rtol=1e-9, atol=1e-15)


def test_static_equilibrium_force_is_k_stretch(arm):
    """Held at rest: f = k (z - L0) from the force sensor, no lateral force, no torque."""
    spec, ref = arm
    p = Plant(spec, force_offset=np.zeros(1), push=False)
    k, l0 = spec.environment.stiffness, spec.environment.rest_length
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = rng.uniform(spec.q_min, spec.q_max)
        p.reset(q)
        p.step(static_torque(p, ref, q), 0)
        np.testing.assert_allclose(p.data.qacc, 0.0, atol=1e-8)
        z = p.task_coordinates()[0]
        force, torque = p.wrench()
        assert p.force()[0] == pytest.approx(k * (z - l0), rel=1e-10)
        np.testing.assert_allclose(force, [0.0, 0.0, k * (z - l0)], atol=1e-9)
        np.testing.assert_allclose(torque, 0.0, atol=1e-9)
        assert p.potential_energy() == pytest.approx(0.5 * k * (z - l0) ** 2, rel=1e-12)


def test_offset_torque_is_d_times_jr(arm):
    spec, ref = arm
    d = spec.simulation.force_offset[0]
    p = Plant(spec, push=False)
    q = np.array(spec.q_seed)
    p.reset(q)
    _, J, _ = ref.task(q)
    np.testing.assert_allclose(p.offset_torque(), d * J[0], rtol=1e-10, atol=1e-12)


def test_gravity_compensated_run_loses_energy(arm):
    """Torque g(q) from Pinocchio (not MuJoCo) at every physics step: spring + kinetic energy only
    decreases (joint damping), and the tool settles where the spring is relaxed."""
    spec, ref = arm
    p = Plant(spec, force_offset=np.zeros(1), push=False)
    energy = []

    def compensate(t, q, qdot, f):
        energy.append(p.kinetic_energy() + p.potential_energy())
        return ref.gravity(q)

    q0 = np.array(spec.q_seed)
    res = simulate(p, compensate, q0, 1.0, p.dt)
    energy = np.array(energy)
    assert res.x.shape == (1000, 6) and res.f.shape == (1000, 1)
    assert np.all(np.diff(energy) <= 1e-6 * energy[0])
    assert energy[-1] < 0.8 * energy[0]


def test_push_is_added_to_the_spring_wrench():
    spec = load_spec("ur5")
    sim = dataclasses.replace(spec.simulation, push_time_s=0.002, push_duration_s=0.002)
    p = Plant(spec.with_scenario(simulation=sim), force_offset=np.zeros(1))
    p.reset(np.array(spec.q_seed))
    k, l0 = spec.environment.stiffness, spec.environment.rest_length
    seen = []
    for _ in range(6):
        z = p.task_coordinates()[0]
        applied = p.data.xfrc_applied[p.tool_body]
        push = applied[:3] - [0.0, 0.0, -k * (z - l0)]
        seen.append(bool(np.any(np.abs(push) > 1e-9)))
        if seen[-1]:
            np.testing.assert_allclose(push, sim.push_force, atol=1e-9)
        p.step(np.zeros(6), 1)
    assert seen == [False, False, True, True, False, False]


def test_plant_refuses_constrained_orientation_without_rotational_stiffness():
    spec = load_spec("ur5")
    task = dataclasses.replace(spec.task, order=(3, 0, 1, 2, 4, 5))  # r = rx
    with pytest.raises(PhforceError, match="rotational_stiffness"):
        Plant(dataclasses.replace(spec, task=task))


def test_natural_coordinates_of_every_task_type():
    from phforce.core.spec import TaskSpec
    from phforce.sim.plant import natural_task_coordinates

    pos = np.array([0.3, -0.4, 0.5])
    anchor = (0.1, 0.1, 0.1)
    sph = TaskSpec("spherical", 1, anchor, "xy", coordinates=("distance", "azimuth", "elevation"))
    d = pos - np.array(anchor)
    np.testing.assert_allclose(
        natural_task_coordinates(sph, pos, np.eye(3)),
        [np.linalg.norm(d), np.arctan2(d[1], d[0]), np.arcsin(d[2] / np.linalg.norm(d))],
        rtol=1e-14,
    )
    cart = TaskSpec("cartesian", 1, anchor, "xy", coordinates=("z", "x"))
    np.testing.assert_array_equal(natural_task_coordinates(cart, pos, np.eye(3)), [0.5, 0.3])
    pose = TaskSpec(
        "pose",
        1,
        anchor,
        "xy",
        coordinates=("x", "y", "z", "rx", "ry", "rz"),
        reference_rpy=(np.pi, 0.0, 0.0),
    )
    flip = np.diag([1.0, -1.0, -1.0])  # R = R_ref: zero rotation vector
    np.testing.assert_allclose(natural_task_coordinates(pose, pos, flip)[3:], 0.0, atol=1e-15)


def test_vendor_refuses_unknown_names(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "phforce.core.urdf_vendor", "--source", str(tmp_path), "my_arm"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "no vendored robot named my_arm" in proc.stderr and "phforce new" in proc.stderr
