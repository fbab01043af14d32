"""Paper audit: the shortcuts and misprints of Navarro-Alarcon et al. (2014), measured.

Each item evaluates one claim of the paper on the states the verifier sampled (the same
:class:`~phforce.check.proofcheck.BatchEvaluation`: the NumPy/Pinocchio reference with exact
derivatives, the compiled controller and the reference plant) and reports its worst and median
residual against a tolerance. An item whose residual exceeds the tolerance is a place where the
paper, read literally, is wrong; phforce implements the corrected form (method notes).

* Appendix B: eq 44 (``E p = dKE/dq'``) for both readings of the layout of
  ``E = 1/2 d_q{p' M^-1}``: as printed, the Jacobian ``E_ij = 1/2 d(M^-1 p)_i / dq_j``, and its
  transpose; eq 45's ``C_skew`` against eq 7's, through eq 43 (the gyroscopic force it must
  reproduce) and through the closed loop of a controller that would use it (eqs 31, 35).
* Eqs 28 and 37 print ``C(x, z)``; the closed loop of eq 31 (which uses ``C(x, pi)``) satisfies
  ``dchi/dt = Q dJcl/dchi'`` with ``C(x, pi)`` in Q, not with ``C(x, z)``; nor does a law that uses
  ``C(x, z)`` in eq 31 give the literal eq 28.
* Eq 40 (the torque decomposition tau_1..tau_5) as printed does not sum to the torque of eq 31;
  with the measured-force feed-forward in tau_1 and the sign of tau_3 corrected it does.

For n = 2 the SymPy check of Appendix B (``phforce.derive.symbolic.check_appendix_b_shortcut``)
adds exact residuals at a rational sample (see :func:`symbolic_appendix_b`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from phforce.check.proofcheck import (
    BatchEvaluation,
    _mv,
    _rel_rows,
    _solve,
    _tr,
    eq43_rhs,
    q_matrix_batch,
)

#: Residuals above this count as "the claim fails" (the identities that hold are at 1e-14).
AUDIT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class AuditItem:
    """One audited claim: what the paper states, how it was measured, and the residuals."""

    name: str
    equations: str
    claim: str
    measured: str
    worst: float
    median: float
    tolerance: float
    samples: int
    expected_to_hold: bool

    @property
    def holds(self) -> bool:
        """Whether the claim holds to tolerance on every sample."""
        return bool(np.isfinite(self.worst) and self.worst <= self.tolerance)

    @property
    def as_expected(self) -> bool:
        """Whether the outcome is the one the method notes record."""
        return self.holds == self.expected_to_hold

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {**asdict(self), "holds": self.holds, "as_expected": self.as_expected}


def _item(
    name: str,
    equations: str,
    claim: str,
    measured: str,
    values: np.ndarray,
    expected_to_hold: bool,
) -> AuditItem:
    return AuditItem(
        name=name,
        equations=equations,
        claim=claim,
        measured=measured,
        worst=float(np.max(values)),
        median=float(np.median(values)),
        tolerance=AUDIT_TOLERANCE,
        samples=len(values),
        expected_to_hold=expected_to_hold,
    )


def e_matrices(ev: BatchEvaluation) -> dict[str, np.ndarray]:
    """Eq 44's E at every sample, in both readings (N, n, n).

    ``as_printed``: E_ij = 1/2 d(M^-1 p)_i / dq_j = -1/2 (M^-1 dM/dq_j qdot)_i (fixed p);
    ``transposed``: its transpose, the reading for which E p = dKE/dq'.
    """
    bt = ev.ref
    dv = -np.einsum("nab,nbcj,nc->naj", bt.Minv, bt.dM, ev.states.qdot)  # d(M^-1 p)/dq
    return {"as_printed": 0.5 * dv, "transposed": 0.5 * _tr(dv)}


def c_skew_eq45(ev: BatchEvaluation, E: np.ndarray) -> np.ndarray:
    """Appendix B's C_skew (eq 45): X - X' with X = T J^-T E J' T^-1 (reference terms)."""
    bt = ev.ref
    X = bt.T @ _tr(np.linalg.inv(bt.J)) @ E @ _tr(bt.J) @ np.linalg.inv(bt.T)
    return X - _tr(X)


