"""Vendor the shipped arms' URDFs from example-robot-data into ``phforce/robots/<name>/``.

The shipped specs reference a URDF next to them (``urdf = "ur5.urdf"``), so nothing is looked up
or downloaded at run time and the spec digest covers the exact model. The vendored files are
derived from the upstream ones by a fixed, reproducible transformation, :func:`vendor_text`:

* ``<visual>``, ``<collision>``, ``<material>``, ``<gazebo>`` and ``<transmission>`` elements are
  removed (phforce needs kinematics and inertias only; the meshes they point to are not copied,
  MuJoCo would otherwise try to load them, and contacts are disabled in the plant anyway);
* a ``<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="false"/>``
  block is added, so that MuJoCo keeps the fixed end-effector and base links as bodies and does
  not alter inertias (see :func:`phforce.sim.plant.check_model_consistency`);
* optionally, ``continuous`` joints become ``revolute`` with the upstream limits (Pinocchio
  models a continuous joint with nq = 2, cos/sin, while phforce's joint vector is one angle per
  joint; the limits are +-2 pi upstream already, so the reachable set is unchanged);
* optionally, a massless tool link on a fixed joint at a link's origin (where the upstream
  flange link carries a hand rigidly attached below it, the force sensor sits between them);
* every kinematic and inertial number is copied verbatim (element order and attribute values
  are kept; only whitespace and comments change).

Upstream: the example-robot-data package (BSD-3-Clause, LAAS-CNRS and others), version
:data:`EXAMPLE_ROBOT_DATA_VERSION`; each robot's own license is recorded in the file header and
in ``phforce/robots/<name>/README.md``. Re-vendor with
``python -m phforce.core.urdf_vendor [--source DIR]`` where DIR is example-robot-data's ``robots/``
folder (found automatically when the ``example-robot-data`` wheel is installed).

This module uses the standard library only.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from phforce.core.errors import PhforceError

EXAMPLE_ROBOT_DATA_VERSION = "6.0.0"
ROBOTS_DIR = Path(__file__).resolve().parents[1] / "robots"
_DROP = ("visual", "collision", "material", "gazebo", "transmission")


@dataclass(frozen=True)
class VendoredRobot:
    """One URDF taken from example-robot-data: where from, where to, which license, what changes."""

    name: str
    upstream: str  # path below example-robot-data's robots/ folder
    origin: str  # the upstream project of the description
    license: str
    continuous_to_revolute: bool = False
    #: (parent link, new link): a massless tool link fixed at the parent link's origin
    tool_link: tuple[str, str] | None = None


ROBOTS = (
    VendoredRobot(
        name="ur5",
        upstream="ur_description/urdf/ur5_robot.urdf",
        origin="ros-industrial/universal_robot, kinetic-devel, ur_description",
        license="BSD (ur_description); example-robot-data BSD-3-Clause",
    ),
    VendoredRobot(
        name="jaco2",
        upstream="kinova_description/robots/kinova.urdf",
        origin="Kinovarobotics/kinova-ros, melodic-devel, kinova_description (j2s6s200)",
        license="BSD (kinova_description); example-robot-data BSD-3-Clause",
        continuous_to_revolute=True,
    ),
    VendoredRobot(
        name="panda",
        upstream="panda_description/urdf/panda.urdf",
        origin="frankaemika/franka_ros, noetic-devel, franka_description",
        license="Apache-2.0 (franka_description); example-robot-data BSD-3-Clause",
        tool_link=("panda_link8", "panda_tool"),
    ),
)


def vendor_text(source: str, robot: VendoredRobot) -> str:
    """The vendored URDF text for ``robot`` from the upstream URDF text ``source``."""
    try:
        root = ET.fromstring(source)
    except ET.ParseError as exc:
        raise PhforceError(f"{robot.upstream}: not valid XML: {exc}") from None
    if root.tag != "robot":
        raise PhforceError(f"{robot.upstream}: the root element is <{root.tag}>, not <robot>")
    parent: ET.Element | str
    for parent in root.iter():
        for child in [c for c in parent if c.tag in _DROP]:
            parent.remove(child)
    changed = []
    if robot.continuous_to_revolute:
        for joint in root.iter("joint"):
            if joint.get("type") == "continuous":
                limit = joint.find("limit")
                if limit is None or limit.get("lower") is None or limit.get("upper") is None:
                    raise PhforceError(
                        f"{robot.upstream}: continuous joint '{joint.get('name')}' has no "
                        "lower/upper limit to keep"
                    )
                joint.set("type", "revolute")
                changed.append(str(joint.get("name")))
    if robot.tool_link is not None:
        parent, name = robot.tool_link
        if parent not in [link.get("name") for link in root.iter("link")]:
            raise PhforceError(f"{robot.upstream}: no link '{parent}' for the tool link")
        ET.SubElement(root, "link", {"name": name})
        joint = ET.SubElement(root, "joint", {"name": f"{name}_joint", "type": "fixed"})
        ET.SubElement(joint, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
        ET.SubElement(joint, "parent", {"link": parent})
        ET.SubElement(joint, "child", {"link": name})
        changed_tool = f"a massless tool link '{name}' added at the origin of '{parent}';"
    else:
        changed_tool = ""
    mj = ET.Element("mujoco")
    ET.SubElement(
        mj,
        "compiler",
        {"discardvisual": "true", "fusestatic": "false", "balanceinertia": "false"},
    )
    root.insert(0, mj)
    ET.indent(root, space="  ")
    lines = [
        f"phforce: {robot.name}, vendored by phforce/core/urdf_vendor.py from example-robot-data "
        f"{EXAMPLE_ROBOT_DATA_VERSION}, robots/{robot.upstream}",
        f"upstream: {robot.origin}",
        f"license: {robot.license}",
        "changes: visual, collision, material, gazebo and transmission elements removed; MuJoCo",
        "compiler block added (fusestatic=false, balanceinertia=false);",
    ]
    if changed_tool:
        lines.append(changed_tool)
    if changed:
        lines.append(
            "continuous joints made revolute with their upstream limits: " + ", ".join(changed)
        )
    lines.append(
        "kinematic and inertial values are unchanged. Regenerate: "
        "python -m phforce.core.urdf_vendor"
    )
    comment = "\n".join("  " + line for line in lines)
    body = ET.tostring(root, encoding="unicode")
    return f'<?xml version="1.0" encoding="utf-8"?>\n<!--\n{comment}\n-->\n{body}\n'


def find_source() -> Path:
    """example-robot-data's ``robots/`` folder from the installed wheel; PhforceError if absent."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        raise PhforceError(
            "example-robot-data is not installed: `pip install "
            f"example-robot-data=={EXAMPLE_ROBOT_DATA_VERSION}` or pass --source DIR"
        ) from None
    for f in files:
        if str(f).endswith(ROBOTS[0].upstream):
            path = Path(str(f.locate()))
            return path.parents[len(Path(ROBOTS[0].upstream).parts) - 1]
    raise PhforceError("example-robot-data is installed but has no ur_description URDFs")


