"""The compliant-surface environment (ur5_surface: m = 3, r = z, rx, ry): the plant's f is dV/dr
along the constrained coordinates, the wrench it applies is the one of potential V (joint torque
-dV/dq = -J_r' f), the spec's rotational keys are validated, and the robust law regulates each
target in closed loop (C backend)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from phforce.codegen.build import compile_shared
from phforce.core.errors import PhforceError, SpecError
from phforce.core.paths import generated_dir
from phforce.core.spec import load_spec
from phforce.reference.model import Reference, target_configuration
from phforce.sim.export import plant_xml
from phforce.sim.metrics import run_metrics, simulate_law
from phforce.sim.plant import Plant, so3_left_jacobian

ROBOT = "ur5_surface"
ROBOT_DIR = Path(__file__).resolve().parents[1] / "phforce" / "robots" / ROBOT


@pytest.fixture(scope="module")
def spec():
    return load_spec(ROBOT)


@pytest.fixture(scope="module")
def plant(spec):
    return Plant(spec, push=False, force_offset=np.zeros(spec.m))


def _states(spec) -> list[np.ndarray]:
    """A few configurations near the target, tilted so that every coordinate is stretched."""
    q_star = target_configuration(spec, Reference(spec))
    rng = np.random.default_rng(3)
    return [q_star] + [q_star + rng.uniform(-0.08, 0.08, spec.n) for _ in range(3)]


def _energy(plant: Plant, q: np.ndarray) -> float:
    plant.reset(q)
    return plant.potential_energy()


def _task_jacobian(plant: Plant, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """dx/dq of the plant's task coordinates by central differences."""
    cols = []
    for k in range(len(q)):
        dq = np.zeros(len(q))
        dq[k] = h
        plant.reset(q + dq)
        xp = plant.task_coordinates()
        plant.reset(q - dq)
        xm = plant.task_coordinates()
        cols.append((xp - xm) / (2 * h))
    return np.array(cols).T


def test_left_jacobian_maps_rotation_vector_rates_to_angular_velocity():
    """w = J_l(phi) phi' for R = exp([phi]x) (finite differences), and J_l^-1 is its inverse."""
    phi, rate, h = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.4, -0.3]), 1e-6

    def rot(v):
        quat = np.zeros(4)
        mujoco.mju_axisAngle2Quat(quat, v / np.linalg.norm(v), np.linalg.norm(v))
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, quat)
        return mat.reshape(3, 3)

    dr = (rot(phi + h * rate) - rot(phi - h * rate)) / (2 * h)
    w_hat = dr @ rot(phi).T
    w = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
    jl, jl_inv = so3_left_jacobian(phi)
    np.testing.assert_allclose(jl @ rate, w, atol=1e-8)
    np.testing.assert_allclose(jl_inv @ jl, np.eye(3), atol=1e-12)


def test_force_is_the_gradient_of_the_potential_along_r(spec, plant):
    """f_i = dV/dr_i: V differentiated along dq = J^-1 e_i (only r_i moves, to first order)."""
    h = 1e-6
    for q in _states(spec):
        jac = _task_jacobian(plant, q)
        plant.reset(q)
        f = plant.true_force()
        stretch = plant.task_coordinates()[: spec.m] - np.array([0.4, 0.0, 0.0])
        assert np.all(np.abs(stretch) > 1e-3)  # every spring is loaded
        for i in range(spec.m):
            dq = np.linalg.solve(jac, np.eye(spec.n)[i])
            dv = (_energy(plant, q + h * dq) - _energy(plant, q - h * dq)) / (2 * h)
            assert f[i] == pytest.approx(dv, rel=1e-5, abs=1e-7), (i, q)


