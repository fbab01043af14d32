"""Robot spec files (TOML): loading, validation and the typed view the rest of phforce uses.

A spec names a URDF, the joints used, the base and end-effector frames, the task coordinates, the
joint damping B, the gains and targets of the controller, the servo period and, for simulation,
the elastic environment and the calibration error. See docs/spec.md.

Validation is done in two stages: :func:`load_spec` checks the file itself (types, ranges, unknown
keys) and :func:`check_against_urdf` checks the names it uses against the URDF. Every failure is a
:class:`~phforce.core.errors.SpecError` that names the field.

Why one module of this size: the typed records and the validation of every table live together
because a table's checks read the records of the tables before it (the task's m sizes the
targets, gains, safety and monitor entries; the URDF's efforts default the torque bounds), and
every message names its field from here. The keys and their types come from
phforce/core/spec_schema.py, each task kind's keys and checks from phforce/tasks/.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

from phforce import tasks
from phforce.core import estimator_kinds, model_urdf, self_motion, spec_schema
from phforce.core.errors import SpecError, cut
from phforce.core.self_motion import SelfMotion
from phforce.tasks.base import floats as _floats
from phforce.tasks.base import shown as _shown

ROBOTS_DIR = Path(__file__).resolve().parents[1] / "robots"
#: Coordinates measured in radians, every task kind's (phforce/tasks/); ``targets.s_deg`` is
#: allowed only when every s is one.
ANGULAR_COORDINATES = tasks.angular_names()


def is_angular(name: str) -> bool:
    """Whether the coordinate ``name`` is an angle (rad): a task type's angular coordinate or a
    self-motion coordinate (phforce/core/self_motion.py)."""
    return name in ANGULAR_COORDINATES or self_motion.is_self_motion(name)


#: Choices of ``[derive] law``: ``closed_form`` (n = 2: the whole law is CasADi SX with the
#: closed-form 2x2 square root), ``kernels`` (any n: CasADi kernels for x, J, M, g and their
#: derivatives; the matrix functions run in the C runtime) and ``auto`` (closed_form for n = 2).
LAW_CHOICES = ("auto", "closed_form", "kernels")
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
#: Spec tables that describe the scenario phforce simulates and samples, not the controller: they
#: do not reach the generated C (RobotSpec.controller_raw, RobotSpec.digest).
SCENARIO_TABLES = ("environment", "simulation", "workspace")

#: Keys and types of a spec (phforce/core/spec_schema.py, the one source of docs/spec.md's table)
_SCHEMA: dict[str, Any] = spec_schema.TYPES
_REQUIRED = spec_schema.REQUIRED


@dataclass(frozen=True)
class TaskSpec:
    """Task coordinates x = [r; s] of the end-effector frame's origin (and orientation).

    ``polar``: distance to ``anchor`` and angle about it in ``plane``; ``spherical``: distance,
    azimuth (about z) and elevation (from the xy plane) about ``anchor``; ``cartesian``: the
    position components ``axes``; ``pose``: position (x, y, z) and the rotation vector
    (rx, ry, rz) of R_ref' R, R_ref the reference orientation. All are expressed in ``frame``
    (a URDF frame fixed to the base; None = the spec's base_frame).

    ``coordinates`` are the natural coordinate names, ``order`` the natural index of each entry
    of x: x[i] = natural[order[i]], the m constrained ones (``constrained``) first.
    ``self_motion`` (redundant arms, phforce/core/self_motion.py) are free coordinates appended
    after the task's own: x = [r; s_task; s_self].
    """

    kind: str
    m: int
    anchor: tuple[float, float, float]
    plane: str
    frame: str | None = None
    coordinates: tuple[str, ...] = ("distance", "angle")
    order: tuple[int, ...] = (0, 1)
    reference_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    self_motion: tuple[SelfMotion, ...] = ()

    @property
    def dim(self) -> int:
        """Dimension of x: the task type's coordinates plus the self-motion ones."""
        return len(self.coordinates) + len(self.self_motion)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the entries of x = [r; s], in order."""
        return tuple(self.coordinates[i] for i in self.order) + tuple(
            sm.name for sm in self.self_motion
        )

    @property
    def constrained(self) -> tuple[str, ...]:
        """Names of the constrained coordinates r."""
        return self.names[: self.m]

    @property
    def free(self) -> tuple[str, ...]:
        """Names of the free coordinates s."""
        return self.names[self.m :]


@dataclass(frozen=True)
class Gains:
    """Controller gains (eqs 16, 27, 34): kf, ks, kpi, ksigma; K = kf + 1.

    The free coordinates' spring (eq 26) is ks_i = ks w_i, with ``ks_weights`` w (one per free
    coordinate, dimensionless; empty = all 1): ``[gains] ks = {position = ..., rotation = ...}``
    gives positions (N/m) and rotations (N m/rad) their own stiffness.
    """

    kf: float
    ks: float
    kpi: float
    ksigma: float
    ks_weights: tuple[float, ...] = ()

    def ks_free(self, count: int) -> tuple[float, ...]:
        """The stiffness ks_i = ks w_i of each of ``count`` free coordinates."""
        weights = self.ks_weights or (1.0,) * count
        if len(weights) != count:
            raise ValueError(f"ks_weights has {len(weights)} entries for {count} coordinates")
        return tuple(self.ks * w for w in weights)


#: Orientation coordinates that a rotational spring may constrain (any task kind's rotations).
ROTATION_COORDINATES = tasks.rotation_names()


@dataclass(frozen=True)
class EnvironmentSpec:
    """The lossless environment used in simulation (eqs 3, 12-13).

    Along each constrained length r_i (a chain's distance or a position axis), with d = r_i - L0:
    f = k d + k2 d^2 + k3 d^3 and V = 1/2 k d^2 + 1/3 k2 d^3 + 1/4 k3 d^4 (``stiffness_poly`` =
    (k2, k3), default (0, 0): the linear chain V = 1/2 k d^2 of eq 12). About each constrained
    orientation coordinate theta_j of a pose task (a component of the rotation vector of R_ref' R):
    a linear rotational spring, V = 1/2 k_r (theta_j - theta0_j)^2 and f = k_r (theta_j -
    theta0_j) (N m: the generalised torque conjugate to theta_j), with k_r =
    ``rotational_stiffness`` and theta0 = ``rotational_rest`` (one per orientation coordinate, in
    the order of task.constrained).
    """

    stiffness: float
    rest_length: float
    stiffness_poly: tuple[float, float] = (0.0, 0.0)
    rotational_stiffness: float | None = None
    rotational_rest: tuple[float, ...] = ()

    def stiffness_vector(self, constrained: tuple[str, ...]) -> tuple[float, ...]:
        """The linear stiffness of each constrained coordinate: k (N/m) for a length, k_r
        (N m/rad) for an orientation coordinate."""
        kr = self.rotational_stiffness
        return tuple(
            float(kr) if c in ROTATION_COORDINATES and kr is not None else self.stiffness
            for c in constrained
        )

    def rest_vector(self, constrained: tuple[str, ...]) -> tuple[float, ...]:
        """The rest value of each constrained coordinate: L0 (m) for a length, theta0_j (rad)
        for an orientation coordinate."""
        rest = iter(self.rotational_rest)
        return tuple(
            next(rest, 0.0) if c in ROTATION_COORDINATES else self.rest_length for c in constrained
        )

    def force(self, stretch: float) -> float:
        """f(d) = k d + k2 d^2 + k3 d^3, N (d = r - L0, m)."""
        k2, k3 = self.stiffness_poly
        return stretch * (self.stiffness + stretch * (k2 + stretch * k3))

    def energy(self, stretch: float) -> float:
        """V(d) = 1/2 k d^2 + 1/3 k2 d^3 + 1/4 k3 d^4, J."""
        k2, k3 = self.stiffness_poly
        return stretch * stretch * (self.stiffness / 2 + stretch * (k2 / 3 + stretch * k3 / 4))

    def stretch_at(self, force: float) -> float:
        """The d >= 0 with f(d) = force (Newton from the linear guess; f is increasing)."""
        d = force / self.stiffness
        for _ in range(50):
            k2, k3 = self.stiffness_poly
            slope = self.stiffness + 2 * k2 * d + 3 * k3 * d * d
            step = (self.force(d) - force) / slope
            d -= step
            if abs(step) < 1e-15:
                break
        return d


@dataclass(frozen=True)
class SimulationSpec:
    """Simulation scenario: horizon, physics step, calibration error d (eq 22) and the push."""

    duration_s: float
    physics_dt_s: float
    force_offset: tuple[float, ...]
    push_time_s: float
    push_duration_s: float
    push_force: tuple[float, float, float]
    #: standard deviation of the Gaussian noise added to the reported force (not the physics), N
    force_noise_std: float = 0.0
    #: seed of that noise (numpy.random.default_rng)
    seed: int = 0


@dataclass(frozen=True)
class EstimatorSpec:
    """The runtime force-rate estimator (phf_estimator_config, Appendix C, eqs 46-48).

    kind: a name of phforce.core.estimator_kinds (``secant``, ``broyden``, ``gradient``); the other
    fields are phf_estimator_config's, one per ``[servo] fdot_*`` key of
    phforce.core.estimator_kinds.PARAMS (there: each key's kind, unit, default and range).
    """

    kind: str
    cutoff_hz: float
    gamma: float
    dr_reg: float
    stiffness0: tuple[float, ...]
    k_eta: float
    w_reg: float
    eta0: tuple[float, ...]


#: Defaults of the [safety] table (docs/c-api.md).
DEFAULT_COND_J_MAX = 1.0e3
DEFAULT_FORCE_RANGE_N = 1.0e3
#: tau_rate_max defaults to +inf: no torque-rate limit. A rate limit is a lag the passivity
#: argument of the torque bound does not cover (docs/safety-limits.md); set it only where the
#: hardware needs one.
DEFAULT_TAU_RATE_MAX = math.inf
#: Default of [monitor] stiffness when the spec has no [environment] table, N/m.
DEFAULT_MONITOR_STIFFNESS = 1.0e3
DEFAULT_MONITOR_TOL_ABS = 1.0e-3
DEFAULT_MONITOR_TOL_REL = 1.0e-3


@dataclass(frozen=True)
class SafetySpec:
    """Limits phf_step enforces (runtime/include/phforce.h, phf_limits).

    cond_J_max: bound on the 2-norm condition number of J; force_range (m, N): |f_i| above it is
    a sensor fault; sigma_max (m, N): anti-windup box on sigma; tau_max (n, N m): the torque bound
    (the whole torque vector is scaled into it); tau_rate_max (n, N m/s): the optional torque-rate
    limit (+inf: off); damping (n, N m s/rad): the diagonal D of the safe
    torque tau = -D qdot output on a fault.
    """

    cond_J_max: float
    force_range: tuple[float, ...]
    sigma_max: tuple[float, ...]
    tau_max: tuple[float, ...]
    tau_rate_max: tuple[float, ...]
    damping: tuple[float, ...]


@dataclass(frozen=True)
class MonitorSpec:
    """Defaults of the runtime passivity monitor (phf_monitor): the stiffness estimate k_hat (m,
    N/m) and calibration-offset estimate d_hat (m, N) in the online Jcl, and the tolerances of the
    per-step increase bound (tol_abs in J, tol_rel relative to Jcl)."""

    stiffness: tuple[float, ...]
    force_offset: tuple[float, ...]
    tol_abs: float
    tol_rel: float


@dataclass(frozen=True)
class ScenarioSpec:
    """The spec's scenario: ``[environment]``, ``[simulation]`` and ``[workspace]``. The plant, the
    simulations, the studies and the sampled checks read it; nothing of it reaches the generated C
    (:meth:`RobotSpec.digest`, the stamp, leaves it out)."""

    #: the elastic environment of the simulations (None: the spec has no [environment])
    environment: EnvironmentSpec | None
    #: the simulation scenario (None: the spec has no [simulation])
    simulation: SimulationSpec | None
    #: the joint region the checks and the workspace scan sample, and the inverse task's seed
    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    q_seed: tuple[float, ...]


@dataclass(frozen=True)
class RobotSpec:
    """A validated robot spec. Angles are in radians, everything else SI.

    Two parts: the controller (every field but ``scenario``: robot, task, gains and targets, servo,
    estimator, safety, monitor, derive options; what :meth:`digest` covers and the generated C is
    stamped with) and the :class:`ScenarioSpec` ``scenario``, whose fields are also readable
    here (``spec.environment`` is ``spec.scenario.environment``); :meth:`with_scenario` returns
    the spec with scenario fields replaced.
    """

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
    scenario: ScenarioSpec
    raw: dict[str, Any]
    safety: SafetySpec | None = None
    monitor: MonitorSpec | None = None
    #: gravity acceleration in the URDF's root (world) frame, m/s^2 ([dynamics] gravity)
    gravity: tuple[float, float, float] = DEFAULT_GRAVITY
    #: whether the laws add the gravity torque g(q) ([dynamics] gravity_compensation)
    gravity_compensation: bool = True
    #: [derive] law: "closed_form" or "kernels" (resolved from "auto")
    law: str = "closed_form"
    #: [derive] jacobi_sweeps: fixed sweep count of the runtime eigensolver (None = default)
    jacobi_sweeps: int | None = None
    #: [servo] fdot_estimator and its parameters (None only for specs built by hand)
    estimator: EstimatorSpec | None = None
    #: the URDF file the spec names (``urdf`` is the model URDF prepared from it, see
    #: phforce/core/model_urdf.py; the same file when it needed no preparation)
    source_urdf: Path | None = None
    #: ``locked``: joints of the URDF held fixed at a value (rad or m), in the spec's order
    locked: tuple[tuple[str, float], ...] = ()

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def environment(self) -> EnvironmentSpec | None:
        """``scenario.environment``."""
        return self.scenario.environment

    @property
    def simulation(self) -> SimulationSpec | None:
        """``scenario.simulation``."""
        return self.scenario.simulation

    @property
    def q_min(self) -> tuple[float, ...]:
        """``scenario.q_min``."""
        return self.scenario.q_min

    @property
    def q_max(self) -> tuple[float, ...]:
        """``scenario.q_max``."""
        return self.scenario.q_max

    @property
    def q_seed(self) -> tuple[float, ...]:
        """``scenario.q_seed``."""
        return self.scenario.q_seed

    def with_scenario(self, **changes: Any) -> RobotSpec:
        """This spec with the scenario's fields in ``changes`` replaced (``environment``,
        ``simulation``, ``q_min``, ``q_max``, ``q_seed``); the controller part is the same object's,
        so :meth:`digest` does not move."""
        return dataclasses.replace(self, scenario=dataclasses.replace(self.scenario, **changes))

    @property
    def m(self) -> int:
        """Number of constrained task coordinates r."""
        return self.task.m

    def params_vector(self) -> list[float]:
        """Runtime parameter vector of the generated law: [kf, ks, kpi, ksigma, f* (m),
        s* (n - m), w (n - m)], w the free coordinates' stiffness weights (ks_i = ks w_i)."""
        g = self.gains
        weights = g.ks_weights or (1.0,) * len(self.s_star)
        return [g.kf, g.ks, g.kpi, g.ksigma, *self.f_star, *self.s_star, *weights]

    def controller_raw(self) -> dict[str, Any]:
        """The spec's tables that reach the generated C: everything but the scenario
        (:data:`SCENARIO_TABLES`). Saved as ``spec.json`` beside the generated code."""
        return {k: v for k, v in self.raw.items() if k not in SCENARIO_TABLES}

    def digest(self) -> str:
        """SHA-256 of what reaches the generated C (for the manifest and every file's stamp):
        :meth:`controller_raw`, the monitor and estimator settings as resolved (their defaults
        come from ``[environment]``) and the model URDF. Editing the scenario (simulation,
        environment, workspace sampling) leaves it unchanged unless a resolved default moves."""
        h = hashlib.sha256()
        h.update(json.dumps(self.controller_raw(), sort_keys=True).encode())
        resolved = {
            "monitor": asdict(self.monitor) if self.monitor is not None else None,
            "estimator": asdict(self.estimator) if self.estimator is not None else None,
        }
        h.update(json.dumps(resolved, sort_keys=True).encode())
        h.update(self.urdf.read_bytes())
        return h.hexdigest()


def resolve_spec_path(spec: str | Path) -> Path:
    """Return the spec file for ``spec``: a path to a TOML file or the name of a shipped robot."""
    p = Path(spec)
    shown = cut(str(spec))
    if "\0" in str(spec):
        raise SpecError("<file>", f"the spec path {shown!r} contains a NUL character")
    try:
        if p.suffix == ".toml" or p.exists():
            if not p.is_file():
                raise SpecError("<file>", f"cannot read spec file {shown}")
            return p.resolve()
        shipped = ROBOTS_DIR / str(spec) / f"{spec}.toml"
        if shipped.is_file():
            return shipped
    except OSError as exc:
        raise SpecError("<file>", f"cannot read spec file {shown}: {exc.strerror}") from None
    names = ", ".join(shipped_robots()) or "none"
    raise SpecError("<file>", f"'{shown}' is neither a spec file nor a shipped robot ({names})")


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
        if expected == "number or numbers" and not isinstance(value, dict):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise SpecError(field, f"must be a number or a table, got {value!r}", where)
        elif expected in ("numbers", "number or numbers"):  # names to numbers, checked later
            if not isinstance(value, dict):
                raise SpecError(field, "must be a table of names to numbers", where)
            for name, v in value.items():
                if isinstance(v, bool) or not isinstance(v, int | float):
                    raise SpecError(f"{field}.{name}", f"must be a number, got {_shown(v)}", where)
        elif isinstance(expected, dict):
            if not isinstance(value, dict):
                raise SpecError(field, "must be a table", where)
            _check_keys(value, expected, f"{field}.", where)
        elif expected is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise SpecError(field, f"must be a number, got {_shown(value)}", where)
        elif expected is bool:
            if not isinstance(value, bool):
                raise SpecError(field, f"must be true or false, got {_shown(value)}", where)
        elif not isinstance(value, expected) or isinstance(value, bool):
            raise SpecError(
                field, f"must be of type {expected.__name__}, got {_shown(value)}", where
            )


def _finite(value: float, field: str, where: str) -> float:
    if not math.isfinite(value):
        raise SpecError(field, f"must be a finite number, got {value}", where)
    return float(value)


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


def _urdf_efforts(urdf: Path, joints: tuple[str, ...]) -> dict[str, float]:
    """Effort limits (``<limit effort=...>``) of the named URDF joints; 0 where a joint has none.

    Only the robot's own ``<joint>`` elements count (not the references inside
    ``<transmission>`` blocks). Lenient: an unparsable URDF or a missing joint gives no entry
    (check_against_urdf reports those).
    """
    try:
        root = model_urdf.read(urdf, "")
    except SpecError:
        return {}
    return {j.name: j.effort for j in model_urdf.joints(root) if j.name in joints}


def _per_entry(
    table: dict[str, Any],
    key: str,
    length: int,
    default: tuple[float, ...],
    where: str,
    allow_zero: bool = False,
) -> tuple[float, ...]:
    """A list of ``length`` entries > 0 (>= 0 with ``allow_zero``), or ``default``."""
    field = f"safety.{key}"
    if key not in table:
        return default
    vals = _floats(table[key], field, where, length)
    for v in vals:
        if v < 0 or (v == 0 and not allow_zero):
            raise SpecError(field, f"entries must be {'>= 0' if allow_zero else '> 0'}", where)
    return vals


def _safety(
    s: dict[str, Any],
    urdf: Path,
    joints: tuple[str, ...],
    damping: tuple[tuple[float, ...], ...],
    m: int,
    where: str,
) -> SafetySpec:
    """The [safety] table with its documented defaults (docs/c-api.md)."""
    n = len(joints)
    cond = float(s.get("cond_J_max", DEFAULT_COND_J_MAX))
    if not (math.isfinite(cond) and cond > 1.0):
        raise SpecError("safety.cond_J_max", f"must be a finite number > 1, got {cond}", where)
    force_range = _per_entry(s, "force_range_N", m, (DEFAULT_FORCE_RANGE_N,) * m, where)
    sigma_max = _per_entry(s, "sigma_max", m, force_range, where)
    if "tau_max" in s:
        tau_max = _per_entry(s, "tau_max", n, (), where)
    else:
        efforts = _urdf_efforts(urdf, joints)
        for j in joints:
            if j in efforts and not efforts[j] > 0:
                raise SpecError(
                    "safety.tau_max",
                    f"missing, and the URDF gives joint '{j}' no effort limit to default to",
                    where,
                )
        tau_max = tuple(efforts.get(j, math.inf) for j in joints)
    rate_default = (DEFAULT_TAU_RATE_MAX,) * n
    tau_rate_max = _per_entry(s, "tau_rate_max", n, rate_default, where)
    if not all(math.isfinite(v) for v in tau_max):
        raise SpecError("safety.tau_max", f"the torque limits {tau_max} are not finite", where)
    safe_damping = _per_entry(
        s, "safe_damping", n, tuple(damping[i][i] for i in range(n)), where, allow_zero=True
    )
    return SafetySpec(cond, force_range, sigma_max, tau_max, tau_rate_max, safe_damping)


def _monitor(
    t: dict[str, Any], env: EnvironmentSpec | None, constrained: tuple[str, ...], where: str
) -> MonitorSpec:
    """The [monitor] table with its documented defaults (the stiffness: each constrained
    coordinate's environment stiffness, N/m or N m/rad)."""
    m = len(constrained)
    k_default = (
        env.stiffness_vector(constrained) if env is not None else (DEFAULT_MONITOR_STIFFNESS,) * m
    )
    stiffness = (
        _floats(t["stiffness"], "monitor.stiffness", where, m)
        if "stiffness" in t
        else tuple(k_default)
    )
    if not all(k > 0 for k in stiffness):
        raise SpecError("monitor.stiffness", "entries must be > 0", where)
    offset = (
        _floats(t["force_offset"], "monitor.force_offset", where, m)
        if "force_offset" in t
        else (0.0,) * m
    )
    tols = []
    for key, default in (
        ("tol_abs", DEFAULT_MONITOR_TOL_ABS),
        ("tol_rel", DEFAULT_MONITOR_TOL_REL),
    ):
        v = float(t.get(key, default))
        if not (math.isfinite(v) and v >= 0):
            raise SpecError(f"monitor.{key}", f"must be a finite number >= 0, got {v}", where)
        tols.append(v)
    return MonitorSpec(stiffness, offset, tols[0], tols[1])


def _rotational_springs(
    e: dict[str, Any], task: TaskSpec, where: str
) -> tuple[float | None, tuple[float, ...]]:
    """[environment] rotational_stiffness (N m/rad) and rotational_rest (rad): required when the
    task constrains orientation coordinates (a pose task's rx, ry, rz), refused otherwise."""
    rotations = [c for c in task.constrained if c in tasks.get(task.kind).rotations]
    if not rotations:
        for key in ("rotational_stiffness", "rotational_rest"):
            if key in e:
                raise SpecError(
                    f"environment.{key}",
                    "the task constrains no orientation coordinate (rx, ry, rz of a pose task); "
                    "remove it",
                    where,
                )
        return None, ()
    if "rotational_stiffness" not in e:
        raise SpecError(
            "environment.rotational_stiffness",
            f"missing: task.constrained names orientation coordinates {rotations}; give the "
            "rotational springs' stiffness (N m/rad)",
            where,
        )
    kr = _positive(e["rotational_stiffness"], "environment.rotational_stiffness", where)
    field = "environment.rotational_rest"
    rest = _floats(e.get("rotational_rest", [0.0] * len(rotations)), field, where, len(rotations))
    if not all(abs(v) < math.pi for v in rest):
        raise SpecError(
            field, "entries must lie within +-pi rad (rotation-vector components)", where
        )
    return kr, rest


def _task(t: dict[str, Any], joints: tuple[str, ...], root: ET.Element, where: str) -> TaskSpec:
    """The [task] table: type, coordinates, which of them are constrained (r first), frame, and
    the self-motion coordinates that complete a redundant arm's task."""
    n = len(joints)
    if "type" not in t:
        raise SpecError("task.type", "missing", where)
    kind = t["type"]
    spec_kind = tasks.get(kind, where)
    for key in tasks.spec_keys():
        if key in t and key not in spec_kind.keys:
            raise SpecError(f"task.{key}", f"not used by task type '{kind}'", where)
    fields = spec_kind.parse(t, where)
    natural = tuple(fields["coordinates"])
    if "constrained" in t:
        names = t["constrained"]
        if not isinstance(names, list) or not all(isinstance(c, str) for c in names):
            raise SpecError("task.constrained", "must be a list of coordinate names", where)
        for c in names:
            if c not in natural:
                raise SpecError(
                    "task.constrained",
                    f"'{c}' is not a coordinate of task type '{kind}' ({', '.join(natural)})",
                    where,
                )
        if len(set(names)) != len(names):
            raise SpecError("task.constrained", "lists a coordinate twice", where)
        m = len(names)
        if "m" in t and t["m"] != m:
            raise SpecError("task.m", f"m = {t['m']} but task.constrained names {m}", where)
    elif "m" in t:
        m = t["m"]
        if m < 1:
            raise SpecError("task.m", f"must be >= 1, got {m}", where)
        if m > len(natural):
            raise SpecError("task.m", f"m = {m} exceeds dim x = {len(natural)}", where)
        names = list(natural[:m])
    else:
        raise SpecError("task.constrained", "missing (name the constrained coordinates)", where)
    if m < 1:
        raise SpecError("task.constrained", "must name at least one coordinate", where)
    if m > n:
        raise SpecError("task.m", f"m = {m} exceeds the number of joints n = {n}", where)
    order = tuple(natural.index(c) for c in names) + tuple(
        i for i, c in enumerate(natural) if c not in names
    )
    frame = t.get("frame")
    joint_types = {j.name: j.type for j in model_urdf.joints(root)}
    extra = self_motion.parse(t, joints, joint_types, model_urdf.links(root), where)
    return TaskSpec(
        self_motion=extra,
        kind=kind,
        m=m,
        anchor=cast(tuple[float, float, float], fields.get("anchor", (0.0, 0.0, 0.0))),
        plane=fields.get("plane", "xy"),
        frame=frame,
        coordinates=natural,
        order=order,
        reference_rpy=cast(tuple[float, float, float], fields.get("reference_rpy", (0.0,) * 3)),
    )


#: Groups of free coordinates that ``[gains] ks`` may give their own stiffness.
KS_GROUPS = ("position", "rotation")


def _ks_groups(value: Any, task: TaskSpec, where: str) -> tuple[float, tuple[float, ...]]:
    """``[gains] ks``: a number (every free coordinate), or a table ``{position = ...,
    rotation = ...}`` (N/m for lengths, N m/rad for angles). Returns (ks, weights): ks the
    first free coordinate's stiffness, weights each free coordinate's over ks (empty = all 1)."""
    if not isinstance(value, dict):
        return float(value), ()
    kinds = ["rotation" if is_angular(c) else "position" for c in task.free]
    for key, v in value.items():
        if key not in KS_GROUPS:
            raise SpecError(f"gains.ks.{key}", f"unknown group (known: {', '.join(KS_GROUPS)})",
                            where)  # fmt: skip
        if key not in kinds:
            raise SpecError(f"gains.ks.{key}", "no free coordinate of this group", where)
        _positive(v, f"gains.ks.{key}", where)
        if not v <= GAIN_MAX:
            raise SpecError(f"gains.ks.{key}", f"must be <= {GAIN_MAX:g}, got {v:g}", where)
    for kind in kinds:
        if kind not in value:
            names = ", ".join(c for c, k in zip(task.free, kinds, strict=True) if k == kind)
            raise SpecError("gains.ks", f"missing {kind} (free coordinates {names})", where)
    if not kinds:
        raise SpecError("gains.ks", "the task has no free coordinates", where)
    ks = float(value[kinds[0]])
    return ks, tuple(float(value[k]) / ks for k in kinds)


def _derive_options(d: dict[str, Any], n: int, where: str) -> tuple[str, int | None]:
    """The [derive] table: which law path to emit, and the eigensolver's fixed sweep count."""
    law = d.get("law", "auto")
    if law not in LAW_CHOICES:
        raise SpecError("derive.law", f"'{cut(law)}' is not one of {', '.join(LAW_CHOICES)}", where)
    if law == "closed_form" and n != 2:
        raise SpecError("derive.law", f"closed_form needs n = 2 joints (this spec has {n})", where)
    if law == "auto":
        law = "closed_form" if n == 2 else "kernels"
    sweeps = d.get("jacobi_sweeps")
    if sweeps is not None and not 1 <= sweeps <= 64:
        raise SpecError("derive.jacobi_sweeps", f"must be in 1..64, got {sweeps}", where)
    return law, sweeps


#: Largest gain accepted ([gains]): beyond it the law's products overflow double precision.
GAIN_MAX = 1.0e12
#: Longest servo period accepted, s.
SERVO_PERIOD_MAX = 1.0
#: Largest |q| (rad) of the [workspace] table: far beyond any joint's range, short of overflow.
JOINT_ANGLE_MAX = 1.0e3
#: Most physics steps a [simulation] may take (duration_s / physics_dt_s).
SIMULATION_STEPS_MAX = 1.0e8


def load_spec(spec: str | Path) -> RobotSpec:
    """Load and validate a spec (a TOML path or the name of a shipped robot)."""
    path = resolve_spec_path(spec)
    where = str(path)
    try:
        raw = tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("<file>", f"not valid TOML: {exc}", where) from None
    except UnicodeDecodeError as exc:
        raise SpecError(
            "<file>", f"not UTF-8 text (byte {exc.start}: {exc.object[exc.start]:#04x})", where
        ) from None
    except RecursionError:
        raise SpecError("<file>", "not valid TOML: values nested too deeply", where) from None
    except OSError as exc:
        raise SpecError("<file>", f"cannot read: {exc.strerror}", where) from None
    _check_keys(raw, _SCHEMA, "", where)
    for key in _REQUIRED:
        if key not in raw:
            raise SpecError(key, "missing", where)

    name = raw["name"]
    check_name(name, where)
    if "\0" in raw["urdf"]:
        raise SpecError("urdf", f"{_shown(raw['urdf'])} contains a NUL character", where)
    try:
        urdf = (path.parent / raw["urdf"]).resolve()
        readable = urdf.is_file()
    except OSError as exc:
        raise SpecError(
            "urdf", f"cannot read URDF file {_shown(raw['urdf'])}: {exc.strerror}", where
        ) from None
    if not readable:
        raise SpecError("urdf", f"cannot read URDF file {cut(str(urdf))}", where)
    joints = raw["joints"]
    if not joints or not all(isinstance(j, str) for j in joints):
        raise SpecError("joints", "must be a non-empty list of joint names", where)
    if len(set(joints)) != len(joints):
        raise SpecError("joints", "lists a joint twice", where)
    n = len(joints)
    locked = tuple((str(k), float(v)) for k, v in raw.get("locked", {}).items())
    if raw["ee_frame"] == raw["base_frame"]:
        raise SpecError(
            "ee_frame",
            f"is the base frame '{cut(raw['base_frame'])}': J would be 0 everywhere",
            where,
        )
    source_urdf = urdf
    urdf = model_urdf.model_urdf(source_urdf, tuple(joints), dict(locked), where)
    _check_frames(urdf, raw, where)

    task = _task(raw["task"], tuple(joints), model_urdf.read(urdf, where), where)
    if n != task.dim:
        own, extra = len(task.coordinates), len(task.self_motion)
        if n > task.dim:
            more = n - task.dim
            hint = "swivel" if n == 7 and own == 6 else f"joint:{joints[0]}"
            raise SpecError(
                "joints",
                f"{n} joints for {task.dim} task coordinates (redundant arm); phforce needs a "
                f"square J: complete the task with {more} self-motion coordinate"
                f'{"s" if more > 1 else ""} in [task] self_motion (e.g. ["{hint}"], see the '
                "redundant arms section of docs/robots.md)",
                where,
            )
        what = f" ({extra} of them self-motion: too many)" if extra else " (too few joints)"
        raise SpecError(
            "joints",
            f"{n} joints for {task.dim} task coordinates{what}; phforce needs a square J",
            where,
        )

    if "damping" not in raw["dynamics"]:
        raise SpecError("dynamics.damping", "missing", where)
    damping = _damping(raw["dynamics"]["damping"], n, where)
    gravity = _floats(
        raw["dynamics"].get("gravity", list(DEFAULT_GRAVITY)), "dynamics.gravity", where, 3
    )
    gravity_comp = bool(raw["dynamics"].get("gravity_compensation", True))
    law, sweeps = _derive_options(raw.get("derive", {}), n, where)
    if task.self_motion and law == "closed_form":  # the closed form's chart is the task's alone
        if raw.get("derive", {}).get("law", "auto") == "closed_form":
            raise SpecError(
                "derive.law", "closed_form has no self-motion coordinates: use kernels", where
            )
        law = "kernels"

    g = raw["gains"]
    for key in ("kf", "ks", "kpi", "ksigma"):
        if key not in g:
            raise SpecError(f"gains.{key}", "missing", where)
        if key != "ks" or not isinstance(g[key], dict):
            _positive(g[key], f"gains.{key}", where)
            if not g[key] <= GAIN_MAX:
                raise SpecError(f"gains.{key}", f"must be <= {GAIN_MAX:g}, got {g[key]:g}", where)
    ks, weights = _ks_groups(g["ks"], task, where)
    gains = Gains(float(g["kf"]), ks, float(g["kpi"]), float(g["ksigma"]), weights)

    tg = raw["targets"]
    if "f" not in tg:
        raise SpecError("targets.f", "missing", where)
    f_star = _floats(tg["f"], "targets.f", where, task.m)
    if ("s" in tg) == ("s_deg" in tg):
        raise SpecError("targets.s", "give exactly one of s (SI units) or s_deg (degrees)", where)
    if "s_deg" in tg:
        linear = [c for c in task.free if not is_angular(c)]
        if linear:
            raise SpecError(
                "targets.s_deg",
                f"the free coordinates include lengths ({', '.join(linear)}); give targets.s "
                "in SI units (m, rad) instead",
                where,
            )
        s_star = tuple(math.radians(v) for v in _floats(tg["s_deg"], "targets.s_deg", where))
    else:
        s_star = _floats(tg["s"], "targets.s", where)
    if len(s_star) != task.dim - task.m:
        raise SpecError("targets.s", f"must have {task.dim - task.m} entries", where)

    sv = raw["servo"]
    if "period_s" not in sv:
        raise SpecError("servo.period_s", "missing", where)
    period = _positive(sv["period_s"], "servo.period_s", where)
    if not period <= SERVO_PERIOD_MAX:
        raise SpecError(
            "servo.period_s", f"must be at most {SERVO_PERIOD_MAX:g} s, got {period:g}", where
        )
    cutoff = _estimator_scalar(sv, estimator_kinds.param("fdot_cutoff_hz"), where)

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
    for key, vals in (("q_min", q_min), ("q_max", q_max), ("q_seed", q_seed)):
        if not all(abs(v) <= JOINT_ANGLE_MAX for v in vals):
            raise SpecError(
                f"workspace.{key}", f"entries must lie within +-{JOINT_ANGLE_MAX:g} rad", where
            )

    env = None
    if "environment" in raw:
        e = raw["environment"]
        for key in ("stiffness", "rest_length"):
            if key not in e:
                raise SpecError(f"environment.{key}", "missing", where)
        env = EnvironmentSpec(
            _positive(e["stiffness"], "environment.stiffness", where),
            _positive(e["rest_length"], "environment.rest_length", where),
            cast(
                tuple[float, float],
                _floats(
                    e.get("stiffness_poly", [0.0, 0.0]), "environment.stiffness_poly", where, 2
                ),
            ),
            *_rotational_springs(e, task, where),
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
            push_time_s=_finite(s.get("push_time_s", 0.0), "simulation.push_time_s", where),
            push_duration_s=_finite(
                s.get("push_duration_s", 0.0), "simulation.push_duration_s", where
            ),
            push_force=cast(
                tuple[float, float, float],
                _floats(s.get("push_force", [0.0, 0.0, 0.0]), "simulation.push_force", where, 3),
            ),
            force_noise_std=float(s.get("force_noise_std", 0.0)),
            seed=int(s.get("seed", 0)),
        )
        if not 0 <= sim.seed < 2**63:
            raise SpecError("simulation.seed", f"must be in 0 .. 2^63 - 1, got {sim.seed}", where)
        if not sim.duration_s / sim.physics_dt_s <= SIMULATION_STEPS_MAX:
            raise SpecError(
                "simulation.duration_s",
                f"duration_s / physics_dt_s = {sim.duration_s / sim.physics_dt_s:.3g} physics "
                f"steps (at most {SIMULATION_STEPS_MAX:g})",
                where,
            )
        if not (math.isfinite(sim.force_noise_std) and sim.force_noise_std >= 0):
            raise SpecError("simulation.force_noise_std", "must be finite and >= 0", where)
        if sim.physics_dt_s > period:
            raise SpecError("simulation.physics_dt_s", "must not exceed servo.period_s", where)
        ratio = period / sim.physics_dt_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise SpecError(
                "simulation.physics_dt_s", "servo.period_s must be a multiple of it", where
            )
        if sim.push_duration_s < 0:
            raise SpecError("simulation.push_duration_s", "must be >= 0", where)
        if not 0 <= sim.push_time_s <= sim.duration_s:
            raise SpecError("simulation.push_time_s", "push must lie inside the run", where)

    safety = _safety(raw.get("safety", {}), urdf, tuple(joints), damping, task.m, where)
    monitor = _monitor(raw.get("monitor", {}), env, task.constrained, where)
    estimator = _estimator(sv, monitor.stiffness, task.m, where)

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
        scenario=ScenarioSpec(
            environment=env, simulation=sim, q_min=q_min, q_max=q_max, q_seed=q_seed
        ),
        raw=raw,
        safety=safety,
        monitor=monitor,
        gravity=cast(tuple[float, float, float], gravity),
        gravity_compensation=gravity_comp,
        law=law,
        jacobi_sweeps=sweeps,
        estimator=estimator,
        source_urdf=source_urdf,
        locked=locked,
    )


#: A tool frame's link may carry at most this fraction of the robot's mass: the simulated force
#: sensor sits at the tool frame's origin and also measures the inertia of what hangs beyond it.
TOOL_MASS_FRACTION = 1e-3


#: The C99 keywords (ISO/IEC 9899:1999, 6.4.1): not usable as a robot name (it prefixes C names).
C99_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)
#: Longest robot name accepted (it becomes part of every emitted C symbol and file name).
NAME_MAX_LENGTH = 64


