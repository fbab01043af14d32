"""``phforce new``: a spec and a vendored URDF for a robot phforce does not ship.

From a raw URDF (ROS/Gazebo style: meshes, ``<transmission>`` blocks, gripper joints, continuous
joints) and the name of the link to regulate force at, :func:`new_robot` writes

* ``DIR/NAME.urdf``: the URDF with visuals, collisions, meshes, materials, gazebo and
  transmission elements removed, continuous joints made revolute, a ``<mujoco>`` compiler block
  (phforce/core/model_urdf.py), and, when the ``--ee`` link carries mass, a massless tool link
  ``<ee>_tool`` on a fixed joint at the ee link's origin plus ``tool_offset`` (the force sensor
  sits between the ee link and the tool); every kinematic and inertial number is unchanged;
* ``DIR/NAME.toml``: a spec that passes ``phforce verify`` and ``phforce simulate`` as written,
  with every choice below commented in the file.

Choices (each printed, with the reason):

* joints: the movable joints on the path from ``base`` (default: the URDF's root link) to
  ``ee``; every other movable joint is locked (at 0, clamped into its limits, or the ``lock``
  value);
* task: the authorable task kind (phforce/tasks/, :attr:`TaskKind.authorable`) whose
  ``default_joints`` is the joint count (a ``redundant`` one for more joints), or the one given;
  its ``default_constrained`` coordinate (or another of its ``constrainable`` ones), pulled by
  a spring along the kind's :meth:`~TaskKind.authoring_direction`; a kind with an anchor places
  it 0.22 m behind the seed's tool position along that direction (an elastic chain);
* self-motion coordinates (a redundant arm: more joints than a pose task's six): among the
  candidates (every joint's angle; for 7 joints and a pose task the elbow's swivel angle, with
  the 2nd, 4th and 6th joints' child links as shoulder, elbow and wrist, its reference the
  base's z made perpendicular to the seed's shoulder-wrist line), greedily the one that
  keeps the largest cond(J) of the completed Jacobian lowest over the workspace box, then the
  next; the comparison is printed;
* seed configuration: the lowest cond(J) of :data:`SEED_SAMPLES` random configurations inside
  the joint limits (cond of the geometric Jacobian rows of the task; the pose task's reference
  orientation is the seed's, so the rotation-vector chart is centred there);
* workspace box: the seed +- a half-width, halved from :data:`BOX_HALF_WIDTH` rad until the
  box's cond(J) stays within :data:`BOX_COND_GROWTH` x the seed's; ``cond_J_max`` is 10 x the
  box's largest;
* force target f*: at most 10 N, and at most a quarter of what the weakest joint has left after
  gravity at the seed (from the URDF efforts); the simulated spring stretches 2 cm at f*;
* gains: the paper's kf = 25, kpi = 0.05, ksigma = 25; ks per group (positions N/m, rotations
  N m/rad), each as large as 500 allows with the group's natural frequency
  sqrt(ks lambda_max(A_group)) at most :data:`OMEGA_H_MAX` / period, and kf lowered likewise for
  the environment's (kf + 1) k;
* joint damping B: the URDF's ``<dynamics damping>``, else :data:`DAMPING_TIME_CONSTANT_S`
  relative to each joint's own inertia M_ii at the seed (a guess: measure your robot's).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from phforce import tasks
from phforce.core import estimator_kinds, model_urdf
from phforce.core.errors import PhforceError, SpecError
from phforce.core.spec import TOOL_MASS_FRACTION
from phforce.tasks.base import toml_list

SEED_SAMPLES = 4000
BOX_HALF_WIDTH = 0.3
BOX_COND_GROWTH = 3.0
OMEGA_H_MAX = 0.3
DAMPING_TIME_CONSTANT_S = 0.1
SPRING_STRETCH_M = 0.02
MAX_FORCE_N = 10.0
_WHERE = "phforce new"


@dataclass
class NewResult:
    """What :func:`new_robot` wrote and chose: the files and one line per choice."""

    spec_path: Path
    urdf_path: Path
    choices: list[tuple[str, str, str]] = field(default_factory=list)  # (what, value, why)


def _fmt(values: np.ndarray | list[float], digits: int = 4) -> str:
    return "[" + ", ".join(f"{float(v):.{digits}g}" for v in values) + "]"


def _limits(root: ET.Element, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = [], []
    by = {j.get("name"): j for j in root.findall("joint")}
    for n in names:
        lim = by[n].find("limit")
        a = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
        b = float(lim.get("upper", "inf")) if lim is not None else math.inf
        if by[n].get("type") == "continuous" or not a < b:
            a, b = -math.pi, math.pi
        lo.append(max(a, -math.pi))
        hi.append(min(b, math.pi))
    return np.array(lo), np.array(hi)


def _damping(root: ET.Element, names: list[str]) -> list[float]:
    by = {j.get("name"): j for j in root.findall("joint")}
    out = []
    for n in names:
        dyn = by[n].find("dynamics")
        out.append(float(dyn.get("damping", "0")) if dyn is not None else 0.0)
    return out


class _Kinematics:
    """Pinocchio model of the locked model URDF: task Jacobian rows, M, g at a configuration."""

    def __init__(
        self, text: str, joints: list[str], base: str, ee: str, task: tasks.TaskKind
    ) -> None:
        import pinocchio as pin

        self.pin = pin
        self.text = text
        self.model = pin.buildModelFromXML(text)
        self.data = self.model.createData()
        if self.model.nv != len(joints):
            raise PhforceError(
                f"the model moves {self.model.nv} joints, the spec {len(joints)}: lock the others"
            )
        self.iq = [self.model.joints[self.model.getJointId(j)].idx_q for j in joints]
        self.iv = [self.model.joints[self.model.getJointId(j)].idx_v for j in joints]
        self.ee = self.model.getFrameId(ee, pin.FrameType.BODY)
        self.base = self.model.getFrameId(base, pin.FrameType.BODY)
        self.task = task
        #: the chosen self-motion coordinates (:meth:`self_motion` entries), rows after the task's
        self.extra: list[tuple[str, ...]] = []

    def _q(self, q: np.ndarray) -> np.ndarray:
        qf = self.pin.neutral(self.model)
        qf[self.iq] = q
        return qf

    def frame(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool position, rotation and geometric Jacobian [Jv; Jw] (base frame, spec joints)."""
        pin, model, data = self.pin, self.model, self.data
        qf = self._q(q)
        pin.computeJointJacobians(model, data, qf)
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, self.ee, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        jac = jac[:, self.iv]
        rb = data.oMf[self.base].rotation
        pos = rb.T @ (data.oMf[self.ee].translation - data.oMf[self.base].translation)
        rot = rb.T @ data.oMf[self.ee].rotation
        jg = np.vstack([rb.T @ jac[:3], rb.T @ jac[3:]])
        return pos, rot, jg

    def links(self, q: np.ndarray, names: tuple[str, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Origin and linear Jacobian (base frame, spec joints) of each link in ``names``."""
        pin, model, data = self.pin, self.model, self.data
        pin.computeJointJacobians(model, data, self._q(q))
        pin.updateFramePlacements(model, data)
        rb, pb = data.oMf[self.base].rotation, data.oMf[self.base].translation
        out = []
        for name in names:
            fid = model.getFrameId(name, pin.FrameType.BODY)
            jac = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            out.append((rb.T @ (data.oMf[fid].translation - pb), rb.T @ jac[:3, self.iv]))
        return out

    def self_motion(self, q: np.ndarray, entry: tuple[str, ...]) -> tuple[float, np.ndarray]:
        """Value and J row of a self-motion candidate: ``("joint", index)`` or
        ``("swivel", shoulder, elbow, wrist, reference axis as "x y z")``."""
        from phforce.reference.model import swivel_jet

        row = np.zeros(len(self.iv))
        if entry[0] == "joint":
            k = int(entry[1])
            row[k] = 1.0
            return float(q[k]), row
        pts = self.links(q, entry[1:4])
        psi = swivel_jet(np.concatenate([p for p, _ in pts]), np.fromstring(entry[4], sep=" "))
        return psi.v, psi.g @ np.vstack([j for _, j in pts])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The rows of the geometric Jacobian the task uses (TaskKind.authoring_rows), then the
        self-motion coordinates' rows."""
        _, _, jg = self.frame(q)
        rows = self.task.authoring_rows(jg)
        if not self.extra:
            return rows
        return np.vstack([rows] + [self.self_motion(q, e)[1] for e in self.extra])

    def cond(self, q: np.ndarray) -> float:
        """cond_2 of :meth:`jacobian` (inf when singular)."""
        return _cond(self.jacobian(q))

    def mass(self, q: np.ndarray) -> np.ndarray:
        """M(q) of the spec's joints (their order)."""
        M = self.pin.crba(self.model, self.data, self._q(q))
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(self.iv, self.iv)]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) of the spec's joints."""
        return self.pin.computeGeneralizedGravity(self.model, self.data, self._q(q))[self.iv]


