"""The model URDF (phforce/core/model_urdf.py): raw ROS-style URDFs, locked joints, frames as
links."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from phforce.core import model_urdf
from phforce.core.errors import SpecError
from phforce.core.spec import ROBOTS_DIR, check_against_urdf, load_spec
from phforce.reference.model import Reference
from phforce.sim.plant import Plant

SHIPPED = ROBOTS_DIR / "planar_elbow"

# a finger on the forearm: a movable joint that the spec does not use
FINGER = """
  <joint name="finger_joint" type="revolute">
    <parent link="link2"/>
    <child link="finger"/>
    <origin xyz="0.02 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="5" velocity="1"/>
  </joint>
  <link name="finger">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>
"""
TRANSMISSION = """
  <transmission name="t2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m2"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
"""
MESH = """<visual><geometry><mesh filename="package://missing/meshes/link2.stl"/></geometry></visual>
    <collision><geometry><mesh filename="package://missing/meshes/link2.dae"/></geometry></collision>
    <inertial>"""


def variant(tmp_path: Path, urdf_edit=lambda u: u, spec_edit=lambda s: s) -> Path:
    """A copy of planar_elbow with edits to its URDF and spec text; returns the spec path."""
    (tmp_path / "planar_elbow.urdf").write_text(
        urdf_edit((SHIPPED / "planar_elbow.urdf").read_text())
    )
    path = tmp_path / "variant.toml"
    path.write_text(spec_edit((SHIPPED / "planar_elbow.toml").read_text()))
    return path


def without_tau_max(spec: str) -> str:
    return "\n".join(ln for ln in spec.splitlines() if not ln.startswith("tau_max"))


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PHFORCE_CACHE_DIR", str(tmp_path / "cache"))


def test_transmission_joints_are_not_robot_joints(tmp_path):
    # a <transmission> names joint2 without a <limit>: the effort comes from the real joint
    path = variant(
        tmp_path,
        lambda u: u.replace("</robot>", TRANSMISSION + "</robot>"),
        without_tau_max,
    )
    spec = load_spec(path)
    assert spec.safety.tau_max == (200.0, 200.0)


def test_unused_movable_joint_names_the_remedy(tmp_path):
    path = variant(tmp_path, lambda u: u.replace("</robot>", FINGER + "</robot>"))
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.field == "locked"
    assert "finger_joint" in str(info.value) and "locked = { finger_joint = 0.0 }" in str(
        info.value
    )


def test_locked_joint_works_in_every_consumer(tmp_path):
    path = variant(
        tmp_path,
        lambda u: u.replace("</robot>", FINGER + "</robot>"),
        lambda s: s.replace(
            'ee_frame = "tool"', 'ee_frame = "tool"\nlocked = { finger_joint = 0.3 }'
        ),
    )
    spec = load_spec(path)
    assert spec.locked == (("finger_joint", 0.3),)
    assert spec.urdf != spec.source_urdf and spec.urdf.is_file()
    check_against_urdf(spec)
    ref = Reference(spec)  # refused the extra joint before locking existed
    q = np.array(spec.q_seed)
    x, J, _ = ref.task(q)
    assert np.all(np.isfinite(J))
    plant = Plant(spec)  # runs the MuJoCo/Pinocchio consistency check
    plant.reset(q)
    assert plant.n == spec.n


def test_lock_folds_the_value_into_the_origin(tmp_path):
    raw = (SHIPPED / "planar_elbow.urdf").read_text().replace("</robot>", FINGER + "</robot>")
    root = model_urdf.parse(raw, "test")
    locked = pin.buildModelFromXML(model_urdf.prepare_text(root, {"finger_joint": 0.3}, "t"))
    full = pin.buildModelFromXML(raw)
    q_full = np.array([0.4, -0.7, 0.3])  # joint2, joint3, finger_joint
    data_l, data_f = locked.createData(), full.createData()
    pin.framesForwardKinematics(locked, data_l, q_full[:2])
    pin.framesForwardKinematics(full, data_f, q_full)
    a = data_l.oMf[locked.getFrameId("finger", pin.FrameType.BODY)]
    b = data_f.oMf[full.getFrameId("finger", pin.FrameType.BODY)]
    assert np.allclose(a.homogeneous, b.homogeneous, atol=1e-14)
    # and the locked body's mass moves with the distal link
    assert locked.nv == 2 and abs(sum(i.mass for i in locked.inertias) - 8.201) < 1e-12


def test_prismatic_lock_moves_along_the_axis(tmp_path):
    raw = (
        (SHIPPED / "planar_elbow.urdf")
        .read_text()
        .replace("</robot>", FINGER.replace('"revolute"', '"prismatic"') + "</robot>")
    )
    text = model_urdf.prepare_text(model_urdf.parse(raw, "t"), {"finger_joint": 0.05}, "t")
    locked, full = pin.buildModelFromXML(text), pin.buildModelFromXML(raw)
    dl, df = locked.createData(), full.createData()
    pin.framesForwardKinematics(locked, dl, np.array([0.1, 0.2]))
    pin.framesForwardKinematics(full, df, np.array([0.1, 0.2, 0.05]))
    fid = "finger"
    assert np.allclose(
        dl.oMf[locked.getFrameId(fid, pin.FrameType.BODY)].homogeneous,
        df.oMf[full.getFrameId(fid, pin.FrameType.BODY)].homogeneous,
        atol=1e-14,
    )


def test_meshes_and_continuous_joints_are_prepared_away(tmp_path):
    path = variant(
        tmp_path,
        lambda u: u.replace(
            '<link name="link2">\n    <inertial>', '<link name="link2">\n    ' + MESH, 1
        ).replace('"joint3" type="revolute"', '"joint3" type="continuous"'),
    )
    spec = load_spec(path)
    text = spec.urdf.read_text()
    assert "mesh" not in text and "continuous" not in text
    Plant(spec)  # MuJoCo failed on the missing mesh files before


def test_frame_shared_by_a_joint_and_a_link(tmp_path):
    # ROS URDFs often name a joint like a link: frames are links, no ambiguity
    path = variant(tmp_path, lambda u: u.replace('"tool_joint"', '"tool"'))
    spec = load_spec(path)
    check_against_urdf(spec)
    ref = Reference(spec)  # "Several frames match the filter" before
    ref.task(np.array(spec.q_seed))


def test_frame_that_is_only_a_joint(tmp_path):
    path = variant(
        tmp_path, spec_edit=lambda s: s.replace('ee_frame = "tool"', 'ee_frame = "joint3"')
    )
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.field == "ee_frame" and "names a joint, not a link" in str(info.value)


def test_tool_frame_with_mass_is_refused(tmp_path):
    path = variant(tmp_path, lambda u: u.replace('<mass value="0.001"/>', '<mass value="0.5"/>'))
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.field == "ee_frame" and "massless tool frame" in str(info.value)


def test_bad_locks(tmp_path):
    finger = lambda u: u.replace("</robot>", FINGER + "</robot>")  # noqa: E731
    cases = {
        "locked.nope": "locked = { finger_joint = 0.0, nope = 1.0 }",
        "locked.joint2": "locked = { finger_joint = 0.0, joint2 = 1.0 }",
        "locked.tool_joint": "locked = { finger_joint = 0.0, tool_joint = 1.0 }",
        "locked.finger_joint": 'locked = { finger_joint = "x" }',
    }
    for field, line in cases.items():
        path = variant(
            tmp_path,
            finger,
            lambda s, line=line: s.replace('ee_frame = "tool"', f'ee_frame = "tool"\n{line}'),
        )
        with pytest.raises(SpecError) as info:
            load_spec(path)
        assert info.value.field == field, (field, str(info.value))


def test_cli_simulate_accepts_a_locked_gripper(tmp_path):
    path = variant(
        tmp_path,
        lambda u: u.replace("</robot>", FINGER + "</robot>"),
        lambda s: s.replace(
            'ee_frame = "tool"', 'ee_frame = "tool"\nlocked = { finger_joint = 0.0 }'
        ),
    )
    proc = subprocess.run(
        [sys.executable, "-m", "phforce.apps.cli", "simulate", str(path), "--backend", "numpy",
         "--duration", "0.05"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr


def test_shipped_urdfs_are_used_as_they_are():
    for name in ("planar_elbow", "ur5", "jaco2"):
        spec = load_spec(name)
        assert spec.urdf == spec.source_urdf


def test_bom_is_accepted(tmp_path):
    path = variant(tmp_path)
    urdf = tmp_path / "planar_elbow.urdf"
    urdf.write_bytes(b"\xef\xbb\xbf" + urdf.read_bytes())
    shutil.copy(path, tmp_path / "again.toml")
    load_spec(tmp_path / "again.toml")
