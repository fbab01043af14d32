"""Task coordinates for any n: the spec keys, the CasADi kernels against the NumPy reference, the
reference against finite differences, the rotation-vector chart's series branches, gravity."""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_task_derivatives_match_finite_differences

from phforce.core.errors import SpecError
from phforce.core.spec import ROBOTS_DIR, check_against_urdf, load_spec
from phforce.derive.general import derive_kernels
from phforce.derive.model import build_rigid_body_model
from phforce.derive.task import (
    KAPPA_SERIES_TH2,
    SERIES_S2,
    rotation_vector,
    so3_left_jacobian_inverse,
)
from phforce.reference.model import SERIES_ANGLE, Reference, so3_jl_inv, so3_log

HERE = Path(__file__).resolve().parent
UR5_SPEC = HERE / "specs" / "ur5_pose.toml"
UR5_URDF = ROBOTS_DIR / "ur5" / "ur5.urdf"
ARM3_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")


def ur5_text(**edits: str) -> str:
    """The UR5 test spec's TOML, whole lines replaced (key -> new line), the URDF path absolute."""
    lines = []
    for line in UR5_SPEC.read_text().splitlines():
        key = line.split("=")[0].strip()
        lines.append(edits.pop(key) if key in edits else line)
    assert not edits, f"keys not in the spec: {list(edits)}"
    text = "\n".join(lines) + "\n"
    return text.replace('"../../phforce/robots/ur5/ur5.urdf"', json.dumps(str(UR5_URDF)))


def arm3_urdf(tmp: Path) -> Path:
    """UR5 with its wrist joints fixed: a 3-DOF arm (square J for 3-D positional tasks)."""
    text = UR5_URDF.read_text()
    for j in ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint"):
        text = text.replace(
            f'<joint name="{j}" type="revolute">', f'<joint name="{j}" type="fixed">'
        )
    out = tmp / "arm3.urdf"
    out.write_text(text)
    return out


def arm3_spec_text(urdf: Path, task: str, targets: str) -> str:
    return f"""
name = "arm3"
urdf = {json.dumps(str(urdf))}
joints = {json.dumps(list(ARM3_JOINTS))}
base_frame = "base_link"
ee_frame = "tool0"
{task}
[dynamics]
damping = [2.0, 2.0, 1.0]
[gains]
kf = 25.0
ks = 500.0
kpi = 0.05
ksigma = 25.0
[targets]
{targets}
[servo]
period_s = 0.002
[workspace]
q_min = [-0.5, -1.9, 1.1]
q_max = [0.5, -1.2, 2.0]
"""


