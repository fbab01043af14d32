"""``phforce new`` on raw URDFs from example-robot-data, then verify and a robust closed loop.

The URDFs are used as the package ships them (meshes, transmissions, gripper joints): nothing is
edited by hand. The verify runs use fewer states and a small envelope than the command's defaults,
to keep the suite short; every section runs.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from phforce.check.envelope import default_scenarios
from phforce.check.verify import VerifyOptions, run_verify
from phforce.core.errors import PhforceError
from phforce.core.spec import load_spec
from phforce.core.urdf_vendor import find_source
from phforce.sim.metrics import run_metrics
from phforce.sim.simulate import run
from phforce.toolchain.pipeline import build_robot

try:
    ERD: Path | None = find_source()
except PhforceError:
    ERD = None
pytestmark = pytest.mark.skipif(ERD is None, reason="example-robot-data (dev extra) not installed")

ROBOTS = {
    # Unitree Z1: 6 joints, a gripper joint (locked by default), <transmission> blocks, meshes
    "z1": ("z1_description/urdf/z1.urdf", ["--ee", "link06"]),
    # SO-100: 3 of its 5 arm joints, a cartesian task; wrist and gripper locked
    "so100": (
        "so_arm_description/urdf/so100.urdf",
        [
            "--ee",
            "wrist",
            "--joints",
            "shoulder_pan",
            "shoulder_lift",
            "elbow_flex",
            "--task",
            "cartesian",
        ],
    ),  # fmt: skip
    # UR10 (ROS description with <transmission> blocks): 6 joints, the flange frame tool0
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ["--ee", "tool0"]),
    # UFACTORY xArm7: a redundant arm (7 joints, <ros2_control> and <transmission> blocks); not
    # shipped: `new` completes the pose task with a self-motion coordinate
    "xarm7": ("xarm_description/urdf/xarm7.urdf", ["--ee", "link7"]),
}
LOCKED = {
    "z1": {"jointGripper"}, "so100": {"wrist_flex", "wrist_roll", "gripper"}, "ur10": set(),
    "xarm7": set(),
}  # fmt: skip
# the Z1's link06, the SO-100's wrist and the xArm's link7 carry mass: a massless tool frame
EE_FRAME = {"z1": "link06_tool", "so100": "wrist_tool", "ur10": "tool0", "xarm7": "link7_tool"}


def _new(tmp: Path, name: str) -> subprocess.CompletedProcess:
    upstream, args = ROBOTS[name]
    return subprocess.run(
        [sys.executable, "-m", "phforce.apps.cli", "new", str(ERD / upstream), "--name", name,
         "--out", str(tmp), *args],
        capture_output=True, text=True,
    )  # fmt: skip


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def made(request, tmp_path_factory):
    """(spec, library, source URDF digest before) for one robot written by ``phforce new``."""
    name = request.param
    tmp = tmp_path_factory.mktemp(name)
    source = ERD / ROBOTS[name][0]
    before = hashlib.sha256(source.read_bytes()).hexdigest()
    proc = _new(tmp, name)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "what was chosen" in proc.stdout
    spec = load_spec(tmp / f"{name}.toml")
    if spec.n > 6:  # the self-motion choice and its comparison are printed
        assert "task.self_motion" in proc.stdout and spec.task.self_motion
    lib = build_robot(spec, tmp / "build").library
    return spec, lib, source, before


def test_new_writes_a_vendored_urdf_and_a_spec(made):
    spec, _, source, before = made
    assert hashlib.sha256(source.read_bytes()).hexdigest() == before  # the raw URDF untouched
    text = spec.source_urdf.read_text()
    for gone in ("<mesh", "<transmission", "<gazebo", "<visual", "<collision"):
        assert gone not in text
    assert {j for j, _ in spec.locked} == LOCKED[spec.name]
    assert spec.ee_frame == EE_FRAME[spec.name]
    for gone in ("<ros2_control", "mu_coulomb"):
        assert gone not in spec.urdf.read_text()


def test_new_spec_passes_verify(made):
    spec, lib, _, _ = made
    opts = VerifyOptions(
        samples=500,
        lib=lib,
        out_dir=lib.parent / "verify",
        envelope_scenarios=[s for s in default_scenarios(spec) if s.noise_N == 0.0][::4],
        envelope_duration_s=4.0,
    )
    doc = run_verify(spec, opts, Console(quiet=True))
    assert doc["passed"], doc["failed"]
    for section in ("checks", "discrete", "envelope", "audit"):
        assert section in doc and doc[section], section


def test_new_spec_robust_loop_within_one_percent(made):
    spec, lib, _, _ = made
    sim = run(spec, "robust", "c", lib.parent, console=Console(quiet=True))
    met = run_metrics(spec, sim)
    assert met.force_error_final_N <= 0.01 * abs(spec.f_star[0]), met


@pytest.mark.parametrize(
    "args, field",
    [
        (["--name", "z1", "--ee", "no_such_link"], "ee_frame"),
        (["--name", "9lives", "--ee", "link06"], "name"),
        (["--name", "z1", "--ee", "link06", "--lock", "jointGripper"], None),
        (["--name", "z1", "--ee", "link06", "--task", "cartesian"], "task.type"),
        (["--name", "z1", "--ee", "link06", "--joints", "joint1", "nope"], "joints[1]"),
    ],
)
def test_new_bad_input_is_one_line_exit_2(args, field, tmp_path):
    if ERD is None:
        pytest.skip("example-robot-data not installed")
    proc = subprocess.run(
        [sys.executable, "-m", "phforce.apps.cli", "new", str(ERD / ROBOTS["z1"][0]),
         "--out", str(tmp_path / "o"), *args],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    if field:
        assert f"'{field}'" in lines[0]
    assert not (tmp_path / "o").exists()


def test_new_then_tune(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "phforce.apps.cli", "new", str(ERD / ROBOTS["so100"][0]),
         "--name", "so100", "--out", str(tmp_path), *ROBOTS["so100"][1], "--tune",
         "--tune-steps", "0"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "what was chosen" in proc.stdout and "phforce tune so100" in proc.stdout
    assert "wrote the gains and period into" in proc.stdout
    load_spec(tmp_path / "so100.toml")


def test_new_spherical_task(tmp_path):
    """A spherical task about an anchor 0.22 m from the seed: the chart, the anchor and the
    targets agree (the NumPy reference law converges in closed loop)."""
    upstream, args = ROBOTS["so100"]
    args = [a if a != "cartesian" else "spherical" for a in args]
    proc = subprocess.run(
        [sys.executable, "-m", "phforce.apps.cli", "new", str(ERD / upstream), "--name", "so100s",
         "--out", str(tmp_path), *args],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    spec = load_spec(tmp_path / "so100s.toml")
    assert spec.task.kind == "spherical" and spec.task.free == ("azimuth", "elevation")
    sim = run(spec, "robust", "numpy", tmp_path, duration_s=4.0, console=Console(quiet=True))
    assert run_metrics(spec, sim).force_error_final_N <= 0.01 * spec.f_star[0]
