"""The MuJoCo validation plant: the spec's robot, from its URDF, pulling an elastic environment.

Why one module of this size: the model is built, stepped and measured through one MjSpec and
its compiled MjModel, and the environment springs, the sensor and the loop share the body and
tendon indices that building them creates; split, each part would take that state as arguments.

The plant is independent of the derived model (no CasADi, nothing from ``phforce.derive`` or
``phforce.codegen``): MuJoCo integrates the rigid-body dynamics of the URDF, the environment is a
MuJoCo spatial tendon or an ideal axis spring, the force is read from MuJoCo force/torque sensors.
It is built with the MjSpec API:

* the URDF is loaded with :meth:`mujoco.MjSpec.from_file` (its ``<mujoco><compiler
  fusestatic="false"/></mujoco>`` block keeps the fixed end-effector link a body);
* joint damping is the diagonal of the spec's B, armature and friction loss are 0, contacts are
  disabled, the timestep is ``simulation.physics_dt_s``, gravity is on (``dynamics.gravity``, in
  the world frame; the controller compensates it from its own model, the plant does not help);
* a site ``phf_tool`` at the origin of the body ``ee_frame``, and ``force`` and ``torque``
  sensors ``phf_force``/``phf_torque`` at it (a wrist sensor: :meth:`Plant.raw_wrench`); with
  ``tool_payload`` a tool body ``phf_payload`` beyond it, whose weight and inertia the sensor
  reads;
* the elastic environment, V = 1/2 k sum_i (r_i - L0)^2 with k = ``environment.stiffness`` and
  L0 = ``environment.rest_length``, depends on the task's constrained coordinates r only (the
  paper's lossless environment, eqs 3, 12-13), and is realised as the task kind says
  (``TaskKind.environment`` and its ``chain_length``/``spring_length``, phforce/tasks/):

  - ``polar``/``spherical`` with r = the distance to ``task.anchor`` (m = 1): a site
    ``phf_anchor`` at the anchor (on the task frame's body) and a spatial tendon ``phf_chain``
    from it to ``phf_tool``, stiffness k, rest length L0, no damping (the paper's elastic chain;
    L = the 3-D distance, equal to the polar r when the tool moves in the anchor's plane);
  - ``cartesian``/``pose`` with r among the position coordinates x, y, z of the task frame: an
    ideal spring along each constrained axis (think of a sprung plate on a frictionless slide),
    V = 1/2 k (r_i - L0)^2: its rest position is r_i = L0 and it exerts no force along the free
    coordinates and no torque. MuJoCo has no element for a fixed-direction spring whose force
    its force sensor sees (actuator and tendon forces enter joint space; the sensor sees body
    wrenches), so the plant applies the spring force -k (r_i - L0) e_i at the tool site as an
    external wrench (``xfrc_applied``), computed from MuJoCo's kinematics at every substep
    (explicit, like MuJoCo's own passive tendon spring). A kind may constrain another length
    the same way (its ``spring_length`` gives r_i and the unit gradient g_i = dr_i/dp, e.g. a
    radius about an axis): the spring force is then -k (r_i - L0) g_i;
  - ``pose`` with r among x, y, z and the rotation-vector components rx, ry, rz of
    theta = log(R_ref' R) (R the tool orientation in the task frame): a compliant surface, the
    axis springs above plus a rotational spring about each constrained orientation coordinate,
    V = 1/2 k_r (theta_j - theta0_j)^2 (``environment.rotational_stiffness``,
    ``rotational_rest``). With A = R_ref' R_F' (R_F the task frame's world orientation) and w
    the tool's world angular velocity, d theta = J_l(theta)^-1 A w (J_l the left Jacobian of
    SO(3), :func:`so3_left_jacobian`), so the torque whose virtual work is -dV/dtheta' d theta
    is M = -(J_l^-1 A)' dV/dtheta; the plant adds it to the tool's ``xfrc_applied``. Its joint
    torque is -J_r' dV/dr, J_r the constrained rows of the task Jacobian.

Sign and timing of the measured force (eqs 12-13). MuJoCo's force sensor gives the force that the
parent body (the arm) exerts on the sensor site's body (the tool), in the site frame. It is
rotated to the world frame with the site rotation and projected on the gradient g_i = dr_i/dp of
each constrained coordinate with respect to the tool position p (a unit vector: from the anchor
to the tool in the task plane or in space, or the task frame's axis), f_i = g_i' F; for an
orientation coordinate, the torque sensor's reading M (about the tool site, world frame) gives the
generalised torque conjugate to theta_j, f_j = e_j' J_l(theta)' A M (N m). At rest that
force balances the environment's pull on the tool, so f = +k (r - L0) when the spring is
stretched: f is the force the robot applies to the environment, dV/dr. Like a real wrist sensor
it also sees whatever else acts on the tool body: the push while it lasts (projected on g) and
the tool's own inertia, m_tool a.g (1 g on planar_elbow: about 2e-4 relative when released from
rest; the shipped 6-DOF arms' tool frames are massless links, zero).

The sensor is an acceleration-stage quantity. :meth:`Plant.reset` and :meth:`Plant.step` both end
with ``mujoco.mj_forward`` at the current state, with the forces applied at that instant (the
torque last held, the calibration offset and the push at the current time) in place, so that
:meth:`Plant.sensors` and :meth:`Plant.task_coordinates` always describe the current state
(t, q, qdot). Each physics substep runs ``mj_step1`` (kinematics at the current state), sets the
joint torque (commanded + calibration offset, from ``mj_jacSite`` at the current state) and the
push, then ``mj_step2`` (dynamics, semi-implicit Euler integration with implicit joint damping).
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from phforce import tasks
from phforce.core.errors import ModelMismatchError, PhforceError
from phforce.core.extras import MissingExtra
from phforce.core.spec import RobotSpec, TaskSpec
from phforce.tasks import rpy_matrix

try:
    import mujoco
except ImportError as exc:
    raise MissingExtra("mujoco", "the MuJoCo plant") from exc

#: MuJoCo's warnings outside :func:`simulate`'s loop (which reports its own), newest last:
#: without a handler MuJoCo writes them to MUJOCO_LOG.TXT in the working directory.
MUJOCO_WARNINGS: collections.deque[str] = collections.deque(maxlen=100)
if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(MUJOCO_WARNINGS.append)

TOOL_SITE = "phf_tool"
ANCHOR_SITE = "phf_anchor"
CHAIN_TENDON = "phf_chain"
FORCE_SENSOR = "phf_force"
TORQUE_SENSOR = "phf_torque"
#: The tool body a ``tool_payload`` adds beyond the sensor site, and its radius (m).
PAYLOAD_BODY = "phf_payload"
PAYLOAD_RADIUS = 0.03

_DEFAULT_PHYSICS_DT_S = 0.001
_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


def _set_coefficient(element: object, attr: str, value: float) -> None:
    """Set a linear stiffness/damping coefficient ([linear, poly...] since MuJoCo 3.7, a scalar
    before)."""
    current = getattr(element, attr)
    if np.ndim(current) == 0:
        setattr(element, attr, float(value))
    else:
        coeffs = np.zeros(np.shape(current))
        coeffs[0] = value
        setattr(element, attr, coeffs)


def _diagonal_damping(spec: RobotSpec) -> list[float]:
    """The diagonal of B; PhforceError if B has off-diagonal entries (MuJoCo damping is per dof)."""
    b = np.asarray(spec.damping, dtype=float)
    off = b - np.diag(np.diag(b))
    if np.any(np.abs(off) > 0.0):
        i, j = np.unravel_index(np.argmax(np.abs(off)), off.shape)
        raise PhforceError(
            f"spec '{spec.name}': dynamics.damping has an off-diagonal entry B[{i}][{j}] = "
            f"{b[i, j]:g}; the MuJoCo plant models joint damping per joint (diagonal B only)"
        )
    return [float(v) for v in np.diag(b)]


def rotation_vector(rot: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle, |angle| <= pi) of a rotation matrix, via the unit
    quaternion (MuJoCo's mju_mat2Quat); exact near the identity (no 0/0)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).reshape(9))
    w, v = quat[0], quat[1:]
    if w < 0.0:  # the same rotation; angle in [0, pi]
        w, v = -w, -v
    s = math.sqrt(float(v @ v))
    if s < 1e-12:
        return 2.0 * v / w
    return (2.0 * math.atan2(s, w) / s) * v


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x, the cross-product matrix of a 3-vector."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def so3_left_jacobian(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J_l(phi), J_l(phi)^-1), the left Jacobian of SO(3) and its inverse at the rotation vector
    phi: d/dt exp([phi]x) = [J_l(phi) phi']x exp([phi]x), so that the angular velocity w of
    R = exp([phi]x) (R' = [w]x R) is w = J_l(phi) phi' and phi' = J_l(phi)^-1 w. Series branches
    below 1e-4 rad (no 0/0)."""
    a = math.sqrt(float(phi @ phi))
    k = _skew(phi)
    k2 = k @ k
    if a < 1e-4:
        c1, c2, c3 = 0.5 - a * a / 24.0, 1.0 / 6.0 - a * a / 120.0, 1.0 / 12.0 + a * a / 720.0
    else:
        c1 = (1.0 - math.cos(a)) / (a * a)
        c2 = (a - math.sin(a)) / (a**3)
        c3 = 1.0 / (a * a) - (1.0 + math.cos(a)) / (2.0 * a * math.sin(a))
    eye = np.eye(3)
    return eye + c1 * k + c2 * k2, eye - 0.5 * k + c3 * k2


