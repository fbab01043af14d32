"""Self-motion coordinates (phforce/core/self_motion.py): the spec's entries, the CasADi chart
against the independent NumPy one, the MuJoCo plant's coordinates, and the refusals."""

from __future__ import annotations

import math
import re

import casadi as cs
import numpy as np
import pytest

from phforce.core.errors import SpecError
from phforce.core.self_motion import SelfMotion
from phforce.core.spec import ROBOTS_DIR, load_spec
from phforce.derive.task import swivel_angle
from phforce.reference.model import Reference, swivel_jet

PANDA = ROBOTS_DIR / "panda" / "panda.toml"


def panda_text(**edits: str) -> str:
    """The shipped panda spec with whole lines replaced (key -> new line(s)), urdf absolute."""
    text = PANDA.read_text()
    text = text.replace('urdf = "panda.urdf"', f'urdf = "{PANDA.parent / "panda.urdf"}"')
    for key, line in edits.items():
        text, count = re.subn(rf"(?m)^{re.escape(key)} = .*$", line, text, count=1)
        assert count == 1, key
    return text


def without_swivel_table(text: str) -> str:
    return re.sub(r"(?ms)^\[task\.swivel\].*?(?=^\[dynamics\])", "", text)


def write(tmp_path, text: str):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def panda():
    return load_spec("panda")


@pytest.fixture(scope="module")
def panda_kernels(panda):
    from phforce.derive.general import derive_kernels

    return derive_kernels(panda)


def test_panda_task_is_square_with_the_swivel_last(panda):
    assert panda.n == 7 and panda.task.dim == 7
    assert panda.task.names == ("z", "x", "y", "rx", "ry", "rz", "swivel")
    assert panda.task.free[-1] == "swivel"
    (sm,) = panda.task.self_motion
    assert sm.kind == "swivel" and sm.frames == ("panda_link2", "panda_link4", "panda_link6")
    assert len(panda.s_star) == 6


def test_swivel_charts_agree_and_turn_with_the_elbow():
    """The CasADi (division-free) and NumPy (normalised) charts are the same angle; rotating the
    elbow about the shoulder-wrist line by t adds t."""
    rng = np.random.default_rng(3)
    sm = SelfMotion(kind="swivel", frames=("a", "b", "c"), reference=(0.0, 0.0, 1.0))
    p = cs.SX.sym("p", 9)
    psi = cs.Function("psi", [p], [swivel_angle(sm, p[0:3], p[3:6], p[6:9])])
    grad = cs.Function("g", [p], [cs.jacobian(swivel_angle(sm, p[0:3], p[3:6], p[6:9]), p)])
    for _ in range(20):
        pts = rng.normal(size=9)
        jet = swivel_jet(pts, np.array(sm.reference))
        assert abs(float(psi(pts)) - jet.v) < 1e-12
        assert np.allclose(np.array(grad(pts)).ravel(), jet.g, atol=1e-10)
        s, e, w = pts[0:3], pts[3:6], pts[6:9]
        u = (w - s) / np.linalg.norm(w - s)
        t = 0.3
        rot = (
            math.cos(t) * np.eye(3)
            + math.sin(t) * np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
            + (1 - math.cos(t)) * np.outer(u, u)
        )
        turned = np.concatenate([s, s + rot @ (e - s), w])
        diff = float(psi(turned)) - float(psi(pts))
        assert abs((diff - t + math.pi) % (2 * math.pi) - math.pi) < 1e-12


def test_reference_self_motion_derivatives_match_finite_differences(panda):
    ref = Reference(panda)
    rng = np.random.default_rng(0)
    q = rng.uniform(panda.q_min, panda.q_max)
    x, J, dJ = ref.task(q)
    eps = 1e-6
    for j in range(panda.n):
        dq = np.eye(panda.n)[j] * eps
        (xp, jp, _), (xm, jm, _) = ref.task(q + dq), ref.task(q - dq)
        assert np.allclose((xp - xm) / (2 * eps), J[:, j], atol=1e-8)
        assert np.allclose((jp - jm) / (2 * eps), dJ[:, :, j], atol=1e-6)


def test_kernels_x_and_J_match_the_reference(panda, panda_kernels):
    """The emitted chart (CasADi) against the NumPy reference, swivel row included."""
    ref = Reference(panda)
    f = cs.Function("xj", [panda_kernels.q], [panda_kernels.x, panda_kernels.J])
    rng = np.random.default_rng(1)
    for q in [np.array(panda.q_seed)] + [rng.uniform(panda.q_min, panda.q_max) for _ in range(8)]:
        x_c, j_c = (np.array(v) for v in f(q))
        x_r, j_r, _ = ref.task(q)
        assert np.allclose(x_c.ravel(), x_r, atol=1e-12)
        assert np.allclose(j_c, j_r, atol=1e-11)


def test_joint_self_motion_row_is_the_unit_row(tmp_path):
    text = without_swivel_table(panda_text(self_motion='self_motion = ["joint:panda_joint3"]'))
    spec = load_spec(write(tmp_path, text))
    assert spec.task.names[-1] == "joint:panda_joint3"
    ref = Reference(spec)
    q = np.array(spec.q_seed) + 0.1
    x, J, dJ = ref.task(q)
    assert x[-1] == q[2]
    assert np.array_equal(J[-1], np.eye(7)[2]) and not dJ[-1].any()


def test_plant_coordinates_match_the_reference(panda):
    from phforce.sim.plant import Plant

    plant = Plant(panda)
    ref = Reference(panda)
    rng = np.random.default_rng(2)
    for q in [np.array(panda.q_seed), rng.uniform(panda.q_min, panda.q_max)]:
        plant.reset(q, np.zeros(7))
        assert np.allclose(plant.task_coordinates(), ref.task(q)[0], atol=1e-10)


