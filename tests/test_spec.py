"""Spec validation: each bad spec gives one clear error naming the field, and exit code 2."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from phforce.core.errors import SpecError
from phforce.core.spec import ROBOTS_DIR, RobotSpec, ScenarioSpec, check_against_urdf, load_spec

SHIPPED = ROBOTS_DIR / "planar_elbow"


def write_variant(tmp_path: Path, edit) -> Path:
    """A copy of the shipped spec (and URDF) with ``edit`` applied to the TOML text."""
    shutil.copy(SHIPPED / "planar_elbow.urdf", tmp_path / "planar_elbow.urdf")
    text = edit((SHIPPED / "planar_elbow.toml").read_text())
    out = tmp_path / "variant.toml"
    out.write_text(text)
    return out


CASES = {
    "missing_frame": (lambda t: t.replace('ee_frame = "tool"', 'ee_frame = "flange"'), "ee_frame"),
    "m_too_large": (lambda t: t.replace("m = 1 ", "m = 3 "), "task.m"),
    "negative_gain": (lambda t: t.replace("kf = 25.0", "kf = -25.0"), "gains.kf"),
    "unknown_key": (lambda t: t.replace("[gains]", "[gains]\nkd = 3.0"), "gains.kd"),
    "unreadable_urdf": (lambda t: t.replace('"planar_elbow.urdf"', '"nope.urdf"'), "urdf"),
    "unknown_joint": (lambda t: t.replace('"joint3"]', '"joint9"]'), "joints[1]"),
    "bad_toml": (lambda t: t + "\n[[[", "<file>"),
    "wrong_length": (lambda t: t.replace("f = [10.0]", "f = [10.0, 2.0]"), "targets.f"),
    "asymmetric_B": (
        lambda t: t.replace("damping = [2.0, 2.0]", "damping = [[2, 1], [0, 2]]"),
        "dynamics.damping",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_spec_names_the_field(case, tmp_path):
    edit, field = CASES[case]
    path = write_variant(tmp_path, edit)
    with pytest.raises(SpecError) as info:
        check_against_urdf(load_spec(path))
    assert info.value.field == field


def test_garbage_urdf_is_reported_against_urdf_field(tmp_path):
    path = write_variant(tmp_path, lambda t: t)
    (tmp_path / "planar_elbow.urdf").write_text("<robot name='x'><link name=")
    with pytest.raises(SpecError) as info:
        check_against_urdf(load_spec(path))
    assert info.value.field == "urdf"


@pytest.mark.parametrize(
    "case", ["missing_frame", "negative_gain", "unknown_key", "m_too_large", "unreadable_urdf"]
)
def test_cli_bad_spec_one_line_exit_2(case, tmp_path):
    edit, field = CASES[case]
    path = write_variant(tmp_path, edit)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "phforce.apps.cli",
            "derive",
            str(path),
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert re.search(rf"spec field '{re.escape(field)}'", lines[0])


def test_shipped_spec_loads(spec):
    assert spec.n == 2 and spec.m == 1
    assert spec.params_vector()[:4] == [25.0, 500.0, 0.05, 25.0]
    assert abs(spec.s_star[0] - 1.1344640137963142) < 1e-15
    check_against_urdf(spec)


def test_unknown_robot_name():
    with pytest.raises(SpecError, match="neither a spec file nor a shipped robot"):
        load_spec("no_such_robot")


SCENARIO_EDITS = {
    "simulation": lambda t: t.replace("duration_s = 20.0", "duration_s = 15.0"),
    "workspace": lambda t: t.replace("q_seed = [0.3, 1.6]", "q_seed = [0.35, 1.6]"),
    # the monitor's stiffness is given explicitly in planar_elbow.toml: nothing else uses it
    "environment": lambda t: t.replace("stiffness = 300.0", "stiffness = 350.0"),
}


@pytest.mark.parametrize("table", sorted(SCENARIO_EDITS))
def test_scenario_edits_leave_the_stamp_alone(table, tmp_path):
    base = load_spec(write_variant(tmp_path, lambda t: t))
    edited = SCENARIO_EDITS[table]((SHIPPED / "planar_elbow.toml").read_text())
    assert edited != (SHIPPED / "planar_elbow.toml").read_text()
    (tmp_path / "edited.toml").write_text(edited)
    assert load_spec(tmp_path / "edited.toml").digest() == base.digest()


def test_controller_edits_change_the_stamp(tmp_path):
    base = load_spec(write_variant(tmp_path, lambda t: t)).digest()
    (tmp_path / "kf.toml").write_text(
        (SHIPPED / "planar_elbow.toml").read_text().replace("kf = 25.0", "kf = 20.0")
    )
    assert load_spec(tmp_path / "kf.toml").digest() != base
    # without [monitor] stiffness, its default is [environment] stiffness: it reaches the C
    text = (SHIPPED / "planar_elbow.toml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("stiffness = [300.0]")]
    (tmp_path / "k1.toml").write_text("\n".join(lines))
    (tmp_path / "k2.toml").write_text(
        "\n".join(lines).replace("stiffness = 300.0", "stiffness = 350.0")
    )
    k1, k2 = load_spec(tmp_path / "k1.toml"), load_spec(tmp_path / "k2.toml")
    assert k2.monitor.stiffness == (350.0,) and k1.digest() != k2.digest()


def test_derive_refuses_a_task_singular_everywhere(tmp_path):
    # a massless tool frame on the elbow's own axis: the distance to the anchor does not
    # depend on joint3, J is singular at every configuration
    path = write_variant(tmp_path, lambda t: t.replace('ee_frame = "tool"', 'ee_frame = "mark"'))
    urdf = tmp_path / "planar_elbow.urdf"
    urdf.write_text(
        urdf.read_text().replace(
            "</robot>",
            '<link name="mark"/><joint name="mark_joint" type="fixed"><parent link="link1"/>'
            '<child link="mark"/><origin xyz="0.29 0 0" rpy="0 0 0"/></joint></robot>',
        )
    )
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "phforce.apps.cli",
            "derive",
            str(path),
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "singular" in lines[0], proc.stderr
    assert not (tmp_path / "out").exists()


def test_ks_per_coordinate_group(tmp_path):
    ur5 = (ROBOTS_DIR / "ur5" / "ur5.toml").read_text().replace('"ur5.urdf"', '"ur5.urdf"')
    shutil.copy(ROBOTS_DIR / "ur5" / "ur5.urdf", tmp_path / "ur5.urdf")
    path = tmp_path / "ur5.toml"
    path.write_text(ur5.replace("ks = 500.0", "ks = { position = 800.0, rotation = 20.0 }"))
    spec = load_spec(path)
    assert spec.task.free == ("x", "y", "rx", "ry", "rz")
    assert spec.gains.ks_free(5) == (800.0, 800.0, 20.0, 20.0, 20.0)
    assert spec.params_vector()[-5:] == [1.0, 1.0, 0.025, 0.025, 0.025]
    for bad, field in (
        ("ks = { position = 800.0 }", "gains.ks"),
        ("ks = { position = 800.0, rotation = 20.0, twist = 1.0 }", "gains.ks.twist"),
        ("ks = { position = 800.0, rotation = -1.0 }", "gains.ks.rotation"),
        ("ks = { position = 800.0, rotation = true }", "gains.ks.rotation"),
    ):
        path.write_text(ur5.replace("ks = 500.0", bad))
        with pytest.raises(SpecError) as info:
            load_spec(path)
        assert info.value.field == field, bad


def test_ks_weights_reach_the_compiled_law(tmp_path):
    """The per-group springs in the C law equal the reference's (kernels path, ur5)."""
    import numpy as np

    from phforce.binding.controller import CController
    from phforce.codegen.build import compile_shared
    from phforce.core.paths import generated_dir
    from phforce.reference.model import Reference

    spec = load_spec("ur5")
    lib = compile_shared(generated_dir() / "ur5", tmp_path / "libur5.so")
    ctrl = CController(lib, "ur5", "robust")
    ref = Reference(spec)
    params = np.array(spec.params_vector())
    params[-3:] = 0.04  # rotations 20 N m/rad against positions 500 N/m
    ctrl.set_params(params)
    rng = np.random.default_rng(0)
    q = np.array(spec.q_seed) + 0.1 * rng.standard_normal(6)
    qdot, f, fdot, sigma = 0.1 * rng.standard_normal(6), [9.0], [0.5], [0.2]
    tau_c, _ = ctrl.law(q, qdot, f, fdot, sigma)
    tau_r, _ = ref.law_robust(q, qdot, np.array(f), np.array(fdot), np.array(sigma), params)
    tau_1, _ = ref.law_robust(
        q, qdot, np.array(f), np.array(fdot), np.array(sigma), np.array(spec.params_vector())
    )
    assert np.max(np.abs(tau_c - tau_r)) <= 1e-9 * np.max(np.abs(tau_r))
    assert np.max(np.abs(tau_r - tau_1)) > 1e-3  # the weights change the torque