def vendor(source: Path, dest: Path = ROBOTS_DIR, names: list[str] | None = None) -> list[Path]:
    """Write the vendored URDFs into ``dest/<name>/<name>.urdf``; return the paths written."""
    unknown = sorted(set(names or ()) - {r.name for r in ROBOTS})
    if unknown:
        raise PhforceError(
            f"no vendored robot named {', '.join(unknown)} (known: "
            f"{', '.join(r.name for r in ROBOTS)}); for your own URDF use `phforce new URDF`"
        )
    out = []
    for robot in ROBOTS:
        if names and robot.name not in names:
            continue
        src = source / robot.upstream
        if not src.is_file():
            raise PhforceError(f"no {robot.upstream} under {source}")
        target = dest / robot.name / f"{robot.name}.urdf"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(vendor_text(src.read_text(), robot))
        out.append(target)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m phforce.core.urdf_vendor [--source DIR] [--dest DIR] [NAME ...]``."""
    p = argparse.ArgumentParser(prog="python -m phforce.core.urdf_vendor", description=__doc__)
    p.add_argument("names", nargs="*", help=f"robots ({', '.join(r.name for r in ROBOTS)})")
    p.add_argument("--source", help="example-robot-data's robots/ folder (default: the wheel's)")
    p.add_argument("--dest", default=str(ROBOTS_DIR), help="robots folder to write into")
    args = p.parse_args(argv)
    try:
        source = Path(args.source) if args.source else find_source()
        for path in vendor(source, Path(args.dest), args.names or None):
            print(f"wrote {path}")
    except PhforceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
