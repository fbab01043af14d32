"""``phforce verify``'s ``generated`` section: the compiled descriptor against the spec, and every
function the generated C exports against the NumPy/Pinocchio reference.

The descriptor (``phf_model`` of ``<robot>_model.c``) carries values the proof checks never
exercise: the default parameter vector (gains, f*, s*, the free coordinates' weights), the servo
period, the ``[safety]`` limits (cond_J_max, force range, sigma_max, tau_max, tau_rate_max, the
safe damping), the ``[monitor]`` defaults and the force-rate estimator's settings. Each is read
from the compiled library and compared with the spec exactly (the emitter writes every number
with ``repr``, which reads back to the same double).

The functions, on a few hundred sampled states (:func:`phforce.check.proofcheck.sample_batch`), each
with the controller's parameters set to the spec's vector:

* ``jacobian``: the descriptor's ``jacobian`` kernel (J, x; it feeds phf_step's singularity
  guard and the estimators) against the reference task map, and the guard's cond_2(J) after a
  phf_step (``phf_cond_J``) against the reference's;
* ``terms``: phf_terms (x, J, M, T, pi, C_skew, C_sym);
* ``law``, ``law_standard``: phf_law (tau, sigma_dot) and phf_law_standard;
* ``energy``: phf_energy (Jcl, its three parts and the passive output y = J^-1 T z) against the
  online energy of derive/monitor.py evaluated on the reference terms;
* ``torque_terms``: the corrected eq 40's five columns and g(q) (closed-form path only).

Each output's per-state relative error is judged against c_vs_numpy's per-state tolerance
max(floor, c cond(A) eps) (:data:`phforce.check.proofcheck.SCALED_TOLERANCES`).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.core import estimator_kinds
from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec

if TYPE_CHECKING:
    from phforce.binding.controller import CController
    from phforce.check.proofcheck import BatchStates
    from phforce.reference.batch import BatchTerms

#: States of the function comparisons (at most; fewer when verify samples fewer).
GENERATED_SAMPLES = 256
#: States at which phf_step's cond_2(J) is compared with the reference's.
GUARD_SAMPLES = 32


def _item(name: str, compiled: list, expected: list) -> dict[str, object]:
    """One descriptor value: compiled and expected, passed when equal entry by entry (an entry
    behind a NULL pointer is None)."""
    compiled = [v if isinstance(v, int | float | str) else None for v in compiled]
    ok = len(compiled) == len(expected) and all(
        a == b for a, b in zip(compiled, expected, strict=False)
    )
    return {"name": name, "compiled": compiled, "spec": expected, "passed": bool(ok)}


class _Null:
    """What a NULL descriptor pointer reads as: every field None, every array empty."""

    def __getattr__(self, name: str) -> _NullField:
        return _NullField()


class _NullField:
    """A field behind a NULL pointer: None as a value, empty as an array."""

    def __getitem__(self, index: object) -> list:
        return []

    def __eq__(self, other: object) -> bool:
        return False

    def __hash__(self) -> int:
        return 0

    def __repr__(self) -> str:
        return "None"


def _kind_name(value: Any) -> object:
    """The estimator kind of a compiled enum ``value`` (phforce.core.estimator_kinds), or the value
    itself when the table has none (it then differs from the spec's name: the item fails)."""
    try:
        return estimator_kinds.by_value(value).name
    except KeyError:
        return value


def descriptor_items(spec: RobotSpec, model: Any) -> list[dict[str, object]]:
    """The values of the compiled ``model`` descriptor (phf_model, read in place) against the
    spec's."""
    n, m = spec.n, spec.m
    sf, mo, es = spec.safety, spec.monitor, spec.estimator
    if sf is None or mo is None or es is None:
        raise PhforceError(f"spec {spec.name} was not loaded with load_spec")
    params = spec.params_vector()
    got = (
        list(model.default_params[: model.n_params])
        if model.default_params and model.n_params == len(params)
        else []
    )
    # a NULL pointer reads as no values: its items fail instead of the read crashing
    lim = model.limits.contents if model.limits else _Null()
    mon = model.monitor.contents if model.monitor else _Null()
    est = model.estimator.contents if model.estimator else _Null()
    g = {"kf": 0, "ks": 1, "kpi": 2, "ksigma": 3}
    items = [
        _item("name", [model.name.decode()], [spec.name]),
        _item("n, m, n_params", [model.n, model.m, model.n_params], [n, m, len(params)]),
        *(_item(f"gains.{k}", got[i : i + 1], params[i : i + 1]) for k, i in g.items()),
        _item("targets.f", got[4 : 4 + m], params[4 : 4 + m]),
        _item("targets.s", got[4 + m : 4 + n], params[4 + m : 4 + n]),
        _item("gains.ks_weights", got[4 + n :], params[4 + n :]),
        _item("servo.period_s", [model.period_s], [spec.period_s]),
        _item("servo.fdot_cutoff_hz", [model.fdot_cutoff_hz], [spec.fdot_cutoff_hz]),
        _item("safety.cond_J_max", [lim.cond_J_max], [sf.cond_J_max]),
        _item("safety.force_range_N", list(lim.force_range[:m]), list(sf.force_range)),
        _item("safety.sigma_max", list(lim.sigma_max[:m]), list(sf.sigma_max)),
        _item("safety.tau_max", list(lim.tau_max[:n]), list(sf.tau_max)),
        _item("safety.tau_rate_max", list(lim.tau_rate_max[:n]), list(sf.tau_rate_max)),
        _item("safety.safe_damping", list(lim.damping[:n]), list(sf.damping)),
        _item("monitor.stiffness", list(mon.k_hat[:m]), list(mo.stiffness)),
        _item("monitor.force_offset", list(mon.d_hat[:m]), list(mo.force_offset)),
        _item("monitor.tol_abs", [mon.tol_abs], [mo.tol_abs]),
        _item("monitor.tol_rel", [mon.tol_rel], [mo.tol_rel]),
        _item(
            "servo.fdot_estimator",
            [_kind_name(est.kind), est.m],
            [es.kind, m],
        ),
        _item("servo.fdot_estimator.cutoff_hz", [est.cutoff_hz], [es.cutoff_hz]),
        _item("servo.fdot_gamma", [est.gamma], [es.gamma]),
        _item("servo.fdot_dr_reg", [est.dr_reg], [es.dr_reg]),
        _item("servo.fdot_stiffness0", list(est.stiffness0[:m]), list(es.stiffness0)),
        _item("servo.fdot_k_eta", [est.k_eta], [es.k_eta]),
        _item("servo.fdot_w_reg", [est.w_reg], [es.w_reg]),
        _item("servo.fdot_eta0", list(est.eta0[: 3 * m]), list(es.eta0)),
    ]
    return items


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-state |a - b| / |b| over the trailing axes; |b| is floored at 1e-12 of its largest
    value over the states (an output that is 0 everywhere, like a planar arm's g, compares
    absolutely). NaN in ``a`` (a failed call) stays NaN."""
    axes = tuple(range(1, a.ndim))
    num = np.sqrt(np.sum((a - b) ** 2, axis=axes))
    den = np.sqrt(np.sum(b**2, axis=axes))
    floor = max(1e-12 * float(np.max(den)) if den.size else 0.0, 1e-300)
    return num / np.maximum(den, floor)


def _rows(call: Callable[[int], tuple[Any, ...]], count: int, shapes: list) -> list:
    """``call(i)`` for every state i, stacked per output; a state whose call raised is NaN."""
    out = [np.full((count, *s), np.nan) for s in shapes]
    for i in range(count):
        try:
            vals = call(i)
        except PhforceError:
            continue
        for o, v in zip(out, vals, strict=True):
            o[i] = np.reshape(v, o.shape[1:])
    return out


def _descriptor_jacobian(
    ctrl: CController,
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The descriptor's ``jacobian`` function pointer as a Python callable q -> (J, x)."""
    model = ctrl.descriptor
    n = model.n
    proto = ctypes.CFUNCTYPE(
        ctypes.c_int,
        ctypes.POINTER(ctypes.c_void_p),
        ctypes.POINTER(ctypes.c_void_p),
        ctypes.POINTER(ctypes.c_longlong),
        ctypes.POINTER(ctypes.c_double),
        ctypes.c_int,
    )
    if not model.jacobian:
        raise PhforceError(f"{model.name.decode()}: the descriptor has no jacobian function")
    fn = proto(model.jacobian)
    iw = (ctypes.c_longlong * max(1, model.sz_iw))()
    w = (ctypes.c_double * max(1, model.sz_w))()
    arg = (ctypes.c_void_p * max(1, model.sz_arg))()
    res = (ctypes.c_void_p * max(1, model.sz_res))()

    def call(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qv = np.ascontiguousarray(q, dtype=np.float64)
        J = np.zeros((n, n), order="F")
        x = np.zeros(n)
        arg[0] = qv.ctypes.data
        res[0], res[1] = J.ctypes.data, x.ctypes.data
        if fn(arg, res, iw, w, 0) != 0:
            raise PhforceError("the jacobian kernel reported an error")
        return np.ascontiguousarray(J), x

    return call


def _mv(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("nij,nj->ni", a, v)


def _tr(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.solve(a, b[..., None])[..., 0]


def reference_outputs(
    spec: RobotSpec, bt: BatchTerms, states: BatchStates, fdot: np.ndarray
) -> dict[str, Any]:
    """The reference value of every compared output at the states (keys ``function.output``):
    the task map, the model terms, both laws, the online energy (k_hat = the states' stiffness,
    d_hat = their d) and the five columns of the corrected eq 40 with g(q)."""
    from phforce.check.proofcheck import reference_laws

    n, m = spec.n, spec.m
    params = np.array(spec.params_vector())
    kf, kpi, ksigma = params[0], params[2], params[3]
    f_star, s_star = params[4 : 4 + m], params[4 + m : 4 + n]
    ks = params[1] * params[4 + n : 4 + 2 * n - m]
    S = states
    du, d2u_xdot, z, tau, sdot, tau_std = reference_laws(spec, bt, S, fdot, params)
    J, T, g = bt.J, bt.T, bt.g
    g = g if g is not None else np.zeros((len(S.q), n))
    kinetic = 0.5 * np.einsum("ni,ni->n", z, z)
    s_err = bt.x[:, m:] - s_star
    potential = 0.5 * (kf + 1) * np.sum((S.f - f_star) ** 2 / S.stiffness, axis=1)
    potential = potential + 0.5 * np.sum(ks * s_err**2, axis=1)
    integral = np.sum((S.sigma - S.d) ** 2, axis=1) / (2 * ksigma)
    y = _solve(J, _mv(T, z))
    f_full = np.concatenate([S.f, np.zeros((len(S.f), n - m))], axis=1)
    sigma_full = np.concatenate([S.sigma, np.zeros((len(S.f), n - m))], axis=1)
    jt = _tr(J)
    tau1 = -_mv(jt, du) + _mv(jt, f_full)
    tau2 = -_mv(np.asarray(spec.damping)[None], _solve(J, _mv(T, kpi * du)))
    tau3 = -_mv(jt, _solve(T, _mv(bt.C_skew, kpi * du)))
    tau4 = -_mv(jt, _solve(T, kpi * d2u_xdot))
    tau5 = -_mv(jt, sigma_full)
    return {
        "jacobian.J": J,
        "jacobian.x": bt.x,
        **{f"terms.{k}": getattr(bt, k) for k in ("x", "J", "M", "T", "pi", "C_skew", "C_sym")},
        "law.tau": tau,
        "law.sigma_dot": sdot,
        "law_standard.tau": tau_std,
        "energy.Jcl": (kinetic + potential + integral)[:, None],
        "energy.parts": np.stack([kinetic, potential, integral], axis=1),
        "energy.y": y,
        "torque_terms.terms": np.stack([tau1, tau2, tau3, tau4, tau5], axis=2),
        "torque_terms.gravity": g,
    }


def compiled_outputs(
    spec: RobotSpec, lib: Path, states: BatchStates, fdot: np.ndarray
) -> dict[str, np.ndarray]:
    """The compiled library's value of every output :func:`reference_outputs` has (the same
    keys; ``torque_terms`` only where the library exports it), with the spec's parameters."""
    from phforce.binding.controller import CController

    n, m = spec.n, spec.m
    S = states
    N = len(S.q)
    params = np.array(spec.params_vector())
    rob = CController(lib, spec.name, "robust")
    std = CController(lib, spec.name, "standard")
    for c in (rob, std):
        c.set_params(params)
    jac = _descriptor_jacobian(rob)
    q, qd, f, sg = S.q, S.qdot, S.f, S.sigma
    out: dict[str, np.ndarray] = {}
    out["jacobian.J"], out["jacobian.x"] = _rows(lambda i: jac(q[i]), N, [(n, n), (n,)])
    names = ("x", "J", "M", "T", "pi", "C_skew", "C_sym")
    shapes = [(n,) if k in ("x", "pi") else (n, n) for k in names]
    terms = _rows(lambda i: tuple(rob.terms(q[i], qd[i])[k] for k in names), N, shapes)
    out.update({f"terms.{k}": v for k, v in zip(names, terms, strict=True)})
    out["law.tau"], out["law.sigma_dot"] = _rows(
        lambda i: rob.law(q[i], qd[i], f[i], fdot[i], sg[i]), N, [(n,), (m,)]
    )
    (out["law_standard.tau"],) = _rows(lambda i: (std.law_standard(q[i], qd[i], f[i]),), N, [(n,)])
    k_hat, d_hat = S.stiffness, S.d
    out["energy.Jcl"], out["energy.parts"], out["energy.y"] = _rows(
        lambda i: rob.energy(q[i], qd[i], f[i], sg[i], k_hat[i], d_hat[i]), N, [(1,), (3,), (n,)]
    )
    if hasattr(rob.lib, f"{spec.name}_torque_terms"):
        out["torque_terms.terms"], out["torque_terms.gravity"] = _rows(
            lambda i: rob.torque_terms(q[i], qd[i], f[i], fdot[i], sg[i]), N, [(n, 5), (n,)]
        )
    return out


def guard_condition(spec: RobotSpec, lib: Path, q: np.ndarray) -> np.ndarray:
    """cond_2(J) as phf_step's singularity guard computes it (phf_cond_J after a step at each
    q, every limit off; NaN where the step faulted)."""
    from phforce.binding.controller import CController

    ctrl = CController(lib, spec.name, "robust")
    ctrl.set_params(np.array(spec.params_vector()))
    ctrl.unlimited()
    out = np.full(len(q), np.nan)
    f = np.array(spec.f_star)
    for i, qi in enumerate(q):
        status, _ = ctrl.step_status(qi, np.zeros(spec.n), f, spec.period_s)
        if status >= 0:
            out[i] = ctrl.cond_J
    return out


def _guard_entry(
    functions: dict[str, dict], cond_c: np.ndarray, bt: BatchTerms, tol: np.ndarray
) -> None:
    """Add the guard's cond_2(J) to the ``jacobian`` entry."""
    k = len(cond_c)
    sv = np.linalg.svd(bt.J[:k], compute_uv=False)
    cond_r = sv[:, 0] / sv[:, -1]
    err = np.abs(cond_c - cond_r) / cond_r
    ratio = np.where(np.isfinite(err), err / tol[:k], np.inf)
    functions["jacobian"]["outputs"]["cond_J (phf_step guard)"] = float(
        np.max(np.where(np.isfinite(err), err, np.inf))
    )
    functions["jacobian"]["margin"] = max(functions["jacobian"]["margin"], float(np.max(ratio)))


def compare_functions(spec: RobotSpec, lib: Path, samples: int, seed: int) -> dict[str, dict]:
    """Per compared function: the worst relative error of each output over the states, the
    margin against the per-state tolerance and whether it passed."""
    from phforce.check.proofcheck import SCALED_TOLERANCES, sample_batch
    from phforce.check.proofcheck import _mv as mv
    from phforce.reference.batch import reference_batch
    from phforce.reference.model import Reference

    ref = Reference(spec)
    states = sample_batch(spec, min(samples, GENERATED_SAMPLES), seed)
    bt = reference_batch(ref, states.q, states.qdot)
    fdot = states.stiffness * mv(bt.J, states.qdot)[:, : spec.m]
    want = reference_outputs(spec, bt, states, fdot)
    got = compiled_outputs(spec, lib, states, fdot)
    rule = SCALED_TOLERANCES["c_vs_numpy"]
    assert bt.cond_A is not None  # reference_batch computes it
    tol = rule.at(bt.cond_A)
    functions: dict[str, dict] = {}
    for key, value in got.items():
        fn, output = key.split(".")
        err = _rel(value, want[key])
        ratio = np.where(np.isfinite(err), err / tol, np.inf)
        entry = functions.setdefault(
            fn, {"outputs": {}, "margin": 0.0, "samples": len(states), "rule": rule.rule()}
        )
        entry["outputs"][output] = float(np.max(np.where(np.isfinite(err), err, np.inf)))
        entry["margin"] = max(entry["margin"], float(np.max(ratio)))
    cond_c = guard_condition(spec, lib, states.q[: min(GUARD_SAMPLES, len(states))])
    _guard_entry(functions, cond_c, bt, tol)
    for entry in functions.values():
        entry["passed"] = bool(entry["margin"] <= 1.0)
    return functions


def run_generated_checks(spec: RobotSpec, lib: Path, samples: int, seed: int) -> dict:
    """The ``generated`` section's JSON: the descriptor items, one entry per compared function
    (worst relative error per output, the margin against the per-state tolerance, passed) and
    ``failed``: the names of the descriptor items and functions that failed. The descriptor is
    read before any controller exists; when phf_init refuses it (a limit out of range) the
    functions are not compared and ``phf_init`` is among the failures."""
    from phforce.binding.controller import load_model

    _lib, model_ptr = load_model(lib, spec.name)
    items = descriptor_items(spec, model_ptr.contents)
    failed = [f"descriptor:{it['name']}" for it in items if not it["passed"]]
    error: str | None = None
    try:
        functions = compare_functions(spec, lib, samples, seed)
    except PhforceError as exc:
        functions, error = {}, str(exc)
        failed.append("phf_init")
    else:
        error = None
        failed += [fn for fn, e in functions.items() if not e["passed"]]
    return {
        "samples": min(samples, GENERATED_SAMPLES),
        "descriptor": items,
        "functions": functions,
        "error": error,
        "failed": failed,
    }
