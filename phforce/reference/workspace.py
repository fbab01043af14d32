"""Singularity scan of a spec's declared joint region ([workspace] q_min, q_max).

phforce needs the task Jacobian J = dx/dq square and well conditioned everywhere the arm goes:
T = sqrt(J M^-1 J') and J^-1 appear in every term of the law. The spec declares the joint region
the checks sample; :func:`scan_workspace` samples it (uniformly, with a fixed seed, plus every
corner of the box and the spec's q_seed) and reports, for the task Jacobian J (from the NumPy
reference, :meth:`phforce.reference.model.Reference.task`) and for the geometric tool Jacobian
[J_v; J_w] (Pinocchio, LOCAL_WORLD_ALIGNED, the arm's own singularities whatever the chart):
the smallest and largest 2-norm condition number, the smallest singular value and where they
occur, and cond(A) of the inverse operational-space inertia A = J M^-1 J'.

:func:`check_workspace` fails (CheckFailed) when cond(J) in the region exceeds the runtime's
limit ``[safety] cond_J_max`` (phf_step refuses such states), so that a spec whose declared
region reaches a singularity is caught before any simulation.

For a redundant arm (``[task] self_motion``) J is the task's rows completed by the self-motion
coordinates' rows. J can lose rank where the task's own rows (6 x 7 for a 7-joint arm holding a
pose) keep full rank: an *algorithmic* singularity of the chosen self-motion coordinates (the
swivel angle's where the elbow reaches the shoulder-wrist line or that line the reference
axis; a joint angle's where the other joints alone cannot make the task's motions). The scan
reports cond of the task's own rows beside cond(J), and the largest ratio of the two with
where it occurs, so an algorithmic singularity is told apart from the arm's own.

Condition numbers of a task with mixed units (metres and radians) depend on the units; they are
reported as they are, in SI.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from phforce.core.errors import CheckFailed, PhforceError
from phforce.core.spec import DEFAULT_COND_J_MAX, RobotSpec

#: Corners of the box are added to the random samples up to this many joints (2^n corners).
MAX_CORNER_JOINTS = 8


@dataclass(frozen=True)
class WorkspaceReport:
    """Conditioning of J over the spec's joint region (see the module docstring)."""

    robot: str
    samples: int
    seed: int
    cond_J_min: float
    cond_J_median: float
    cond_J_max: float
    q_cond_J_max: tuple[float, ...]
    sigma_min_J: float
    q_sigma_min_J: tuple[float, ...]
    cond_geometric_max: float
    sigma_min_geometric: float
    cond_A_median: float
    cond_A_max: float
    cond_J_limit: float
    #: redundant arms: largest cond of the task's own rows (without the self-motion rows), and
    #: the largest cond(J) / that cond with its configuration (0 and () otherwise)
    cond_task_rows_max: float = 0.0
    algorithmic_ratio_max: float = 0.0
    q_algorithmic_max: tuple[float, ...] = ()

    @property
    def passed(self) -> bool:
        """cond(J) stays below the runtime's limit everywhere sampled."""
        return math.isfinite(self.cond_J_max) and self.cond_J_max < self.cond_J_limit

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        d = asdict(self)
        d["passed"] = self.passed
        return d

    def summary(self) -> str:
        """One line for logs."""
        return (
            f"{self.robot}: cond(J) {self.cond_J_min:.3g} .. {self.cond_J_max:.3g} (median "
            f"{self.cond_J_median:.3g}, limit {self.cond_J_limit:.3g}), sigma_min(J) "
            f"{self.sigma_min_J:.3g}; geometric [Jv; Jw]: cond <= {self.cond_geometric_max:.3g}, "
            f"sigma_min >= {self.sigma_min_geometric:.3g}; cond(A) median {self.cond_A_median:.3g}"
            f", max {self.cond_A_max:.3g} ({self.samples} configurations)"
            + (
                f"; self-motion: the task's own rows cond <= {self.cond_task_rows_max:.3g}, "
                f"cond(J) at most {self.algorithmic_ratio_max:.3g} x theirs"
                if self.algorithmic_ratio_max
                else ""
            )
        )


def sample_workspace(spec: RobotSpec, samples: int, seed: int = 0) -> np.ndarray:
    """Configurations in [q_min, q_max]: q_seed, the box's corners (n <= 8), then uniform ones."""
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    rows = [np.array(spec.q_seed)]
    if spec.n <= MAX_CORNER_JOINTS:
        rows += [np.where(np.array(c), hi, lo) for c in itertools.product((0, 1), repeat=spec.n)]
    rng = np.random.default_rng(seed)
    extra = max(0, samples - len(rows))
    out = np.vstack([*rows, rng.uniform(lo, hi, size=(extra, spec.n))]) if extra else np.array(rows)
    return out[: max(samples, 1)] if samples < len(rows) else out


