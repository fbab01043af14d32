"""The MuJoCo validation plant: the spec's robot, built from its URDF, pulling an elastic chain.

The plant is independent of the derived model (no CasADi, nothing from ``phforce.derive`` or
``phforce.codegen``): MuJoCo integrates the rigid-body dynamics of the URDF, the chain is a MuJoCo
spatial tendon, the force is read from a MuJoCo force sensor. It is built with the MjSpec API:

* the URDF is loaded with :meth:`mujoco.MjSpec.from_file` (its ``<mujoco><compiler
  fusestatic="false"/></mujoco>`` block keeps the fixed end-effector link a body);
* joint damping is the diagonal of the spec's B, armature and friction loss are 0, contacts are
  disabled, the timestep is ``simulation.physics_dt_s``, gravity stays on;
* a site ``phf_tool`` at the origin of the body ``ee_frame``, a site ``phf_anchor`` on the world
  body at ``task.anchor``, a spatial tendon ``phf_chain`` between them with stiffness k =
  ``environment.stiffness``, rest length L0 = ``environment.rest_length`` and no damping
  (V = 1/2 k (L - L0)^2, L the distance between the sites), and a ``force`` sensor ``phf_force``
  at ``phf_tool``.

Sign and timing of the measured force (eqs 12-13). MuJoCo's force sensor gives the force that the
parent body (the arm) exerts on the sensor site's body (the tool), in the site frame. It is
rotated to the world frame with the site rotation and projected on the unit vector u_r pointing
from the anchor to the tool (in the task plane). At rest that force balances the chain's pull on
the tool, so f = +k (r - L0) when the chain is stretched: f is the force the robot applies to the
environment, dV/dr. Like a real wrist sensor it also sees whatever else acts on the tool body: the
push while it lasts (projected on u_r) and the tool's own inertia, m_tool a.u_r (1 g on
planar_elbow: about 2e-4 relative when released from rest, zero in static equilibrium).

The sensor is an acceleration-stage quantity. :meth:`Plant.reset` and :meth:`Plant.step` both end
with ``mujoco.mj_forward`` at the current state, with the forces applied at that instant (the
torque last held, the calibration offset and the push at the current time) in place, so that
:meth:`Plant.sensors` and :meth:`Plant.task_coordinates` always describe the current state
(t, q, qdot). Each physics substep runs ``mj_step1`` (kinematics at the current state), sets the
joint torque (commanded + calibration offset, from ``mj_jacSite`` at the current state) and the
push, then ``mj_step2`` (dynamics, semi-implicit Euler integration with implicit joint damping).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from phforce.errors import ModelMismatchError, PhforceError
from phforce.spec import PLANES, RobotSpec

TOOL_SITE = "phf_tool"
ANCHOR_SITE = "phf_anchor"
CHAIN_TENDON = "phf_chain"
FORCE_SENSOR = "phf_force"

_DEFAULT_PHYSICS_DT_S = 0.001
_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


def _set_coefficient(element: object, attr: str, value: float) -> None:
    """Set a linear stiffness/damping coefficient ([linear, poly...] in MuJoCo 4, a scalar in 3)."""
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


class Plant:
    """The MuJoCo model of a spec's robot and its elastic environment, with the simulated sensors.

    ``force_offset`` overrides ``simulation.force_offset`` (the calibration error d, length m, along
    +r); ``push=False`` switches the push of ``simulation.push_*`` off.

    Attributes: ``model``/``data`` (MuJoCo), ``spec``, ``n``, ``m``, ``dt`` (physics step, s),
    ``force_offset`` (d, shape (m,)), ``push_force`` (world frame, N), ``push_window`` ((start,
    end) in s, or None when off), ``tool_site``, ``anchor_site``, ``tool_body`` (MuJoCo ids).
    """

    def __init__(
        self,
        spec: RobotSpec,
        *,
        force_offset: np.ndarray | None = None,
        push: bool = True,
    ) -> None:
        if spec.environment is None:
            raise PhforceError(
                f"spec '{spec.name}' has no [environment] table: the plant needs the chain's "
                "stiffness and rest length"
            )
        if spec.m != 1:
            raise PhforceError(
                f"spec '{spec.name}' has m = {spec.m}: the MuJoCo plant models one elastic chain "
                "along r (m = 1)"
            )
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
        self._d_r = float(d[0])

        self.push_force = np.zeros(3) if sim is None else np.asarray(sim.push_force, dtype=float)
        self._push_k: tuple[int, int] | None = None
        self.push_window: tuple[float, float] | None = None
        if push and sim is not None and sim.push_duration_s > 0 and np.any(self.push_force != 0):
            k0 = round(sim.push_time_s / self.dt)
            k1 = k0 + max(1, round(sim.push_duration_s / self.dt))
            self._push_k = (k0, k1)
            self.push_window = (k0 * self.dt, k1 * self.dt)

        self.model = self._build(spec)
        self.data = mujoco.MjData(self.model)
        m_, d_ = self.model, self.data
        self.tool_site = mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITE)
        self.anchor_site = mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_SITE, ANCHOR_SITE)
        self.tool_body = int(m_.site_bodyid[self.tool_site])
        sensor = mujoco.mj_name2id(m_, mujoco.mjtObj.mjOBJ_SENSOR, FORCE_SENSOR)
        adr = int(m_.sensor_adr[sensor])
        self._force_reading = d_.sensordata[adr : adr + 3]  # view, updated in place by MuJoCo
        self._tool_pos = d_.site_xpos[self.tool_site]  # view
        self._tool_mat = d_.site_xmat[self.tool_site]  # view (9,)
        self._plane = PLANES[spec.task.plane]

        # work buffers (no allocation in the inner loop)
        self._tau = np.zeros(self.n)
        self._jacp = np.zeros((3, m_.nv))
        self._u = np.zeros(3)
        self._w = np.zeros(3)
        self._qfrc_applied = d_.qfrc_applied  # view
        self._f_world = np.zeros(3)
        self._k = 0  # physics steps since reset; t = k dt
        self._push_on = False

        mujoco.mj_forward(m_, d_)
        self._anchor_pos = d_.site_xpos[self.anchor_site].copy()
        self._anchor_ij = (
            float(self._anchor_pos[self._plane[0]]),
            float(self._anchor_pos[self._plane[1]]),
        )
        self._check_base(spec)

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

        tool = mspec.body(spec.ee_frame)
        if tool is None:
            bodies = ", ".join(b.name for b in mspec.bodies)
            raise PhforceError(
                f"ee_frame '{spec.ee_frame}' is not a body of the MuJoCo model ({bodies}); is "
                'fusestatic="false" set in the URDF\'s <mujoco><compiler/></mujoco> block?'
            )
        tool.add_site(name=TOOL_SITE, pos=[0.0, 0.0, 0.0])
        mspec.worldbody.add_site(name=ANCHOR_SITE, pos=list(spec.task.anchor))

        chain = mspec.add_tendon(name=CHAIN_TENDON)
        _set_coefficient(chain, "stiffness", env.stiffness)
        _set_coefficient(chain, "damping", 0.0)
        chain.springlength = [env.rest_length, env.rest_length]
        chain.frictionloss = 0.0
        chain.armature = 0.0
        chain.wrap_site(TOOL_SITE)
        chain.wrap_site(ANCHOR_SITE)

        mspec.add_sensor(
            name=FORCE_SENSOR,
            type=mujoco.mjtSensor.mjSENS_FORCE,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=TOOL_SITE,
        )

        mspec.option.timestep = self.dt
        mspec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        # no contacts; no silent reset to qpos0 on divergence (simulate() reports it instead)
        mspec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
            mujoco.mjtDisableBit.mjDSBL_AUTORESET
        )
        try:
            return mspec.compile()
        except Exception as exc:
            raise PhforceError(
                f"MuJoCo cannot compile the plant of {spec.urdf.name}: {exc}"
            ) from None

    def _check_base(self, spec: RobotSpec) -> None:
        base = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, spec.base_frame)
        if base < 0:
            raise PhforceError(f"base_frame '{spec.base_frame}' is not a body of the MuJoCo model")
        pos = self.data.xpos[base]
        mat = self.data.xmat[base].reshape(3, 3)
        if (
            self.model.body_weldid[base] != 0
            or np.max(np.abs(pos)) > 1e-12
            or np.max(np.abs(mat - np.eye(3))) > 1e-12
        ):
            raise PhforceError(
                f"base_frame '{spec.base_frame}' must be the URDF root, fixed at the world origin"
            )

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

    def _apply(self) -> None:
        """Set qfrc_applied = tau + offset and xfrc_applied = push (current kinematics, time)."""
        qfrc = self._qfrc_applied
        if self._d_r != 0.0:
            self._offset_into(qfrc)
            qfrc += self._tau
        else:
            qfrc[:] = self._tau
        if self._push_k is not None:
            on = self._push_k[0] <= self._k < self._push_k[1]
            if on != self._push_on:
                self.data.xfrc_applied[self.tool_body, :3] = self.push_force if on else 0.0
                self._push_on = on

    def _offset_into(self, out: np.ndarray) -> None:
        """out = d J_pos' u_r (mj_jacSite at the current kinematics), without allocating."""
        mujoco.mj_jacSite(self.model, self.data, self._jacp, None, self.tool_site)
        i, j = self._plane
        tool = self._tool_pos.tolist()
        dx = tool[i] - self._anchor_ij[0]
        dy = tool[j] - self._anchor_ij[1]
        r = math.hypot(dx, dy)
        c = self._d_r / r if r > 0.0 else 0.0
        w = self._w
        w[i] = c * dx
        w[j] = c * dy
        np.dot(w, self._jacp, out=out)

    def _refresh(self) -> None:
        """Forward dynamics at the current state with the forces of this instant in place."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        self._apply()
        mujoco.mj_forward(m, d)

    def step(self, tau: np.ndarray, n_substeps: int) -> None:
        """Hold the joint torque ``tau`` for ``n_substeps`` physics steps (zero-order hold).

        At every substep the calibration offset d J_r(q)' (J_r = u_r' J_pos, from mj_jacSite at the
        current state) is added to tau, and the push is applied at the tool inside its window. Ends
        with mj_forward at the new state.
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
    def _unit_r(self) -> float:
        """Fill self._u with the unit vector anchor -> tool in the task plane; return r."""
        i, j = self._plane
        dx = self._tool_pos[i] - self._anchor_pos[i]
        dy = self._tool_pos[j] - self._anchor_pos[j]
        r = math.hypot(dx, dy)
        u = self._u
        if r > 0.0:
            u[i] = dx / r
            u[j] = dy / r
        else:  # tool on the anchor: the direction of r is undefined
            u[i] = u[j] = 0.0
        return r

    def offset_torque(self, out: np.ndarray | None = None) -> np.ndarray:
        """The calibration-offset torque d J_pos(q)' u_r = d J_r' at the current kinematics."""
        if out is None:
            out = np.zeros(self.n)
        self._offset_into(out)
        return out

    def tension(self) -> float:
        """Measured force along r, N (eqs 12-13): u_r' R_site s, s the force sensor reading."""
        self._unit_r()
        np.dot(self._tool_mat.reshape(3, 3), self._force_reading, out=self._f_world)
        return float(np.dot(self._u, self._f_world))

    def sensors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qdot, f) at the current state (copies); f, shape (m,) = (1,): the signed tension."""
        d = self.data
        return d.qpos.copy(), d.qvel.copy(), np.array([self.tension()])

    def task_coordinates(self) -> np.ndarray:
        """[r, s]: distance and angle (atan2) of tool - anchor in the task plane (MuJoCo sites)."""
        i, j = self._plane
        dx = self._tool_pos[i] - self._anchor_pos[i]
        dy = self._tool_pos[j] - self._anchor_pos[j]
        return np.array([math.hypot(dx, dy), math.atan2(dy, dx)])

    def potential_energy(self) -> float:
        """The chain's energy 1/2 k (L - L0)^2, L = MuJoCo's tendon length (no gravity term)."""
        env = self.spec.environment
        assert env is not None
        stretch = float(self.data.ten_length[0]) - env.rest_length
        return 0.5 * env.stiffness * stretch * stretch

    def kinetic_energy(self) -> float:
        """1/2 qdot' M(q) qdot at the current state (MuJoCo's mass matrix)."""
        m, d = self.model, self.data
        mv = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, mv, d.qvel)
        return 0.5 * float(np.dot(d.qvel, mv))


@dataclass
class SimResult:
    """A run sampled at the servo rate: row k is the state at t[k] = k period and the torque held on
    [t[k], t[k] + period). x = [r, s]. push_time_s/push_end_s: the push window (nan when off)."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    f: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    push_time_s: float
    push_end_s: float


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
    x = np.empty((steps, 2))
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
            f[k, 0] = plant.tension()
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