def natural_task_coordinates(task: TaskSpec, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """The task's natural coordinates (``task.coordinates``) of a tool pose in the task frame.

    ``pos`` is the tool origin and ``rot`` its orientation, both relative to the task frame; the
    kind's plant measurement (``TaskKind.measure``, phforce/tasks/), an implementation
    independent of ``phforce.derive``.
    """
    return tasks.get(task.kind).measure(task, pos, rot)


def self_motion_values(task: TaskSpec, q: np.ndarray, links: dict[str, np.ndarray]) -> np.ndarray:
    """The self-motion coordinates (phforce/core/self_motion.py) of joint angles ``q`` and the link
    origins ``links`` (task frame): a joint's angle, or the swivel angle, measured here as the
    angle from the reference axis's component normal to the shoulder-wrist line to the
    elbow's, about that line."""
    out = np.empty(len(task.self_motion))
    for i, sm in enumerate(task.self_motion):
        if sm.kind == "joint":
            out[i] = q[sm.index]
            continue
        s, e, w = (links[f] for f in sm.frames)
        u = (w - s) / np.linalg.norm(w - s)
        a = np.asarray(sm.reference)
        a_n, d_n = a - (a @ u) * u, (e - s) - ((e - s) @ u) * u
        out[i] = math.atan2(float(u @ np.cross(a_n, d_n)), float(a_n @ d_n))
    return out


def environment_kind(spec: RobotSpec) -> str:
    """How the plant realises the spec's environment: ``"chain"`` (a spatial tendon to the anchor,
    r = the distance), ``"axis"`` (ideal springs along the constrained lengths: position axes,
    or another length whose gradient the kind gives, ``TaskKind.spring_length``) or
    ``"surface"`` (axis springs plus rotational springs about constrained orientation
    coordinates such as a pose task's rx, ry, rz, a compliant surface): the task kind's
    ``environment`` (phforce/tasks/).

    PhforceError when the task's constrained coordinates are none of these (e.g. a polar angle).
    """
    return tasks.get(spec.task.kind).environment(spec)


class Plant:
    """The MuJoCo model of a spec's robot and its elastic environment, with the simulated sensors.

    ``force_offset`` overrides ``simulation.force_offset`` (the calibration error d, length m, along
    +r); ``push=False`` switches the push of ``simulation.push_*`` off. ``check=True`` (default)
    runs :func:`check_model_consistency` on a few configurations before the plant is used.
    ``stiffness_poly`` ((k2, k3)) overrides ``environment.stiffness_poly``: the chain's force is
    f = k d + k2 d^2 + k3 d^3, d = r - L0 (MuJoCo's polynomial tendon stiffness [k, k2, k3]).
    ``force_noise_std`` (N) and ``seed`` override ``simulation.force_noise_std``/``seed``:
    Gaussian noise, drawn once per state (each reset and each :meth:`step`), added to the force
    that :meth:`force` reports (not to the physics; :meth:`true_force` is the noise-free one).
    ``tool_payload`` ((mass, centre of mass)): a tool body ``phf_payload`` of that mass (kg),
    its centre of mass (m) given in the end-effector frame, welded to ``ee_frame`` beyond the
    sensor site (a solid sphere of radius :data:`PAYLOAD_RADIUS` about its centre): the sensor
    then reads its weight and inertia too (:meth:`raw_wrench`, :meth:`force`), as a wrist sensor
    with a tool does; the controller's model does not know it (compensate it with
    phf_set_payload, phforce.reference.payload). :func:`check_model_consistency` adds it to
    Pinocchio's model of the URDF.

    Attributes: ``model``/``data`` (MuJoCo), ``spec``, ``n``, ``m``, ``dt`` (physics step, s),
    ``environment`` ("chain", "axis" or "surface", see :func:`environment_kind`),
    ``force_offset`` (d, shape (m,)), ``push_force`` (world frame, N), ``push_window`` ((start,
    end) in s, or None when off), ``tool_site``, ``anchor_site`` (-1 without a chain),
    ``tool_body``, ``frame_body`` (the task frame's body) (MuJoCo ids).
    """

    def __init__(
        self,
        spec: RobotSpec,
        *,
        force_offset: np.ndarray | None = None,
        push: bool = True,
        check: bool = True,
        stiffness_poly: tuple[float, float] | None = None,
        force_noise_std: float | None = None,
        seed: int | None = None,
        tool_payload: tuple[float, tuple[float, float, float]] | None = None,
    ) -> None:
        self.payload_mass, self.payload_com = 0.0, np.zeros(3)
        if tool_payload is not None:
            mass, com = float(tool_payload[0]), np.asarray(tool_payload[1], dtype=float)
            if not (math.isfinite(mass) and mass > 0) or com.shape != (3,):
                raise PhforceError(
                    f"tool_payload must be (mass > 0, centre of mass (3)), got {tool_payload!r}"
                )
            if not np.all(np.isfinite(com)):
                raise PhforceError(f"tool_payload's centre of mass must be finite, got {com}")
            self.payload_mass, self.payload_com = mass, com.copy()
        if spec.environment is None:
            raise PhforceError(
                f"spec '{spec.name}' has no [environment] table: the plant needs the "
                "environment's stiffness and rest length"
            )
        self.environment = environment_kind(spec)
        self.spec = spec
        self.n = spec.n
        self.m = spec.m
        sim = spec.simulation
        self.dt = sim.physics_dt_s if sim is not None else _DEFAULT_PHYSICS_DT_S

        d = np.zeros(self.m) if sim is None else np.asarray(sim.force_offset, dtype=float)
        if force_offset is not None:
            d = np.asarray(force_offset, dtype=float).reshape(-1)
        if d.shape != (self.m,) or not np.all(np.isfinite(d)):
            raise PhforceError(f"force_offset must be {self.m} finite numbers, got {d!r}")
        self.force_offset = d.copy()
        self._offset_active = bool(np.any(d != 0.0))

        self.push_force = np.zeros(3) if sim is None else np.asarray(sim.push_force, dtype=float)
        self._push_k: tuple[int, int] | None = None
        self.push_window: tuple[float, float] | None = None
        if push and sim is not None and sim.push_duration_s > 0 and np.any(self.push_force != 0):
            k0 = round(sim.push_time_s / self.dt)
            k1 = k0 + max(1, round(sim.push_duration_s / self.dt))
            self._push_k = (k0, k1)
            self.push_window = (k0 * self.dt, k1 * self.dt)

        poly = spec.environment.stiffness_poly if stiffness_poly is None else stiffness_poly
        self.stiffness_poly = (float(poly[0]), float(poly[1]))
        if not all(math.isfinite(v) for v in self.stiffness_poly):
            raise PhforceError(f"stiffness_poly must be finite, got {poly!r}")
        std = float(sim.force_noise_std if sim is not None else 0.0)
        if force_noise_std is not None:
            std = float(force_noise_std)
        if not (math.isfinite(std) and std >= 0):
            raise PhforceError(f"force_noise_std must be finite and >= 0, got {std}")
        self.force_noise_std = std
        self.seed = int(seed if seed is not None else (sim.seed if sim is not None else 0))
        self._rng = np.random.default_rng(self.seed)
        self._noise = np.zeros(self.m)

        self._frame_name = spec.task.frame or spec.base_frame
        self.model = self._build(spec)
        self.data = mujoco.MjData(self.model)
        m_, d_ = self.model, self.data
        self.tool_site = mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITE)
        self.anchor_site = mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_SITE, ANCHOR_SITE)
        self.tool_body = int(m_.site_bodyid[self.tool_site])
        self.frame_body = mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_BODY, self._frame_name)
        readings = []
        for name in (FORCE_SENSOR, TORQUE_SENSOR):
            adr = int(m_.sensor_adr[mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_SENSOR, name)])
            readings.append(d_.sensordata[adr : adr + 3])  # views, updated in place by MuJoCo
        self._force_reading, self._torque_reading = readings
        self._tool_pos = d_.site_xpos[self.tool_site]  # view
        self._tool_mat = d_.site_xmat[self.tool_site]  # view (9,)
        self._tool_com = d_.xipos[self.tool_body]  # view
        self._xfrc_tool = d_.xfrc_applied[self.tool_body]  # view (6,)
        self._links = {  # the bodies whose origins self-motion coordinates read
            link: mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_BODY, link)
            for sm in spec.task.self_motion
            for link in sm.frames
            if link
        }
        missing = [link for link, body in self._links.items() if body < 0]
        if missing:
            raise PhforceError(f"the MuJoCo model has no body for link(s) {', '.join(missing)}")
        springs = self.environment in ("axis", "surface")
        constrained = spec.task.names[: self.m]
        # (index in r, name) of the constrained lengths (the kind's spring_length) and (index in
        # r, rotation-vector component) of the constrained orientation coordinates
        self._kind = tasks.get(spec.task.kind)
        rotations = self._kind.rotations
        self._axes = [(k, c) for k, c in enumerate(constrained) if springs and c not in rotations]
        self._rotations = [
            (k, tasks.ROTATION_VECTOR[c])
            for k, c in enumerate(constrained)
            if springs and c in rotations
        ]
        env = spec.environment
        self._stiffness = np.array(env.stiffness_vector(constrained))
        self._rest = np.array(env.rest_vector(constrained))
        self._is_rotation = np.array([c in rotations for c in constrained], dtype=bool)

        # work buffers (no allocation in the inner loop)
        self._tau = np.zeros(self.n)
        self._jacp = np.zeros((3, m_.nv))
        self._r = np.zeros(self.m)
        self._grad = np.zeros((self.m, 3))  # dr/dp, world frame (unit rows; 0 for rotations)
        # d theta/d w (J_l^-1 A) and the map of the world torque on f (J_l' A), rows of the
        # constrained orientation coordinates (0 for lengths)
        self._grad_rot = np.zeros((self.m, 3))
        self._proj_rot = np.zeros((self.m, 3))
        self._jacr = np.zeros((3, m_.nv))
        self._rot_at = np.full(9, np.nan)  # tool orientation of _grad_rot/_proj_rot (none yet)
        self._moment = np.zeros(3)
        self._w = np.zeros(3)
        self._spring = np.zeros(3)
        self._qfrc_applied = d_.qfrc_applied  # view
        self._f_world = np.zeros(3)
        self._k = 0  # physics steps since reset; t = k dt
        self._push_on = False

        mujoco.mj_forward(m_, d_)
        self._check_base(spec)
        # the task frame is fixed to the base (spec check): its world placement is a constant
        self._frame_pos = d_.xpos[self.frame_body].copy()
        self._frame_rot = d_.xmat[self.frame_body].reshape(3, 3).copy()
        self._frame_axes = [self._frame_rot[:, a].copy() for a in range(3)]
        # A = R_ref' R_F': theta = log(A R_tool) is the rotation vector of R_ref' R (R in the frame)
        self._rel_map = np.array(rpy_matrix(spec.task.reference_rpy)).T @ self._frame_rot.T
        self._anchor_pos = (
            d_.site_xpos[self.anchor_site].copy() if self.anchor_site >= 0 else np.zeros(3)
        )
        if check:
            check_model_consistency(spec, self, samples=8)

    # ------------------------------------------------------------------ construction
    def _build(self, spec: RobotSpec) -> mujoco.MjModel:
        env = spec.environment
        assert env is not None
        try:
            mspec = mujoco.MjSpec.from_file(str(spec.urdf))
        except Exception as exc:  # mujoco raises ValueError with the parser's message
            raise PhforceError(f"MuJoCo cannot load URDF {spec.urdf}: {exc}") from None

        names = [j.name for j in mspec.joints]
        if names != list(spec.joints):
            raise PhforceError(
                f"the MuJoCo model of {spec.urdf.name} has joints {names}, the spec lists "
                f"{list(spec.joints)}: the plant needs exactly the spec's joints, in tree order "
                "(make the other URDF joints fixed)"
            )
        for joint, b in zip(mspec.joints, _diagonal_damping(spec), strict=True):
            if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
                raise PhforceError(f"joint '{joint.name}' is not revolute in MuJoCo")
            _set_coefficient(joint, "damping", b)
            _set_coefficient(joint, "stiffness", 0.0)
            joint.armature = 0.0
            joint.frictionloss = 0.0

        def named_body(name: str, what: str) -> Any:
            found = mspec.body(name)
            if found is None:
                bodies = ", ".join(b.name for b in mspec.bodies)
                raise PhforceError(
                    f"{what} '{name}' is not a body of the MuJoCo model ({bodies}); is "
                    'fusestatic="false" set in the URDF\'s <mujoco><compiler/></mujoco> block?'
                )
            return found

        tool = named_body(spec.ee_frame, "ee_frame")
        frame = named_body(self._frame_name, "task frame")
        tool.add_site(name=TOOL_SITE, pos=[0.0, 0.0, 0.0])
        if self.payload_mass > 0.0:
            inertia = 0.4 * self.payload_mass * PAYLOAD_RADIUS**2  # solid sphere
            body = tool.add_body(name=PAYLOAD_BODY, pos=list(self.payload_com))
            body.explicitinertial = True
            body.ipos = [0.0, 0.0, 0.0]  # the centre of mass at the body's origin
            body.iquat = [1.0, 0.0, 0.0, 0.0]
            body.mass = self.payload_mass
            body.inertia = [inertia, inertia, inertia]

        if self.environment == "chain":
            frame.add_site(name=ANCHOR_SITE, pos=list(spec.task.anchor))
            chain = mspec.add_tendon(name=CHAIN_TENDON)
            _set_coefficient(chain, "stiffness", env.stiffness)
            if any(self.stiffness_poly):
                coeffs = np.array(chain.stiffness, dtype=float).reshape(-1)
                if coeffs.size < 3:
                    raise PhforceError("a nonlinear chain (stiffness_poly) needs MuJoCo >= 3.7")
                coeffs[1:3] = self.stiffness_poly
                chain.stiffness = coeffs
            _set_coefficient(chain, "damping", 0.0)
            chain.springlength = [env.rest_length, env.rest_length]
            chain.frictionloss = 0.0
            chain.armature = 0.0
            chain.wrap_site(TOOL_SITE)
            chain.wrap_site(ANCHOR_SITE)

        for name, kind in (
            (FORCE_SENSOR, mujoco.mjtSensor.mjSENS_FORCE),
            (TORQUE_SENSOR, mujoco.mjtSensor.mjSENS_TORQUE),
        ):
            mspec.add_sensor(
                name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=TOOL_SITE
            )

        mspec.option.timestep = self.dt
        mspec.option.gravity = list(spec.gravity)
        mspec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        # no contacts; no silent reset to qpos0 on divergence (simulate() reports it instead)
        mspec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
            mujoco.mjtDisableBit.mjDSBL_AUTORESET
        )
        self.mjspec = mspec  # the MjSpec the model was compiled from (phforce.sim.export uses it)
        try:
            return mspec.compile()
        except Exception as exc:
            raise PhforceError(
                f"MuJoCo cannot compile the plant of {spec.urdf.name}: {exc}"
            ) from None

    def _check_base(self, spec: RobotSpec) -> None:
        base = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, spec.base_frame)
        if base < 0:
            raise PhforceError(
                f"base_frame '{spec.base_frame}' is not a body of the MuJoCo model; is "
                'fusestatic="false" set in the URDF\'s <mujoco><compiler/></mujoco> block?'
            )
        pos = self.data.xpos[base]
        mat = self.data.xmat[base].reshape(3, 3)
        if (
            self.model.body_weldid[base] != 0
            or np.max(np.abs(pos)) > 1e-12
            or np.max(np.abs(mat - np.eye(3))) > 1e-12
        ):
            raise PhforceError(
                f"base_frame '{spec.base_frame}' must be fixed at the world origin (the URDF root "
                "or a link welded to it without offset)"
            )
        if self.model.body_weldid[self.frame_body] != 0:
            raise PhforceError(f"task frame '{self._frame_name}' moves with the joints")

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        """Simulated time since the last reset, s (an integer number of physics steps)."""
        return self._k * self.dt

    def reset(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        """Set the state (q, qdot; qdot = 0 if None) at time 0, no torque, and run mj_forward."""
        q = np.asarray(q, dtype=float).reshape(-1)
        qd = np.zeros(self.n) if qdot is None else np.asarray(qdot, dtype=float).reshape(-1)
        if q.shape != (self.n,) or qd.shape != (self.n,):
            raise PhforceError(f"reset needs q and qdot of length {self.n}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise PhforceError(f"reset needs a finite state, got q = {q}, qdot = {qd}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q
        d.qvel[:] = qd
        self._k = 0
        d.time = 0.0
        self._tau[:] = 0.0
        self._push_on = False
        self._refresh()

    def _constraint(self) -> np.ndarray:
        """r at the current kinematics; fills the world-frame gradient rows g_i = dr_i/dp."""
        tool = self._tool_pos
        r, grad = self._r, self._grad
        task = self.spec.task
        if self.environment == "chain":
            r[0] = self._kind.chain_length(task, tool - self._anchor_pos, self._frame_axes, grad[0])
        else:
            d = tool - self._frame_pos
            for k, c in self._axes:
                r[k] = self._kind.spring_length(task, c, d, self._frame_axes, grad[k])
            if self._rotations and not np.array_equal(self._tool_mat, self._rot_at):
                self._rot_at[:] = self._tool_mat  # the orientation the rows below belong to
                a_map = self._rel_map
                theta = rotation_vector(a_map @ self._tool_mat.reshape(3, 3))
                jl, jl_inv = so3_left_jacobian(theta)
                down = jl_inv @ a_map  # d theta = J_l^-1 A w (w: world angular velocity)
                up = jl.T @ a_map  # f_theta = J_l' A M for a world torque M (virtual work)
                for k, j in self._rotations:
                    r[k] = theta[j]
                    self._grad_rot[k] = down[j]
                    self._proj_rot[k] = up[j]
        return r

    def _apply(self) -> None:
        """Set qfrc_applied = tau + offset and xfrc_applied = spring + push (current kinematics)."""
        qfrc = self._qfrc_applied
        springs = self.environment != "chain"
        if self._offset_active or springs:
            self._constraint()
        if self._offset_active:
            self._offset_into(qfrc)
            qfrc += self._tau
        else:
            qfrc[:] = self._tau
        on = self._push_k is not None and self._push_k[0] <= self._k < self._push_k[1]
        if springs:
            spring, moment = self._spring, self._moment
            spring[:] = 0.0
            k2, k3 = self.stiffness_poly
            for k, _ in self._axes:
                dk = self._r[k] - self._rest[k]
                spring -= (dk * (self._stiffness[k] + dk * (k2 + dk * k3))) * self._grad[k]
            xfrc = self._xfrc_tool
            # the spring acts at the tool site; xfrc_applied acts at the body's centre of mass:
            # the torque (p_site - p_com) x F about it
            c0, c1, c2 = self._tool_pos - self._tool_com
            s0, s1, s2 = spring
            xfrc[3], xfrc[4], xfrc[5] = c1 * s2 - c2 * s1, c2 * s0 - c0 * s2, c0 * s1 - c1 * s0
            if self._rotations:
                # the wrench whose virtual work is -dV/dtheta' d theta: M = -(J_l^-1 A)' dV/dtheta
                moment[:] = 0.0
                for k, _ in self._rotations:
                    torque = self._stiffness[k] * (self._r[k] - self._rest[k])
                    moment -= torque * self._grad_rot[k]
                xfrc[3:] += moment
            xfrc[:3] = spring
            if on:
                xfrc[:3] += self.push_force
            self._push_on = on
        elif on != self._push_on:
            self._xfrc_tool[:3] = self.push_force if on else 0.0
            self._push_on = on

    def _offset_into(self, out: np.ndarray) -> None:
        """out = J_r' d, J_r = G J_pos (+ (J_l^-1 A) J_rot for constrained orientation
        coordinates) (mj_jacSite at the current kinematics; needs _constraint)."""
        if not self._rotations:
            mujoco.mj_jacSite(self.model, self.data, self._jacp, None, self.tool_site)
            np.dot(self.force_offset, self._grad, out=self._w)
            np.dot(self._w, self._jacp, out=out)
            return
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.tool_site)
        np.dot(self.force_offset, self._grad, out=self._w)
        np.dot(self._w, self._jacp, out=out)
        out += (self.force_offset @ self._grad_rot) @ self._jacr

    def _refresh(self) -> None:
        """Forward dynamics at the current state with the forces of this instant in place."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        self._apply()
        mujoco.mj_forward(m, d)
        if self.force_noise_std > 0.0:  # a new sensor sample per state (not in the physics)
            self._noise[:] = self._rng.normal(0.0, self.force_noise_std, self.m)

    def step(self, tau: np.ndarray, n_substeps: int) -> None:
        """Hold the joint torque ``tau`` for ``n_substeps`` physics steps (zero-order hold).

        At every substep the calibration offset J_r(q)' d (J_r = G J_pos, from mj_jacSite at the
        current state) is added to tau, the axis springs' wrench is applied at the tool, and the
        push inside its window. Ends with mj_forward at the new state.
        """
        self._tau[:] = tau
        m, d = self.model, self.data
        step1, step2, apply = mujoco.mj_step1, mujoco.mj_step2, self._apply
        for _ in range(n_substeps):
            step1(m, d)
            apply()
            step2(m, d)
            self._k += 1
        d.time = self._k * self.dt
        self._refresh()

    # ------------------------------------------------------------------ measurements
    def offset_torque(self, out: np.ndarray | None = None) -> np.ndarray:
        """The calibration-offset torque J_r' d at the current kinematics (:meth:`_offset_into`)."""
        if out is None:
            out = np.zeros(self.n)
        self._constraint()
        self._offset_into(out)
        return out

    def wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """(force, torque) that the arm exerts on the tool at ``phf_tool``, world frame (copies)."""
        rot = self._tool_mat.reshape(3, 3)
        return rot @ self._force_reading, rot @ self._torque_reading

    def raw_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """The force/torque sensor's raw reading (copies): the force and the torque about the
        site ``phf_tool`` (the end-effector origin) that the arm exerts on the tool side, in the
        site's frame (= the end-effector frame), with whatever the tool side carries in it (a
        ``tool_payload``'s weight and inertia). The input of phf_step_wrench."""
        return self._force_reading.copy(), self._torque_reading.copy()

    def static_raw_wrench(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`raw_wrench` with the arm held still at q, free of the environment and the
        push (no spring force, no xfrc_applied): joint torques equal to MuJoCo's gravity torque,
        so qacc = 0 and the sensor reads the tool side's weight alone. Uses its own MjData (the
        plant's state is left alone); for payload identification (phforce.reference.payload)."""
        if self.environment == "chain":
            raise PhforceError(
                "static_raw_wrench needs an axis environment (a chain's tendon cannot be "
                "detached from the compiled model)"
            )
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[:] = np.asarray(q, dtype=float)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        d.qfrc_applied[:] = d.qfrc_bias
        mujoco.mj_forward(m, d)
        adr = [
            int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)])
            for name in (FORCE_SENSOR, TORQUE_SENSOR)
        ]
        return d.sensordata[adr[0] : adr[0] + 3].copy(), d.sensordata[adr[1] : adr[1] + 3].copy()

    def force(self) -> np.ndarray:
        """Measured f (eqs 12-13), shape (m,): f_i = g_i' R_site s, s the force sensor reading,
        plus the sensor noise of this state (``force_noise_std``; 0 by default)."""
        return self.true_force() + self._noise

    def true_force(self) -> np.ndarray:
        """The noise-free f (eqs 12-13), shape (m,): f_i = g_i' R_site s for a length; for an
        orientation coordinate theta_j, the generalised torque conjugate to it, f_j = e_j' J_l(
        theta)' A R_site t (t the torque sensor reading about the site, A = R_ref' R_F': the
        virtual work f_j d theta_j equals that of the wrench, t' w)."""
        self._constraint()
        rot = self._tool_mat.reshape(3, 3)
        np.dot(rot, self._force_reading, out=self._f_world)
        f = self._grad @ self._f_world
        if self._rotations:
            f += self._proj_rot @ (rot @ self._torque_reading)
        return f

    def tension(self) -> float:
        """The first entry of :meth:`force` (the signed tension of the chain when m = 1)."""
        return float(self.force()[0])

    def sensors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qdot, f) at the current state (copies); f has shape (m,)."""
        d = self.data
        return d.qpos.copy(), d.qvel.copy(), self.force()

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Tool origin and orientation relative to the task frame (MuJoCo site ``phf_tool``)."""
        rot_f = self._frame_rot
        pos = rot_f.T @ (self._tool_pos - self._frame_pos)
        return pos, rot_f.T @ self._tool_mat.reshape(3, 3)

    def task_coordinates(self) -> np.ndarray:
        """x = [r; s] from the MuJoCo sites (:func:`natural_task_coordinates`, reordered)."""
        pos, rot = self.tool_pose()
        task = self.spec.task
        x = natural_task_coordinates(task, pos, rot)[list(task.order)]
        if not task.self_motion:
            return x
        rot_f = self._frame_rot
        links = {
            link: rot_f.T @ (self.data.xpos[body] - self._frame_pos)
            for link, body in self._links.items()
        }
        return np.concatenate([x, self_motion_values(task, self.data.qpos, links)])

    def potential_energy(self) -> float:
        """The environment's energy sum_i V(r_i - L0), V(d) = 1/2 k d^2 + 1/3 k2 d^3 + 1/4 k3 d^4
        over the constrained lengths (chain: MuJoCo's tendon length), plus 1/2 k_r (theta_j -
        theta0_j)^2 over the constrained orientation coordinates (no gravity term)."""
        env = self.spec.environment
        assert env is not None
        if self.environment == "chain":
            stretch = np.array([float(self.data.ten_length[0]) - env.rest_length])
        else:
            stretch = self._constraint() - self._rest
        k2, k3 = self.stiffness_poly
        lengths = stretch[~self._is_rotation]
        rotations = stretch[self._is_rotation]
        return float(
            np.sum(lengths**2 * (env.stiffness / 2 + lengths * (k2 / 3 + lengths * k3 / 4)))
            + 0.5 * np.sum(self._stiffness[self._is_rotation] * rotations**2)
        )

    def kinetic_energy(self) -> float:
        """1/2 qdot' M(q) qdot at the current state (MuJoCo's mass matrix)."""
        m, d = self.model, self.data
        mv = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, mv, d.qvel)
        return 0.5 * float(np.dot(d.qvel, mv))


