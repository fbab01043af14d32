"""Robot spec files (TOML): loading, validation and the typed view the rest of phforce uses.

A spec names a URDF, the joints used, the base and end-effector frames, the task coordinates, the
joint damping B, the gains and targets of the controller, the servo period and, for simulation,
the elastic environment and the calibration error. See README.md, "The spec format".

Validation is done in two stages: :func:`load_spec` checks the file itself (types, ranges, unknown
keys) and :func:`check_against_urdf` checks the names it uses against the URDF. Every failure is a
:class:`~phforce.errors.SpecError` that names the field.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from phforce.errors import SpecError

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
TASK_TYPES = ("polar",)
PLANES = {"xy": (0, 1), "yz": (1, 2), "zx": (2, 0)}

_SCHEMA: dict[str, Any] = {
    "name": str,
    "urdf": str,
    "joints": list,
    "base_frame": str,
    "ee_frame": str,
    "task": {"type": str, "plane": str, "anchor": list, "m": int},
    "dynamics": {"damping": list},
    "gains": {"kf": float, "ks": float, "kpi": float, "ksigma": float},
    "targets": {"f": list, "s": list, "s_deg": list},
    "servo": {"period_s": float, "fdot_cutoff_hz": float},
    "workspace": {"q_min": list, "q_max": list, "q_seed": list},
    "environment": {"stiffness": float, "rest_length": float},
    "simulation": {
        "duration_s": float,
        "physics_dt_s": float,
        "force_offset": list,
        "push_time_s": float,
        "push_duration_s": float,
        "push_force": list,
    },
}
_REQUIRED = (
    "name",
    "urdf",
    "joints",
    "base_frame",
    "ee_frame",
    "task",
    "dynamics",
    "gains",
    "targets",
    "servo",
    "workspace",
)


@dataclass(frozen=True)
class TaskSpec:
    """Task coordinates x = [r; s]. ``polar``: r = distance to ``anchor``, s = angle in ``plane``.
    """

    kind: str
    m: int
    anchor: tuple[float, float, float]
    plane: str

    @property
    def dim(self) -> int:
        """Dimension of x."""
        return 2


@dataclass(frozen=True)
class Gains:
    """Controller gains (eqs 16, 27, 34): kf, ks, kpi, ksigma; K = kf + 1."""

    kf: float
    ks: float
    kpi: float
    ksigma: float


@dataclass(frozen=True)
class EnvironmentSpec:
    """The elastic chain used in simulation: V = 1/2 k (r - L0)^2 along r, fixed at the anchor."""

    stiffness: float
    rest_length: float


@dataclass(frozen=True)
class SimulationSpec:
    """Simulation scenario: horizon, physics step, calibration error d (eq 22) and the push."""

    duration_s: float
    physics_dt_s: float
    force_offset: tuple[float, ...]
    push_time_s: float
    push_duration_s: float
    push_force: tuple[float, float, float]


@dataclass(frozen=True)
class RobotSpec:
    """A validated robot spec. Angles are in radians, everything else SI."""

    name: str
    path: Path
    urdf: Path
    joints: tuple[str, ...]
    base_frame: str
    ee_frame: str
    task: TaskSpec
    damping: tuple[tuple[float, ...], ...]
    gains: Gains
    f_star: tuple[float, ...]
    s_star: tuple[float, ...]
    period_s: float
    fdot_cutoff_hz: float
    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    q_seed: tuple[float, ...]
    environment: EnvironmentSpec | None
    simulation: SimulationSpec | None
    raw: dict[str, Any]

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def m(self) -> int:
        """Number of constrained task coordinates r."""
        return self.task.m

    def params_vector(self) -> list[float]:
        """Runtime parameter vector of the generated law: [kf, ks, kpi, ksigma, f*, s*]."""
        g = self.gains
        return [g.kf, g.ks, g.kpi, g.ksigma, *self.f_star, *self.s_star]

    def digest(self) -> str:
        """SHA-256 of the spec's content and of the URDF it names (for the manifest)."""
        h = hashlib.sha256()
        h.update(json.dumps(self.raw, sort_keys=True).encode())
        h.update(self.urdf.read_bytes())
        return h.hexdigest()


def resolve_spec_path(spec: str | Path) -> Path:
    """Return the spec file for ``spec``: a path to a TOML file or the name of a shipped robot."""
    p = Path(spec)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise SpecError("<file>", f"cannot read spec file {p}")
        return p.resolve()
    shipped = ROBOTS_DIR / str(spec) / f"{spec}.toml"
    if shipped.is_file():
        return shipped
    names = ", ".join(shipped_robots()) or "none"
    raise SpecError("<file>", f"'{spec}' is neither a spec file nor a shipped robot ({names})")


def shipped_robots() -> list[str]:
    """Names of the robots shipped with phforce."""
    return sorted(d.name for d in ROBOTS_DIR.iterdir() if (d / f"{d.name}.toml").is_file())