BAD = {
    "missing": ("self_motion", "", "joints", "self_motion", True),
    "unknown": ("self_motion", 'self_motion = ["elbow"]', "task.self_motion", "neither"),
    "not_a_joint": ("self_motion", 'self_motion = ["joint:j9"]', "task.self_motion", "j9"),
    "prismatic": (
        "self_motion",
        'self_motion = ["joint:panda_finger_joint1"]',
        "task.self_motion",
        "not one of the spec's joints",
    ),
    "twice": ("self_motion", 'self_motion = ["swivel", "swivel"]', "task.self_motion", "twice"),
    "too_many": (
        "self_motion",
        'self_motion = ["swivel", "joint:panda_joint1"]',
        "joints",
        "too many",
    ),
    "not_a_list": ("self_motion", 'self_motion = "swivel"', "task.self_motion", "list"),
    "no_link": ("elbow", 'elbow = "panda_link9"', "task.swivel.elbow", "not a link"),
    "same_links": ("elbow", 'elbow = "panda_link2"', "task.swivel", "three different"),
    "zero_axis": ("reference", "reference = [0.0, 0.0, 0.0]", "task.swivel.reference", "nonzero"),
    "unused_table": (
        "self_motion",
        'self_motion = ["joint:panda_joint1"]',
        "task.swivel",
        "not used",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_self_motion_entries_name_the_field(case, tmp_path):
    key, line, field, words, *drop = BAD[case]
    text = panda_text(**{key: line})
    with pytest.raises(SpecError) as info:
        load_spec(write(tmp_path, without_swivel_table(text) if drop else text))
    assert info.value.field == field
    assert words in str(info.value)


def test_swivel_without_its_table_is_refused(tmp_path):
    text = without_swivel_table(panda_text())
    with pytest.raises(SpecError) as info:
        load_spec(write(tmp_path, text))
    assert info.value.field == "task.swivel" and "missing" in str(info.value)


def test_workspace_scan_tells_algorithmic_singularities_apart(tmp_path):
    """panda_joint2's angle as the seventh coordinate: the completed J is singular where the
    other six joints cannot make the pose's motions (q1 = q3 = q5 = 0 among them), although the
    arm's own rows keep full rank; the check names it."""
    from phforce.core.errors import CheckFailed
    from phforce.reference.workspace import check_workspace, scan_workspace

    shipped = scan_workspace(load_spec("panda"), samples=200)
    assert shipped.cond_J_max < 50 and shipped.algorithmic_ratio_max < 5
    text = without_swivel_table(panda_text(self_motion='self_motion = ["joint:panda_joint2"]'))
    spec = load_spec(write(tmp_path, text))
    report = scan_workspace(spec, samples=200)
    assert report.cond_task_rows_max < 20 and report.algorithmic_ratio_max > 1e6
    with pytest.raises(CheckFailed, match="algorithmic singularity"):
        check_workspace(spec, samples=200)


def test_self_motion_candidates_are_compared_on_the_same_workspace(tmp_path):
    from phforce.apps.cli import main
    from phforce.reference.workspace import self_motion_candidates

    rows = self_motion_candidates(load_spec("panda"), samples=60)
    names = [n for n, _ in rows]
    assert sorted(names) == sorted([f"joint:panda_joint{i}" for i in range(1, 8)] + ["swivel"])
    maxima = [r.cond_J_max for _, r in rows]
    assert maxima == sorted(maxima) and maxima[-1] > 1e6  # joint 2: algorithmically singular
    out = tmp_path / "cands.json"
    assert main(["workspace", "panda", "--samples", "60", "--self-motion-candidates",
                 "--json", str(out)]) == 0  # fmt: skip
    assert out.read_text().count('"name"') == 8
    with pytest.raises(Exception, match="no \\[task\\] self_motion"):
        self_motion_candidates(load_spec("ur5"), samples=5)


def test_a_two_joint_arm_with_a_self_motion_coordinate_takes_the_kernels_path(tmp_path):
    """planar_elbow with one cartesian axis and its elbow angle as the second coordinate: the
    closed form (n = 2) has no self-motion rows, so `auto` picks the kernels, and an explicit
    closed_form is refused."""
    from phforce.derive.general import derive_kernels

    src = ROBOTS_DIR / "planar_elbow" / "planar_elbow.toml"
    text = src.read_text().replace('urdf = "planar_elbow.urdf"',
                                   f'urdf = "{src.parent / "planar_elbow.urdf"}"')  # fmt: skip
    spec0 = load_spec(src)
    task = re.search(r"(?ms)^\[task\].*?(?=^\[)", text).group(0)
    joint = spec0.joints[1]
    text = text.replace(task, f'[task]\ntype = "cartesian"\naxes = ["x"]\nconstrained = ["x"]\n'
                              f'self_motion = ["joint:{joint}"]\n\n')  # fmt: skip
    text = re.sub(r"(?m)^s(_deg)? = .*$", "s = [1.5]", text)
    spec = load_spec(write(tmp_path, text))
    assert spec.law == "kernels" and spec.task.names == ("x", f"joint:{joint}")
    kd = derive_kernels(spec)
    q = np.array(spec.q_seed)
    x, J = (np.array(v) for v in cs.Function("f", [kd.q], [kd.x, kd.J])(q))
    ref = Reference(spec).task(q)
    assert np.allclose(x.ravel(), ref[0], atol=1e-12) and np.allclose(J, ref[1], atol=1e-12)
    (tmp_path / "closed").mkdir()
    with pytest.raises(SpecError, match="closed_form has no self-motion"):
        load_spec(write(tmp_path / "closed", text + '\n[derive]\nlaw = "closed_form"\n'))