@dataclass
class SimResult:
    """A run sampled at the servo rate: row k is the state at t[k] = k period and the torque held on
    [t[k], t[k] + period). x = [r; s] (task coordinates from MuJoCo's sites), f the measured force
    (m entries). push_time_s/push_end_s: the push window (nan when off). status: phf_step's status
    at every sample where the controller is the compiled one (None otherwise)."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    f: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    push_time_s: float
    push_end_s: float
    status: np.ndarray | None = None


def simulate(
    plant: Plant,
    controller: Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    q0: np.ndarray,
    duration_s: float,
    period_s: float,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run the sampled-data loop: reset at (q0, 0), then every ``period_s`` read the sensors, call
    ``controller(t, q, qdot, f) -> tau`` and hold tau for period_s / dt physics steps.

    The arrays passed to the controller are rows of the result (distinct per call; do not modify
    them). ``progress`` is called with the fraction done (0..1) about every 1 %. Raises PhforceError
    if the period is not a multiple of the physics step, if tau has the wrong shape, or when the
    state becomes non-finite (naming the time).
    """
    ratio = period_s / plant.dt
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > 1e-9 * max(1.0, ratio):
        raise PhforceError(
            f"servo period {period_s} s is not a multiple of the physics step {plant.dt} s"
        )
    steps = round(duration_s / period_s)
    if steps < 1:
        raise PhforceError(f"duration {duration_s} s is shorter than one servo period")
    n = plant.n
    t = np.arange(steps) * period_s
    q = np.empty((steps, n))
    qdot = np.empty((steps, n))
    f = np.empty((steps, plant.m))
    x = np.empty((steps, plant.spec.task.dim))
    tau = np.empty((steps, n))

    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)  # no MUJOCO_LOG.TXT; reported below instead
    try:
        plant.reset(q0)
        d = plant.data
        bad = [d.warning[w] for w in _INSTABILITY_WARNINGS]
        every = max(1, steps // 100)
        for k in range(steps):
            q[k] = d.qpos
            qdot[k] = d.qvel
            f[k] = plant.force()
            x[k] = plant.task_coordinates()
            u = np.asarray(controller(float(t[k]), q[k], qdot[k], f[k]), dtype=float)
            if u.shape != (n,):
                raise PhforceError(
                    f"the controller returned tau of shape {u.shape}, expected ({n},)"
                )
            tau[k] = u
            plant.step(u, substeps)
            if any(w.number for w in bad) or not math.isfinite(d.qpos.sum() + d.qvel.sum()):
                why = f"; MuJoCo: {messages[0].strip()}" if messages else ""
                raise PhforceError(
                    f"the simulation diverged: non-finite or huge state at t = {plant.time:.4f} s "
                    f"(torque {u} held from t = {t[k]:.4f} s){why}"
                )
            if progress is not None and (k + 1) % every == 0:
                progress((k + 1) / steps)
    finally:
        mujoco.set_mju_user_warning(previous)
    if progress is not None and steps % every != 0:
        progress(1.0)
    window = plant.push_window
    start, end = window if window is not None else (math.nan, math.nan)
    return SimResult(t=t, q=q, qdot=qdot, f=f, x=x, tau=tau, push_time_s=start, push_end_s=end)


def _relative_error(a: np.ndarray, b: np.ndarray, floor: float = 1e-12) -> float:
    """max |a - b| / max(max |b|, floor)."""
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), floor))


