"""The wrist force/torque sensor path: phf_wrench_force and phf_step_wrench (runtime/src/wrench.c)
against the NumPy + Pinocchio reference (Reference.wrench_force), and against the MuJoCo plant's
own force f (phforce/sim/plant.py: the same sign, f = dV/dr at rest)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import run_runtime_c_test

from phforce.binding.controller import CController
from phforce.core.errors import PhforceError
from phforce.core.paths import generated_dir
from phforce.core.spec import load_spec
from phforce.reference.model import Reference
from phforce.sim.plant import Plant
from phforce.toolchain.pipeline import cached_compile

ROBOTS = ("planar_elbow", "ur5", "jaco2")


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix (from a unit quaternion)."""
    w, x, y, z = rng.normal(size=4) / 1.0
    s = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / s, x / s, y / s, z / s
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.fixture(scope="module")
def libs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("wrench")
    return {r: cached_compile(generated_dir() / r, out / f"lib{r}.so") for r in ROBOTS}


def test_wrench_unit_tests_in_c(tmp_path):
    """runtime/tests/test_wrench.c (a fake 4-joint model: row exchanges, a mount, a payload at
    rest, a singular J, faults) under ASan/UBSan, strict warnings."""
    run_runtime_c_test("test_wrench", tmp_path)


@pytest.mark.parametrize("robot", ROBOTS)
def test_c_matches_the_numpy_reference(robot, libs):
    """Random q, wrench, mount, payload and bias: f and w from C within 1e-12 (relative) of the
    reference's, which uses Pinocchio's frame Jacobian and its own task Jacobian."""
    spec = load_spec(robot)
    ref = Reference(spec)
    ctrl = CController(libs[robot], robot)
    rng = np.random.default_rng(11)
    for _ in range(12):
        q = rng.uniform(spec.q_min, spec.q_max)
        force, torque = rng.normal(size=3) * 20.0, rng.normal(size=3) * 2.0
        pos, rot = rng.normal(size=3) * 0.05, random_rotation(rng)
        mass, com = float(rng.uniform(0.1, 3.0)), rng.normal(size=3) * 0.05
        bias_f, bias_t = rng.normal(size=3), rng.normal(size=3) * 0.1
        ctrl.set_sensor_mount(pos, rot)
        ctrl.set_payload(mass, com, bias_f, bias_t)
        f_c, w_c = ctrl.wrench_force(q, force, torque)
        f_r, w_r = ref.wrench_force(q, force, torque, pos, rot, mass, com, bias_f, bias_t)
        assert np.abs(w_c - w_r).max() <= 1e-12 * np.abs(w_r).max()
        assert np.abs(f_c - f_r).max() <= 1e-12 * max(np.abs(f_r).max(), 1e-300)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_payload_at_rest_reads_zero(robot, libs):
    """A raw reading that is exactly the bias plus the payload's weight (F = -m g_s, com x F)
    compensates to w = 0, so f = 0; the uncompensated force is the weight's along r."""
    spec = load_spec(robot)
    ref = Reference(spec)
    ctrl = CController(libs[robot], robot)
    rng = np.random.default_rng(3)
    pos, rot = np.array([0.01, -0.02, 0.03]), random_rotation(rng)
    mass, com = 1.5, np.array([0.02, 0.0, 0.06])
    bias_f, bias_t = np.array([0.5, -0.3, 1.2]), np.array([0.02, 0.01, -0.03])
    ctrl.set_sensor_mount(pos, rot)
    for _ in range(4):
        q = rng.uniform(spec.q_min, spec.q_max)
        g_s = ref.sensor_gravity(q, rot)
        f_p = -mass * g_s
        force, torque = bias_f + f_p, bias_t + np.cross(com, f_p)
        ctrl.set_payload(mass, com, bias_f, bias_t)
        f, w = ctrl.wrench_force(q, force, torque)
        assert np.abs(w).max() <= 1e-13 * mass * 9.81
        assert np.abs(f).max() <= 1e-12 * mass * 9.81
        ctrl.set_payload(0.0, np.zeros(3), bias_f, bias_t)
        f_raw, _ = ctrl.wrench_force(q, force, torque)
        f_ref, _ = ref.wrench_force(q, force, torque, pos, rot, 0.0, None, bias_f, bias_t)
        np.testing.assert_allclose(f_raw, f_ref, rtol=1e-12, atol=1e-12)
        if spec.name == "ur5":  # r = z: the weight reads as +m |g| along r
            assert f_raw[0] == pytest.approx(mass * 9.81, rel=1e-12)


