"""The force-rate estimator experiment (section V, Figs. 8-9) and the closed loop with each one.

Scenario (:class:`Scenario`): the shipped planar elbow with two overrides and no new robot (the
generated controller is the shipped one; only the simulated environment changes):

* a nonlinear elastic chain, f = k d + k2 d^2 + k3 d^3, d = r - L0 (``[environment]
  stiffness_poly = [k2, k3]``; here k = 300 N/m from the spec and k3 = 2e4 N/m^3, so the
  stiffness df/dr = k + 3 k3 d^2 rises from 300 N/m to about 640 N/m over the trajectory);
* Gaussian noise of 0.05 N on the reported force (``[simulation] force_noise_std``, fixed seed).

Open loop (:func:`run_experiment`, Figs. 8-9): a task-space PD tracking controller (no force
control) moves the end effector so that r varies over about 6 cm at 0.5 Hz and 1 Hz while the chain
stays stretched. Every servo period each compiled C estimator (phf_estimator_update, Appendix C,
eqs 46-48) is fed the noisy measured f, r = x(q)[:m] and rdot = (J(q) qdot)[:m] from the compiled
model, and its force difference delta_f_hat = fdot_hat dt is compared with the measured
delta_f(t) = f(t) - f(t - dt) (Fig. 9) and with the true noise-free rate f'(d) rdot dt: RMS errors
and the lag (peak of the cross-correlation with the true rate).

Closed loop (:func:`closed_loop`): the robust law (eqs 27-34) with each estimator in phf_step, on
the same nonlinear noisy chain, with the spec's calibration error d = 4 N and no push; the figure of
merit is |f - f*| of the noise-free chain force averaged over the last second.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from phforce.binding.controller import CController
from phforce.binding.estimators import CEstimator
from phforce.core.errors import PhforceError
from phforce.core.schema import versioned
from phforce.core.spec import EnvironmentSpec, RobotSpec
from phforce.reference.estimators import EstimatorConfig, config_of
from phforce.reference.model import Reference
from phforce.sim.plant import Plant, simulate

if TYPE_CHECKING:
    from phforce.core.console import Console

_DP = ctypes.POINTER(ctypes.c_double)


@dataclass(frozen=True)
class Scenario:
    """The simulated environment and trajectory of the experiment (SI units)."""

    stiffness_poly: tuple[float, float] = (0.0, 2.0e4)
    force_noise_std: float = 0.05
    seed: int = 0
    duration_s: float = 12.0
    warmup_s: float = 1.0
    #: r_d(t) = L0 + stretch + a1 sin(2 pi f1 t) + a2 sin(2 pi f2 t + 0.7)
    stretch: float = 0.045
    r_amplitudes: tuple[float, float] = (0.025, 0.008)
    r_hz: tuple[float, float] = (0.5, 1.0)
    #: s_d(t) = s* + s_amp sin(2 pi s_hz t)
    s_amplitude_deg: float = 10.0
    s_hz: float = 0.25
    #: task-space PD gains (r: N/m, N s/m; s: N m/rad, N m s/rad)
    kp: tuple[float, float] = (3000.0, 200.0)
    kd: tuple[float, float] = (60.0, 6.0)

    def environment(self, spec: RobotSpec) -> EnvironmentSpec:
        """The spec's chain with this scenario's polynomial stiffness."""
        if spec.environment is None:
            raise PhforceError(f"spec {spec.name} has no [environment]")
        return replace(spec.environment, stiffness_poly=self.stiffness_poly)


#: The estimators compared (label -> config); m = 1. "works" settings first, then the two
#: settings Appendix C's literal rules imply and that fail (the raw k_eta, no regularisation).
def estimator_configs(spec: RobotSpec) -> dict[str, EstimatorConfig]:
    """The compared settings: the spec's defaults of each kind plus the literal variants."""
    es = spec.estimator
    if es is None:
        raise PhforceError(f"spec {spec.name} has no estimator settings")
    base = replace(config_of(es, spec.m), kind="secant")
    return {
        f"secant, {es.cutoff_hz:g} Hz low-pass": base,
        f"broyden, Gamma {es.gamma:g}, dr_reg {es.dr_reg * 1e3:g} mm": replace(
            base, kind="broyden"
        ),
        f"gradient, k_eta {es.k_eta:g} (normalised), w_reg {es.w_reg * 1e3:g} mm": replace(
            base, kind="gradient"
        ),
        # eq 47 literally: no regularisation (dr_reg = 1 nm only avoids 0/0)
        f"broyden, Gamma {es.gamma:g}, unregularised": replace(base, kind="broyden", dr_reg=1e-9),
        # eq 48 literally: eta -= k_eta W' err with the paper's k_eta = 5e6 (w_reg = 1 m makes the
        # runtime's normalised step k_eta W' err / (|W|^2 + 1) equal to it within |W|^2 ~ 1e-6)
        "gradient, paper's raw k_eta 5e6": replace(base, kind="gradient", k_eta=5e6, w_reg=1.0),
    }