def _fmt(v: np.ndarray) -> str:
    """A vector on one line, 4 significant digits."""
    return "[" + ", ".join(f"{float(x):.4g}" for x in np.ravel(v)) + "]"


#: Quantities compared by :func:`check_model_consistency`, with what they mean.
#: Kinematics first: a kinematic error also shows in M(q) and g(q), and is named first.
CONSISTENCY_QUANTITIES = {
    "tool_position": "tool position",
    "tool_orientation": "tool orientation",
    "tool_jacobian": "translational tool Jacobian",
    "tool_jacobian_rotational": "rotational tool Jacobian",
    "mass_matrix": "joint-space mass matrix M(q)",
    "gravity_torque": "gravity torque g(q)",
}


def _mismatch_causes(key: str, spec: RobotSpec, model: mujoco.MjModel, pmodel: Any) -> str:
    """Likely causes of a mismatch in ``key``, with what can be read off the two models."""
    import pinocchio as pin

    notes = []
    if np.any(model.dof_armature != 0):
        notes.append(f"MuJoCo has joint armature {_fmt(model.dof_armature)}")
    links = {f.name for f in pmodel.frames if f.type == pin.FrameType.BODY}
    bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(model.nbody)}
    fused = sorted(links - bodies - {"universe", "world"})
    if fused:
        notes.append(f"URDF links missing from MuJoCo (fused?): {', '.join(fused)}")
    if key in ("mass_matrix", "gravity_torque"):
        m_mj = float(model.body_mass.sum())
        m_pin = float(sum(i.mass for i in pmodel.inertias))
        if abs(m_mj - m_pin) > 1e-9 * max(m_pin, 1.0):
            notes.append(f"total mass MuJoCo {m_mj:.6g} kg vs Pinocchio {m_pin:.6g} kg")
        causes = (
            "inertias dropped, moved or altered (fixed links fused: set <compiler "
            'fusestatic="false"/>; balanceinertia, inertiafromgeom, boundmass), armature added '
            "to the joints"
        )
        if key == "gravity_torque":
            g_mj = np.asarray(model.opt.gravity)
            if np.max(np.abs(g_mj - np.asarray(spec.gravity))) > 0:
                notes.append(f"MuJoCo gravity {g_mj} vs the spec's {spec.gravity}")
            causes += ", a different gravity vector"
    else:
        causes = (
            "the tool site is not at ee_frame's origin (fixed joints fused by MuJoCo move the "
            'frame: set <compiler fusestatic="false"/>), a different joint axis, origin or frame'
        )
    return causes + (f" [{'; '.join(notes)}]" if notes else "")