def check_name(name: str, where: str = "") -> None:
    """Refuse a robot name that is not a plain ASCII C identifier of at most
    :data:`NAME_MAX_LENGTH` characters, is a C99 keyword, collides with the runtime's names
    (``phf``, ``phf_*``, ``PHF_*``) or has a leading, trailing or double underscore (CasADi
    refuses those in function names)."""
    shown = name if len(name) <= 40 else name[:40] + "..."
    if len(name) > NAME_MAX_LENGTH:
        raise SpecError(
            "name", f"'{shown}' has {len(name)} characters (at most {NAME_MAX_LENGTH})", where
        )
    if not (name.isascii() and name.isidentifier()):
        raise SpecError(
            "name", f"'{shown}' must be a C identifier (ASCII letters, digits, _)", where
        )
    if name in C99_KEYWORDS:
        raise SpecError("name", f"'{name}' is a C keyword", where)
    if name == "phf" or name.lower().startswith("phf_"):
        raise SpecError("name", f"'{name}' collides with the runtime's names (phf, phf_*)", where)
    if name.startswith("_") or name.endswith("_") or "__" in name:
        raise SpecError("name", f"'{name}' has a leading, trailing or double underscore", where)


def _check_frames(urdf: Path, raw: dict[str, Any], where: str) -> None:
    """The spec's frames are links of the model URDF; the tool frame's link carries (almost) no
    mass. Frames are URDF links: a joint of the same name (common in ROS URDFs) is not one."""
    root = model_urdf.read(urdf, where)
    names = model_urdf.links(root)
    joint_names = {j.name for j in model_urdf.joints(root)}
    task = raw.get("task", {})
    keys = ("base_frame", "ee_frame") + (("task.frame",) if "frame" in task else ())
    for key in keys:
        frame = task["frame"] if key == "task.frame" else raw[key]
        if frame in names:
            continue
        shown = ", ".join(names[:40]) + (", ..." if len(names) > 40 else "")
        what = "names a joint, not a link" if frame in joint_names else "is not a link"
        raise SpecError(key, f"'{cut(frame)}' {what} of the URDF (links: {shown})", where)
    ee = raw["ee_frame"]
    mass, total = model_urdf.link_mass(root, ee), model_urdf.total_mass(root)
    if not mass <= TOOL_MASS_FRACTION * total:
        raise SpecError(
            "ee_frame",
            f"link '{ee}' carries {mass:.4g} kg (with the links fixed to it) of the robot's "
            f"{total:.4g} kg: a force sensor at its origin would also measure that mass's "
            "inertia; use a massless tool frame beyond it (a link with no <inertial> on a fixed "
            f"joint; `phforce new --ee {ee}` adds one)",
            where,
        )


