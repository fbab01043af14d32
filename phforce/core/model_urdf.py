"""The model URDF: the one robot description that derive, the reference, the plant and the export
all read.

A user's URDF is usually written for ROS and Gazebo: it references meshes, carries
``<transmission>`` and ``<gazebo>`` blocks, models grippers as extra movable joints and may use
``continuous`` joints. phforce needs kinematics and inertias only, and one joint angle per spec
joint. :func:`model_urdf` turns the spec's URDF into that model by a fixed transformation
(:func:`prepare_text`):

* ``<visual>``, ``<collision>``, ``<material>``, ``<gazebo>``, ``<transmission>`` and
  ``<ros2_control>`` elements are removed (so MuJoCo never looks for a mesh file);
* every joint of the spec's ``locked`` table becomes ``fixed``, its value folded into the joint's
  origin (a revolute joint's origin rotated about its axis by the value, a prismatic one's moved
  along it), so every consumer sees the same rigid body at the same place;
* ``continuous`` joints become ``revolute`` with wide limits (+-:data:`CONTINUOUS_LIMIT` rad):
  Pinocchio models a continuous joint with two coordinates (cos, sin), phforce with one angle;
* a movable joint's ``<axis>`` of non-unit length is normalised;
* ``<dynamics>`` keeps only the URDF's ``damping`` and ``friction`` attributes (vendor
  extensions such as Franka's ``D``, ``K``, ``mu_coulomb`` make urdfdom print a warning per
  joint, and nothing reads them);
* a ``<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="false"/>``
  block replaces any existing one, so that MuJoCo keeps fixed links (base, tool) as bodies and
  does not alter inertias;
* every other kinematic and inertial number is kept verbatim.

Before that, :func:`validate` refuses a URDF whose numbers are not finite or not physical
(masses, inertias, centres of mass, joint origins, axes and limits, massless moving subtrees).

A URDF that needs none of these (the shipped robots' vendored files) is used as it is; otherwise
the prepared text is written once to a content-addressed file in the cache folder
(:func:`cache_dir`), so that the spec digest covers exactly the model the controller is derived
from. The module uses the standard library only. Why one module of this size: the preparation
steps each rewrite the same element tree in order, and their validation messages share its
helpers.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from phforce.core.errors import SpecError, cut

#: Elements removed from the model (nothing phforce computes depends on them).
DROPPED_ELEMENTS = (
    "visual", "collision", "material", "gazebo", "transmission", "ros2_control"
)  # fmt: skip
#: Joint types with one coordinate that a spec can use or lock.
ONE_DOF_TYPES = ("revolute", "continuous", "prismatic")
#: Joint types phforce cannot use or lock (several coordinates).
MULTI_DOF_TYPES = ("floating", "planar")
#: Limits (rad) given to a continuous joint made revolute: wide enough never to bind.
CONTINUOUS_LIMIT = 4.0 * math.pi
_COMPILER = {"discardvisual": "true", "fusestatic": "false", "balanceinertia": "false"}
#: The attributes of ``<dynamics>`` that the URDF format defines.
DYNAMICS_ATTRIBUTES = ("damping", "friction")


def _extra_dynamics(root: ET.Element) -> list[ET.Element]:
    """The ``<dynamics>`` elements with attributes the URDF format does not define."""
    return [d for d in root.iter("dynamics") if any(k not in DYNAMICS_ATTRIBUTES for k in d.attrib)]


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of a URDF: name, type, parent and child links, effort limit (0 if none)."""

    name: str
    type: str
    parent: str
    child: str
    effort: float


def parse(text: str, where: str, field: str = "urdf") -> ET.Element:
    """The ``<robot>`` element of a URDF text (a UTF-8 byte-order mark is accepted)."""
    try:
        root = ET.fromstring(text.lstrip("\ufeff"))
    except ET.ParseError as exc:
        raise SpecError(field, f"the URDF is not valid XML: {exc}", where) from None
    if root.tag != "robot":
        raise SpecError(field, f"the URDF's root element is <{root.tag}>, not <robot>", where)
    return root