def _choose_self_motion(
    kin: _Kinematics,
    joints: list[str],
    q_seed: np.ndarray,
    qs: np.ndarray,
    count: int,
    choices: list[tuple[str, str, str]],
) -> tuple[list[str], tuple[str, str, str, np.ndarray] | None]:
    """Pick ``count`` self-motion coordinates greedily: each time the candidate whose completed
    Jacobian has the lowest largest cond over the seed and the box samples ``qs``. Sets
    ``kin.extra``; returns the spec names and the swivel table (None when not chosen)."""
    root_joints = {j.name: j for j in model_urdf.joints(ET.fromstring(kin.text))}
    cands: dict[str, tuple[str, ...]] = {
        f"joint:{j}": ("joint", str(i)) for i, j in enumerate(joints)
    }
    swivel = None
    if len(joints) == kin.task.dimension + 1 == 7:  # one redundant joint of a 6-D task
        sh, el, wr = (root_joints[joints[i]].child for i in (1, 3, 5))
        (ps, _), (_, _), (pw, _) = kin.links(q_seed, (sh, el, wr))
        u = (pw - ps) / np.linalg.norm(pw - ps)
        # the reference: "up" (the base's z) made perpendicular to the seed's shoulder-wrist
        # line, so that the line stays far from it near the seed (x when the line is vertical)
        up = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        axis = up - (up @ u) * u
        axis = np.round(axis / np.linalg.norm(axis), 4)
        cands["swivel"] = ("swivel", sh, el, wr, " ".join(repr(float(v)) for v in axis))
        swivel = (sh, el, wr, axis)
    configs = np.vstack([q_seed[None], qs])
    chosen: list[str] = []
    for _ in range(count):
        scores = {}
        for name, entry in cands.items():
            if name in chosen:
                continue
            kin.extra = [cands[c] for c in chosen] + [entry]
            scores[name] = max(kin.cond(q) for q in configs)
        best = min(scores, key=lambda c: (scores[c], c))
        chosen.append(best)
        ranked = sorted(scores, key=lambda c: (scores[c], c))
        table = ", ".join(f"{c} {scores[c]:.3g}" for c in ranked)
        choices.append(("task.self_motion", best, f"largest cond(J) over the workspace: {table}"))
    kin.extra = [cands[c] for c in chosen]
    if not all(math.isfinite(kin.cond(q)) for q in configs[:1]):
        raise PhforceError("no self-motion coordinate completes the task to an invertible J")
    return chosen, (swivel if "swivel" in chosen else None)