def _check_keys(table: dict[str, Any], schema: dict[str, Any], prefix: str, where: str) -> None:
    for key, value in table.items():
        field = f"{prefix}{key}"
        if key not in schema:
            known = ", ".join(sorted(schema))
            raise SpecError(field, f"unknown key (known here: {known})", where)
        expected = schema[key]
        if isinstance(expected, dict):
            if not isinstance(value, dict):
                raise SpecError(field, "must be a table", where)
            _check_keys(value, expected, f"{field}.", where)
        elif expected is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise SpecError(field, f"must be a number, got {value!r}", where)
        elif not isinstance(value, expected) or isinstance(value, bool):
            raise SpecError(field, f"must be of type {expected.__name__}, got {value!r}", where)


def _floats(value: Any, field: str, where: str, length: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise SpecError(field, f"must be a list of numbers, got {value!r}", where)
    if length is not None and len(value) != length:
        raise SpecError(field, f"must have {length} entries, got {len(value)}", where)
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise SpecError(field, "entries must be finite", where)
    return out


def _positive(value: float, field: str, where: str) -> float:
    if not (math.isfinite(value) and value > 0):
        raise SpecError(field, f"must be > 0, got {value}", where)
    return float(value)


def _damping(value: list, n: int, where: str) -> tuple[tuple[float, ...], ...]:
    field = "dynamics.damping"
    if value and all(isinstance(v, list) for v in value):
        rows = tuple(_floats(row, field, where, n) for row in value)
        if len(rows) != n:
            raise SpecError(field, f"must be {n} x {n}", where)
    else:
        diag = _floats(value, field, where, n)
        rows = tuple(tuple(d if i == j else 0.0 for j in range(n)) for i, d in enumerate(diag))
    for i in range(n):
        for j in range(n):
            if abs(rows[i][j] - rows[j][i]) > 1e-12 * (1 + abs(rows[i][j])):
                raise SpecError(field, "B must be symmetric", where)
    # positive definite: Cholesky by hand (n is small), no numpy needed here
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = rows[i][j] - sum(low[i][k] * low[j][k] for k in range(j))
            if i == j:
                if acc <= 0:
                    raise SpecError(field, "B must be positive definite", where)
                low[i][i] = math.sqrt(acc)
            else:
                low[i][j] = acc / low[j][j]
    return rows


def load_spec(spec: str | Path) -> RobotSpec:
    """Load and validate a spec (a TOML path or the name of a shipped robot)."""
    path = resolve_spec_path(spec)
    where = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("<file>", f"not valid TOML: {exc}", where) from None
    except OSError as exc:
        raise SpecError("<file>", f"cannot read: {exc.strerror}", where) from None
    _check_keys(raw, _SCHEMA, "", where)
    for key in _REQUIRED:
        if key not in raw:
            raise SpecError(key, "missing", where)

    name = raw["name"]
    if not name.isidentifier():
        raise SpecError("name", "must be a C identifier (letters, digits, _)", where)
    urdf = (path.parent / raw["urdf"]).resolve()
    if not urdf.is_file():
        raise SpecError("urdf", f"cannot read URDF file {urdf}", where)
    joints = raw["joints"]
    if not joints or not all(isinstance(j, str) for j in joints):
        raise SpecError("joints", "must be a non-empty list of joint names", where)
    if len(set(joints)) != len(joints):
        raise SpecError("joints", "lists a joint twice", where)
    n = len(joints)

    t = raw["task"]
    for key in ("type", "m"):
        if key not in t:
            raise SpecError(f"task.{key}", "missing", where)
    if t["type"] not in TASK_TYPES:
        raise SpecError("task.type", f"'{t['type']}' is not one of {', '.join(TASK_TYPES)}", where)
    plane = t.get("plane", "xy")
    if plane not in PLANES:
        raise SpecError("task.plane", f"must be one of {', '.join(PLANES)}", where)
    if "anchor" not in t:
        raise SpecError("task.anchor", "missing (polar coordinates need an anchor)", where)
    anchor = _floats(t["anchor"], "task.anchor", where, 3)
    task = TaskSpec(kind=t["type"], m=t["m"], anchor=anchor, plane=plane)  # type: ignore[arg-type]
    if task.m < 1:
        raise SpecError("task.m", f"must be >= 1, got {task.m}", where)
    if task.m > task.dim:
        raise SpecError("task.m", f"m = {task.m} exceeds dim x = {task.dim}", where)
    if task.m > n:
        raise SpecError("task.m", f"m = {task.m} exceeds the number of joints n = {n}", where)
    if n != task.dim:
        what = "redundant arm" if n > task.dim else "too few joints"
        raise SpecError(
            "joints",
            f"{n} joints for {task.dim} task coordinates ({what}); phforce needs a square J",
            where,
        )

    if "damping" not in raw["dynamics"]:
        raise SpecError("dynamics.damping", "missing", where)
    damping = _damping(raw["dynamics"]["damping"], n, where)

    g = raw["gains"]
    for key in ("kf", "ks", "kpi", "ksigma"):
        if key not in g:
            raise SpecError(f"gains.{key}", "missing", where)
        _positive(g[key], f"gains.{key}", where)
    gains = Gains(float(g["kf"]), float(g["ks"]), float(g["kpi"]), float(g["ksigma"]))

    tg = raw["targets"]
    if "f" not in tg:
        raise SpecError("targets.f", "missing", where)
    f_star = _floats(tg["f"], "targets.f", where, task.m)
    if ("s" in tg) == ("s_deg" in tg):
        raise SpecError("targets.s", "give exactly one of s (SI units) or s_deg (degrees)", where)
    if "s_deg" in tg:
        s_star = tuple(math.radians(v) for v in _floats(tg["s_deg"], "targets.s_deg", where))
    else:
        s_star = _floats(tg["s"], "targets.s", where)
    if len(s_star) != task.dim - task.m:
        raise SpecError("targets.s", f"must have {task.dim - task.m} entries", where)

    sv = raw["servo"]
    if "period_s" not in sv:
        raise SpecError("servo.period_s", "missing", where)
    period = _positive(sv["period_s"], "servo.period_s", where)
    cutoff = _positive(sv.get("fdot_cutoff_hz", 80.0), "servo.fdot_cutoff_hz", where)

    ws = raw["workspace"]
    for key in ("q_min", "q_max"):
        if key not in ws:
            raise SpecError(f"workspace.{key}", "missing", where)
    q_min = _floats(ws["q_min"], "workspace.q_min", where, n)
    q_max = _floats(ws["q_max"], "workspace.q_max", where, n)
    if not all(lo < hi for lo, hi in zip(q_min, q_max, strict=True)):
        raise SpecError("workspace.q_max", "every entry must exceed q_min", where)
    seed = ws.get("q_seed", [0.5 * (lo + hi) for lo, hi in zip(q_min, q_max, strict=True)])
    q_seed = _floats(seed, "workspace.q_seed", where, n)

    env = None
    if "environment" in raw:
        e = raw["environment"]
        for key in ("stiffness", "rest_length"):
            if key not in e:
                raise SpecError(f"environment.{key}", "missing", where)
        env = EnvironmentSpec(
            _positive(e["stiffness"], "environment.stiffness", where),
            _positive(e["rest_length"], "environment.rest_length", where),
        )

    sim = None
    if "simulation" in raw:
        s = raw["simulation"]
        sim = SimulationSpec(
            duration_s=_positive(s.get("duration_s", 20.0), "simulation.duration_s", where),
            physics_dt_s=_positive(s.get("physics_dt_s", 0.001), "simulation.physics_dt_s", where),
            force_offset=_floats(
                s.get("force_offset", [0.0] * task.m), "simulation.force_offset", where, task.m
            ),
            push_time_s=float(s.get("push_time_s", 0.0)),
            push_duration_s=float(s.get("push_duration_s", 0.0)),
            push_force=_floats(  # type: ignore[arg-type]
                s.get("push_force", [0.0, 0.0, 0.0]), "simulation.push_force", where, 3
            ),
        )
        if sim.physics_dt_s > period:
            raise SpecError("simulation.physics_dt_s", "must not exceed servo.period_s", where)
        ratio = period / sim.physics_dt_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise SpecError(
                "simulation.physics_dt_s", "servo.period_s must be a multiple of it", where
            )
        if sim.push_duration_s < 0 or not 0 <= sim.push_time_s <= sim.duration_s:
            raise SpecError("simulation.push_time_s", "push must lie inside the run", where)

    return RobotSpec(
        name=name,
        path=path,
        urdf=urdf,
        joints=tuple(joints),
        base_frame=raw["base_frame"],
        ee_frame=raw["ee_frame"],
        task=task,
        damping=damping,
        gains=gains,
        f_star=f_star,
        s_star=s_star,
        period_s=period,
        fdot_cutoff_hz=cutoff,
        q_min=q_min,
        q_max=q_max,
        q_seed=q_seed,
        environment=env,
        simulation=sim,
        raw=raw,
    )


def check_against_urdf(spec: RobotSpec) -> None:
    """Check that the URDF parses and has the spec's joints (revolute, in one chain) and frames."""
    import pinocchio as pin  # URDF parsing

    where = str(spec.path)
    try:
        model = pin.buildModelFromUrdf(str(spec.urdf))
    except Exception as exc:  # pinocchio raises ValueError/RuntimeError with a message
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SpecError("urdf", f"cannot parse URDF {spec.urdf}: {first}", where) from None
    for i, joint in enumerate(spec.joints):
        if not model.existJointName(joint):
            known = ", ".join(n for n in model.names[1:])
            raise SpecError(f"joints[{i}]", f"no joint '{joint}' in the URDF ({known})", where)
        jmodel = model.joints[model.getJointId(joint)]
        if jmodel.nq != 1 or not jmodel.shortname().startswith("JointModelR"):
            raise SpecError(f"joints[{i}]", f"'{joint}' is not a revolute joint", where)
    for key in ("base_frame", "ee_frame"):
        frame = getattr(spec, key)
        if not model.existFrame(frame):
            bodies = ", ".join(f.name for f in model.frames if f.type == pin.FrameType.BODY)
            raise SpecError(key, f"no frame '{frame}' in the URDF (links: {bodies})", where)