def _estimator_scalar(sv: dict[str, Any], p: estimator_kinds.Param, where: str) -> float:
    """``[servo] p.key`` (default ``p.default``), checked against ``p``'s range."""
    value = float(sv[p.key]) if p.key in sv else estimator_kinds.default(p.key)
    if not p.admits(value):
        note = f" ({p.range_note})" if p.range_note else ""
        shown = "be > 0" if p.interval() == "> 0" else f"lie in {p.interval()}{note}"
        raise SpecError(f"servo.{p.key}", f"must {shown}, got {value}", where)
    return value


def _estimator(sv: dict[str, Any], k_hat: tuple[float, ...], m: int, where: str) -> EstimatorSpec:
    """[servo] fdot_*: the estimator kind and its parameters, each key as
    phforce.core.estimator_kinds.PARAMS describes it (a vector's default repeats its template per
    direction, ``k_hat`` standing for the [monitor] stiffness estimate)."""
    kind = sv.get("fdot_estimator", estimator_kinds.DEFAULT_KIND)
    if kind not in estimator_kinds.NAMES:
        raise SpecError(
            "servo.fdot_estimator",
            f"must be one of {', '.join(estimator_kinds.NAMES)}, got {_shown(kind)}",
            where,
        )
    values: dict[str, Any] = {}
    for p in estimator_kinds.PARAMS:
        if p.shape == estimator_kinds.SCALAR:
            values[p.field] = _estimator_scalar(sv, p, where)
            continue
        default = [k if t == "k_hat" else t for k in k_hat for t in p.template]
        length = m * len(p.template)
        values[p.field] = _floats(sv.get(p.key, default), f"servo.{p.key}", where, length)
    return EstimatorSpec(kind=kind, **values)