def _scale_scenario_numbers(text: str, tables: tuple[str, ...]) -> str:
    """``text`` with every decimal number in the given tables' ``key = value`` lines times 1.1
    (the physics step is left alone: it must divide the servo period)."""
    out, table = [], ""
    for line in text.splitlines():
        head = re.match(r"\s*\[([A-Za-z_.]+)\]", line)
        if head:
            table = head.group(1)
        elif table in tables and "=" in line and not line.startswith("physics_dt_s"):
            key, _, rest = line.partition("=")
            value, hash_, comment = rest.partition("#")
            value = re.sub(r"-?\d+\.\d+", lambda mo: repr(round(float(mo.group()) * 1.1, 9)), value)
            line = key + "=" + value + hash_ + comment
        out.append(line)
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("robot", sorted(p.name for p in ROBOTS_DIR.iterdir() if p.is_dir()))
def test_shipped_specs_stamps_ignore_simulation_and_environment(robot, tmp_path):
    """Scaling the numbers of [simulation] and [environment] in a shipped spec moves the scenario
    but not spec.digest(), the stamp of every generated file."""
    base = load_spec(ROBOTS_DIR / robot / f"{robot}.toml")
    shutil.copytree(ROBOTS_DIR, tmp_path, dirs_exist_ok=True)  # a spec may name a sibling's URDF
    path = tmp_path / robot / f"{robot}.toml"
    path.write_text(_scale_scenario_numbers(path.read_text(), ("simulation", "environment")))
    edited = load_spec(path)
    assert edited.environment != base.environment and edited.simulation != base.simulation
    assert edited.digest() == base.digest()


def test_the_spec_has_a_controller_part_and_a_scenario_part():
    """Every field of RobotSpec but ``scenario`` is the controller's; the scenario's fields read
    through, and with_scenario replaces them without touching the controller or the stamp."""
    spec = load_spec("ur5")
    assert isinstance(spec.scenario, ScenarioSpec)
    scenario_fields = {f.name for f in dataclasses.fields(ScenarioSpec)}
    assert scenario_fields == {"environment", "simulation", "q_min", "q_max", "q_seed"}
    assert not scenario_fields & {f.name for f in dataclasses.fields(RobotSpec)}
    for name in scenario_fields:
        assert getattr(spec, name) is getattr(spec.scenario, name)
    assert spec.simulation is not None
    moved = spec.with_scenario(
        environment=None,
        simulation=dataclasses.replace(spec.simulation, duration_s=1.0),
        q_seed=tuple(0.0 for _ in spec.q_seed),
    )
    assert moved.environment is None and moved.simulation.duration_s == 1.0
    assert moved.digest() == spec.digest() and moved.gains is spec.gains
    assert spec.simulation.duration_s != 1.0  # the original is unchanged (frozen)
    with pytest.raises(TypeError):
        spec.with_scenario(gains=spec.gains)  # a controller field is not the scenario's
