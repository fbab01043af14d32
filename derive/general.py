"""The general-n derivation: compact CasADi kernels, with the matrix functions left to the runtime.

For n > 2 the closed-form square root of derive/law.py does not exist, and unrolling an iterative
one in SX (with AD through it) gives hundreds of thousands of instructions. Instead only the
rigid-body model and its derivatives are emitted, and the C runtime (runtime/src/law_general.c)
does Cholesky, the eigendecomposition of A, T = sqrt(A), and C(x, pi) w through the Sylvester
identity (see docs/design-general-n.md and runtime/include/phforce_kernels.h):

  k0(q, cos q, sin q) -> (x, J, M, g)
  kda(q, cos q, sin q, u, GJ, GM) -> (dJ[u], dM[u], grad_q(<GJ, J> + <GM, M>))

``kda`` fuses the forward directional derivative and the reverse-mode gradient of a scalar in
one function, so that they share the primal computation: J's by CasADi (cs.jtimes,
cs.gradient), M's written out over world-frame composite inertias (derive/inertia.py).
``jacobian(q) -> (J, x)`` is emitted as well for phf_step (its conditioning check and the
force-rate estimators' r = x[:m]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as cs

from phforce.core.spec import RobotSpec
from phforce.derive.model import FUNCTION_OPTIONS, RigidBodyModel, build_rigid_body_model
from phforce.derive.task import task_coordinates, task_jacobian

if TYPE_CHECKING:
    from phforce.derive.law import Derivation

#: Largest accepted relative off-diagonal residual max |a_pq| / sqrt(a_pp a_qq) of the runtime
#: eigensolver. Measured (3000 random SPD 6 x 6, cond up to 1e7, near-degenerate pairs): once the
#: residual is below 1e-10 the error of T and T^-1 is at most 2.3 x the residual plus the
#: conditioning's own round-off (which eigh shares), so 1e-10 costs no accuracy.
JACOBI_TOL = 1e-10


#: Largest accepted cond(A) = l_max / l_min: beyond it J is so near singular that T^-1 and J^-1
#: lose more than about 6 digits, and the runtime reports an error instead of a torque. UR5's A
#: reaches about 1e3 in its workspace and 1e5 over its joint range (method notes).
COND_A_MAX = 1e10


def default_sweeps(n: int) -> int:
    """Fixed cyclic Jacobi sweep count (round-robin order) for an n x n A: max(4, n).

    Sized off-line for badly conditioned A (docs/design-general-n.md): worst residual over random
    SPD matrices with cond(A) = 1e6 and 1e10 (300 each) and clustered spectra, n = 3: 1e-43
    after 4 sweeps; n = 6: < 1e-16 after 6 (1.1e-17 over 3000 more with cond up to 1e7 and
    near-degenerate pairs; 5 sweeps leave up to 6e-4); n = 8: < 1e-35 after 8. UR5's A over its
    workspace needs 5 (1e-10 after 4, 8e-30 after 5). A state that needs more is reported at run
    time (PHF_KERNELS_EEIG, so phf_step's PHF_ERR_EVAL), never used silently.
    """
    return max(4, n)


@dataclass
class KernelDerivation:
    """The kernels of one robot spec (and the symbols they are built from).

    ``x, J, M, g`` are SX of q; ``xt, Jt, Mt, gt`` the same quantities as SX of (q, c, s) with
    c, s the symbols standing for cos(q), sin(q) (derive/model.py, TrigForm), from which k0 and
    kda are emitted: the runtime computes the sines and cosines once per law call.
    """

    spec: RobotSpec
    rb: RigidBodyModel
    q: cs.SX
    x: cs.SX
    J: cs.SX
    M: cs.SX
    g: cs.SX
    sweeps: int
    c: cs.SX
    s: cs.SX
    xt: cs.SX
    Jt: cs.SX
    Mt: cs.SX
    gt: cs.SX
    tol: float = JACOBI_TOL
    cond_max: float = COND_A_MAX
    variant: str = "exact"

    def functions(self) -> dict[str, cs.Function]:
        """The CasADi functions emitted as C, named ``<robot>_<what>``.

        kda's derivatives along q are total: with z = (q, c, s), the direction u is
        (u, -s o u, c o u) and grad_q = grad_q|_(c,s) - s o grad_c + c o grad_s.
        """
        name, n = self.spec.name, self.spec.n
        q, c, s = self.q, self.c, self.s
        u = cs.SX.sym("u", n)
        gj = cs.SX.sym("GJ", n, n)
        gm = cs.SX.sym("GM", n, n)
        z = cs.vertcat(q, c, s)
        dz = cs.vertcat(u, -s * u, c * u)
        dj = cs.jtimes(self.Jt, z, dz)
        dyn = self.rb.trig.dynamics if self.rb.trig is not None else None
        if dyn is not None:  # M's derivatives written out (derive/inertia.py), J's by AD
            dm = dyn.directional(u)
            gz = cs.gradient(cs.sum1(cs.sum2(gj * self.Jt)), z)
            grad = gz[:n] - s * gz[n : 2 * n] + c * gz[2 * n :] + dyn.gradient(gm)
        else:
            dm = cs.jtimes(self.Mt, z, dz)
            scalar = cs.sum1(cs.sum2(gj * self.Jt)) + cs.sum1(cs.sum2(gm * self.Mt))
            gz = cs.gradient(scalar, z)
            grad = gz[:n] - s * gz[n : 2 * n] + c * gz[2 * n :]
        opts = FUNCTION_OPTIONS
        d = cs.densify  # the runtime reads dense column-major outputs (no structural zeros)
        k0 = cs.Function(
            f"{name}_k0",
            [q, c, s],
            [d(self.xt), d(self.Jt), d(self.Mt), d(self.gt)],
            ["q", "cos_q", "sin_q"],
            ["x", "J", "M", "g"],
            opts,
        )
        kda = cs.Function(
            f"{name}_kda",
            [q, c, s, u, gj, gm],
            [d(dj), d(dm), d(grad)],
            ["q", "cos_q", "sin_q", "u", "GJ", "GM"],
            ["dJ_u", "dM_u", "grad"],
            opts,
        )
        # J and x: the conditioning check and the force-rate estimators' r, rdot (phf_step)
        jac = cs.Function(f"{name}_jacobian", [q], [d(self.J), d(self.x)], ["q"], ["J", "x"], opts)
        return {"k0": k0, "kda": kda, "jacobian": jac}


#: Largest accepted relative difference between the geometric J and dx/dq by AD (derive time).
JACOBIAN_CHECK_RTOL = 1e-10


def check_task_jacobian(
    spec: RobotSpec, q: cs.SX, x: cs.SX, J: cs.SX, samples: int = 16, seed: int = 0
) -> float:
    """Compare J (geometric, derive/task.py) with CasADi's dx/dq at sampled q; return the worst.

    The samples are ``spec``'s seed pose and ``samples`` uniform workspace poses (the charts'
    series branches near the reference orientation are covered by tests/test_tasks.py). Raises
    ModelMismatchError above JACOBIAN_CHECK_RTOL: the emitted J must be the Jacobian of x.
    """
    import numpy as np

    from phforce.core.errors import ModelMismatchError

    f = cs.Function("jac_check", [q], [J, cs.jacobian(x, q)])
    rng = np.random.default_rng(seed)
    poses = [np.array(spec.q_seed)] + [rng.uniform(spec.q_min, spec.q_max) for _ in range(samples)]
    worst = 0.0
    for qv in poses:
        j_geo, j_ad = (np.array(v) for v in f(qv))
        err = float(np.abs(j_geo - j_ad).max() / max(1.0, np.abs(j_ad).max()))
        worst = float(np.maximum(worst, err))  # NaN propagates (max(0.0, nan) is 0.0)
    if not worst <= JACOBIAN_CHECK_RTOL:
        raise ModelMismatchError(
            f"{spec.name}: the geometric task Jacobian and dx/dq by AD differ by {worst:.3g} "
            f"(relative; tolerance {JACOBIAN_CHECK_RTOL:g})"
        )
    return worst


def derive_kernels(spec: RobotSpec, rb: RigidBodyModel | None = None) -> KernelDerivation:
    """The kernels of ``spec`` (any n; J must be square, which the spec loader enforces).

    J is built from the geometric Jacobian (derive/task.py, task_jacobian), not by
    differentiating x: UR5's kernels went from k0 2238 and kda 9502 SX instructions (kda
    differentiates J once more) to 1579 and 6834 (the stamps, docs/design-general-n.md). It is
    checked against dx/dq (check_task_jacobian).
    """
    rb = rb if rb is not None else build_rigid_body_model(spec)
    n = spec.n
    tr = rb.trig
    if tr is None:
        raise ValueError("derive_kernels needs the model's trig form (build_rigid_body_model)")
    xt = task_coordinates(spec.task, tr.tool, tr.rotation, tr.q, tr.points)
    Jt = task_jacobian(spec.task, tr.tool, tr.rotation, tr.velocity_jacobian, tr.q, tr.points)
    x, J = tr.to_q(xt), tr.to_q(Jt)
    g = rb.gravity if rb.gravity is not None else cs.SX.zeros(n)
    check_task_jacobian(spec, rb.q, x, J)
    sweeps = spec.jacobi_sweeps or default_sweeps(n)
    return KernelDerivation(
        spec=spec, rb=rb, q=rb.q, x=x, J=J, M=rb.M, g=g, sweeps=sweeps,
        c=tr.c, s=tr.s, xt=xt, Jt=Jt, Mt=tr.M, gt=tr.gravity,
    )  # fmt: skip


def derive_any(
    spec: RobotSpec, rb: RigidBodyModel | None = None, **kwargs: str
) -> KernelDerivation | Derivation:
    """The derivation ``spec``'s ``[derive] law`` asks for: closed form (n = 2) or kernels."""
    if spec.law == "kernels":
        if kwargs.get("variant", "exact") != "exact":
            from phforce.core.errors import PhforceError

            raise PhforceError("law variants exist only for the closed-form path (n = 2)")
        return derive_kernels(spec, rb)
    from phforce.derive.law import derive

    return derive(spec, rb, **kwargs)
