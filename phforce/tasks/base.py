"""The task-kind interface (:class:`TaskKind`) and the registry of kinds (:func:`register`,
:func:`get`, :func:`kinds`). See the package docstring for what a kind holds and how to add one.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from phforce.core.errors import PhforceError, SpecError, cut

if TYPE_CHECKING:
    import casadi as cs

    from phforce.core.spec import RobotSpec, TaskSpec
    from phforce.reference.model import Reference

#: Planes of the task frame (``[task] plane``): the two axes spanning each, right-handed (the
#: third axis of the frame is their normal, ``NORMALS``).
PLANES = {"xy": (0, 1), "yz": (1, 2), "zx": (2, 0)}
#: The normal axis of each plane (x cross y = z, y cross z = x, z cross x = y).
NORMALS = {"xy": 2, "yz": 0, "zx": 1}
#: Position axes of the task frame by name.
AXES = {"x": 0, "y": 1, "z": 2}
#: The rotation vector's components by name (TaskKind.rotations).
ROTATION_VECTOR = {"rx": 0, "ry": 1, "rz": 2}

#: A chart's value, Jacobian and Jacobian derivatives: x (k), J = dx/dq (k x n) and dJ/dq_j in
#: dJ[:, :, j] (k x n x n); batched with a leading sample axis.
Chart = tuple[np.ndarray, np.ndarray, np.ndarray]


#: A sine or cosine of a constant angle (an rpy angle of the spec or of a URDF origin) closer to
#: 0 than this is taken as exactly 0: cos(pi/2) in doubles is 6.1e-17, sin(pi) 1.2e-16, and such
#: residues of the rounding of pi/2 would otherwise survive as nonzero constants through every
#: product of the kinematic chain (the counts: docs/design-general-n.md, "Exact rotations"). An
#: angle given to fewer digits keeps its own sine and cosine (ur5's 1.57079632679: cos = 4.9e-12).
TRIG_ZERO = 1e-15


def exact_trig_value(v: float) -> float:
    """``v`` (a sine or cosine of a constant angle) with a residue below TRIG_ZERO in magnitude
    set to 0."""
    return 0.0 if abs(v) < TRIG_ZERO else v


def _cos_sin(angle: float) -> tuple[float, float]:
    """cos and sin of ``angle`` through :func:`exact_trig_value`: a multiple of 90 degrees gives
    an exact rotation, so the task's kernels carry no products of the residue."""
    return exact_trig_value(math.cos(angle)), exact_trig_value(math.sin(angle))


