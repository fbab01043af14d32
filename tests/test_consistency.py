"""MuJoCo vs Pinocchio model consistency (phforce.sim.plant.check_model_consistency) on every
shipped robot, and its failure on perturbed models: the message names the quantity, the entry, the
size of the error, q and the likely cause."""

from __future__ import annotations

import dataclasses
import re

import mujoco
import numpy as np
import pytest

from phforce.core.errors import ModelMismatchError, PhforceError
from phforce.core.spec import load_spec, shipped_robots
from phforce.sim.plant import CONSISTENCY_QUANTITIES, Plant, check_model_consistency


@pytest.fixture(scope="module")
def ur5():
    return load_spec("ur5")


@pytest.mark.parametrize("robot", shipped_robots())
def test_shipped_robots_are_consistent(robot):
    spec = load_spec(robot)
    errors = check_model_consistency(spec, Plant(spec, check=False), samples=20)
    assert set(errors) == set(CONSISTENCY_QUANTITIES)
    assert max(errors.values()) < 1e-12, errors


def _fails(spec, plant, pattern: str) -> str:
    with pytest.raises(ModelMismatchError) as info:
        check_model_consistency(spec, plant, samples=4)
    msg = str(info.value)
    assert re.search(pattern, msg), msg
    assert "at q = [" in msg and "relative error" in msg and "Likely causes" in msg
    return msg


def test_armature_is_named(ur5):
    p = Plant(ur5)
    p.model.dof_armature[4] = 0.01
    msg = _fails(ur5, p, r"mass matrix M\(q\) \(6 x 6\).*entry \[4, 4\]")
    assert "MuJoCo has joint armature [0, 0, 0, 0, 0.01, 0]" in msg


def test_moved_inertia_fails_on_the_mass_matrix(ur5):
    p = Plant(ur5)
    b = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_BODY, "forearm_link")
    p.model.body_ipos[b, 2] += 0.01
    _fails(ur5, p, r"^MuJoCo and Pinocchio disagree on the joint-space mass matrix")


def test_changed_mass_is_reported_with_the_totals(ur5):
    p = Plant(ur5)
    b = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_BODY, "wrist_2_link")
    p.model.body_mass[b] *= 1.1
    _fails(ur5, p, r"total mass MuJoCo .* kg vs Pinocchio .* kg")


def test_moved_joint_fails_on_the_tool_position_first(ur5):
    p = Plant(ur5)
    b = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_BODY, "forearm_link")
    p.model.body_pos[b, 2] += 0.005
    _fails(ur5, p, r"disagree on the tool position \(3\).*fusestatic")


def test_rotated_tool_site_fails_on_the_orientation(ur5):
    p = Plant(ur5)
    p.model.site_quat[p.tool_site] = [np.cos(0.01), np.sin(0.01), 0.0, 0.0]
    p.model.site_sameframe[p.tool_site] = 0  # the compiled model skips site_quat otherwise
    _fails(ur5, p, r"disagree on the tool orientation \(3 x 3\)")


def test_wrong_gravity_fails_on_the_gravity_torque(ur5):
    p = Plant(ur5)
    p.model.opt.gravity[:] = [0.0, 0.0, -9.7]
    _fails(ur5, p, r"gravity torque g\(q\) \(6\).*MuJoCo gravity \[")


def test_plant_checks_itself_at_construction(ur5, monkeypatch):
    """Plant(spec) runs the check before it can be simulated (here: MuJoCo's armature is on)."""
    original = mujoco.MjSpec.compile

    def with_armature(self):
        model = original(self)
        model.dof_armature[:] = 0.05
        return model

    monkeypatch.setattr(mujoco.MjSpec, "compile", with_armature)
    with pytest.raises(ModelMismatchError, match="armature"):
        Plant(ur5)


def test_fused_static_links_are_caught(ur5, tmp_path):
    """Without the <mujoco> compiler block MuJoCo fuses the fixed links (base_link into the world,
    tool0 into wrist_3_link)."""
    text = ur5.urdf.read_text()
    urdf = tmp_path / "ur5_fused.urdf"
    urdf.write_text(re.sub(r"<mujoco>.*?</mujoco>", "", text, flags=re.S))
    with pytest.raises(PhforceError, match='base_link.*not a body.*fusestatic="false"'):
        Plant(dataclasses.replace(ur5, urdf=urdf))
