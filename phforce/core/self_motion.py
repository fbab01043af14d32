"""Self-motion coordinates: what completes a redundant arm's task to a square, invertible J.

The paper's construction (T = sqrtm(J M^-1 J'), pi = T J^-T p, eq 7; the closed loop of eqs
35-39) needs x(q) to be a local diffeomorphism. A 7-joint arm holding a 6-D pose has a
one-dimensional self-motion; adding coordinates that parametrise it, appended to the task's free
coordinates s and held by the ks spring like any other free coordinate, gives a square J, and
every identity and proof of the paper holds unchanged.

``[task] self_motion`` lists them, each one of:

* ``"joint:NAME"``: the angle of the spec's revolute joint NAME (rad); its J row is the unit
  row e_k, so it never loses rank by itself, but the augmented J does where the other joints'
  task rows are dependent without joint k (an algorithmic singularity);
* ``"swivel"``: the elbow's swivel (arm) angle about the shoulder-wrist line (rad), for arms
  with a spherical-like shoulder and wrist (Panda, iiwa, Gen3). With S, E, W the origins of the
  ``[task.swivel]`` links ``shoulder``, ``elbow``, ``wrist`` in the task frame, w = W - S,
  d = E - S and the reference axis a (``reference``, default z of the task frame), the angle
  between the planes (w, a) and (w, d) about w:

      psi = atan2(|w| w . (a x d), |w|^2 a . d - (a . w)(d . w))

  It is undefined where either plane is: the shoulder-wrist line parallel to the reference axis
  (w x a = 0) or the elbow on that line (w x d = 0, the arm stretched or folded). Both are
  algorithmic singularities: the arm's own Jacobian has full rank there. Choose ``reference``
  away from the directions the shoulder-wrist line takes in the workspace (psi = 0 when the
  elbow lies in the plane of w and the reference axis, on the reference's side); the workspace
  scan and the runtime's cond_2(J) guard see both singularities, since they are where the
  augmented J loses rank.

This module parses and checks the spec's entries (no symbolic work: derive/task.py builds the
CasADi chart, phforce/reference/model.py the independent NumPy one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from phforce.core.errors import SpecError, cut

#: Prefix of a joint-angle self-motion coordinate (``"joint:NAME"``).
JOINT_PREFIX = "joint:"
#: Name of the swivel-angle self-motion coordinate.
SWIVEL = "swivel"
#: Keys of the ``[task.swivel]`` table.
SWIVEL_FRAMES = ("shoulder", "elbow", "wrist")
#: The swivel angle's default reference axis (task frame).
DEFAULT_REFERENCE = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class SelfMotion:
    """One self-motion coordinate: ``kind`` "joint" (the angle of joint ``joint``, index
    ``index`` in the spec's joints) or "swivel" (the elbow's swivel angle, from the origins of
    the links ``frames`` = (shoulder, elbow, wrist), about the unit ``reference`` axis)."""

    kind: str
    joint: str = ""
    index: int = -1
    frames: tuple[str, str, str] = ("", "", "")
    reference: tuple[float, float, float] = DEFAULT_REFERENCE

    @property
    def name(self) -> str:
        """The coordinate's name among the task's free coordinates."""
        return f"{JOINT_PREFIX}{self.joint}" if self.kind == "joint" else SWIVEL


def is_self_motion(name: str) -> bool:
    """Whether a coordinate name is a self-motion coordinate's (they are all angles)."""
    return name == SWIVEL or name.startswith(JOINT_PREFIX)


def parse(
    task: dict[str, Any],
    joints: tuple[str, ...],
    joint_types: dict[str, str],
    links: list[str],
    where: str,
) -> tuple[SelfMotion, ...]:
    """``[task] self_motion`` and ``[task.swivel]`` as :class:`SelfMotion` entries (SpecError
    naming the field for anything malformed)."""
    entries = task.get("self_motion", [])
    swivel_table = task.get("swivel")
    if not isinstance(entries, list) or not all(isinstance(e, str) for e in entries):
        raise SpecError(
            "task.self_motion", 'must be a list of names ("joint:NAME" or "swivel")', where
        )
    if len(set(entries)) != len(entries):
        raise SpecError("task.self_motion", "lists a coordinate twice", where)
    out = []
    for entry in entries:
        if entry == SWIVEL:
            out.append(_swivel(swivel_table, links, where))
        elif entry.startswith(JOINT_PREFIX):
            name = entry[len(JOINT_PREFIX) :]
            if name not in joints:
                raise SpecError(
                    "task.self_motion",
                    f"'{cut(entry)}': '{cut(name)}' is not one of the spec's joints",
                    where,
                )
            if joint_types.get(name) not in ("revolute", "continuous"):
                raise SpecError(
                    "task.self_motion",
                    f"'{cut(entry)}': only a revolute joint's angle can be a self-motion "
                    f"coordinate ('{cut(name)}' is {joint_types.get(name, 'unknown')})",
                    where,
                )
            out.append(SelfMotion(kind="joint", joint=name, index=joints.index(name)))
        else:
            raise SpecError(
                "task.self_motion",
                f'\'{cut(entry)}\' is neither "joint:NAME" nor "swivel"',
                where,
            )
    if swivel_table is not None and SWIVEL not in entries:
        raise SpecError("task.swivel", 'not used (task.self_motion does not list "swivel")', where)
    return tuple(out)


def _swivel(table: Any, links: list[str], where: str) -> SelfMotion:
    """The ``[task.swivel]`` table: three distinct links and a nonzero reference axis."""
    if table is None:
        raise SpecError(
            "task.swivel",
            "missing (the swivel angle needs [task.swivel] shoulder, elbow and wrist links)",
            where,
        )
    frames = []
    for key in SWIVEL_FRAMES:
        if key not in table:
            raise SpecError(f"task.swivel.{key}", "missing", where)
        link = table[key]
        if link not in links:
            raise SpecError(f"task.swivel.{key}", f"'{cut(link)}' is not a link of the URDF",
                            where)  # fmt: skip
        frames.append(link)
    if len(set(frames)) != 3:
        raise SpecError("task.swivel", "shoulder, elbow and wrist must be three different links",
                        where)  # fmt: skip
    ref = table.get("reference", list(DEFAULT_REFERENCE))
    if (
        not isinstance(ref, list)
        or len(ref) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in ref)
    ):
        raise SpecError("task.swivel.reference", "must be a list of 3 numbers", where)
    norm = math.sqrt(sum(float(v) * float(v) for v in ref))
    if not (math.isfinite(norm) and norm > 1e-9):
        raise SpecError("task.swivel.reference", "must be a finite, nonzero axis", where)
    unit = tuple(float(v) / norm for v in ref)
    return SelfMotion(
        kind="swivel",
        frames=(frames[0], frames[1], frames[2]),
        reference=(unit[0], unit[1], unit[2]),
    )
