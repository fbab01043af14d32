"""Model numbers of the URDF (phforce/core/model_urdf.py, validate): non-finite or unphysical
masses, inertias, origins and axes are refused with one SpecError naming the link or joint;
unit-free axes, omitted origins and massless tool links are accepted. Comparisons treat NaN as
failure."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from phforce.core import model_urdf
from phforce.core.errors import ModelMismatchError, SpecError
from phforce.core.spec import ROBOTS_DIR, load_spec

SHIPPED = ROBOTS_DIR / "planar_elbow"
LINK1_INERTIA = 'ixx="0.0025" ixy="0" ixz="0" iyy="0.0350417" iyz="0" izz="0.0350417"'
LINK1_INERTIAL = re.compile(r"<link name=\"link1\">\s*<inertial>.*?</inertial>", re.S)
LINK2_INERTIAL = re.compile(r"(<link name=\"link2\">)\s*<inertial>.*?</inertial>", re.S)
JOINT3_ORIGIN = '<origin xyz="0.29 0 0" rpy="0 0 0"/>'


def variant(tmp_path: Path, edit) -> Path:
    """planar_elbow with an edited URDF; returns the spec path."""
    text = (SHIPPED / "planar_elbow.urdf").read_text()
    edited = edit(text)
    assert edited != text
    (tmp_path / "planar_elbow.urdf").write_text(edited)
    path = tmp_path / "variant.toml"
    path.write_text((SHIPPED / "planar_elbow.toml").read_text())
    return path


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PHFORCE_CACHE_DIR", str(tmp_path / "cache"))


def _all_massless(text: str) -> str:
    return re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', text)


#: (id, edit of the URDF text, words the one-line error must contain)
BAD = [
    (
        "mass_nan",
        lambda t: t.replace('<mass value="5.0"/>', '<mass value="nan"/>'),
        ["link1", "<mass>", "nan"],
    ),
    (
        "mass_inf",
        lambda t: t.replace('<mass value="5.0"/>', '<mass value="inf"/>'),
        ["link1", "<mass>"],
    ),
    (
        "mass_text",
        lambda t: t.replace('<mass value="5.0"/>', '<mass value="heavy"/>'),
        ["link1", "<mass>"],
    ),
    (
        "mass_negative",
        lambda t: t.replace('<mass value="5.0"/>', '<mass value="-5.0"/>'),
        ["link1", "negative"],
    ),
    ("izz_nan", lambda t: t.replace('izz="0.024025"', 'izz="nan"'), ["link2", "izz"]),
    (
        "com_nan",
        lambda t: t.replace('<origin xyz="0.145 0 0"', '<origin xyz="nan 0 0"'),
        ["link1", "<inertial><origin>"],
    ),
    (
        "com_two_numbers",
        lambda t: t.replace('<origin xyz="0.145 0 0"', '<origin xyz="0.1 0"'),
        ["link1", "<inertial><origin>"],
    ),
    ("all_massless", _all_massless, ["joint2", "no mass"]),
    (
        "moving_link_without_inertial",
        lambda t: LINK2_INERTIAL.sub(r"\1", t),
        ["joint3", "link2", "no <inertial>"],
    ),
    (
        "inertia_negative",
        lambda t: t.replace(LINK1_INERTIA, LINK1_INERTIA.replace('ixx="0.0025"', 'ixx="-0.0025"')),
        ["link1", "positive semi-definite"],
    ),
    (
        "inertia_not_psd",
        lambda t: t.replace(LINK1_INERTIA, LINK1_INERTIA.replace('ixy="0"', 'ixy="0.05"')),
        ["link1", "positive semi-definite"],
    ),
    (
        "inertia_triangle",
        lambda t: t.replace(LINK1_INERTIA, LINK1_INERTIA.replace('izz="0.0350417"', 'izz="0.08"')),
        ["link1", "triangle inequality"],
    ),
    (
        "inertia_missing_entry",
        lambda t: t.replace(' iyz="0" izz="0.0350417"', ""),
        ["link1", "<inertia> has no iyz"],
    ),
    (
        "inertial_without_inertia",
        lambda t: LINK1_INERTIAL.sub(
            '<link name="link1"><inertial><mass value="5.0"/></inertial>', t
        ),
        ["link1", "<mass> and an <inertia>"],
    ),
    (
        "joint_origin_nan",
        lambda t: t.replace(JOINT3_ORIGIN, '<origin xyz="nan 0 0" rpy="0 0 0"/>'),
        ["joint3", "<origin>"],
    ),
    (
        "joint_rpy_inf",
        lambda t: t.replace(JOINT3_ORIGIN, '<origin xyz="0.29 0 0" rpy="0 inf 0"/>'),
        ["joint3", "rpy"],
    ),
    (
        "axis_nan",
        lambda t: t.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 nan"/>', 1),
        ["joint2", "<axis>"],
    ),
    (
        "axis_zero",
        lambda t: t.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1),
        ["joint2", "zero vector"],
    ),
    ("limit_nan", lambda t: t.replace('effort="200"', 'effort="nan"', 1), ["joint2", "effort"]),
    (
        "fixed_origin_nan",
        lambda t: t.replace('<origin xyz="0.31 0 0"', '<origin xyz="0.31 nan 0"'),
        ["tool_joint", "<origin>"],
    ),
]


@pytest.mark.parametrize("edit,words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_model_numbers_are_refused(tmp_path, edit, words):
    with pytest.raises(SpecError) as err:
        load_spec(variant(tmp_path, edit))
    msg = str(err.value)
    assert err.value.field == "urdf"
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_non_unit_axis_is_normalised(tmp_path):
    spec = load_spec(
        variant(tmp_path, lambda t: t.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 2.5"/>'))
    )
    assert spec.urdf != spec.source_urdf  # prepared: the model URDF has unit axes
    model = pin.buildModelFromUrdf(str(spec.urdf))
    shipped = pin.buildModelFromUrdf(str(SHIPPED / "planar_elbow.urdf"))
    q = np.array([0.3, 1.2])
    d1, d2 = model.createData(), shipped.createData()
    np.testing.assert_allclose(pin.crba(model, d1, q), pin.crba(shipped, d2, q), atol=1e-14)
    for j in model_urdf.parse(spec.urdf.read_text(), "").findall("joint"):
        axis = j.find("axis")
        if axis is not None:
            assert math.isclose(math.hypot(*map(float, axis.get("xyz").split())), 1.0)


def test_omitted_origins_and_massless_tools_are_accepted(tmp_path):
    def edit(t: str) -> str:
        t = t.replace('<origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis', "<axis")  # joint2: identity
        return re.sub(r"(<link name=\"tool\">)\s*<inertial>.*?</inertial>", r"\1", t, flags=re.S)

    spec = load_spec(variant(tmp_path, edit))
    assert spec.n == 2


def test_zero_inertia_massless_link_is_accepted(tmp_path):
    # ur5's ee_link: <mass value="0"/> and an all-zero inertia, on a fixed joint
    load_spec("ur5")


def test_crosscheck_fails_on_nan(monkeypatch):
    from phforce.derive.model import build_rigid_body_model, crosscheck_with_pinocchio

    spec = load_spec("planar_elbow")
    rb = build_rigid_body_model(spec)
    crba = pin.crba
    monkeypatch.setattr(pin, "crba", lambda m, d, q: crba(m, d, q) * np.nan)
    with pytest.raises(ModelMismatchError, match="mass_matrix"):
        crosscheck_with_pinocchio(spec, rb, samples=3)


def test_model_consistency_keeps_a_nan_error(monkeypatch):
    from phforce.sim import plant as plant_mod

    spec = load_spec("planar_elbow")
    plant = plant_mod.Plant(spec, check=False)
    calls = {"n": 0}
    real = plant_mod._relative_error

    def first_nan(a, b, floor=1e-12):
        calls["n"] += 1
        return math.nan if calls["n"] == 1 else real(a, b, floor)

    monkeypatch.setattr(plant_mod, "_relative_error", first_nan)
    with pytest.raises(ModelMismatchError, match="mass matrix|relative error nan"):
        plant_mod.check_model_consistency(spec, plant, samples=3)