@dataclass
class Trace:
    """The open-loop run sampled at the servo rate (row k at t[k])."""

    t: np.ndarray
    r: np.ndarray
    rdot: np.ndarray
    f: np.ndarray  # measured (noisy)
    f_true: np.ndarray  # the chain's force f(d), noise-free
    fdot_true: np.ndarray  # f'(d) rdot
    dt: float


@dataclass
class EstimatorResult:
    """One estimator on the trace: its delta_f_hat and the figures of merit (after warm-up)."""

    label: str
    kind: str
    delta_f_hat: np.ndarray
    rms_vs_measured_N: float
    rms_vs_true_N: float
    lag_ms: float | None
    diverged_at_s: float | None
    extra: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready figures (not the series)."""
        return {
            "label": self.label,
            "kind": self.kind,
            # None when it diverged (strict JSON has no Infinity)
            "rms_vs_measured_N": _finite(self.rms_vs_measured_N),
            "rms_vs_true_N": _finite(self.rms_vs_true_N),
            "lag_ms": self.lag_ms,
            "diverged_at_s": self.diverged_at_s,
            **self.extra,
        }


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _desired(sc: Scenario, spec: RobotSpec, t: float) -> tuple[np.ndarray, np.ndarray]:
    """x_d(t) and xdot_d(t) of the trajectory."""
    env = spec.environment
    assert env is not None
    (a1, a2), (f1, f2) = sc.r_amplitudes, sc.r_hz
    w1, w2, ws = 2 * math.pi * f1, 2 * math.pi * f2, 2 * math.pi * sc.s_hz
    sa = math.radians(sc.s_amplitude_deg)
    r = env.rest_length + sc.stretch + a1 * math.sin(w1 * t) + a2 * math.sin(w2 * t + 0.7)
    rd = a1 * w1 * math.cos(w1 * t) + a2 * w2 * math.cos(w2 * t + 0.7)
    s = spec.s_star[0] + sa * math.sin(ws * t)
    sd = sa * ws * math.cos(ws * t)
    return np.array([r, s]), np.array([rd, sd])


def record_trace(spec: RobotSpec, lib: Path, sc: Scenario) -> Trace:
    """Fig. 8: the PD-tracked trajectory in MuJoCo (nonlinear chain, noisy force sensor); r and
    rdot from the compiled model (x(q), J(q) qdot), f as the plant reports it."""
    if spec.n != 2 or spec.m != 1 or spec.task.kind != "polar":
        raise PhforceError("the estimator experiment is written for a planar polar task (n=2, m=1)")
    ctrl = CController(lib, spec.name, "robust")  # only its model terms (x, J) are used
    env = sc.environment(spec)
    plant = Plant(
        spec,
        push=False,
        force_offset=np.zeros(spec.m),
        stiffness_poly=sc.stiffness_poly,
        force_noise_std=sc.force_noise_std,
        seed=sc.seed,
    )
    x0, _ = _desired(sc, spec, 0.0)
    q0 = Reference(spec).inverse_task(x0, np.array(spec.q_seed))
    kp, kd = np.array(sc.kp), np.array(sc.kd)

    def controller(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        terms = ctrl.terms(q, qdot)
        xd, xdd = _desired(sc, spec, t)
        err = xd - terms["x"]
        err[1] = (err[1] + math.pi) % (2 * math.pi) - math.pi
        v = kp * err + kd * (xdd - terms["J"] @ qdot)
        return terms["J"].T @ v

    sim = simulate(plant, controller, q0, sc.duration_s, spec.period_s)
    r = np.empty(len(sim.t))
    rdot = np.empty(len(sim.t))
    for k in range(len(sim.t)):
        terms = ctrl.terms(sim.q[k], sim.qdot[k])
        r[k] = terms["x"][0]
        rdot[k] = (terms["J"] @ sim.qdot[k])[0]
    d = r - env.rest_length
    k2, k3 = env.stiffness_poly
    f_true = np.array([env.force(v) for v in d])
    slope = env.stiffness + 2 * k2 * d + 3 * k3 * d * d
    return Trace(
        t=sim.t,
        r=r,
        rdot=rdot,
        f=sim.f[:, 0].copy(),
        f_true=f_true,
        fdot_true=slope * rdot,
        dt=spec.period_s,
    )


def _lag_ms(est: np.ndarray, ref: np.ndarray, dt: float, max_lag: int = 50) -> float | None:
    """Lag of ``est`` behind ``ref`` (ms, > 0 = late): the peak of their cross-correlation over
    shifts of -max_lag..max_lag samples, refined by a parabola through the peak and its two
    neighbours (sub-sample); None when est is flat or not finite."""
    a, b = est - est.mean(), ref - ref.mean()
    if not np.all(np.isfinite(a)) or float(a @ a) == 0.0:
        return None
    n = len(a)
    lags = np.arange(-max_lag, max_lag + 1)
    corr = np.array(
        [float(a[g:] @ b[: n - g]) if g >= 0 else float(a[: n + g] @ b[-g:]) for g in lags]
    )
    i = int(np.argmax(corr))
    shift = 0.0
    if 0 < i < len(lags) - 1:
        c0, c1, c2 = corr[i - 1], corr[i], corr[i + 1]
        den = c0 - 2 * c1 + c2
        shift = 0.5 * (c0 - c2) / den if den < 0 else 0.0
    return float((lags[i] + shift) * dt * 1e3)


def run_estimator(
    lib: Path, label: str, cfg: EstimatorConfig, tr: Trace, warmup_s: float
) -> EstimatorResult:
    """Feed one C estimator the trace; delta_f_hat = fdot_hat dt against the measured and the true
    force difference (RMS over t >= warmup_s) and its lag behind the true one."""
    est = CEstimator(lib, cfg)
    out = np.zeros(cfg.m)
    fdot = np.full(len(tr.t), np.nan)
    diverged: float | None = None
    s_peak = 0.0
    for k in range(len(tr.t)):
        status = est.lib.phf_estimator_update(
            ctypes.byref(est.state),
            np.array([tr.f[k]]).ctypes.data_as(_DP),
            np.array([tr.r[k]]).ctypes.data_as(_DP),
            np.array([tr.rdot[k]]).ctypes.data_as(_DP),
            float(tr.dt),
            out.ctypes.data_as(_DP),
        )
        if status != 0 or not math.isfinite(out[0]) or abs(out[0]) > 1e6:
            diverged = float(tr.t[k])
            break
        fdot[k] = out[0]
        if tr.t[k] >= warmup_s:
            s_peak = float(np.maximum(s_peak, abs(float(est.state.S[0]))))  # NaN propagates
    dfh = fdot * tr.dt
    dfm = np.concatenate([[0.0], np.diff(tr.f)])
    dft = tr.fdot_true * tr.dt
    keep = tr.t >= warmup_s
    if diverged is not None:
        return EstimatorResult(label, cfg.kind, dfh, math.inf, math.inf, None, diverged)
    rms_m = float(np.sqrt(np.mean((dfh[keep] - dfm[keep]) ** 2)))
    rms_t = float(np.sqrt(np.mean((dfh[keep] - dft[keep]) ** 2)))
    extra = {"peak_abs_delta_f_hat_N": float(np.max(np.abs(dfh[keep])))}
    if cfg.kind == "broyden":
        extra["final_stiffness_N_per_m"] = float(est.state.S[0])
        extra["peak_abs_stiffness_N_per_m"] = s_peak
    return EstimatorResult(
        label, cfg.kind, dfh, rms_m, rms_t, _lag_ms(dfh[keep], dft[keep], tr.dt), None, extra
    )


@dataclass
class Experiment:
    """The trace and every estimator's result, plus the measured difference's own figures."""

    trace: Trace
    results: list[EstimatorResult]
    measured_rms_vs_true_N: float
    scenario: Scenario

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        tr, sc = self.trace, self.scenario
        keep = tr.t >= sc.warmup_s
        return {
            "scenario": {
                "stiffness_poly": list(sc.stiffness_poly),
                "r_hz": list(sc.r_hz),
                "r_amplitudes_m": list(sc.r_amplitudes),
                "force_noise_std_N": sc.force_noise_std,
                "seed": sc.seed,
                "duration_s": sc.duration_s,
                "warmup_s": sc.warmup_s,
            },
            "r_range_m": [float(tr.r[keep].min()), float(tr.r[keep].max())],
            "f_range_N": [float(tr.f_true[keep].min()), float(tr.f_true[keep].max())],
            "true_delta_f_rms_N": float(np.sqrt(np.mean((tr.fdot_true[keep] * tr.dt) ** 2))),
            "measured_delta_f_rms_error_vs_true_N": self.measured_rms_vs_true_N,
            "estimators": [r.as_dict() for r in self.results],
        }


def run_experiment(spec: RobotSpec, lib: Path, sc: Scenario | None = None) -> Experiment:
    """Figs. 8-9: record the trace, then run every estimator of :func:`estimator_configs`."""
    sc = sc or Scenario()
    tr = record_trace(spec, lib, sc)
    results = [
        run_estimator(lib, label, cfg, tr, sc.warmup_s)
        for label, cfg in estimator_configs(spec).items()
    ]
    keep = tr.t >= sc.warmup_s
    dfm = np.concatenate([[0.0], np.diff(tr.f)])
    meas = float(np.sqrt(np.mean((dfm[keep] - tr.fdot_true[keep] * tr.dt) ** 2)))
    return Experiment(tr, results, meas, sc)


# ------------------------------------------------------------------ closed loop
@dataclass(frozen=True)
class ClosedLoopResult:
    """The robust law with one estimator on the nonlinear noisy chain."""

    label: str
    kind: str
    force_error_final_N: float  # mean |f_true - f*| over the last second
    force_error_final_measured_N: float  # the same with the noisy measured f
    angle_error_final_deg: float
    diverged: str | None

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (None for a diverged run's errors)."""
        return {k: _finite(v) if isinstance(v, float) else v for k, v in self.__dict__.items()}