def check_against_urdf(spec: RobotSpec) -> None:
    """Check that the URDF parses and has the spec's joints (revolute, in one chain) and frames."""
    import pinocchio as pin  # URDF parsing

    where = str(spec.path)
    try:  # urdfdom prints its complaints to the console: they become part of the one message
        with model_urdf.native_output_captured() as printed:
            model = pin.buildModelFromUrdf(str(spec.urdf))
    except Exception as exc:  # pinocchio raises ValueError/RuntimeError with a message
        said = [ln.strip() for ln in printed + str(exc).strip().splitlines() if ln.strip()]
        first = cut(said[0]) if said else type(exc).__name__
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
        if not model.existFrame(frame, pin.FrameType.BODY):
            bodies = ", ".join(f.name for f in model.frames if f.type == pin.FrameType.BODY)
            raise SpecError(key, f"no frame '{frame}' in the URDF (links: {bodies})", where)
    frame = spec.task.frame
    if frame is not None:
        if not model.existFrame(frame, pin.FrameType.BODY):
            bodies = ", ".join(f.name for f in model.frames if f.type == pin.FrameType.BODY)
            raise SpecError(
                "task.frame", f"no frame '{frame}' in the URDF (links: {bodies})", where
            )
        # the task frame must be fixed relative to the base frame: compare two configurations
        data = model.createData()
        fb = model.getFrameId(spec.base_frame, pin.FrameType.BODY)
        ft = model.getFrameId(frame, pin.FrameType.BODY)
        rel = []
        for k in range(2):
            qf = pin.neutral(model)
            for j, joint in enumerate(spec.joints):
                qf[model.joints[model.getJointId(joint)].idx_q] = 0.3 + 0.7 * k * (j + 1)
            pin.framesForwardKinematics(model, data, qf)
            rel.append((data.oMf[fb].inverse() * data.oMf[ft]).homogeneous)
        if abs(rel[0] - rel[1]).max() > 1e-12:
            raise SpecError(
                "task.frame", f"frame '{frame}' moves with the joints relative to base_frame", where
            )
