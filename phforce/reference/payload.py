"""Payload identification for a wrist force/torque sensor: mass, centre of mass and bias wrench
from static poses, by linear least squares.

At rest the sensor reads the bias plus the weight of what it carries (phforce.h,
phf_wrench_force; the same convention as the MuJoCo plant's sensor: the wrench the arm side
exerts on the tool side, sensor frame, about the sensor origin):

    F   = b_F - m g_s
    tau = b_tau + c x (-m g_s) = b_tau + g_s x h,     h = m c,

with g_s the gravity vector in the sensor frame at that pose. Linear in theta = (m, h, b_F, b_tau)
(10 unknowns): each pose gives six rows, [-g_s, 0, I, 0] for F and [0, [g_s]x, 0, I] for tau.
The system has full rank when at least three poses have affinely independent g_s: m against
b_F needs g_s to change, h against b_tau needs the changes of g_s to span a plane
(tau_i - tau_j = (g_i - g_j) x h). The result is what
phf_set_payload takes (CController.set_payload).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec

#: Largest accepted condition number of the scaled least-squares design (beyond it the poses do
#: not vary the gravity direction enough to separate the weight from the bias).
COND_MAX = 1e8


@dataclass(frozen=True)
class PayloadEstimate:
    """An identified payload: mass (kg), centre of mass (m), bias force (N) and torque (N m),
    all in the sensor frame; ``residual_force``/``residual_torque`` the RMS fit residuals and
    ``cond`` the condition number of the (column-scaled) design."""

    mass: float
    com: np.ndarray
    bias_force: np.ndarray
    bias_torque: np.ndarray
    residual_force: float
    residual_torque: float
    cond: float


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def identify_payload(gravity: np.ndarray, force: np.ndarray, torque: np.ndarray) -> PayloadEstimate:
    """Least-squares (m, c, b_F, b_tau) from k static readings (see the module).

    ``gravity``, ``force``, ``torque``: (k, 3) arrays, row i the gravity vector in the sensor
    frame and the raw reading at pose i. PhforceError for mismatched shapes, non-finite data,
    fewer than 3 poses, a design whose condition number exceeds :data:`COND_MAX`, or a mass
    not above 0 (c = h / m is then undefined).
    """
    g = np.asarray(gravity, dtype=float)
    fo = np.asarray(force, dtype=float)
    to = np.asarray(torque, dtype=float)
    if g.ndim != 2 or g.shape[1] != 3 or fo.shape != g.shape or to.shape != g.shape:
        raise PhforceError(
            f"gravity, force and torque must be (k, 3) arrays of one k, got {g.shape}, "
            f"{fo.shape}, {to.shape}"
        )
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(fo)) and np.all(np.isfinite(to))):
        raise PhforceError("payload identification needs finite gravity vectors and readings")
    k = g.shape[0]
    if k < 3:
        raise PhforceError(f"payload identification needs at least 3 poses, got {k}")
    design = np.zeros((6 * k, 10))
    rhs = np.zeros(6 * k)
    eye = np.eye(3)
    for i in range(k):
        rows = slice(6 * i, 6 * i + 3)
        design[rows, 0] = -g[i]
        design[rows, 4:7] = eye
        rhs[rows] = fo[i]
        rows = slice(6 * i + 3, 6 * i + 6)
        design[rows, 1:4] = _skew(g[i])
        design[rows, 7:10] = eye
        rhs[rows] = to[i]
    scale = np.linalg.norm(design, axis=0)
    scale[scale == 0.0] = 1.0
    scaled = design / scale
    cond = float(np.linalg.cond(scaled))
    if not cond <= COND_MAX:
        raise PhforceError(
            f"the poses do not separate the payload from the bias (condition number {cond:.3g} "
            f"> {COND_MAX:g}): vary the sensor's orientation against gravity (3 or more poses "
            "whose gravity directions are not collinear)"
        )
    theta = np.linalg.lstsq(scaled, rhs, rcond=None)[0] / scale
    mass = float(theta[0])
    if not mass > 0.0:
        raise PhforceError(f"the identified mass is {mass:.6g} kg (not > 0): no payload to fit")
    res = rhs - design @ theta
    res_f = np.concatenate([res[6 * i : 6 * i + 3] for i in range(k)])
    res_t = np.concatenate([res[6 * i + 3 : 6 * i + 6] for i in range(k)])
    return PayloadEstimate(
        mass=mass,
        com=theta[1:4] / mass,
        bias_force=theta[4:7].copy(),
        bias_torque=theta[7:10].copy(),
        residual_force=float(np.sqrt(np.mean(res_f**2))),
        residual_torque=float(np.sqrt(np.mean(res_t**2))),
        cond=cond,
    )


def identify_payload_from_poses(
    spec: RobotSpec,
    q: np.ndarray,
    force: np.ndarray,
    torque: np.ndarray,
    mount_rotation: np.ndarray | None = None,
) -> PayloadEstimate:
    """:func:`identify_payload` from joint angles: ``q`` (k, n) static poses, ``force`` and
    ``torque`` (k, 3) the raw readings there; the gravity vector in the sensor frame from the
    spec's gravity and Pinocchio's forward kinematics of the URDF (Reference.sensor_gravity;
    ``mount_rotation``: the sensor's axes in the end-effector frame, identity by default)."""
    from phforce.reference.model import Reference

    qs = np.atleast_2d(np.asarray(q, dtype=float))
    if qs.shape[1] != spec.n:
        raise PhforceError(f"q must be (k, {spec.n}) joint angles, got {qs.shape}")
    ref = Reference(spec)
    gravity = np.array([ref.sensor_gravity(qi, mount_rotation) for qi in qs])
    return identify_payload(gravity, force, torque)