def test_step_wrench_is_step_with_the_mapped_force(libs):
    """Two controllers in lockstep: phf_step_wrench(q, qdot, wrench) writes the torque and
    sigma that phf_step(q, qdot, f) writes for f = phf_wrench_force(q, wrench), bit for bit."""
    spec = load_spec("ur5")
    a, b = CController(libs["ur5"], "ur5"), CController(libs["ur5"], "ur5")
    for c in (a, b):
        c.set_sensor_mount([0.0, 0.0, 0.02], np.eye(3))
        c.set_payload(1.0, [0.0, 0.0, 0.05], [0.1, 0.2, 0.3], [0.0, 0.01, 0.0])
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(spec.q_min, spec.q_max)
        qdot = rng.normal(size=6) * 0.1
        force = np.array([0.0, 0.0, 10.0]) + rng.normal(size=3)
        torque = rng.normal(size=3) * 0.1
        st_a, tau_a, f_a = a.step_wrench_status(q, qdot, force, torque, spec.period_s)
        f_b, _ = b.wrench_force(q, force, torque)
        st_b, tau_b = b.step_status(q, qdot, f_b, spec.period_s)
        assert st_a == st_b and st_a >= 0
        assert np.array_equal(f_a, f_b) and np.array_equal(tau_a, tau_b)
        assert np.array_equal(a.sigma, b.sigma)


def test_step_wrench_faults_to_the_safe_torque(libs):
    """A non-finite wrench is phf_step's PHF_ERR_NONFINITE fault: tau = -D qdot, sigma kept."""
    spec = load_spec("ur5")
    c = CController(libs["ur5"], "ur5")
    q, qdot = np.array(spec.q_seed), np.full(6, 0.1)
    st, _, _ = c.step_wrench_status(q, qdot, [0.0, 0.0, 10.0], np.zeros(3), spec.period_s)
    assert st >= 0
    sigma = c.sigma
    st, tau, _ = c.step_wrench_status(q, qdot, [0.0, np.nan, 10.0], np.zeros(3), spec.period_s)
    assert st == -3  # PHF_ERR_NONFINITE
    np.testing.assert_allclose(tau, -np.array(c.limits.damping[:6]) * qdot, rtol=0, atol=0)
    assert np.array_equal(c.sigma, sigma)


def test_mount_and_payload_are_validated(libs):
    c = CController(libs["planar_elbow"], "planar_elbow")
    pos, rot = c.sensor_mount
    assert np.array_equal(rot, np.eye(3)) and np.array_equal(pos, np.zeros(3))
    assert c.payload["mass"] == 0.0
    with pytest.raises(PhforceError, match="PHF_ERR_ARG"):
        c.set_sensor_mount(np.zeros(3), np.diag([1.0, 1.0, -1.0]))  # a reflection
    with pytest.raises(PhforceError, match="PHF_ERR_ARG"):
        c.set_sensor_mount(np.zeros(3), 1.001 * np.eye(3))
    with pytest.raises(PhforceError, match="PHF_ERR_ARG"):
        c.set_payload(-1.0, np.zeros(3))
    with pytest.raises(PhforceError, match="PHF_ERR_ARG"):
        c.set_payload(1.0, [0.0, np.inf, 0.0])
    assert c.payload["mass"] == 0.0
    c.set_payload(2.0, [0.0, 0.0, 0.1], [1.0, 2.0, 3.0])
    assert c.payload["mass"] == 2.0
    np.testing.assert_array_equal(c.payload["bias_force"], [1.0, 2.0, 3.0])