def rpy_matrix(rpy: tuple[float, ...]) -> tuple[tuple[float, ...], ...]:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention, as nested tuples (row-major), the
    sines and cosines of multiples of 90 degrees exact (:func:`_cos_sin`)."""
    cr, sr = _cos_sin(rpy[0])
    cp, sp = _cos_sin(rpy[1])
    cy, sy = _cos_sin(rpy[2])
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def skew_batch(v: np.ndarray) -> np.ndarray:
    """[v]x for every row of v (N, 3)."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -v[:, 2], v[:, 1]
    out[:, 1, 0], out[:, 1, 2] = v[:, 2], -v[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -v[:, 1], v[:, 0]
    return out


def floats(value: Any, field: str, where: str, length: int | None = None) -> tuple[float, ...]:
    """A list of finite numbers (``length`` of them when given), else SpecError naming ``field``."""
    if not isinstance(value, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise SpecError(field, f"must be a list of numbers, got {shown(value)}", where)
    if length is not None and len(value) != length:
        raise SpecError(field, f"must have {length} entries, got {len(value)}", where)
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise SpecError(field, "entries must be finite", where)
    return out


def shown(value: Any) -> str:
    """``repr(value)`` for a message, cut to errors.SHOWN_MAX characters."""
    try:
        return cut(repr(value))
    except RecursionError:
        return f"a deeply nested {type(value).__name__}"


def toml_list(values: np.ndarray | list[float] | tuple[float, ...]) -> str:
    """A TOML array of the numbers ``values``, each rounded to 6 decimals."""
    return "[" + ", ".join(repr(round(float(v), 6)) for v in values) + "]"


def axis_length(name: str, d: np.ndarray, axes: list[np.ndarray], grad: np.ndarray) -> float:
    """r = g' d along the task frame's axis g named ``name`` (x, y, z); writes g into ``grad``."""
    axis = axes[AXES[name]]
    grad[:] = axis
    return float(axis @ d)


def parse_plane(t: dict[str, Any], where: str) -> str:
    """``[task] plane`` (default ``xy``), one of :data:`PLANES`."""
    plane = t.get("plane", "xy")
    if plane not in PLANES:
        raise SpecError("task.plane", f"must be one of {', '.join(PLANES)}", where)
    return str(plane)


def parse_anchor(t: dict[str, Any], kind: str, where: str) -> tuple[float, ...]:
    """``[task] anchor`` (required): a point of the task frame, m."""
    if "anchor" not in t:
        raise SpecError("task.anchor", f"missing ({kind} coordinates need an anchor)", where)
    return floats(t["anchor"], "task.anchor", where, 3)


def parse_plane_and_anchor(t: dict[str, Any], kind: str, where: str) -> dict[str, Any]:
    """``[task] plane`` then ``anchor`` (:func:`parse_plane`, :func:`parse_anchor`), as the
    TaskSpec fields ``plane`` and ``anchor``."""
    plane = parse_plane(t, where)
    return {"plane": plane, "anchor": parse_anchor(t, kind, where)}


class TaskKind:
    """One task kind: its coordinates, spec keys, charts, batch form, plant environment and C
    export. Subclasses set the class attributes and override the methods their kind needs; a
    method a kind does not support raises PhforceError naming the kind (never a silent default).
    """

    #: The value of ``[task] type``.
    name: ClassVar[str] = ""
    #: Natural coordinate names (before the constrained ones are moved to the front).
    coordinates: ClassVar[tuple[str, ...]] = ()
    #: The coordinates measured in radians.
    angular: ClassVar[tuple[str, ...]] = ()
    #: The coordinates a rotational spring of the plant may constrain (N m/rad): components
    #: rx, ry, rz of the rotation vector of R_ref' R (``reference_rpy``), which the plant
    #: measures from the tool orientation.
    rotations: ClassVar[tuple[str, ...]] = ()
    #: ``[task]`` keys this kind reads, with their type for the spec's key check (spec._SCHEMA).
    keys: ClassVar[dict[str, Any]] = {}
    #: docs/spec.md: what the coordinates are, and what each key means.
    summary: ClassVar[str] = ""
    key_docs: ClassVar[str] = ""
    #: docs/spec.md: how the MuJoCo plant realises the environment.
    environment_docs: ClassVar[str] = ""
    #: Whether :meth:`batch_chart` evaluates the chart on arrays (proofcheck); else per sample.
    vectorised: ClassVar[bool] = False
    #: Whether ``phforce export-plant`` (and examples/rt_loop) can carry the plant.
    exports_c: ClassVar[bool] = False
    #: Whether ``phforce new`` writes specs of this kind: it then defines the attributes below
    #: and every ``authoring_*`` method (:func:`register` checks); else those methods raise.
    authorable: ClassVar[bool] = False
    #: The joint count for which ``phforce new`` picks this kind when no task is given (its
    #: number of coordinates), or None; a :attr:`redundant` default is also picked for more
    #: joints, up to the next larger default.
    default_joints: ClassVar[int | None] = None
    #: Whether ``phforce new`` writes the kind for an arm with more joints than coordinates,
    #: completed by self-motion coordinates.
    redundant: ClassVar[bool] = False
    #: The constrained coordinate ``phforce new`` writes when none is given, and those it may
    #: write (one of them, the simulated spring's).
    default_constrained: ClassVar[tuple[str, ...]] = ()
    constrainable: ClassVar[tuple[str, ...]] = ()

    @property
    def dimension(self) -> int:
        """The number of natural coordinates."""
        return len(self.coordinates)

    # --- spec ------------------------------------------------------------------------------
    def parse(self, t: dict[str, Any], where: str) -> dict[str, Any]:
        """The kind's TaskSpec fields from the ``[task]`` table (its own keys, validated):
        ``coordinates`` (natural order) and any of ``anchor``, ``plane``, ``reference_rpy``."""
        return {"coordinates": self.coordinates}

    # --- CasADi (derive/task.py; casadi imported here, never at module level) --------------
    def casadi_coordinates(self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None) -> cs.SX:
        """The natural coordinates as CasADi SX of the tool position (and rotation)."""
        raise PhforceError(f"task type '{self.name}' has no CasADi chart")

    def casadi_jacobian(
        self, task: TaskSpec, tool: cs.SX, rotation: cs.SX | None, velocity_jacobian: cs.SX
    ) -> cs.SX:
        """dx/dq of the natural coordinates from the geometric Jacobian [v; omega] (task frame).

        Default, for a chart of the tool position alone: the chart's exact 3-vector Jacobian
        times the linear rows."""
        import casadi as cs

        p = cs.SX.sym("p", 3)
        chart = cs.jacobian(self.casadi_coordinates(task, p, None), p)
        return cs.substitute(chart, p, tool) @ velocity_jacobian[:3, :]

    # --- NumPy (phforce/reference/model.py; independent of CasADi) --------------------------------
    def reference_chart(self, ref: Reference, q: np.ndarray) -> Chart:
        """x, J and dJ/dq_j of the natural coordinates at q (Pinocchio kinematics from ``ref``)."""
        raise PhforceError(f"task type '{self.name}' has no NumPy chart")

    def batch_chart(self, ref: Reference, raw: dict[str, np.ndarray]) -> Chart:
        """:meth:`reference_chart` on arrays (natural order), from proofcheck's batched
        kinematics ``raw`` (``e``, ``R``, ``je``, ``jw``, ``he``, ``dw``); only when
        :attr:`vectorised`."""
        raise PhforceError(f"task type '{self.name}' has no vectorised chart")

    # --- MuJoCo plant (phforce/sim/plant.py) -----------------------------------------------------
    def measure(self, task: TaskSpec, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The natural coordinates of a tool pose measured in the plant (task frame)."""
        raise PhforceError(f"the plant has no task coordinates for task type '{self.name}'")

    def environment(self, spec: RobotSpec) -> str:
        """How the plant realises the spec's environment: ``"chain"`` (a spatial tendon to the
        anchor), ``"axis"`` (ideal springs along the constrained lengths, :meth:`spring_length`)
        or ``"surface"`` (those plus rotational springs on :attr:`rotations`); PhforceError when
        it cannot."""
        raise PhforceError(f"spec '{spec.name}': no MuJoCo environment for task type '{self.name}'")

    def chain_length(
        self, task: TaskSpec, d: np.ndarray, axes: list[np.ndarray], grad: np.ndarray
    ) -> float:
        """A chain's r from d = tool - anchor (world) and the task frame's world axes; writes
        the unit world gradient dr/dp into ``grad`` (0 where undefined)."""
        raise PhforceError(f"task type '{self.name}' has no elastic chain")

    def chain_dims(self, task: TaskSpec) -> list[int]:
        """The axes a chain's length is measured over (exported plants' ``phf_dims``)."""
        raise PhforceError(f"task type '{self.name}' has no elastic chain")

    def spring_length(
        self,
        task: TaskSpec,
        name: str,
        d: np.ndarray,
        axes: list[np.ndarray],
        grad: np.ndarray,
    ) -> float:
        """The constrained length ``name`` from d = tool - task frame origin (world) and the
        task frame's world axes; writes its world gradient dr/dp (a unit vector, orthogonal to
        the other constrained lengths' gradients) into ``grad``."""
        raise PhforceError(f"task type '{self.name}' has no spring along '{name}'")

    # --- phforce new (phforce/apps/new.py) ----------------------------------------------------
    def not_authorable(self) -> PhforceError:
        """The error for a kind ``phforce new`` does not write, naming the kinds it writes."""
        return PhforceError(
            f"task type '{self.name}' is not written by `phforce new` (it writes "
            f"{', '.join(authorable_kinds())}): write its [task] table by hand"
        )

    def authoring_rows(self, jg: np.ndarray) -> np.ndarray:
        """The rows of the geometric Jacobian ``jg`` = [Jv; Jw] (task frame, 6 x n) whose
        cond ``phforce new`` minimises over the seed candidates and the workspace box."""
        raise self.not_authorable()

    def authoring_direction(self, constrained: str) -> np.ndarray:
        """The unit vector (task frame) along which the constrained coordinate ``constrained``
        grows at the seed: the simulated spring pulls along it."""
        raise self.not_authorable()

    def authoring_anchor(
        self, pos: np.ndarray, direction: np.ndarray, distance: float
    ) -> np.ndarray | None:
        """The ``anchor`` written for the seed's tool position ``pos``: ``distance`` behind it
        along ``direction``; None for a kind without an anchor."""
        raise self.not_authorable()

    def authoring_jacobian(
        self, pos: np.ndarray, jg: np.ndarray, anchor: np.ndarray | None
    ) -> np.ndarray:
        """J of the written chart (natural order) at a tool position ``pos`` with geometric
        Jacobian ``jg``, about ``anchor`` (the rotation rows at the seed's orientation)."""
        raise self.not_authorable()

    def authoring_values(self, pos: np.ndarray, anchor: np.ndarray | None) -> dict[str, float]:
        """The natural coordinates of the written chart at the seed's tool position ``pos``
        (rotations: 0, the reference orientation being the seed's)."""
        raise self.not_authorable()

    def authoring_task_lines(self, anchor: np.ndarray | None, rot: np.ndarray) -> list[str]:
        """The kind's own ``[task]`` lines (after ``type`` and ``constrained``) for the seed's
        tool orientation ``rot`` and the written ``anchor``."""
        raise self.not_authorable()

    # --- helpers for the kinds ---------------------------------------------------------------
    def chain_environment(self, spec: RobotSpec, coordinate: str = "distance") -> str:
        """``"chain"`` when ``coordinate`` alone is constrained (m = 1), else PhforceError."""
        task = spec.task
        constrained = task.names[: task.m]
        if task.m != 1:
            raise PhforceError(
                f"spec '{spec.name}' has m = {task.m}: the MuJoCo plant models one elastic chain "
                "along r (m = 1)"
            )
        if constrained != (coordinate,):
            raise PhforceError(
                f"spec '{spec.name}': the MuJoCo plant models the {self.name} task's environment "
                f'as an elastic chain along the {coordinate} (constrained = ["{coordinate}"]), '
                f"not {list(constrained)}"
            )
        return "chain"

    def spring_environment(self, spec: RobotSpec, lengths: tuple[str, ...]) -> str:
        """``"axis"`` when every constrained coordinate is one of ``lengths``, ``"surface"``
        when some are :attr:`rotations` too, else PhforceError."""
        task = spec.task
        constrained = task.names[: task.m]
        bad = [c for c in constrained if c not in lengths and c not in self.rotations]
        if bad:
            what = f" (and rotational springs about {', '.join(self.rotations)})" * bool(
                self.rotations
            )
            raise PhforceError(
                f"spec '{spec.name}': the MuJoCo plant models springs along "
                f"{', '.join(lengths)}{what} only for a {self.name} task; constrained "
                f"coordinates {bad} are neither"
            )
        if any(c in self.rotations for c in constrained):
            if spec.environment is not None and spec.environment.rotational_stiffness is None:
                raise PhforceError(
                    f"spec '{spec.name}': constrained orientation coordinates need "
                    "environment.rotational_stiffness (N m/rad)"
                )
            return "surface"
        return "axis"


_REGISTRY: dict[str, TaskKind] = {}


def register(cls: type[TaskKind]) -> type[TaskKind]:
    """Class decorator: add one instance of the kind ``cls`` to the registry under ``cls.name``."""
    if not cls.name or cls.name in _REGISTRY:
        raise PhforceError(f"task kind {cls.__name__}: name {cls.name!r} is empty or taken")
    unknown = set(cls.angular) - set(cls.coordinates)
    if unknown or not set(cls.rotations) <= set(cls.angular) & set(ROTATION_VECTOR):
        raise PhforceError(f"task kind {cls.name}: angular/rotations not among its coordinates")
    if cls.authorable:
        check_authorable(cls)
    _REGISTRY[cls.name] = cls()
    return cls


class AnchorAuthoring:
    """``phforce new``'s anchor for the charts about one (polar, spherical): it lies ``distance``
    behind the seed's tool position along the kind's :meth:`TaskKind.authoring_direction`. Listed
    before TaskKind in a kind's bases."""

    def authoring_anchor(
        self, pos: np.ndarray, direction: np.ndarray, distance: float
    ) -> np.ndarray | None:
        """``distance`` behind the tool along ``direction``."""
        return pos - distance * direction


class AxisAuthoring:
    """``phforce new``'s spring direction and anchor for the charts of the tool position along
    the task frame's axes (cartesian, pose): the constrained axis itself, and no anchor. Listed
    before TaskKind in a kind's bases."""

    def authoring_direction(self, constrained: str) -> np.ndarray:
        """The position axis ``constrained``."""
        return np.eye(3)[AXES[constrained]]

    def authoring_anchor(
        self, pos: np.ndarray, direction: np.ndarray, distance: float
    ) -> np.ndarray | None:
        """None: the chart has no anchor."""
        return None


#: The methods an authorable kind defines (:attr:`TaskKind.authorable`).
AUTHORING_METHODS = (
    "authoring_rows",
    "authoring_direction",
    "authoring_anchor",
    "authoring_jacobian",
    "authoring_values",
    "authoring_task_lines",
)


def check_authorable(cls: type[TaskKind]) -> None:
    """PhforceError unless the authorable kind ``cls`` defines every authoring method and its
    constrained coordinates and default joint count fit its coordinates and the registry."""
    missing = [m for m in AUTHORING_METHODS if getattr(cls, m) is getattr(TaskKind, m)]
    if missing:
        raise PhforceError(f"task kind {cls.name}: authorable but no {', '.join(missing)}")
    constrainable = set(cls.constrainable)
    if not cls.default_constrained or not (
        set(cls.default_constrained) <= constrainable <= set(cls.coordinates)
    ):
        raise PhforceError(
            f"task kind {cls.name}: default_constrained not among constrainable, or those not "
            "among its coordinates"
        )
    if cls.default_joints is not None:
        if cls.default_joints != len(cls.coordinates):
            raise PhforceError(f"task kind {cls.name}: default_joints is not its dimension")
        taken = [k.name for k in _REGISTRY.values() if k.default_joints == cls.default_joints]
        if taken:
            raise PhforceError(
                f"task kind {cls.name}: {taken[0]} is already the default for "
                f"{cls.default_joints} joints"
            )


def kinds() -> tuple[str, ...]:
    """The registered kinds' names, in registration order."""
    return tuple(_REGISTRY)


def authorable_kinds() -> tuple[str, ...]:
    """The kinds ``phforce new`` writes (:attr:`TaskKind.authorable`), in registration order."""
    return tuple(name for name, kind in _REGISTRY.items() if kind.authorable)


def default_joint_counts() -> dict[str, int]:
    """Each authorable kind that ``phforce new`` picks by default, with its joint count, the
    largest count first."""
    out = {k.name: k.default_joints for k in _REGISTRY.values() if k.authorable}
    counts = {name: n for name, n in out.items() if n is not None}
    return dict(sorted(counts.items(), key=lambda item: -item[1]))


def get(kind: str, where: str = "") -> TaskKind:
    """The registered kind ``kind``; SpecError on ``task.type`` naming the known kinds."""
    try:
        return _REGISTRY[kind]
    except (KeyError, TypeError):
        raise SpecError(
            "task.type", f"'{cut(str(kind))}' is not one of {', '.join(_REGISTRY)}", where
        ) from None


def spec_keys() -> dict[str, Any]:
    """Every kind's ``[task]`` keys with their types (the union, for the spec's key check)."""
    out: dict[str, Any] = {}
    for kind in _REGISTRY.values():
        out.update(kind.keys)
    return out