def write(tmp: Path, text: str, name: str = "variant.toml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------------------------ spec keys
def test_pose_task_layout_puts_r_first():
    spec = load_spec(UR5_SPEC)
    t = spec.task
    assert (t.kind, spec.n, spec.m) == ("pose", 6, 1)
    assert t.coordinates == ("x", "y", "z", "rx", "ry", "rz")
    assert t.names == ("z", "x", "y", "rx", "ry", "rz") and t.order == (2, 0, 1, 3, 4, 5)
    assert t.constrained == ("z",) and t.free == ("x", "y", "rx", "ry", "rz")
    assert spec.law == "kernels" and spec.gravity_compensation and spec.gravity == (0, 0, -9.81)
    assert np.allclose(t.reference_rpy, np.radians([180.0, 0.0, -90.0]))


def test_three_dof_task_types(tmp_path):
    urdf = arm3_urdf(tmp_path)
    sph = load_spec(
        write(
            tmp_path,
            arm3_spec_text(
                urdf,
                '[task]\ntype = "spherical"\nanchor = [0.3, 0.1, 0.0]\nconstrained = ["distance"]',
                "f = [5.0]\ns_deg = [20.0, 30.0]",
            ),
        )
    )
    assert sph.task.names == ("distance", "azimuth", "elevation") and sph.m == 1
    assert sph.s_star == pytest.approx((math.radians(20.0), math.radians(30.0)))
    cart = load_spec(
        write(
            tmp_path,
            arm3_spec_text(
                urdf,
                '[task]\ntype = "cartesian"\naxes = ["x", "y", "z"]\nconstrained = ["y", "z"]',
                "f = [5.0, 1.0]\ns = [0.4]",
            ),
        )
    )
    assert cart.task.names == ("y", "z", "x") and cart.m == 2 and cart.task.order == (1, 2, 0)
    check_against_urdf(cart)
    # the legacy key m: the first m natural coordinates are constrained
    legacy = load_spec("planar_elbow")
    assert legacy.task.names == ("distance", "angle") and legacy.law == "closed_form"


BAD = {
    "unknown_type": ({"type": 'type = "helix"'}, "task.type"),
    "unknown_coordinate": ({"constrained": 'constrained = ["w"]'}, "task.constrained"),
    "twice": ({"constrained": 'constrained = ["z", "z"]'}, "task.constrained"),
    "m_disagrees": ({"constrained": 'constrained = ["z"]\nm = 2'}, "task.m"),
    "anchor_on_pose": ({"constrained": 'constrained = ["z"]\nanchor = [0, 0, 0]'}, "task.anchor"),
    "s_deg_with_lengths": ({"s": "s_deg = [1.0, 2.0, 0.0, 0.0, 0.0]"}, "targets.s_deg"),
    "closed_form_n6": (
        {"gravity_compensation": 'gravity_compensation = true\n[derive]\nlaw = "closed_form"'},
        "derive.law",
    ),
    "sweeps_zero": (
        {"gravity_compensation": "gravity_compensation = true\n[derive]\njacobi_sweeps = 0"},
        "derive.jacobi_sweeps",
    ),
    "gravity_not_bool": (
        {"gravity_compensation": "gravity_compensation = 1"},
        "dynamics.gravity_compensation",
    ),
    "gravity_length": ({"gravity": "gravity = [0.0, -9.81]"}, "dynamics.gravity"),
    "redundant": (
        {"type": 'type = "cartesian"', "reference_rpy_deg": "", "s": "s = [0.5, 0.1]"},
        "joints",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_general_specs_name_the_field(case, tmp_path):
    edits, field = BAD[case]
    with pytest.raises(SpecError) as info:
        load_spec(write(tmp_path, ur5_text(**edits)))
    assert info.value.field == field
    if case == "redundant":
        assert "redundant arm" in str(info.value)
        assert "self_motion" in str(info.value)  # the remedy


@pytest.mark.parametrize(
    ("frame", "field"), [("no_such_link", "task.frame"), ("wrist_1_link", "task.frame")]
)
def test_task_frame_must_exist_and_be_fixed(frame, field, tmp_path):
    text = ur5_text(constrained=f'constrained = ["z"]\nframe = "{frame}"')
    with pytest.raises(SpecError) as info:
        check_against_urdf(load_spec(write(tmp_path, text)))
    assert info.value.field == field


# --------------------------------------------------------------- CasADi kernels vs the reference
def _cases(tmp: Path) -> dict[str, Path | str]:
    urdf = arm3_urdf(tmp)
    return {
        "polar": "planar_elbow",
        "pose": UR5_SPEC,
        # the pose task in the URDF's `base` frame (base_link turned by pi about z; R_ref's yaw
        # turns with it, so the chart stays away from its singularity at pi), r = (rz, x)
        "pose_in_frame": write(
            tmp,
            ur5_text(
                constrained='constrained = ["rz", "x"]\nframe = "base"',
                reference_rpy_deg="reference_rpy_deg = [180.0, 0.0, 90.0]",
                s="s = [0.1, 0.0, 0.0, 0.0]",
            )
            .replace("f = [10.0]", "f = [1.0, 2.0]")
            # a constrained orientation needs the plant's rotational spring
            .replace("[environment]", "[environment]\nrotational_stiffness = 20.0", 1),
            "pose_frame.toml",
        ),
        "spherical": write(
            tmp,
            arm3_spec_text(
                urdf,
                '[task]\ntype = "spherical"\nanchor = [0.3, 0.1, -0.2]\n'
                'constrained = ["elevation"]',
                "f = [5.0]\ns = [0.3, 0.5]",
            ),
            "sph.toml",
        ),
        "cartesian": write(
            tmp,
            arm3_spec_text(
                urdf,
                '[task]\ntype = "cartesian"\nconstrained = ["z"]',
                "f = [5.0]\ns = [0.4, 0.1]",
            ),
            "cart.toml",
        ),
    }


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    return _cases(tmp_path_factory.mktemp("tasks"))


KINDS = ["polar", "pose", "pose_in_frame", "spherical", "cartesian"]


@pytest.mark.parametrize("kind", KINDS)
def test_kernels_match_the_reference(kind, cases):
    """k0 (x, J, M, g) and kda (dJ[u], dM[u], the reverse-mode gradient) against NumPy/Pinocchio."""
    spec = load_spec(cases[kind])
    check_against_urdf(spec)
    ref = Reference(spec)
    f = derive_kernels(spec).functions()
    rng = np.random.default_rng(11)
    n = spec.n
    for _ in range(15):
        q = rng.uniform(spec.q_min, spec.q_max)
        x, J, M, g = (np.array(v) for v in _k0(f, q))
        xr, Jr, dJr = ref.task(q)
        Mr, dMr = ref.mass(q)
        np.testing.assert_allclose(x.ravel(), xr, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, Jr, rtol=0, atol=1e-12)
        np.testing.assert_allclose(M, Mr, rtol=0, atol=1e-12 * np.abs(Mr).max())
        np.testing.assert_allclose(g.ravel(), ref.gravity(q), rtol=0, atol=1e-11)
        u = rng.normal(size=n)
        gj, gm = rng.normal(size=(n, n)), rng.normal(size=(n, n))
        dju, dmu, grad = (np.array(v) for v in _kda(f, q, u, gj, gm))
        np.testing.assert_allclose(dju, np.einsum("abj,j->ab", dJr, u), rtol=0, atol=1e-11)
        np.testing.assert_allclose(dmu, np.einsum("abj,j->ab", dMr, u), rtol=0, atol=1e-11)
        grad_ref = np.einsum("ab,abj->j", gj, dJr) + np.einsum("ab,abj->j", gm, dMr)
        np.testing.assert_allclose(grad.ravel(), grad_ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize("kind", ["pose", "pose_in_frame", "spherical", "cartesian"])
def test_reference_task_derivatives_match_finite_differences(kind, cases):
    spec = load_spec(cases[kind])
    ref = Reference(spec)
    assert_task_derivatives_match_finite_differences(spec, ref)


def test_reference_mass_and_gravity_derivatives_for_six_joints():
    spec = load_spec(UR5_SPEC)
    ref = Reference(spec)
    q = np.array(spec.q_seed) + 0.1
    M, dM = ref.mass(q)
    h = 1e-6
    for j in range(6):
        e = np.eye(6)[j] * h
        np.testing.assert_allclose(
            dM[:, :, j], (ref.mass(q + e)[0] - ref.mass(q - e)[0]) / (2 * h), atol=1e-8
        )
    # g(q) is Pinocchio's with the spec's gravity: the torque that holds the arm at rest
    model = pin.buildModelFromUrdf(str(spec.urdf))
    model.gravity.linear[:] = [0.0, 0.0, -9.81]
    data = model.createData()
    np.testing.assert_allclose(
        ref.gravity(q), pin.rnea(model, data, q, np.zeros(6), np.zeros(6)), atol=1e-12
    )


# ---------------------------------------------------------------------- the orientation chart
def test_rotation_vector_is_smooth_at_the_reference_orientation(tmp_path):
    """Reference orientation = the tool's orientation at q0: x's rotation part is exactly 0 there,
    and J, dJ (CasADi's series branch) agree with the reference (its own series branch)."""
    base = load_spec(UR5_SPEC)
    q0 = np.array(base.q_seed)
    ref0 = Reference(base)
    rpy = pin.rpy.matrixToRpy(ref0.kinematics(q0)["R"])
    text = ur5_text(reference_rpy_deg=f"reference_rpy = {json.dumps([float(v) for v in rpy])}")
    spec = load_spec(write(tmp_path, text))
    ref = Reference(spec)
    f = derive_kernels(spec).functions()
    # across all branches' thresholds: the asin series (|v|^2 < SERIES_S2), the reference's theta
    # series, and the left Jacobian's kappa series (theta^2 < KAPPA_SERIES_TH2)
    angles = []
    for dq in (0.0, 1e-9, 1e-4, 0.02, 0.04, 0.06, 0.2, 0.3, 0.5, 0.6, 0.65, 0.8):
        q = q0 + dq * np.array([1.0, -0.5, 0.3, 0.7, -0.2, 0.9])
        x, J, _, _ = (np.array(v) for v in _k0(f, q))
        xr, Jr, dJr = ref.task(q)
        assert np.all(np.isfinite(J))
        np.testing.assert_allclose(x.ravel(), xr, atol=1e-13)
        np.testing.assert_allclose(J, Jr, atol=1e-12)
        u = np.linspace(-1, 1, 6)
        dju = np.array(_kda(f, q, u, np.zeros((6, 6)), np.zeros((6, 6)))[0])
        np.testing.assert_allclose(dju, np.einsum("abj,j->ab", dJr, u), atol=1e-11)
        angles.append(float(np.linalg.norm(x.ravel()[3:])))
    x0 = np.array(_k0(f, q0)[0]).ravel()
    assert np.abs(x0[3:]).max() < 1e-12
    th2 = np.square(angles)
    assert th2.min() < KAPPA_SERIES_TH2 < th2.max()  # both sides of the kappa switch were seen


def test_left_jacobian_inverse_matches_the_reference_on_both_sides_of_its_series():
    """derive/task.py's Jl(phi)^-1 (kappa series below KAPPA_SERIES_TH2) against the reference's
    so3_jl_inv (its own series below SERIES_ANGLE), across both switches and up to 2.5 rad."""
    phi = cs.SX.sym("phi", 3)
    f = cs.Function("jl_inv", [phi], [so3_left_jacobian_inverse(phi)])
    axis = np.array([0.3, -0.8, 0.5]) / np.linalg.norm([0.3, -0.8, 0.5])
    switch = math.sqrt(KAPPA_SERIES_TH2)
    for theta in (0.0, 1e-8, 1e-3, SERIES_ANGLE, 0.2, switch * (1 - 1e-9), switch,
                  switch * (1 + 1e-9), 0.5, 1.0, 2.5):  # fmt: skip
        np.testing.assert_allclose(
            np.array(f(theta * axis)), so3_jl_inv(theta * axis)[0], rtol=0, atol=1e-14
        )


def _k0(f, q):
    """The k0 kernel at q (it takes cos q and sin q as inputs too)."""
    return f["k0"](q, np.cos(q), np.sin(q))


def _kda(f, q, u, gj, gm):
    """The kda kernel at q along u with reverse seeds gj, gm."""
    return f["kda"](q, np.cos(q), np.sin(q), u, gj, gm)


def test_chart_branches_are_continuous():
    """CasADi's asin series (|v|^2 < SERIES_S2) and NumPy's theta series (< SERIES_ANGLE) each
    agree with their exact branch on both sides of the switch, to round-off."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    r = cs.SX.sym("R", 3, 3)
    phi_fn = cs.Function("phi", [r], [rotation_vector(r)])
    jac_fn = cs.Function("dphi", [r], [cs.jacobian(rotation_vector(r), r)])
    s_switch = math.asin(math.sqrt(SERIES_S2))
    for theta in (
        s_switch * (1 - 1e-6),
        s_switch * (1 + 1e-6),
        SERIES_ANGLE * 0.999999,
        SERIES_ANGLE * 1.000001,
        1e-7,
        0.0,
    ):
        R = pin.exp3(theta * axis)
        np.testing.assert_allclose(np.array(phi_fn(R)).ravel(), theta * axis, atol=1e-15)
        np.testing.assert_allclose(so3_log(R), theta * axis, atol=1e-15)
        assert np.all(np.isfinite(np.array(jac_fn(R))))
    # Jl^-1 (and its coefficient's derivative) on both sides of the NumPy switch
    for side in (1 - 1e-7, 1 + 1e-7):
        phi = SERIES_ANGLE * side * axis
        jinv, beta, dbeta = so3_jl_inv(phi)
        np.testing.assert_allclose(jinv, np.linalg.inv(pin.Jexp3(phi)).T, atol=1e-14)
    lo, hi = (
        so3_jl_inv(SERIES_ANGLE * (1 - 1e-9) * axis),
        so3_jl_inv(SERIES_ANGLE * (1 + 1e-9) * axis),
    )
    assert abs(lo[1] - hi[1]) < 1e-12 and abs(lo[2] - hi[2]) < 1e-9


# ------------------------------------------------------------------------------------ gravity
def test_gravity_compensation_switch(tmp_path):
    on = load_spec(UR5_SPEC)
    off = load_spec(write(tmp_path, ur5_text(gravity_compensation="gravity_compensation = false")))
    rb_on, rb_off = build_rigid_body_model(on), build_rigid_body_model(off)
    q = np.array(on.q_seed) + 0.05
    g_on = np.array(cs.Function("g", [rb_on.q], [rb_on.gravity])(q)).ravel()
    assert np.linalg.norm(g_on) > 10.0  # the UR5 in gravity
    assert cs.Function("g", [rb_off.q], [rb_off.gravity])(q).nnz() == 0 or np.allclose(
        np.array(cs.Function("g", [rb_off.q], [rb_off.gravity])(q)), 0.0
    )
    assert np.all(Reference(off).gravity(q) == 0.0)
    # planar_elbow: vertical joint axes, g(q) is structurally zero in the SX
    pe = build_rigid_body_model(load_spec("planar_elbow"))
    assert all(pe.gravity[i].is_zero() for i in range(2))


# ------------------------------------------------------------------------------- the registry
def test_docs_task_table_is_generated():
    from phforce.tasks.docs import COMMAND, render, spec_doc

    text = spec_doc().read_text()
    assert render(text) == text, f"docs/spec.md's task-kinds table is stale: run `{COMMAND}`"


def test_unknown_task_kind_fails_loudly_everywhere():
    from phforce import tasks
    from phforce.core.spec import TaskSpec
    from phforce.derive.task import natural_coordinates, natural_jacobian
    from phforce.sim.plant import environment_kind, natural_task_coordinates

    with pytest.raises(SpecError) as info:
        tasks.get("helix")
    assert info.value.field == "task.type"
    assert all(k in str(info.value) for k in ("polar", "spherical", "cartesian", "pose"))
    task = TaskSpec("helix", 1, (0.0, 0.0, 0.0), "xy", coordinates=("a", "b"))
    tool = cs.SX.sym("p", 3)
    with pytest.raises(SpecError):
        natural_coordinates(task, tool)
    with pytest.raises(SpecError):
        natural_jacobian(task, tool, None, cs.SX.sym("J", 6, 2))
    with pytest.raises(SpecError):
        natural_task_coordinates(task, np.zeros(3), np.eye(3))
    spec = load_spec("planar_elbow")
    import dataclasses

    with pytest.raises(SpecError):
        environment_kind(dataclasses.replace(spec, task=task))


def test_every_kind_declares_its_coordinates_and_keys():
    from phforce import tasks
    from phforce.core.spec import _SCHEMA

    assert {"polar", "spherical", "cartesian", "pose"} <= set(tasks.kinds())
    for name in tasks.kinds():
        kind = tasks.get(name)
        assert kind.name == name and kind.coordinates and kind.summary and kind.environment_docs
        assert set(kind.angular) <= set(kind.coordinates)
        assert set(kind.keys) <= set(_SCHEMA["task"])


def test_the_spec_loader_builds_no_casadi_expression():
    import subprocess
    import sys

    code = (
        "import sys, phforce, phforce.core.spec, phforce.reference.model, phforce.tasks\n"
        "phforce.core.spec.load_spec('ur5')\n"
        "assert 'casadi' not in sys.modules, 'casadi imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# --- phforce new reads the registry --------------------------------------------------------


@pytest.fixture
def registry(monkeypatch):
    """The task registry, restored after the test (kinds a test registers leave with it)."""
    from phforce.tasks import base

    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    return base


def _new_task_choices() -> tuple[str, ...]:
    """The choices of ``phforce new --task`` in a freshly built parser."""
    from phforce.apps.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.choices and "new" in a.choices)
    task = next(a for a in sub.choices["new"]._actions if "--task" in a.option_strings)
    return tuple(task.choices)


def test_new_and_its_cli_hold_no_task_kind_names():
    """phforce new and its CLI name no kind: every rule they apply comes from the registry."""
    import ast

    from phforce import tasks
    from phforce.core.paths import REPO_ROOT

    names = set(tasks.kinds())
    for module in ("phforce/apps/new.py", "phforce/apps/cli.py"):
        tree = ast.parse((REPO_ROOT / module).read_text())
        found = {
            node.value
            for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
        }
        assert not found & names, f"{module} names task kinds {sorted(found & names)}"


def test_new_task_choices_are_the_authorable_kinds():
    from phforce import tasks

    written = tuple(k for k in tasks.kinds() if tasks.get(k).authorable)
    assert _new_task_choices() == tasks.authorable_kinds() == written
    assert {"polar", "spherical", "cartesian", "pose"} <= set(written)
    assert "cylindrical" not in written
    assert tasks.default_joint_counts() == {"pose": 6, "cartesian": 3, "polar": 2}


def test_a_registered_kind_is_written_by_new(registry, tmp_path):
    """A kind registered here (cartesian's rules under another name) is a choice of
    ``--task`` and ``phforce new`` writes it."""
    from phforce.apps.new import new_robot
    from phforce.tasks.cartesian import Cartesian

    class MadeUp(Cartesian):
        name = "made_up"
        default_joints = None

    registry.register(MadeUp)
    assert "made_up" in _new_task_choices()
    result = new_robot(
        UR5_URDF, "arm3", "tool0", joints=list(ARM3_JOINTS), task="made_up", out_dir=tmp_path
    )
    assert '\n[task]\ntype = "made_up"\nconstrained = ["z"]\n' in result.spec_path.read_text()


def test_a_kind_new_does_not_write_is_refused_naming_it(registry, tmp_path):
    from phforce import tasks
    from phforce.apps.new import new_robot
    from phforce.core.errors import PhforceError

    class Unwritten(tasks.TaskKind):
        name = "unwritten"
        coordinates = ("a",)

    registry.register(Unwritten)
    assert "unwritten" not in _new_task_choices()
    for name in ("unwritten", "cylindrical"):
        with pytest.raises(PhforceError) as info:
            new_robot(UR5_URDF, "arm3", "tool0", task=name, out_dir=tmp_path / "o")
        message = str(info.value)
        assert "\n" not in message and f"'{name}'" in message and "phforce new" in message
        calls = {
            "authoring_rows": (np.zeros((6, 3)),),
            "authoring_direction": ("a",),
            "authoring_anchor": (np.zeros(3), np.ones(3), 0.2),
            "authoring_jacobian": (np.zeros(3), np.zeros((6, 3)), None),
            "authoring_values": (np.zeros(3), None),
            "authoring_task_lines": (None, np.eye(3)),
        }
        assert set(calls) == set(registry.AUTHORING_METHODS)
        for method, args in calls.items():
            with pytest.raises(PhforceError, match=f"'{name}'"):
                getattr(tasks.get(name), method)(*args)
    assert not (tmp_path / "o").exists()
    with pytest.raises(SpecError, match="task.type"):
        new_robot(UR5_URDF, "arm3", "tool0", task="helix", out_dir=tmp_path / "o")


def test_an_authorable_kind_must_define_the_authoring_rules(registry):
    from phforce import tasks
    from phforce.core.errors import PhforceError
    from phforce.tasks.cartesian import Cartesian

    class Half(tasks.TaskKind):
        name = "half"
        coordinates = ("a",)
        authorable = True
        default_constrained = ("a",)
        constrainable = ("a",)

    with pytest.raises(PhforceError, match="authoring_rows"):
        registry.register(Half)

    class SecondDefault(Cartesian):
        name = "second_default"

    with pytest.raises(PhforceError, match="cartesian is already the default for 3 joints"):
        registry.register(SecondDefault)

    class Unconstrainable(Cartesian):
        name = "unconstrainable"
        default_joints = None
        constrainable = ("w",)

    with pytest.raises(PhforceError, match="constrainable"):
        registry.register(Unconstrainable)
    assert not {"half", "second_default", "unconstrainable"} & set(tasks.kinds())


def test_rpy_matrix_of_multiples_of_90_degrees_is_exact():
    # panda's reference_rpy_deg = [180, 0, -45]: sin(pi) is 1.2e-16 in doubles, taken as 0
    from phforce.tasks import rpy_matrix

    r = np.array(rpy_matrix((math.pi, 0.0, -math.pi / 4)))
    assert r[2, 1] == 0.0 and r[0, 2] == 0.0 and r[1, 2] == 0.0 and r[2, 0] == 0.0
    assert r[2, 2] == -1.0
    # an angle that is not a multiple of 90 degrees keeps its own sines and cosines
    small = np.array(rpy_matrix((1e-9, 0.0, 0.0)))
    assert small[2, 1] == math.sin(1e-9)