@pytest.mark.parametrize("robot", ("planar_elbow", "ur5"))
def test_same_sign_as_the_plant(robot, libs):
    """The MuJoCo plant's raw sensor wrench (site phf_tool at the end-effector origin, no
    payload) maps to the plant's own f (eqs 12-13) along a closed-loop run: its force part to
    round-off; the whole wrench also within 1e-5 relative (the plant's f leaves out the torque,
    which on planar_elbow's polar task enters f through J^-T Jg': the tool link's inertia, 1 g;
    on ur5's pose task a torque does not enter the force components)."""
    spec = load_spec(robot)
    plant = Plant(spec, push=False)
    ctrl = CController(libs[robot], robot)
    ref = CController(libs[robot], robot)
    q0 = np.array(spec.q_seed)
    plant.reset(q0)
    for _ in range(200):
        q, qdot, _ = plant.sensors()
        force, torque = plant.raw_wrench()
        f_plant = plant.true_force()
        scale = max(1.0, np.abs(f_plant).max())
        f_c, _ = ref.wrench_force(q, force, np.zeros(3))
        assert np.abs(f_c - f_plant).max() <= 1e-9 * scale
        f_c, _ = ref.wrench_force(q, force, torque)
        assert np.abs(f_c - f_plant).max() <= (1e-9 if robot == "ur5" else 1e-5) * scale
        plant.step(ctrl.step(q, qdot, f_plant, spec.period_s), round(spec.period_s / plant.dt))


#: The tool of the closed-loop test: 1 kg, its centre of mass 5 cm out along the flange's z.
TOOL_MASS, TOOL_COM = 1.0, (0.0, 0.0, 0.05)


def run_with_tool(lib: Path, compensate: bool, duration_s: float = 4.0) -> np.ndarray:
    """ur5 (shipped spec, its calibration offset, no push) in MuJoCo with a 1 kg tool beyond the
    wrist sensor, the robust law on phf_step_wrench's force; returns the environment's force
    k (z - L0) at every servo sample.

    Gains: the tool's inertial force m a enters the measured f, so the law's direct force gain
    kf and the secant's differentiation of f close a loop through the tool's acceleration
    (with the shipped kf = 25 and the 80 Hz secant even 10 g diverges into the torque bound):
    kf = 0, ksigma = 100 and fdot = k rdot (Broyden with S fixed at the spring's k, gamma
    1e-6), measured to converge within 1 % in under 3 s."""
    from phforce.reference.estimators import EstimatorConfig
    from phforce.reference.model import target_configuration
    from phforce.sim.plant import simulate

    spec = load_spec("ur5")
    env = spec.environment
    plant = Plant(spec, push=False, tool_payload=(TOOL_MASS, TOOL_COM))
    ctrl = CController(lib, "ur5")
    params = ctrl.default_params.copy()
    params[0], params[3] = 0.0, 100.0  # kf, ksigma
    ctrl.set_params(params)
    ctrl.set_estimator(
        EstimatorConfig(kind="broyden", m=1, gamma=1e-6, dr_reg=1e-3, stiffness0=(env.stiffness,))
    )
    if compensate:
        ctrl.set_payload(TOOL_MASS, TOOL_COM)
    true_force: list[float] = []

    def law(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        force, torque = plant.raw_wrench()
        status, tau, _ = ctrl.step_wrench_status(q, qdot, force, torque, spec.period_s)
        assert status >= 0, (t, status)
        true_force.append(env.stiffness * (plant.task_coordinates()[0] - env.rest_length))
        return tau

    q0 = target_configuration(spec, Reference(spec))
    simulate(plant, law, q0, duration_s, spec.period_s)
    return np.array(true_force)


def test_closed_loop_with_a_compensated_tool(libs):
    """With the payload compensated the environment's force is within 1 % of f* over the last
    second; uncompensated the loop regulates f + m |g| instead, 9.8 N off (98 %)."""
    f_star = load_spec("ur5").f_star[0]
    period = load_spec("ur5").period_s
    last = round(1.0 / period)
    ok = run_with_tool(libs["ur5"], compensate=True)
    assert np.abs(ok[-last:] - f_star).max() <= 0.01 * f_star
    off = run_with_tool(libs["ur5"], compensate=False)
    err = np.abs(off[-last:] - f_star)
    assert err.min() >= 0.5 * TOOL_MASS * 9.81