def check_model_consistency(
    spec: RobotSpec, plant: Plant, samples: int = 20, rtol: float = 1e-6, seed: int = 0
) -> dict[str, float]:
    """Compare MuJoCo with Pinocchio, both from the spec's URDF, at q uniform in [q_min, q_max].

    Quantities (:data:`CONSISTENCY_QUANTITIES`): the joint-space mass matrix (mj_fullM vs crba,
    symmetrised), the gravity torque (qfrc_bias at qdot = 0 vs computeGeneralizedGravity with the
    spec's gravity), the tool position and orientation (site ``phf_tool`` vs the placement of
    ``ee_frame``) and its translational and rotational Jacobians (mj_jacSite vs getFrameJacobian
    LOCAL_WORLD_ALIGNED). Errors are relative to the largest entry of Pinocchio's value (the
    orientation: absolute, in rotation-matrix entries; positions: at least 1 mm; gravity: at
    least |g| total mass x 1 cm). Returns the largest error of each; raises ModelMismatchError,
    naming the quantity, the entry, both values, the error and q, when one exceeds rtol. Uses
    its own MjData, so the plant's state is left alone.
    """
    import pinocchio as pin

    pmodel = pin.buildModelFromUrdf(str(spec.urdf))
    pmodel.gravity.linear[:] = spec.gravity
    pdata = pmodel.createData()
    if not pmodel.existFrame(spec.ee_frame, pin.FrameType.BODY):
        raise ModelMismatchError(f"Pinocchio has no frame '{spec.ee_frame}' in {spec.urdf.name}")
    fid = pmodel.getFrameId(spec.ee_frame, pin.FrameType.BODY)
    if plant.payload_mass > 0.0:  # the plant's tool body, on the joint that carries ee_frame
        frame = pmodel.frames[fid]
        inertia = 0.4 * plant.payload_mass * PAYLOAD_RADIUS**2
        body = pin.Inertia(plant.payload_mass, np.zeros(3), inertia * np.eye(3))
        at = frame.placement * pin.SE3(np.eye(3), plant.payload_com)
        pmodel.inertias[frame.parentJoint] = pmodel.inertias[frame.parentJoint] + at.act(body)
        pdata = pmodel.createData()
    iq, iv = [], []
    for name in spec.joints:
        if not pmodel.existJointName(name):
            raise ModelMismatchError(f"Pinocchio has no joint '{name}' in {spec.urdf.name}")
        jm = pmodel.joints[pmodel.getJointId(name)]
        if jm.nq != 1 or jm.nv != 1:
            raise ModelMismatchError(f"joint '{name}' is not a 1-dof joint in Pinocchio")
        iq.append(jm.idx_q)
        iv.append(jm.idx_v)
    iv_arr = np.array(iv)

    m = plant.model
    d = mujoco.MjData(m)
    n = spec.n
    if m.nv != n:
        raise ModelMismatchError(
            f"MuJoCo's model of {spec.urdf.name} has {m.nv} degrees of freedom, the spec {n}"
        )
    m_mj = np.zeros((m.nv, m.nv))
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    g_floor = float(np.linalg.norm(spec.gravity)) * float(m.body_mass.sum()) * 0.01
    rng = np.random.default_rng(seed)
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    # key -> (error, q, MuJoCo value, Pinocchio value)
    worst: dict[str, tuple[float, np.ndarray | None, np.ndarray | None, np.ndarray | None]] = {
        key: (0.0, None, None, None) for key in CONSISTENCY_QUANTITIES
    }
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, m_mj)
        mujoco.mj_jacSite(m, d, jacp, jacr, plant.tool_site)

        qp = pin.neutral(pmodel)
        qp[iq] = q
        m_pin = pin.crba(pmodel, pdata, qp)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        m_pin = m_pin[np.ix_(iv_arr, iv_arr)]
        g_pin = pin.computeGeneralizedGravity(pmodel, pdata, qp)[iv_arr]
        pin.computeJointJacobians(pmodel, pdata, qp)
        pin.updateFramePlacements(pmodel, pdata)
        placement = pdata.oMf[fid]
        jac_pin = pin.getFrameJacobian(pmodel, pdata, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        jac_pin = jac_pin[:, iv_arr]

        pairs = {
            "mass_matrix": (m_mj[:n, :n].copy(), m_pin, 1e-12),
            "gravity_torque": (d.qfrc_bias[:n].copy(), g_pin, g_floor),
            "tool_position": (d.site_xpos[plant.tool_site].copy(), placement.translation, 1e-3),
            "tool_orientation": (
                d.site_xmat[plant.tool_site].reshape(3, 3).copy(),
                placement.rotation,
                1.0,
            ),
            "tool_jacobian": (jacp[:, :n].copy(), jac_pin[:3], 1e-12),
            "tool_jacobian_rotational": (jacr[:, :n].copy(), jac_pin[3:], 1e-12),
        }
        for key, (a, b, floor) in pairs.items():
            err = _relative_error(a, np.asarray(b), floor)
            # a NaN error is the worst and stays so (``not err <= nan`` would replace it)
            prev = worst[key][0]
            if worst[key][1] is None or (not err <= prev and not math.isnan(prev)):
                worst[key] = (err, q.copy(), a, np.array(b))

    errors = {key: v[0] for key, v in worst.items()}
    bad = [key for key, e in errors.items() if not e <= rtol]
    if bad:
        key = bad[0]
        err, q_bad, a, b = worst[key]
        assert q_bad is not None and a is not None and b is not None
        where = _fmt(q_bad)
        diff = np.abs(a - b)
        idx = np.unravel_index(int(np.nanargmax(diff)) if np.any(np.isfinite(diff)) else 0, a.shape)
        entry = ", ".join(str(int(i)) for i in idx)
        shape = " x ".join(str(s) for s in a.shape)
        others = ", ".join(f"{k} {e:.2e}" for k, e in errors.items())
        raise ModelMismatchError(
            f"MuJoCo and Pinocchio disagree on the {CONSISTENCY_QUANTITIES[key]} ({shape}) of "
            f"{spec.urdf.name}: entry [{entry}] is {a[idx]:.6g} in MuJoCo and {b[idx]:.6g} in "
            f"Pinocchio, relative error {err:.3e} > {rtol:g} at q = {where} (all: {others}). "
            f"Likely causes: {_mismatch_causes(key, spec, m, pmodel)}"
        )
    return errors