def _relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(max |b|, 1e-12)."""
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-12))


def check_model_consistency(
    spec: RobotSpec, plant: Plant, samples: int = 20, rtol: float = 1e-6, seed: int = 0
) -> dict[str, float]:
    """Compare MuJoCo with Pinocchio, both from the spec's URDF, at q uniform in [q_min, q_max].

    Quantities: the joint-space mass matrix (mj_fullM vs crba, symmetrised), the tool position
    (site ``phf_tool`` vs the placement of ``ee_frame``) and its translational Jacobian (mj_jacSite
    vs getFrameJacobian LOCAL_WORLD_ALIGNED, linear rows). Returns the largest relative error of
    each ({"mass_matrix", "tool_position", "tool_jacobian"}); raises ModelMismatchError when one
    exceeds rtol. Uses its own MjData, so the plant's state is left alone.
    """
    import pinocchio as pin

    pmodel = pin.buildModelFromUrdf(str(spec.urdf))
    pdata = pmodel.createData()
    if not pmodel.existFrame(spec.ee_frame):
        raise ModelMismatchError(f"Pinocchio has no frame '{spec.ee_frame}' in {spec.urdf.name}")
    fid = pmodel.getFrameId(spec.ee_frame)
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
    m_mj = np.zeros((m.nv, m.nv))
    jac_mj = np.zeros((3, m.nv))
    rng = np.random.default_rng(seed)
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    worst: dict[str, tuple[float, np.ndarray | None]] = {
        "mass_matrix": (0.0, None),
        "tool_position": (0.0, None),
        "tool_jacobian": (0.0, None),
    }
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, m_mj)
        mujoco.mj_jacSite(m, d, jac_mj, None, plant.tool_site)
        pos_mj = d.site_xpos[plant.tool_site]

        qp = pin.neutral(pmodel)
        qp[iq] = q
        m_pin = pin.crba(pmodel, pdata, qp)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        m_pin = m_pin[np.ix_(iv_arr, iv_arr)]
        pin.computeJointJacobians(pmodel, pdata, qp)
        pin.updateFramePlacements(pmodel, pdata)
        pos_pin = pdata.oMf[fid].translation
        jac_pin = pin.getFrameJacobian(pmodel, pdata, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        jac_pin = jac_pin[:3, iv_arr]

        for key, err in (
            ("mass_matrix", _relative_error(m_mj[:n, :n], m_pin)),
            ("tool_position", _relative_error(pos_mj, pos_pin)),
            ("tool_jacobian", _relative_error(jac_mj[:, :n], jac_pin)),
        ):
            if err > worst[key][0]:
                worst[key] = (err, q.copy())

    errors = {key: v[0] for key, v in worst.items()}
    bad = [key for key, e in errors.items() if not e <= rtol]
    if bad:
        key = bad[0]
        q_bad = worst[key][1]
        where = np.array2string(q_bad, precision=4) if q_bad is not None else "?"
        others = ", ".join(f"{k} {e:.2e}" for k, e in errors.items())
        raise ModelMismatchError(
            f"MuJoCo and Pinocchio disagree on the {key.replace('_', ' ')} of {spec.urdf.name}: "
            f"relative error {errors[key]:.3e} > {rtol:g} at q = {where} (all: {others}). Usual "
            'causes: fixed joints fused by MuJoCo (set <compiler fusestatic="false"/>), inertias '
            "dropped or moved (balanceinertia, inertiafromgeom, discardvisual), armature or an "
            "extra body or joint in one model"
        )
    return errors