def test_applied_wrench_is_conservative_with_potential_v(spec, plant):
    """The joint torque of the environment's wrench is -dV/dq = -J_r' f."""
    h = 1e-6
    m, d = plant.model, plant.data
    for q in _states(spec):
        plant.reset(q)
        f = plant.true_force()
        qfrc = np.zeros(m.nv)
        xfrc = d.xfrc_applied[plant.tool_body]
        mujoco.mj_applyFT(m, d, xfrc[:3].copy(), xfrc[3:].copy(), d.xipos[plant.tool_body].copy(),
                          plant.tool_body, qfrc)  # fmt: skip
        grad = np.array(
            [
                (_energy(plant, q + h * e) - _energy(plant, q - h * e)) / (2 * h)
                for e in np.eye(spec.n)
            ]
        )
        np.testing.assert_allclose(qfrc, -grad, rtol=1e-5, atol=1e-7)
        jac_r = _task_jacobian(plant, q)[: spec.m]
        np.testing.assert_allclose(jac_r.T @ f, grad, rtol=1e-5, atol=1e-7)


def test_offset_torque_is_jr_transpose_d(spec, plant):
    """The calibration error d enters as J_r' d (eq 22), rotation rows included."""
    d = np.array([4.0, 0.1, -0.1])
    off = Plant(spec, push=False, force_offset=d, check=False)
    q = _states(spec)[1]
    off.reset(q)
    jac_r = _task_jacobian(plant, q)[: spec.m]
    off.reset(q)
    np.testing.assert_allclose(off.offset_torque(), jac_r.T @ d, rtol=1e-6, atol=1e-8)


def _edited(tmp_path: Path, old: str, new: str) -> Path:
    text = (ROBOT_DIR / f"{ROBOT}.toml").read_text()
    assert old in text
    urdf = ROBOT_DIR.parent / "ur5" / "ur5.urdf"
    text = text.replace(old, new).replace('"../ur5/ur5.urdf"', f'"{urdf}"')
    path = tmp_path / "surface.toml"
    path.write_text(text.replace(f'name = "{ROBOT}"', 'name = "my_surface"'))
    return path


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("rotational_stiffness = 20.0", "", "environment.rotational_stiffness"),
        ("rotational_stiffness = 20.0", "rotational_stiffness = -1.0",
         "environment.rotational_stiffness"),
        ("rotational_rest = [0.0, 0.0]", "rotational_rest = [0.0]", "environment.rotational_rest"),
        ("rotational_rest = [0.0, 0.0]", "rotational_rest = [0.0, 4.0]",
         "environment.rotational_rest"),
        ('constrained = ["z", "rx", "ry"]', 'constrained = ["z", "x", "y"]',
         "environment.rotational_stiffness"),
    ],
)  # fmt: skip
def test_rotational_environment_keys_are_validated(tmp_path, old, new, field):
    with pytest.raises(SpecError) as err:
        load_spec(_edited(tmp_path, old, new))
    assert err.value.field == field


def test_export_refuses_the_rotational_springs(spec):
    with pytest.raises(PhforceError, match="rotational"):
        plant_xml(spec)


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> Path:
    gen = generated_dir() / ROBOT
    if not gen.is_dir():
        pytest.skip(f"generated/{ROBOT} is missing: run `phforce regenerate {ROBOT}`")
    return compile_shared(gen, tmp_path_factory.mktemp(ROBOT) / f"lib{ROBOT}.so")


def test_robust_law_regulates_each_constrained_coordinate(spec, lib):
    """The C robust law with the calibration error d, no push: within 1 % of each target (N, N m)
    over the last second."""
    sim = dataclasses.replace(spec.simulation, duration_s=5.0, push_duration_s=0.0)
    short = spec.with_scenario(simulation=sim)
    run = simulate_law(short, lib, "robust", target_configuration(short, Reference(short)))
    last = run.t >= run.t[-1] - 1.0
    err = np.abs(run.f[last] - np.array(spec.f_star)).max(axis=0)
    assert np.all(err <= 0.01 * np.abs(np.array(spec.f_star))), err
    # the demo's per-coordinate figures are the means of the same errors
    per = run_metrics(short, run).force_errors_final
    want = np.abs(run.f[last] - np.array(spec.f_star)).mean(axis=0)
    np.testing.assert_allclose(per, want, rtol=1e-12)