def scan_workspace(spec: RobotSpec, samples: int = 2000, seed: int = 0) -> WorkspaceReport:
    """Sample the spec's joint region and report the conditioning of J (module docstring)."""
    import pinocchio as pin

    from phforce.reference.model import Reference

    ref = Reference(spec)
    model = pin.buildModelFromUrdf(str(spec.urdf))
    data = model.createData()
    ee = model.getFrameId(spec.ee_frame, pin.FrameType.BODY)
    idx = [model.joints[model.getJointId(j)].idx_v for j in spec.joints]
    iq = [model.joints[model.getJointId(j)].idx_q for j in spec.joints]
    qs = sample_workspace(spec, samples, seed)
    cond_j, smin_j, cond_g, smin_g, cond_a, cond_t = [], [], [], [], [], []
    own = len(spec.task.coordinates)
    for q in qs:
        _, J, _ = ref.task(q)
        s = np.linalg.svd(J, compute_uv=False)
        cond_j.append(s[0] / s[-1] if s[-1] > 0 else math.inf)
        smin_j.append(s[-1])
        if spec.task.self_motion:
            st = np.linalg.svd(J[:own], compute_uv=False)
            cond_t.append(st[0] / st[-1] if st[-1] > 0 else math.inf)
        M, _ = ref.mass(q)
        cond_a.append(float(np.linalg.cond(J @ np.linalg.solve(M, J.T))))
        qf = pin.neutral(model)
        qf[iq] = q
        pin.computeJointJacobians(model, data, qf)
        pin.updateFramePlacements(model, data)
        jg = pin.getFrameJacobian(model, data, ee, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        jg = jg[:, idx] if spec.n >= 6 else jg[:3, idx]
        sg = np.linalg.svd(jg, compute_uv=False)[: spec.n]
        cond_g.append(sg[0] / sg[-1] if sg[-1] > 0 else math.inf)
        smin_g.append(sg[-1])
    cond_arr = np.array(cond_j)
    k_max, k_min = int(np.argmax(cond_arr)), int(np.argmin(np.array(smin_j)))
    limit = spec.safety.cond_J_max if spec.safety is not None else DEFAULT_COND_J_MAX
    extra: dict[str, Any] = {}
    if cond_t:
        ratio = cond_arr / np.array(cond_t)
        k_alg = int(np.argmax(np.where(np.isfinite(ratio), ratio, np.inf)))
        extra = {
            "cond_task_rows_max": float(max(cond_t)),
            "algorithmic_ratio_max": float(ratio[k_alg]),
            "q_algorithmic_max": tuple(float(v) for v in qs[k_alg]),
        }
    return WorkspaceReport(
        robot=spec.name,
        samples=len(qs),
        seed=seed,
        cond_J_min=float(cond_arr.min()),
        cond_J_median=float(np.median(cond_arr)),
        cond_J_max=float(cond_arr.max()),
        q_cond_J_max=tuple(float(v) for v in qs[k_max]),
        sigma_min_J=float(min(smin_j)),
        q_sigma_min_J=tuple(float(v) for v in qs[k_min]),
        cond_geometric_max=float(max(cond_g)),
        sigma_min_geometric=float(min(smin_g)),
        cond_A_median=float(np.median(cond_a)),
        cond_A_max=float(max(cond_a)),
        cond_J_limit=float(limit),
        **extra,
    )


def self_motion_candidates(
    spec: RobotSpec, samples: int = 2000, seed: int = 0
) -> list[tuple[str, WorkspaceReport]]:
    """A redundant arm's last self-motion coordinate replaced in turn by each candidate (every
    joint's angle, and the spec's swivel angle if it has one), each scanned over the same
    workspace; sorted by the largest cond(J). PhforceError for a spec without self-motion."""
    import dataclasses

    from phforce.core.self_motion import SelfMotion

    task = spec.task
    if not task.self_motion:
        raise PhforceError(f"spec {spec.name} has no [task] self_motion to compare")
    cands = [SelfMotion(kind="joint", joint=j, index=i) for i, j in enumerate(spec.joints)]
    cands += [sm for sm in task.self_motion if sm.kind == "swivel"]
    out = []
    for cand in cands:
        if cand in task.self_motion[:-1]:
            continue
        alt = dataclasses.replace(task, self_motion=(*task.self_motion[:-1], cand))
        out.append((cand.name, scan_workspace(dataclasses.replace(spec, task=alt), samples, seed)))
    return sorted(out, key=lambda item: (item[1].cond_J_max, item[0]))


def check_workspace(spec: RobotSpec, samples: int = 2000, seed: int = 0) -> WorkspaceReport:
    """:func:`scan_workspace`, raising CheckFailed when cond(J) reaches ``safety.cond_J_max``."""
    report = scan_workspace(spec, samples, seed)
    if not report.passed:
        q = "[" + ", ".join(f"{v:.4g}" for v in report.q_cond_J_max) + "]"
        hint = ""
        if report.algorithmic_ratio_max and report.q_algorithmic_max == report.q_cond_J_max:
            hint = (
                f" (an algorithmic singularity: there cond(J) is {report.algorithmic_ratio_max:.3g}"
                " x that of the task's own rows; another [task] self_motion coordinate may avoid"
                " it)"
            )
        raise CheckFailed(
            f"{spec.name}: the declared workspace [q_min, q_max] reaches cond(J) = "
            f"{report.cond_J_max:.3g} at q = {q}, above safety.cond_J_max = "
            f"{report.cond_J_limit:.3g} (the runtime would refuse it as singular){hint}; shrink "
            "[workspace] away from the singularity"
        )
    return report


def in_workspace(spec: RobotSpec, q: np.ndarray, margin: float = 0.0) -> bool:
    """Whether q lies in [q_min + margin, q_max - margin]."""
    q = np.asarray(q, dtype=float)
    if q.shape != (spec.n,):
        raise PhforceError(f"q must have {spec.n} entries, got shape {q.shape}")
    return bool(
        np.all(q >= np.array(spec.q_min) + margin) and np.all(q <= np.array(spec.q_max) - margin)
    )