def _cond(j: np.ndarray) -> float:
    s = np.linalg.svd(j, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 1e-12 else math.inf


def authorable_kind(task: str) -> tasks.TaskKind:
    """The registered kind ``task`` if ``phforce new`` writes it: SpecError on ``task.type`` for
    an unknown kind, PhforceError naming a kind it does not write."""
    kind = tasks.get(task, _WHERE)
    if not kind.authorable:
        raise kind.not_authorable()
    return kind


def default_kind(n: int) -> tasks.TaskKind:
    """The kind written for an arm of ``n`` joints: the authorable kind whose ``default_joints``
    is n, else the redundant one with the largest ``default_joints`` below n."""
    counts = tasks.default_joint_counts()
    for name, count in counts.items():  # the largest count first
        if count == n or (count < n and tasks.get(name).redundant):
            return tasks.get(name)
    shown = ", ".join(f"{name}: {count}" for name, count in counts.items())
    raise SpecError("task.type", f"{n} joints: give --task ({shown})", _WHERE)


def new_robot(
    urdf: Path,
    name: str,
    ee: str,
    *,
    base: str | None = None,
    joints: list[str] | None = None,
    lock: dict[str, float] | None = None,
    tool_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    task: str | None = None,
    constrained: list[str] | None = None,
    period_s: float = 1e-3,
    out_dir: Path | None = None,
    seed: int = 0,
) -> NewResult:
    """Write ``out_dir/name.toml`` and ``out_dir/name.urdf`` for the raw URDF ``urdf`` (module
    docstring); returns the paths and the choices made."""
    given = authorable_kind(task) if task is not None else None
    if not name.isidentifier() or not name.isascii():
        raise SpecError("name", f"'{name}' is not a C identifier (letters, digits, _)", _WHERE)
    if not (math.isfinite(period_s) and period_s > 0):
        raise SpecError("servo.period_s", f"must be > 0, got {period_s}", _WHERE)
    out_dir = Path(out_dir) if out_dir is not None else Path(name)
    raw_root = model_urdf.read(Path(urdf), _WHERE)
    links = model_urdf.links(raw_root)
    for key, link in (("ee_frame", ee), ("base_frame", base)):
        if link is not None and link not in links:
            shown = ", ".join(links)
            raise SpecError(key, f"'{link}' is not a link of {urdf} (links: {shown})", _WHERE)
    choices: list[tuple[str, str, str]] = []
    if base is None:
        base = model_urdf.root_link(raw_root)
        choices.append(("base_frame", base, "the URDF's root link"))
    path = model_urdf.chain(raw_root, base, ee)
    movable = [j for j in model_urdf.joints(raw_root) if j.type in model_urdf.ONE_DOF_TYPES]
    if joints is None:
        joints = [j.name for j in path if j.type in model_urdf.ONE_DOF_TYPES]
        choices.append(("joints", ", ".join(joints), f"the movable joints from {base} to {ee}"))
    revolute = [m.name for m in movable if m.type != "prismatic"]
    j: str | model_urdf.UrdfJoint
    for i, j in enumerate(joints):
        if j not in revolute:
            raise SpecError(
                f"joints[{i}]",
                f"'{j}' is not a revolute joint of {urdf} ({', '.join(revolute)})",
                _WHERE,
            )
    lock = dict(lock or {})
    for j in lock:
        if j not in {m.name for m in movable}:
            raise SpecError(f"locked.{j}", f"no movable joint '{j}' in {urdf}", _WHERE)
    for j in movable:
        if j.name in joints or j.name in lock:
            continue
        lo, hi = _limits(raw_root, [j.name])
        lock[j.name] = float(min(max(0.0, lo[0]), hi[0]))
    if lock:
        choices.append(
            ("locked", ", ".join(f"{k} = {v:g}" for k, v in lock.items()),
             "movable joints the task does not use (given by --lock, else 0 within limits)")
        )  # fmt: skip
    n = len(joints)
    kind = given if given is not None else default_kind(n)
    if given is None:
        redundant = " (redundant)" if n > kind.dimension else ""
        choices.append(("task", kind.name, f"{n} joints{redundant}"))
    task, dim = kind.name, kind.dimension
    if dim > n or (dim < n and not kind.redundant):
        hint = "" if dim > n else " (give --joints for a subset of them)"
        raise SpecError(
            "task.type", f"task '{task}' has {dim} coordinates, the arm {n} joints{hint}", _WHERE
        )
    constrained = list(constrained or kind.default_constrained)
    allowed = kind.constrainable
    if len(constrained) != 1 or constrained[0] not in allowed:
        raise SpecError(
            "task.constrained",
            f"phforce new writes one constrained coordinate among {', '.join(allowed)} (the "
            f"simulated spring's); got {constrained}: edit the written spec for more",
            _WHERE,
        )

    # the vendored URDF: prepared, plus a massless tool link when the ee link carries mass
    locked_root = ET.fromstring(model_urdf.prepare_text(raw_root, lock, _WHERE))
    vend = ET.fromstring(ET.tostring(raw_root))
    ee_frame = ee
    ee_mass = model_urdf.link_mass(locked_root, ee)
    total = model_urdf.total_mass(locked_root)
    if not ee_mass <= TOOL_MASS_FRACTION * total or any(tool_offset):
        ee_frame = f"{ee}_tool"
        if ee_frame in links:
            raise SpecError("ee_frame", f"the URDF already has a link '{ee_frame}'", _WHERE)
        ET.SubElement(vend, "link", {"name": ee_frame})
        joint = ET.SubElement(vend, "joint", {"name": f"{ee_frame}_joint", "type": "fixed"})
        ET.SubElement(joint, "parent", {"link": ee})
        ET.SubElement(joint, "child", {"link": ee_frame})
        ET.SubElement(
            joint, "origin", {"xyz": " ".join(repr(float(v)) for v in tool_offset), "rpy": "0 0 0"}
        )
        choices.append(
            ("ee_frame", ee_frame,
             f"{ee} carries {ee_mass:.3g} kg: a massless tool link at its origin + "
             f"{_fmt(list(tool_offset))} m, the force sensor between them")
        )  # fmt: skip
    vend_text = model_urdf.prepare_text(vend, {}, _WHERE)
    model_text = model_urdf.prepare_text(vend, lock, _WHERE)

    kin = _Kinematics(model_text, joints, base, ee_frame, kind)
    lo, hi = _limits(raw_root, joints)
    rng = np.random.default_rng(seed)
    margin = 0.1 * (hi - lo)
    cands = rng.uniform(lo + margin, hi - margin, size=(SEED_SAMPLES, n))
    conds = np.array([kin.cond(q) for q in cands])
    q_seed = cands[int(np.argmin(conds))]
    c_seed = float(conds.min())
    if not math.isfinite(c_seed):
        raise PhforceError(f"the task's Jacobian is singular at every sampled configuration ({ee})")
    choices.append(("q_seed", _fmt(q_seed), f"lowest cond(J) = {c_seed:.3g} of {SEED_SAMPLES} "
                    "random configurations within the joint limits"))  # fmt: skip

    half = BOX_HALF_WIDTH
    box_rng = np.random.default_rng(seed + 1)
    while True:
        q_min, q_max = np.maximum(q_seed - half, lo), np.minimum(q_seed + half, hi)
        qs = box_rng.uniform(q_min, q_max, size=(200, n))
        box_cond = max(kin.cond(q) for q in qs)
        if box_cond <= BOX_COND_GROWTH * c_seed or half < 0.02:
            break
        half /= 2

    extra_names: list[str] = []
    swivel_table: tuple[str, str, str, np.ndarray] | None = None
    if n > dim:
        extra_names, swivel_table = _choose_self_motion(kin, joints, q_seed, qs, n - dim, choices)

    pos, rot, jg = kin.frame(q_seed)
    M, grav = kin.mass(q_seed), kin.gravity(q_seed)
    efforts = {j.name: j.effort for j in model_urdf.joints(raw_root)}
    tau_max = np.array([efforts.get(j, 0.0) for j in joints])
    if not np.all(tau_max > 0):
        missing = [j for j, t in zip(joints, tau_max, strict=True) if not t > 0]
        raise SpecError(
            "safety.tau_max", f"the URDF gives joints {', '.join(missing)} no effort limit", _WHERE
        )
    # the constrained direction: a position axis, or from an anchor to the tool (the chain)
    direction = kind.authoring_direction(constrained[0])
    anchor = kind.authoring_anchor(pos, direction, SPRING_STRETCH_M + 0.2)
    j_r = direction @ jg[:3]
    spare = tau_max - np.abs(grav)
    if np.any(spare <= 0):
        raise PhforceError(
            f"at the seed configuration gravity needs more torque than the URDF's efforts allow "
            f"({_fmt(np.abs(grav))} vs {_fmt(tau_max)} N m)"
        )
    reach = [s / abs(j) for s, j in zip(spare, j_r, strict=True) if abs(j) > 1e-6]
    f_star = float(f"{min(MAX_FORCE_N, 0.25 * min(reach)):.2g}")
    stiffness = f_star / SPRING_STRETCH_M
    choices.append(("targets.f", f"{f_star:g} N", "at most 10 N and a quarter of the weakest "
                    "joint's spare torque after gravity"))  # fmt: skip

    # gains: ks, kf bounded by the sampled-data frequency rule
    def task_jacobian(q: np.ndarray) -> np.ndarray:
        """J of the task's own chart at q (about the anchor; the rotation rows at the seed's
        R_ref), then the self-motion rows."""
        p, _, jq = kin.frame(q)
        rows = kind.authoring_jacobian(p, jq, anchor)
        if not kin.extra:
            return rows
        return np.vstack([rows] + [kin.self_motion(q, e)[1] for e in kin.extra])

    box_cond = max(_cond(task_jacobian(q)) for q in qs)
    choices.append(("workspace", f"q_seed +- {half:.3g} rad", f"cond(J) <= {box_cond:.3g} there"))
    cond_limit = float(f"{max(100.0, 10 * box_cond):.2g}")
    jx = task_jacobian(q_seed)
    A = jx @ np.linalg.solve(M, jx.T)
    coords = list(kind.coordinates) + extra_names
    r_idx = [coords.index(c) for c in constrained]
    s_idx = [i for i in range(len(A)) if i not in r_idx]
    w_max = OMEGA_H_MAX / period_s
    groups = {
        group: [
            i
            for i in s_idx
            if (coords[i] in kind.angular or coords[i] in extra_names) == (group == "rotation")
        ]  # fmt: skip
        for group in ("position", "rotation")
    }
    ks_groups = {}
    for group, idx in groups.items():
        if idx:
            lam = float(np.linalg.eigvalsh(A[np.ix_(idx, idx)]).max())
            ks_groups[group] = float(f"{min(500.0, w_max**2 / lam):.2g}") if lam > 0 else 500.0
    ks_text = (
        repr(next(iter(ks_groups.values())))
        if len(ks_groups) == 1
        else "{ " + ", ".join(f"{k} = {v!r}" for k, v in ks_groups.items()) + " }"
    )
    lam_r = float(np.linalg.eigvalsh(A[np.ix_(r_idx, r_idx)]).max())
    kf = float(f"{max(1.0, min(25.0, w_max**2 / (stiffness * lam_r) - 1)):.2g}")
    choices.append(("gains", f"kf = {kf:g}, ks = {ks_text}, kpi = 0.05, ksigma = 25",
                    f"natural frequencies <= {OMEGA_H_MAX:g}/period (free) and "
                    f"{OMEGA_H_MAX:g}/period (force)"))  # fmt: skip

    urdf_damping = _damping(raw_root, joints)
    damping = [
        b if b > 0 else float(f"{max(M[i, i] / DAMPING_TIME_CONSTANT_S, 1e-3):.2g}")
        for i, b in enumerate(urdf_damping)
    ]
    if not all(b > 0 for b in urdf_damping):
        choices.append(
            (
                "dynamics.damping",
                _fmt(damping),
                "no <dynamics damping> in the URDF: "
                f"M_ii / {DAMPING_TIME_CONSTANT_S:g} s at the seed (measure yours)",
            )
        )

    # targets and scenario
    natural = kind.authoring_values(pos, anchor)
    s_star = [natural[c] for c in kind.coordinates if c not in constrained]
    s_star += [kin.self_motion(q_seed, e)[0] for e in kin.extra]
    r_value = float(natural[constrained[0]])
    rest_length = r_value - f_star / stiffness

    lines = [
        f"# {name}: written by `phforce new` from {Path(urdf).name}. Every value below was chosen",
        "# by `phforce new` (the reason is beside it); check them against your robot.",
        f'name = "{name}"',
        f'urdf = "{name}.urdf"',
        "joints = [" + ", ".join(f'"{j}"' for j in joints) + "]",
        f'base_frame = "{base}"',
        f'ee_frame = "{ee_frame}"',
    ]
    if lock:
        lines.append(
            "locked = { " + ", ".join(f"{k} = {v!r}" for k, v in lock.items()) + " }"
            "  # joints held fixed (rad or m)"
        )
    lines += ["", "[task]", f'type = "{task}"',
              "constrained = [" + ", ".join(f'"{c}"' for c in constrained) + "]"]  # fmt: skip
    lines += kind.authoring_task_lines(anchor, rot)
    if extra_names:
        lines.append("self_motion = [" + ", ".join(f'"{c}"' for c in extra_names) + "]"
                     "  # completes the redundant arm's task (lowest cond(J))")  # fmt: skip
    if swivel_table is not None:
        sh, el, wr, axis = swivel_table
        lines += ["", "[task.swivel]  # the elbow's swivel angle about the shoulder-wrist line",
                  f'shoulder = "{sh}"', f'elbow = "{el}"', f'wrist = "{wr}"',
                  f"reference = {toml_list(axis)}  # psi = 0: the elbow on its side"]  # fmt: skip
    lines += [
        "", "[dynamics]", f"damping = {toml_list(damping)}  # B, N m s/rad",
        "", "[gains]", f"kf = {kf!r}", f"ks = {ks_text}  # N/m, N m/rad", "kpi = 0.05",
        "ksigma = 25.0",
        "", "[targets]", f"f = [{f_star!r}]", f"s = {toml_list(s_star)}",
        "", "[servo]", f"period_s = {period_s!r}",
        f"fdot_cutoff_hz = {estimator_kinds.default('fdot_cutoff_hz')!r}",
        "", "[workspace]", f"q_min = {toml_list(q_min)}", f"q_max = {toml_list(q_max)}",
        f"q_seed = {toml_list(q_seed)}",
        "", "[safety]", f"cond_J_max = {cond_limit!r}  # 10 x the workspace's largest cond(J)",
        "", "[monitor]  # the controller's own estimate of the environment (reaches the C)",
        f"stiffness = [{stiffness!r}]  # k_hat, N/m",
        "", "[environment]  # simulation only: a spring along the constrained coordinate",
        f"stiffness = {stiffness!r}", f"rest_length = {round(rest_length, 6)!r}",
        "", "[simulation]", "duration_s = 10.0", "physics_dt_s = " + repr(min(period_s, 1e-3)),
        f"force_offset = [{round(0.4 * f_star, 6)!r}]",
        "push_time_s = 5.0", "push_duration_s = 0.05",
        f"push_force = {toml_list([2 * f_star, 2 * f_star, 0.0])}",
    ]  # fmt: skip
    out_dir.mkdir(parents=True, exist_ok=True)
    urdf_path = out_dir / f"{name}.urdf"
    spec_path = out_dir / f"{name}.toml"
    urdf_path.write_text(vend_text)
    spec_path.write_text("\n".join(lines) + "\n")
    return NewResult(spec_path, urdf_path, choices)