def c_skew_at(ev: BatchEvaluation, w: np.ndarray) -> np.ndarray:
    """Eq 7's C_skew evaluated at the momentum coordinate ``w`` instead of pi (it is linear in
    pi): dpi/dq at the joint momentum p_w = J' T^-1 w."""
    bt = ev.ref
    n = bt.T.shape[1]
    Jinv = np.linalg.inv(bt.J)
    Jinv_t = _tr(Jinv)
    v = _solve(bt.T, w)  # J^-T p_w
    dpi = np.empty_like(bt.dpi_dq)
    TJt = bt.T @ Jinv_t
    for j in range(n):
        dpi[:, :, j] = _mv(bt.dT[..., j], v) - _mv(TJt @ _tr(bt.dJ[..., j]), v)
    return TJt @ _tr(dpi) - dpi @ Jinv @ bt.T


def _zdot_shift(ev: BatchEvaluation, dz: np.ndarray) -> np.ndarray:
    """dchi/dt with ``dz`` added to its z rows (what a different eq 31 would change)."""
    n = ev.spec.n
    out = ev.dchi.copy()
    out[:, n : 2 * n] += dz
    return out


def audit_batch(ev: BatchEvaluation) -> list[AuditItem]:
    """Every numerical audit item (module docstring) on the verifier's sampled states."""
    bt, S = ev.ref, ev.states
    n, m = ev.spec.n, ev.spec.m
    kpi, ksigma = ev.params[2], ev.params[3]
    items: list[AuditItem] = []
    es = e_matrices(ev)
    c7 = bt.C_skew
    rhs43 = eq43_rhs(bt, S.qdot)
    for label, E in es.items():
        desc = "E_ij = 1/2 d(M^-1 p)_i/dq_j" if label == "as_printed" else "E = (that)'"
        items.append(
            _item(
                f"eq44_E_{label}",
                "eq 44",
                "E p = dKE/dq' with E = 1/2 d_q{p' M^-1}",
                f"|E p - dKE/dq'| / |dKE/dq'|, {desc}",
                _rel_rows(_mv(E, bt.p), bt.dKE_dq),
                expected_to_hold=label == "transposed",
            )
        )
    for label, E in es.items():
        c45 = c_skew_eq45(ev, E)
        items.append(
            _item(
                f"eq45_vs_eq7_E_{label}",
                "eqs 7, 45",
                "eq 45 computes the C_skew of eq 7",
                f"|C_skew(eq 45) - C_skew(eq 7)| / |C_skew(eq 7)|, E {label.replace('_', ' ')}",
                _rel_rows(c45, c7),
                expected_to_hold=False,
            )
        )
        items.append(
            _item(
                f"eq45_eq43_E_{label}",
                "eqs 43, 45",
                "eq 45's C_skew reproduces the gyroscopic force of eq 43",
                f"|-C_skew(eq 45) pi - rhs(eq 43)| / |rhs|, E {label.replace('_', ' ')}",
                _rel_rows(-_mv(c45, bt.pi), rhs43),
                expected_to_hold=False,
            )
        )
        dz = -_mv(c45 - c7, kpi * ev.du)  # eq 31 with C_skew of eq 45: zdot changes by this
        items.append(
            _item(
                f"eq45_closed_loop_E_{label}",
                "eqs 31, 35, 45",
                "a controller using eq 45 keeps dchi/dt = Q dJcl/dchi'",
                "|dchi/dt - Q dJcl/dchi'| / |Q dJcl/dchi'| with eq 45's C_skew in eq 31, "
                f"E {label.replace('_', ' ')}",
                _rel_rows(_zdot_shift(ev, dz), ev.Qg),
                expected_to_hold=False,
            )
        )

    # eqs 28/37: C(x, z) against C(x, pi)
    c_z = c_skew_at(ev, ev.z) + bt.C_sym
    c_pi = bt.C_skew + bt.C_sym
    Qz = q_matrix_batch(bt.T, c_z, kpi, ksigma, m)
    Qzg = _mv(Qz, ev.grad)
    Qpg = _mv(q_matrix_batch(bt.T, c_pi, kpi, ksigma, m), ev.grad)
    items.append(
        _item(
            "eq28_37_literal_C_x_z",
            "eqs 28, 35, 37",
            "the closed loop of eq 31 is dchi/dt = Q dJcl/dchi' with C(x, z) in Q",
            "|dchi/dt - Q_z dJcl/dchi'| / |Q_z dJcl/dchi'|, shipped law (eq 31, C at pi)",
            _rel_rows(ev.dchi, Qzg),
            expected_to_hold=False,
        )
    )
    items.append(
        _item(
            "eq28_37_corrected_C_x_pi",
            "eqs 28, 35, 37",
            "(corrected) the same with C(x, pi) in Q",
            "|dchi/dt - Q_pi dJcl/dchi'| / |Q_pi dJcl/dchi'| (reference T, C)",
            _rel_rows(ev.dchi, Qpg),
            expected_to_hold=True,
        )
    )
    dz = -_mv(c_z - c_pi, kpi * ev.du)  # eq 31 evaluated with C(x, z)
    items.append(
        _item(
            "eq31_with_C_x_z",
            "eqs 28, 31, 37",
            "a law that uses C(x, z) in eq 31 gives the literal eq 28",
            "|dchi/dt - Q_z dJcl/dchi'| / |Q_z dJcl/dchi'|, law with C(x, z)",
            _rel_rows(_zdot_shift(ev, dz), Qzg),
            expected_to_hold=False,
        )
    )

    # eq 40: the torque decomposition
    J, T = bt.J, bt.T
    Jt = _tr(J)
    zeros = np.zeros((len(ev), n - m))
    kdu = kpi * ev.du
    tau1 = -_mv(Jt, ev.du)
    B = np.array(ev.spec.damping, dtype=float)
    tau2 = -_mv(B @ np.linalg.inv(J) @ T, kdu)
    tau3 = _mv(Jt @ np.linalg.inv(T) @ bt.C_skew, kdu)
    tau4 = -_mv(Jt @ np.linalg.inv(T), kpi * ev.d2u_xdot)
    tau5 = -_mv(Jt, np.concatenate([S.sigma, zeros], axis=1))
    printed = tau1 + tau2 + tau3 + tau4 + tau5
    tau = ev.tau_c - (bt.g if bt.g is not None else 0.0)  # eq 40 has no gravity term
    ff = _mv(Jt, np.concatenate([S.f, zeros], axis=1))
    corrected = tau1 + ff + tau2 - tau3 + tau4 + tau5
    items.append(
        _item(
            "eq40_as_printed",
            "eqs 31, 40",
            "tau_1 + ... + tau_5 of eq 40 is the torque of eq 31",
            "|sum tau_i - tau| / |tau|, tau the compiled robust law less g(q)",
            _rel_rows(printed, tau),
            expected_to_hold=False,
        )
    )
    items.append(
        _item(
            "eq40_corrected",
            "eqs 31, 40",
            "(corrected) with tau_1 + J'[f; 0] and -tau_3",
            "|sum tau_i - tau| / |tau|, tau the compiled robust law less g(q)",
            _rel_rows(corrected, tau),
            expected_to_hold=True,
        )
    )
    return items


def symbolic_appendix_b() -> list[dict[str, object]] | str:
    """The exact SymPy check of Appendix B for the planar model, as dicts (or why it is not
    available: an import error or a missing function)."""
    try:
        from phforce.derive.symbolic import check_appendix_b_shortcut
    except ImportError as exc:
        return f"unavailable: {exc}"
    try:
        results = check_appendix_b_shortcut()
    except NotImplementedError:
        return "unavailable: check_appendix_b_shortcut is not implemented yet"
    return [r.as_dict() for r in results]