def read(path: Path, where: str, field: str = "urdf") -> ET.Element:
    """:func:`parse` of a URDF file."""
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise SpecError(field, f"cannot read URDF {path}: {exc.strerror}", where) from None
    except UnicodeDecodeError:
        raise SpecError(field, f"URDF {path} is not UTF-8 text", where) from None
    return parse(text, where, field)


def joints(root: ET.Element) -> list[UrdfJoint]:
    """The robot's joints, in file order (only ``<robot>``'s own ``<joint>`` children: the
    ``<joint>`` elements inside ``<transmission>`` blocks are references, not joints)."""
    out = []
    for j in root.findall("joint"):
        limit = j.find("limit")
        try:
            effort = float(limit.get("effort", "0")) if limit is not None else 0.0
        except ValueError:
            effort = 0.0
        parent, child = j.find("parent"), j.find("child")
        out.append(
            UrdfJoint(
                name=str(j.get("name")),
                type=str(j.get("type")),
                parent=str(parent.get("link")) if parent is not None else "",
                child=str(child.get("link")) if child is not None else "",
                effort=effort,
            )
        )
    return out


def links(root: ET.Element) -> list[str]:
    """The robot's link names, in file order."""
    return [str(link.get("name")) for link in root.findall("link")]


def root_link(root: ET.Element) -> str:
    """The link that is no joint's child (the tree's root); SpecError unless there is one."""
    children = {j.child for j in joints(root)}
    roots = [name for name in links(root) if name not in children]
    if len(roots) != 1:
        raise SpecError("urdf", f"the URDF has {len(roots)} root links ({', '.join(roots)})")
    return roots[0]


def chain(root: ET.Element, base: str, tip: str) -> list[UrdfJoint]:
    """The joints from link ``base`` down to link ``tip`` (base first); SpecError when ``tip``
    does not hang below ``base``."""
    by_child = {j.child: j for j in joints(root)}
    path: list[UrdfJoint] = []
    link = tip
    while link != base:
        joint = by_child.get(link)
        if joint is None:
            raise SpecError("ee_frame", f"link '{tip}' does not hang below link '{base}'")
        path.append(joint)
        link = joint.parent
    return path[::-1]


def link_mass(root: ET.Element, link: str) -> float:
    """Mass (kg) of ``link`` and of every link rigidly attached below it (``fixed`` joints)."""
    masses = {}
    for el in root.findall("link"):
        mass = el.find("inertial/mass")
        try:
            masses[el.get("name")] = float(mass.get("value", "0")) if mass is not None else 0.0
        except ValueError:
            masses[el.get("name")] = math.nan
    total, todo = 0.0, [link]
    all_joints = joints(root)
    while todo:
        name = todo.pop()
        total += masses.get(name, 0.0)
        todo += [j.child for j in all_joints if j.parent == name and j.type == "fixed"]
    return total


def total_mass(root: ET.Element) -> float:
    """Sum of every link's mass, kg."""
    out = 0.0
    for el in root.findall("link"):
        mass = el.find("inertial/mass")
        if mass is not None:
            try:
                out += float(mass.get("value", "0"))
            except ValueError:
                return math.nan
    return out


def _floats3(text: str | None, default: tuple[float, float, float]) -> list[float]:
    if text is None:
        return list(default)
    vals = [float(v) for v in text.split()]
    if len(vals) != 3:
        raise ValueError(f"expected 3 numbers, got {text!r}")
    return vals