def closed_loop(
    spec: RobotSpec,
    lib: Path,
    label: str,
    cfg: EstimatorConfig,
    sc: Scenario | None = None,
    duration_s: float = 10.0,
) -> ClosedLoopResult:
    """Robust law (eqs 27-34) with ``cfg`` in phf_step, the spec's calibration error d, no push,
    on the scenario's chain and noise; starts at the linear-chain target
    (:func:`phforce.reference.model.target_configuration`: f about 0.6 N above f* on the stiffer
    chain, plus the offset d)."""
    from phforce.reference.model import target_configuration
    from phforce.sim.metrics import angle_error_deg

    sc = sc or Scenario()
    env = sc.environment(spec)
    ctrl = CController(lib, spec.name, "robust")
    ctrl.set_estimator(cfg)
    plant = Plant(
        spec,
        push=False,
        stiffness_poly=sc.stiffness_poly,
        force_noise_std=sc.force_noise_std,
        seed=sc.seed,
    )
    q0 = target_configuration(spec, Reference(spec))
    period = spec.period_s

    def controller(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        return ctrl.step(q, qdot, f, period)

    f_star = float(spec.f_star[0])
    try:
        sim = simulate(plant, controller, q0, duration_s, period)
    except PhforceError as exc:
        return ClosedLoopResult(label, cfg.kind, math.inf, math.inf, math.inf, str(exc)[:200])
    last = sim.t >= sim.t[-1] - 1.0
    f_true = np.array([env.force(v - env.rest_length) for v in sim.x[:, 0]])
    return ClosedLoopResult(
        label=label,
        kind=cfg.kind,
        force_error_final_N=float(np.mean(np.abs(f_true[last] - f_star))),
        force_error_final_measured_N=float(np.mean(np.abs(sim.f[last, 0] - f_star))),
        angle_error_final_deg=float(angle_error_deg(spec, sim)[last].mean()),
        diverged=None,
    )


def plot_experiment(exp: Experiment, path: Path, title: str) -> None:
    """Fig. 8 (r and f against time) and Fig. 9 (delta_f_hat of each working estimator against the
    measured and the true force difference, a 2 s window)."""
    from phforce.core.extras import pyplot

    plt = pyplot("the estimators' plot")

    tr = exp.trace
    ok = [r for r in exp.results if r.diverged_at_s is None and r.rms_vs_true_N < 1.0]
    fig, axes = plt.subplots(2 + len(ok), 1, figsize=(9, 3 + 2.0 * (2 + len(ok))), sharex=False)
    axes[0].plot(tr.t, 1e3 * tr.r, lw=1.0)
    axes[0].set_ylabel("r (mm)")
    axes[0].set_title(
        "Fig. 8: constrained displacement r and force f (PD tracking, no force control)"
    )
    axes[1].plot(tr.t, tr.f, lw=0.6, color="0.6", label="measured f (0.05 N noise)")
    axes[1].plot(tr.t, tr.f_true, lw=1.0, color="k", label="chain force f(d)")
    axes[1].set_ylabel("f (N)")
    axes[1].set_xlabel("time (s)")
    axes[1].legend(loc="upper right", fontsize=8)
    t0 = exp.scenario.warmup_s + 4.0
    win = (tr.t >= t0) & (tr.t <= t0 + 2.0)
    dfm = np.concatenate([[0.0], np.diff(tr.f)])
    for ax, res in zip(axes[2:], ok, strict=True):
        ax.plot(tr.t[win], dfm[win], lw=0.6, color="0.65", label="measured delta f")
        ax.plot(tr.t[win], tr.fdot_true[win] * tr.dt, lw=1.2, color="k", label="true f' rdot dt")
        ax.plot(tr.t[win], res.delta_f_hat[win], lw=1.0, color="C3", label="estimate")
        lag = "n/a" if res.lag_ms is None else f"{res.lag_ms:.0f} ms"
        ax.set_title(
            f"Fig. 9: {res.label}: RMS {1e3 * res.rms_vs_true_N:.1f} mN vs true, lag {lag}",
            fontsize=9,
        )
        ax.set_ylabel("delta f (N)")
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.98))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_command(
    spec_name: str,
    out_dir: Path,
    json_path: Path | None,
    plot_path: Path | None,
    console: Console,
    closed_loop_s: float = 10.0,
) -> bool:
    """``phforce estimators``: build the spec's controller, run the open-loop comparison at the
    nominal trajectory and at twice its frequencies, the closed loop with each estimator, print
    the tables, write the plot and the JSON; True when every "works" setting holds f within 1 %."""
    import json

    from phforce.core.console import Table
    from phforce.core.spec import load_spec
    from phforce.toolchain.pipeline import build_robot

    spec = load_spec(spec_name)
    build = build_robot(spec, out_dir)
    lib = build.library
    scenarios = {"nominal": Scenario(), "fast (2x frequencies)": Scenario(r_hz=(1.0, 2.0))}
    exps = {name: run_experiment(spec, lib, sc) for name, sc in scenarios.items()}
    configs = estimator_configs(spec)
    loops = {
        label: closed_loop(spec, lib, label, cfg, duration_s=closed_loop_s)
        for label, cfg in configs.items()
    }
    f_star = float(spec.f_star[0])
    for name, exp in exps.items():
        d = exp.as_dict()
        table = Table(
            title=(
                f"{spec.name}, {name} trajectory: r in [{1e3 * d['r_range_m'][0]:.0f}, "
                f"{1e3 * d['r_range_m'][1]:.0f}] mm, f in [{d['f_range_N'][0]:.1f}, "
                f"{d['f_range_N'][1]:.1f}] N; RMS of true delta f "
                f"{1e3 * d['true_delta_f_rms_N']:.0f} mN, measured delta f vs true "
                f"{1e3 * exp.measured_rms_vs_true_N:.0f} mN"
            )
        )
        for col in ("estimator", "RMS vs measured (mN)", "RMS vs true (mN)", "lag (ms)", "note"):
            table.add_column(col, justify="left" if col in ("estimator", "note") else "right")
        for r in exp.results:
            if r.diverged_at_s is not None:
                table.add_row(r.label, "-", "-", "-", f"diverged at t = {r.diverged_at_s:.2f} s")
                continue
            note = ""
            if "peak_abs_stiffness_N_per_m" in r.extra:
                note = f"peak |S| {r.extra['peak_abs_stiffness_N_per_m']:.0f} N/m"
            table.add_row(
                r.label,
                f"{1e3 * r.rms_vs_measured_N:.1f}",
                f"{1e3 * r.rms_vs_true_N:.1f}",
                "-" if r.lag_ms is None else f"{r.lag_ms:.1f}",
                note,
            )
        console.print(table)
    assert spec.simulation is not None  # the closed loop ran with it
    ctab = Table(
        title=(
            f"closed loop, robust law with each estimator ({closed_loop_s:g} s, d = "
            f"{spec.simulation.force_offset[0]:g} N, 0.05 N noise, nonlinear chain; "
            f"mean over the last second, f* = {f_star:g} N)"
        )
    )
    for col in (
        "estimator",
        "|f - f*| true (N)",
        "% of f*",
        "|f - f*| measured (N)",
        "|s - s*| (deg)",
    ):
        ctab.add_column(col, justify="left" if col == "estimator" else "right")
    for label, res in loops.items():
        if res.diverged is not None:
            ctab.add_row(label, "diverged", "-", "-", "-")
            continue
        ctab.add_row(
            label,
            f"{res.force_error_final_N:.4f}",
            f"{100 * res.force_error_final_N / f_star:.2f}",
            f"{res.force_error_final_measured_N:.4f}",
            f"{res.angle_error_final_deg:.3f}",
        )
    console.print(ctab)
    plot = plot_path or out_dir / f"{spec.name}_estimators.png"
    plot_experiment(
        exps["nominal"],
        plot,
        f"{spec.name}: nonlinear chain (k3 = {Scenario().stiffness_poly[1]:g} N/m^3), "
        f"{Scenario().force_noise_std:g} N force noise, C estimators (Appendix C)",
    )
    console.print(f"plot: {plot}")
    works = [label for label in list(configs)[:3]]
    ok = all(loops[w].force_error_final_N <= 0.01 * f_star for w in works)
    if json_path is not None:
        doc = {
            "robot": spec.name,
            "open_loop": {name: exp.as_dict() for name, exp in exps.items()},
            "closed_loop": {label: r.as_dict() for label, r in loops.items()},
            "plot": str(plot),
            "all_working_settings_within_1_percent": ok,
        }
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(versioned(doc), indent=2) + "\n")
        console.print(f"json: {json_path}")
    return ok