def _rpy_matrix(rpy: list[float]) -> list[list[float]]:
    cr, sr = math.cos(rpy[0]), math.sin(rpy[0])
    cp, sp = math.cos(rpy[1]), math.sin(rpy[1])
    cy, sy = math.cos(rpy[2]), math.sin(rpy[2])
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def matrix_rpy(r: list[list[float]]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention."""
    pitch = math.atan2(-r[2][0], math.hypot(r[0][0], r[1][0]))
    if math.hypot(r[0][0], r[1][0]) < 1e-12:  # gimbal lock: put the whole turn in yaw
        return 0.0, pitch, math.atan2(-r[0][1], r[1][1])
    return math.atan2(r[2][1], r[2][2]), pitch, math.atan2(r[1][0], r[0][0])


def _axis_rotation(axis: list[float], angle: float) -> list[list[float]]:
    x, y, z = axis
    c, s, v = math.cos(angle), math.sin(angle), 1.0 - math.cos(angle)
    return [
        [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
        [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
        [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
    ]


def _matmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _num(v: float) -> str:
    return repr(float(v)) if v != 0 else "0"


def _lock(joint: ET.Element, value: float, where: str) -> None:
    """Make ``joint`` fixed at ``value`` (rad or m), its origin moved accordingly."""
    name = joint.get("name")
    field = f"locked.{name}"
    origin = joint.find("origin")
    try:
        xyz = _floats3(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0))
        rpy = _floats3(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0))
        axis_el = joint.find("axis")
        axis = _floats3(axis_el.get("xyz") if axis_el is not None else None, (1.0, 0.0, 0.0))
    except ValueError as exc:
        raise SpecError(field, f"cannot read joint '{name}' of the URDF: {exc}", where) from None
    norm = math.sqrt(sum(a * a for a in axis))
    if not (math.isfinite(norm) and norm > 0):
        raise SpecError(field, f"joint '{name}' has a zero or non-finite axis", where)
    axis = [a / norm for a in axis]
    rot = _rpy_matrix(rpy)
    if joint.get("type") == "prismatic":
        xyz = [xyz[i] + value * sum(rot[i][k] * axis[k] for k in range(3)) for i in range(3)]
    else:
        rpy = list(matrix_rpy(_matmul(rot, _axis_rotation(axis, value))))
    for tag in ("axis", "limit", "dynamics", "safety_controller", "calibration", "mimic"):
        for el in joint.findall(tag):
            joint.remove(el)
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    origin.set("xyz", " ".join(_num(v) for v in xyz))
    origin.set("rpy", " ".join(_num(v) for v in rpy))
    joint.set("type", "fixed")


def check_joint_use(
    root: ET.Element, used: tuple[str, ...], locked: dict[str, float], where: str
) -> None:
    """Every movable joint of the URDF is either used by the spec or locked: one rule for every
    command, so that derive, the reference and the plant model the same robot."""
    by_name = {j.name: j for j in joints(root)}
    for i, name in enumerate(used):
        joint = by_name.get(name)
        if joint is None:
            known = ", ".join(j.name for j in by_name.values() if j.type in ONE_DOF_TYPES)
            raise SpecError(f"joints[{i}]", f"no joint '{name}' in the URDF ({known})", where)
        if joint.type not in ("revolute", "continuous"):
            raise SpecError(
                f"joints[{i}]", f"'{name}' is a {joint.type} joint; phforce needs revolute", where
            )
    for name, value in locked.items():
        joint = by_name.get(name)
        field = f"locked.{name}"
        if joint is None:
            raise SpecError(field, f"no joint '{name}' in the URDF", where)
        if name in used:
            raise SpecError(field, f"joint '{name}' is in `joints`; it cannot be locked", where)
        if joint.type not in ONE_DOF_TYPES:
            raise SpecError(
                field, f"joint '{name}' is {joint.type}; only one-coordinate joints lock", where
            )
        if not math.isfinite(value):
            raise SpecError(field, f"must be a finite number, got {value}", where)
    for j in by_name.values():
        if j.type in MULTI_DOF_TYPES:
            raise SpecError(
                "urdf", f"joint '{j.name}' is {j.type}: phforce models fixed-base arms", where
            )
    free = [
        j.name
        for j in by_name.values()
        if j.type in ONE_DOF_TYPES and j.name not in used and j.name not in locked
    ]
    if free:
        example = ", ".join(f"{n} = 0.0" for n in free)
        raise SpecError(
            "locked",
            f"the URDF moves joint{'s' if len(free) > 1 else ''} {', '.join(free)}, which the "
            f"spec neither uses nor locks; add them to `joints` or lock them: locked = "
            f"{{ {example} }}",
            where,
        )


#: Relative tolerance of the inertia checks (semi-definiteness and the triangle inequality
#: I1 + I2 >= I3 of the principal moments), relative to the trace of the inertia matrix.
INERTIA_RTOL = 1e-6
#: Absolute tolerance of those checks, kg m^2 (for inertias that are zero up to rounding).
INERTIA_ATOL = 1e-12
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: Largest magnitude of a URDF origin, axis, mass or inertia entry (m, rad, kg, kg m^2): far
#: beyond any robot, short of overflowing the products the model is built from.
URDF_VALUE_MAX = 1.0e9


def _vector(el: ET.Element | None, attr: str, what: str, default: tuple[float, ...]) -> list[float]:
    """The finite 3-vector ``el.attr`` (``default`` when ``el`` or the attribute is absent)."""
    text = el.get(attr) if el is not None else None
    if text is None:
        return list(default)
    try:
        vals = [float(v) for v in text.split()]
    except ValueError:
        vals = []
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{what} {attr}={_cut(text)!r} is not three finite numbers")
    if not all(abs(v) <= URDF_VALUE_MAX for v in vals):
        raise ValueError(f"{what} {attr}={_cut(text)!r} exceeds {URDF_VALUE_MAX:g} in magnitude")
    return vals


def _number(el: ET.Element, attr: str, what: str, bound: float = math.inf) -> float:
    """The finite number ``el.attr``, at most ``bound`` in magnitude."""
    text = el.get(attr)
    if text is None:
        raise ValueError(f"{what} has no {attr}")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ValueError(f"{what} {attr}={_cut(text)!r} is not a finite number")
    if not abs(value) <= bound:
        raise ValueError(f"{what} {attr}={_cut(text)!r} exceeds {bound:g} in magnitude")
    return value


def _cut(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


def _sym_eigenvalues(a: list[list[float]]) -> list[float]:
    """Eigenvalues of a symmetric 3x3 matrix, ascending (closed form, Smith 1961)."""
    p1 = a[0][1] ** 2 + a[0][2] ** 2 + a[1][2] ** 2
    q = (a[0][0] + a[1][1] + a[2][2]) / 3.0
    if p1 == 0.0:
        return sorted(a[i][i] for i in range(3))
    p2 = sum((a[i][i] - q) ** 2 for i in range(3)) + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b = [[(a[i][j] - (q if i == j else 0.0)) / p for j in range(3)] for i in range(3)]
    det = (
        b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0])
    )
    phi = math.acos(min(1.0, max(-1.0, det / 2.0))) / 3.0
    hi = q + 2.0 * p * math.cos(phi)
    lo = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return [lo, 3.0 * q - hi - lo, hi]


def _inertial_mass(link: ET.Element) -> float:
    """Mass of a link whose ``<inertial>`` :func:`validate` accepted (0 when it has none)."""
    mass = link.find("inertial/mass")
    return float(mass.get("value", "0")) if mass is not None else 0.0


def _check_inertial(link: ET.Element, where: str) -> None:
    name = link.get("name")
    inertial = link.find("inertial")
    if inertial is None:
        return
    field, at = "urdf", f"link '{name}': "
    try:
        _vector(inertial.find("origin"), "xyz", "<inertial><origin>", (0.0, 0.0, 0.0))
        _vector(inertial.find("origin"), "rpy", "<inertial><origin>", (0.0, 0.0, 0.0))
        mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
        if mass_el is None or inertia_el is None:
            raise ValueError("<inertial> needs a <mass> and an <inertia>")
        mass = _number(mass_el, "value", "<mass>", URDF_VALUE_MAX)
        values = {k: _number(inertia_el, k, "<inertia>", URDF_VALUE_MAX) for k in _INERTIA_KEYS}
    except ValueError as exc:
        raise SpecError(field, at + str(exc), where) from None
    if mass < 0:
        raise SpecError(field, at + f"<mass> value={mass:g} is negative", where)
    xx, xy, xz, yy, yz, zz = (values[k] for k in _INERTIA_KEYS)
    eig = _sym_eigenvalues([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    trace = xx + yy + zz
    tol = INERTIA_RTOL * abs(trace) + INERTIA_ATOL
    shown = " ".join(f"{k}={values[k]:g}" for k in _INERTIA_KEYS)
    if not eig[0] >= -tol:
        raise SpecError(
            field,
            at + f"<inertia> {shown} is not positive semi-definite (smallest principal moment "
            f"{eig[0]:.3g} kg m^2)",
            where,
        )
    if not 2.0 * eig[2] <= trace + tol:
        raise SpecError(
            field,
            at + f"<inertia> {shown} violates the triangle inequality of principal moments "
            f"({eig[0]:.3g} + {eig[1]:.3g} < {eig[2]:.3g}): no rigid body has it",
            where,
        )


def _check_joint_numbers(joint: ET.Element, where: str) -> None:
    name = joint.get("name")
    field, at = "urdf", f"joint '{name}': "
    try:
        _vector(joint.find("origin"), "xyz", "<origin>", (0.0, 0.0, 0.0))
        _vector(joint.find("origin"), "rpy", "<origin>", (0.0, 0.0, 0.0))
        axis = _vector(joint.find("axis"), "xyz", "<axis>", (1.0, 0.0, 0.0))
        limit = joint.find("limit")
        bounds = {}
        for attr in ("lower", "upper", "effort", "velocity"):
            if limit is not None and limit.get(attr) is not None:
                bounds[attr] = _number(limit, attr, "<limit>")
    except ValueError as exc:
        raise SpecError(field, at + str(exc), where) from None
    if bounds.get("lower", -math.inf) > bounds.get("upper", math.inf):
        shown = f"lower={bounds['lower']:g} exceeds upper={bounds['upper']:g}"
        raise SpecError(field, at + f"<limit> {shown}", where)
    if joint.get("type") != "fixed" and not any(axis):
        raise SpecError(field, at + "<axis> xyz is the zero vector", where)


def validate(root: ET.Element, used: tuple[str, ...], where: str) -> None:
    """Refuse a URDF whose model numbers are not finite or not physical, with a SpecError that
    names the link or joint and the element:

    * every joint's ``<origin>`` (omitted: identity), ``<axis>`` (omitted: x; non-zero unless the
      joint is fixed; any length: the model URDF normalises it) and ``<limit>`` numbers finite;
    * every ``<inertial>``: origin finite, a ``<mass>`` >= 0 and an ``<inertia>`` of six finite
      numbers, positive semi-definite and satisfying the triangle inequality of principal moments
      (both to :data:`INERTIA_RTOL` of its trace plus :data:`INERTIA_ATOL`);
    * every joint in ``used`` moves a subtree of positive total mass, and when nothing below it
      moves, its child link has an ``<inertial>`` of its own (a massless link between two joints,
      or a massless tool fixed to a link, is fine).
    """
    link: ET.Element | None
    for link in root.findall("link"):
        _check_inertial(link, where)
    all_joints = root.findall("joint")
    for joint in all_joints:
        _check_joint_numbers(joint, where)
    children: dict[str, list[UrdfJoint]] = {}
    for j in joints(root):
        children.setdefault(j.parent, []).append(j)
    by_name = {str(el.get("name")): el for el in root.findall("link")}
    for j in joints(root):
        for role, link_name in (("parent", j.parent), ("child", j.child)):
            if link_name and link_name not in by_name:
                raise SpecError(
                    "urdf",
                    f"joint '{j.name}': its {role} link '{cut(link_name)}' is not a link of the "
                    "URDF",
                    where,
                )
        if j.name not in used:
            continue
        mass, moves_below, todo = 0.0, False, [j.child]
        while todo:
            name = todo.pop()
            if name in by_name:
                mass += _inertial_mass(by_name[name])
            for c in children.get(name, []):
                moves_below = moves_below or c.name in used
                todo.append(c.child)
        field, at = "urdf", f"joint '{j.name}' "
        if not mass > 0:
            raise SpecError(
                field,
                at + f"moves link '{j.child}' and what hangs below it, which have no mass (every "
                "<inertial> below it is absent or has mass 0): M(q) would be singular",
                where,
            )
        link = by_name.get(j.child)
        if not moves_below and link is not None and link.find("inertial") is None:
            raise SpecError(
                field,
                at + f"moves link '{j.child}', which has no <inertial> (give the link its mass and "
                "inertia; a massless tool link belongs on a fixed joint below it)",
                where,
            )


def _axis_to_normalise(joint: ET.Element) -> list[float] | None:
    """The unit axis of a movable ``joint`` whose ``<axis>`` is not unit length (else None)."""
    axis_el = joint.find("axis")
    if axis_el is None or joint.get("type") == "fixed":
        return None
    axis = _floats3(axis_el.get("xyz"), (1.0, 0.0, 0.0))
    norm = math.sqrt(sum(a * a for a in axis))
    if abs(norm - 1.0) <= 1e-12:
        return None
    return [a / norm for a in axis]


def needs_preparation(root: ET.Element, locked: dict[str, float]) -> bool:
    """Whether :func:`prepare_text` would change the model (else the file is used as it is)."""
    if locked or any(el.tag in DROPPED_ELEMENTS for el in root.iter()):
        return True
    if any(j.type == "continuous" for j in joints(root)):
        return True
    if any(_axis_to_normalise(j) is not None for j in root.findall("joint")):
        return True
    if _extra_dynamics(root):
        return True
    compiler = root.find("mujoco/compiler")
    return compiler is None or any(compiler.get(k) != v for k, v in _COMPILER.items())


def prepare_text(root: ET.Element, locked: dict[str, float], where: str) -> str:
    """The model URDF text (module docstring) from a parsed URDF; ``root`` is left unchanged."""
    root = ET.fromstring(ET.tostring(root))
    for parent in root.iter():
        for child in [c for c in parent if c.tag in DROPPED_ELEMENTS or c.tag == "mujoco"]:
            parent.remove(child)
    for dyn in _extra_dynamics(root):
        for key in [k for k in dyn.attrib if k not in DYNAMICS_ATTRIBUTES]:
            del dyn.attrib[key]
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name in locked:
            _lock(joint, float(locked[name]), where)
            continue
        unit = _axis_to_normalise(joint)
        axis = joint.find("axis")
        if unit is not None and axis is not None:  # a unit to write means an <axis> was read
            axis.set("xyz", " ".join(_num(v) for v in unit))
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
            limit.set("lower", _num(-CONTINUOUS_LIMIT))
            limit.set("upper", _num(CONTINUOUS_LIMIT))
    mj = ET.Element("mujoco")
    ET.SubElement(mj, "compiler", dict(_COMPILER))
    root.insert(0, mj)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


@contextmanager
def native_output_captured() -> Iterator[list[str]]:
    """Redirect file descriptors 1 and 2 to a temporary file for the block (what C and C++
    libraries print there, e.g. urdfdom's console lines inside Pinocchio's URDF parser); the
    lines printed are appended to the yielded list when the block ends."""
    lines: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            try:
                yield lines
            finally:
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
                tmp.seek(0)
                lines.extend(tmp.read().decode("utf-8", "replace").splitlines())
    finally:
        for fd in saved:
            os.close(fd)


def cache_dir() -> Path:
    """Where prepared model URDFs are kept: ``$PHFORCE_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/phforce`` (default ``~/.cache/phforce``)."""
    env = os.environ.get("PHFORCE_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "phforce"


def model_urdf(source: Path, used: tuple[str, ...], locked: dict[str, float], where: str) -> Path:
    """The model URDF of ``source`` with ``locked`` joints: ``source`` itself when it needs no
    preparation, else a content-addressed file in :func:`cache_dir` (written once, atomically)."""
    root = read(source, where)
    check_joint_use(root, used, locked, where)
    validate(root, used, where)
    if not needs_preparation(root, locked):
        return source
    text = prepare_text(root, locked, where)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    target = cache_dir() / "urdf" / f"{source.stem}-{digest}.urdf"
    if target.is_file() and target.read_text() == text:
        return target
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, target)
    except OSError as exc:
        raise SpecError(
            "urdf",
            f"cannot write the prepared model URDF into {target.parent} ({exc.strerror}); set "
            "PHFORCE_CACHE_DIR to a writable folder",
            where,
        ) from None
    return target
