"""Robustness envelope: the shipped controller in closed loop over a grid of off-nominal conditions.

Each scenario runs the compiled law (``phf_step`` at the spec's servo period) on the MuJoCo plant
(:class:`phforce.sim.plant.Plant`, the spec's physics step, no push) from the same perturbed start
as the discrete-time study (x* + [0.3 f*/k; 5 deg] at rest, sigma = 0; x* the target of the
scenario's environment) and varies:

* the environment stiffness, ``stiffness_factor`` x the spec's (the linear and the rotational
  springs alike; the target r* = r0 + f*/k moves;
  when it is out of the arm's reach the run starts from the nominal target and is reported
  ``reachable = False``);
* force-sensor noise, Gaussian with standard deviation ``noise_N`` added to every force sample the
  controller sees (fixed seed);
* a measurement delay of ``delay_samples`` servo samples (q, qdot and f);
* the calibration error d (eq 22): the spec's d scaled to first entry ``force_offset_N`` (m > 1:
  the other entries in proportion; ``force_offset_N`` on every entry when the spec has no d);
* a push at the tool, ``push_N`` (magnitude, N, along the spec's ``push_force`` direction or the
  base frame's x axis when the spec has none) for ``push_duration_s`` from 40 % of the run;
* the plant's joint damping, ``damping_factor`` x the spec's B (the law keeps the spec's B).

Each scenario runs ``phf_step`` as shipped, with the spec's ``[safety]`` limits (a fault is an
outcome: the step's safe torque is held and the run goes on), and, where that run did not
converge, the law alone (every limit off, :meth:`phforce.binding.controller.CController.unlimited`;
when no limit acted and no fault occurred the two are the same run and the second is not made). A
case that converges with the law alone, not with the limits, and whose law-alone torque stays within
tau_max on all but :data:`SATURATED_FRACTION` of its steps (the bound acts transiently) is a
regression of the limits (:func:`limits_regressions`); one whose law alone needs more than tau_max
on more steps than that converges only with torques the actuators do not have, and is reported,
not counted.

Two grids: :func:`default_scenarios` (120 runs, ``phforce verify``'s default) and
:func:`full_scenarios` (200 runs, ``phforce verify --envelope full``: stiffness 0.1x-10x, damping
0.25x-4x, a 60 N push for 0.1 s, a delay of 0-1 sample, noise 0-0.1 N), whose runs also make the
law-alone run wherever a limit acted (``compare_without_limits``), so that every case says whether
it converges without the limits.

A run has converged when it did not diverge and, over its last second, the mean |f - f*| (the true
chain force) is at most 1 % of |f*| and the mean |s - s*| at most 1 deg.

Runs are independent: :func:`run_envelope` submits one task per scenario to an executor with the
``concurrent.futures`` interface (``submit(fn, *args)`` returning a future with ``result()``). The
default is a :class:`concurrent.futures.ProcessPoolExecutor` with 2 workers; on a cluster pass a
Dask executor (``distributed.Client(address).get_executor()``) or Ray's futures
(:func:`make_executor` builds either; they are the optional extras ``phforce[dask]`` and
``phforce[ray]``). Workers need the spec and the compiled library at the same paths (a shared file
system) and phforce installed.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec

#: Default sweep axes (factors of the spec's stiffness; N; samples; factors of the spec's d).
STIFFNESS_FACTORS = (0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
NOISE_N = (0.0, 0.05, 0.5)
DELAYS = (0, 1)
OFFSET_FACTORS = (1.0, 2.5)
#: Push axis: (factor of the spec's push magnitude, duration in s); damping axis: factors of B.
PUSHES = ((1.0, 0.05), (2.0, 0.05), (1.0, 0.1), (2.0, 0.1))
DAMPING_FACTORS = (0.25, 0.5, 2.0, 4.0)
#: Push magnitude when the spec has no push, N; the push starts at this fraction of the run.
DEFAULT_PUSH_N = 10.0
PUSH_AT = 0.4
#: The largest fraction of steps on which the law alone may exceed tau_max for a case to count
#: in :func:`limits_regressions`.
SATURATED_FRACTION = 0.05


class Executor(Protocol):
    """What :func:`run_envelope` needs of an executor (concurrent.futures, Dask, Ray adapter)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Any:  # returns a future
        """Schedule ``fn(*args)``; the returned object has ``result()``."""
        ...


@dataclass(frozen=True)
class Scenario:
    """One off-nominal condition (module docstring)."""

    stiffness_factor: float = 1.0
    noise_N: float = 0.0
    delay_samples: int = 0
    force_offset_N: float = 0.0
    law: str = "robust"
    seed: int = 0
    push_N: float = 0.0
    push_duration_s: float = 0.0
    damping_factor: float = 1.0
    #: run the law alone (every limit off) wherever a limit acted, converged or not
    compare_without_limits: bool = False


@dataclass(frozen=True)
class ScenarioResult:
    """Outcome of one scenario."""

    scenario: Scenario
    converged: bool
    diverged: bool
    reachable: bool
    force_error_final_N: float
    angle_error_final_deg: float
    max_force_error_N: float
    wall_s: float
    message: str = ""
    #: steps on which phf_step limited the torque or sigma, and faulted (the as-shipped run)
    limited_steps: int = 0
    faults: int = 0
    #: the law alone (every limit off): converged (None: not run, the step as shipped
    #: converged), its final force error and the fraction of its steps with |tau_i| > tau_max_i
    converged_without_limits: bool | None = None
    force_error_final_without_limits_N: float = math.nan
    saturated_fraction_without_limits: float = math.nan

    def as_dict(self) -> dict[str, object]:
        """Flat JSON-ready form (the scenario's fields first)."""
        out = asdict(self.scenario)
        out.update({k: v for k, v in asdict(self).items() if k != "scenario"})
        return out


def _push_magnitude(spec: RobotSpec) -> float:
    """|push_force| of the spec's [simulation], or DEFAULT_PUSH_N when it has none."""
    sim = spec.simulation
    mag = float(np.linalg.norm(sim.push_force)) if sim is not None else 0.0
    return mag if mag > 0 else DEFAULT_PUSH_N


def _nominal_offset(spec: RobotSpec) -> float:
    """The spec's calibration error d (its first entry), N; 4 N when it has none."""
    sim = spec.simulation
    d0 = float(sim.force_offset[0]) if sim is not None and sim.force_offset else 0.0
    return d0 if d0 != 0.0 else 4.0


def default_scenarios(spec: RobotSpec, law: str = "robust") -> list[Scenario]:
    """The full grid of the stiffness, noise, delay and d axes (d in multiples of the spec's
    calibration error, 4 N when the spec has none), then at the nominal stiffness and d the push
    axis (:data:`PUSHES`, magnitudes in multiples of the spec's push) at every damping factor
    (1 and :data:`DAMPING_FACTORS`) and the damping axis without a push."""
    d0 = _nominal_offset(spec)
    out: list[Scenario] = []
    for k in STIFFNESS_FACTORS:
        for noise in NOISE_N:
            for delay in DELAYS:
                for fo in OFFSET_FACTORS:
                    out.append(Scenario(k, noise, delay, fo * d0, law, seed=len(out)))
    push0 = _push_magnitude(spec)
    for b in (1.0, *DAMPING_FACTORS):
        pushes = [(0.0, 0.0)] if b != 1.0 else []
        for pf, dur in (*pushes, *PUSHES):
            out.append(Scenario(1.0, 0.0, 0, d0, law, len(out), pf * push0, dur, b))
    return out


#: The full grid (:func:`full_scenarios`): stiffness and damping factors, the push (N, s), delays
#: (samples) and sensor noise (N).
FULL_STIFFNESS_FACTORS = (0.1, 0.3, 1.0, 3.0, 10.0)
FULL_DAMPING_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)
FULL_PUSH = (60.0, 0.1)
FULL_DELAYS = (0, 1)
FULL_NOISE_N = (0.0, 0.1)


def full_scenarios(spec: RobotSpec, law: str = "robust") -> list[Scenario]:
    """Every combination of :data:`FULL_STIFFNESS_FACTORS`, :data:`FULL_DAMPING_FACTORS`, no push
    or :data:`FULL_PUSH` (along the spec's push direction), :data:`FULL_DELAYS` and
    :data:`FULL_NOISE_N`, at the spec's calibration error (4 N when it has none): 200 runs, each
    compared with the law alone wherever a limit acted."""
    d0 = _nominal_offset(spec)
    out: list[Scenario] = []
    for k in FULL_STIFFNESS_FACTORS:
        for b in FULL_DAMPING_FACTORS:
            for push_n, dur in ((0.0, 0.0), FULL_PUSH):
                for delay in FULL_DELAYS:
                    for noise in FULL_NOISE_N:
                        out.append(
                            Scenario(k, noise, delay, d0, law, len(out), push_n, dur, b, True)
                        )
    return out


#: The grids ``phforce verify --envelope`` chooses from.
ENVELOPES: dict[str, Callable[[RobotSpec], list[Scenario]]] = {
    "default": default_scenarios,
    "full": full_scenarios,
}


def _offset(spec_offset: tuple[float, ...], first: float, m: int) -> tuple[float, ...]:
    """The calibration error of a scenario: the spec's d scaled to first entry ``first`` (every
    entry ``first`` when the spec's d is 0 or its first entry is)."""
    if len(spec_offset) == m and spec_offset[0] != 0.0:
        return tuple(float(v) * first / spec_offset[0] for v in spec_offset)
    return (float(first),) * m


def _closed_loop(
    spec: RobotSpec,
    plant_kwargs: dict[str, Any],
    ctrl: Any,
    scenario: Scenario,
    q0: np.ndarray,
    duration_s: float,
) -> tuple[Any, np.ndarray, str]:
    """One run of ``ctrl`` (phf_step via step_status) on a fresh plant: (SimResult or None,
    statuses, message)."""
    from phforce.sim.plant import Plant, simulate

    plant = Plant(spec, **plant_kwargs)
    rng = np.random.default_rng(scenario.seed)
    period, m = spec.period_s, spec.m
    queue: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    statuses: list[int] = []

    def controller(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        seen = f + scenario.noise_N * rng.standard_normal(m) if scenario.noise_N else f
        queue.append((q, qdot, seen))
        qd, qdd, fd = queue.pop(0) if len(queue) > scenario.delay_samples else queue[0]
        status, tau = ctrl.step_status(qd, qdd, fd, period)
        statuses.append(status)
        return tau

    try:
        res = simulate(plant, controller, q0, duration_s, period)
        return res, np.array(statuses, dtype=int), ""
    except PhforceError as exc:
        return None, np.array(statuses, dtype=int), str(exc).splitlines()[0]


def run_scenario(
    spec_path: str, lib_path: str, scenario: Scenario, duration_s: float = 10.0
) -> ScenarioResult:
    """Simulate one scenario (a top-level function, so that process and cluster workers can
    import it). ``spec_path`` is a spec file or a shipped robot's name."""
    from phforce.binding.controller import CController
    from phforce.check.discrete import initial_state
    from phforce.core.spec import load_spec
    from phforce.reference.model import Reference
    from phforce.sim.metrics import angle_error_deg, force_error

    t0 = time.perf_counter()
    spec = load_spec(spec_path)
    env, sim = spec.environment, spec.simulation
    if env is None or sim is None:
        raise PhforceError(f"spec {spec.name} needs [environment] and [simulation] for the sweep")
    m = spec.m
    ref = Reference(spec)
    nominal_q0 = initial_state(spec, ref)
    kr = env.rotational_stiffness
    spec = spec.with_scenario(
        environment=dataclasses.replace(
            env,
            stiffness=env.stiffness * scenario.stiffness_factor,
            rotational_stiffness=None if kr is None else kr * scenario.stiffness_factor,
        ),
        simulation=dataclasses.replace(
            sim, force_offset=_offset(sim.force_offset, scenario.force_offset_N, m)
        ),
    )
    reachable, message = True, ""
    try:
        q0 = initial_state(spec, ref)
    except PhforceError as exc:
        reachable, message, q0 = False, f"target out of reach: {exc}", nominal_q0
    push = scenario.push_N > 0 and scenario.push_duration_s > 0
    if push:
        assert spec.simulation is not None  # the copy of sim made above
        base = np.asarray(sim.push_force, dtype=float)
        unit = base / np.linalg.norm(base) if np.any(base != 0) else np.array([1.0, 0.0, 0.0])
        fx, fy, fz = (float(v) for v in scenario.push_N * unit)
        spec = spec.with_scenario(
            simulation=dataclasses.replace(
                spec.simulation,
                push_time_s=PUSH_AT * duration_s,
                push_duration_s=scenario.push_duration_s,
                push_force=(fx, fy, fz),
            ),
        )
    if scenario.damping_factor != 1.0:  # the plant's B only: the compiled law keeps its own
        b = np.asarray(spec.damping, dtype=float) * scenario.damping_factor
        spec = dataclasses.replace(spec, damping=tuple(tuple(float(v) for v in r) for r in b))
    plant_kwargs = {"push": push}
    f_star = float(np.linalg.norm(spec.f_star))

    def outcome(res: Any) -> tuple[bool, float, float, float]:
        if res is None:
            return False, math.nan, math.nan, math.nan
        err = force_error(spec, res)
        last = res.t >= res.t[-1] - 1.0
        f_err = float(err[last].mean())
        ang = float(angle_error_deg(spec, res)[last].mean())
        return f_err <= 0.01 * f_star and ang <= 1.0, f_err, ang, float(err.max())

    shipped = CController(Path(lib_path), spec.name, scenario.law)
    res, st, why = _closed_loop(spec, plant_kwargs, shipped, scenario, q0, duration_s)
    diverged = res is None
    if why:
        message = (message + "; " if message else "") + why
    converged, f_err, ang, peak = outcome(res)
    limited, faults = int(np.sum(st > 0)), int(np.sum(st < 0))
    tau_max = np.asarray(shipped.limits.tau_max[: spec.n], dtype=float)
    converged_alone: bool | None = None
    f_err_alone = sat_alone = math.nan
    if not (limited or faults or diverged):  # no limit acted: the step was the law throughout
        converged_alone, f_err_alone, sat_alone = converged, f_err, 0.0
    elif not converged or scenario.compare_without_limits:
        alone = CController(Path(lib_path), spec.name, scenario.law)
        alone.unlimited()
        res_alone, _, _ = _closed_loop(spec, plant_kwargs, alone, scenario, q0, duration_s)
        converged_alone, f_err_alone, _, _ = outcome(res_alone)
        if res_alone is not None:
            sat_alone = float(np.mean(np.any(np.abs(res_alone.tau) > tau_max, axis=1)))
    return ScenarioResult(
        scenario=scenario,
        converged=bool(converged),
        diverged=diverged,
        reachable=reachable,
        force_error_final_N=f_err,
        angle_error_final_deg=ang,
        max_force_error_N=peak,
        wall_s=time.perf_counter() - t0,
        message=message,
        limited_steps=limited,
        faults=faults,
        converged_without_limits=None if converged_alone is None else bool(converged_alone),
        force_error_final_without_limits_N=f_err_alone,
        saturated_fraction_without_limits=sat_alone,
    )


def limits_regressions(results: Iterable[ScenarioResult]) -> list[ScenarioResult]:
    """The scenarios that converge with the law alone, whose law-alone torque exceeds tau_max on
    at most :data:`SATURATED_FRACTION` of the steps, and that do not converge with phf_step as
    shipped (it diverged, faulted or limit-cycled: not within 1 % of f* over the last second)."""
    return [
        r
        for r in results
        if r.converged_without_limits
        and not r.converged
        and r.saturated_fraction_without_limits <= SATURATED_FRACTION
    ]


class SerialExecutor:
    """Runs each submitted call at once, in this process (debugging, tiny sweeps)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Future:
        """Call ``fn(*args)`` now; return a finished future."""
        fut: Future = Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as exc:  # delivered through result(), like a pool's
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait: bool = True) -> None:
        """Nothing to release."""


class RayExecutor:
    """Ray's tasks behind ``submit``: each call is a ``ray.remote`` task; its ObjectRef's
    ``future()`` is a concurrent.futures future."""

    def __init__(self, address: str | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise PhforceError("the ray executor needs Ray: pip install 'phforce[ray]'") from exc
        if not ray.is_initialized():
            ray.init(address=address)
        self._ray = ray

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Any:
        """Run ``fn(*args)`` as a Ray task."""
        return self._ray.remote(fn).remote(*args).future()

    def shutdown(self, wait: bool = True) -> None:
        """Leave the Ray runtime to its owner."""


def make_executor(kind: str = "process", workers: int = 2, address: str | None = None) -> Any:
    """An executor by name: ``process`` (ProcessPoolExecutor, spawn, ``workers``), ``serial``,
    ``dask`` (``distributed.Client(address).get_executor()``; a local cluster when address is
    None) or ``ray`` (:class:`RayExecutor`)."""
    if kind == "process":
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn")
        )
    if kind == "serial":
        return SerialExecutor()
    if kind == "dask":
        try:
            from distributed import Client
        except ImportError as exc:
            raise PhforceError("the dask executor needs Dask: pip install 'phforce[dask]'") from exc
        client = Client(address) if address else Client(n_workers=workers)
        return client.get_executor()
    if kind == "ray":
        return RayExecutor(address)
    raise PhforceError(f"unknown executor {kind!r} (process, serial, dask or ray)")


@dataclass
class EnvelopeResult:
    """All scenario results, in the order of the scenarios."""

    spec_name: str
    results: list[ScenarioResult]
    duration_s: float
    executor: str
    wall_s: float

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {
            "duration_s": self.duration_s,
            "executor": self.executor,
            "wall_s": self.wall_s,
            "converged": sum(r.converged for r in self.results),
            "converged_without_limits": sum(
                r.converged_without_limits is True and not r.converged for r in self.results
            ),
            "limits_regressions": len(limits_regressions(self.results)),
            # the law alone: runs where its outcome is known (made, or the same run as shipped)
            "law_alone_known": sum(r.converged_without_limits is not None for r in self.results),
            "law_alone_converged": sum(r.converged_without_limits is True for r in self.results),
            "runs": len(self.results),
            "rows": [r.as_dict() for r in self.results],
        }


def run_envelope(
    spec: RobotSpec,
    lib: Path,
    scenarios: Iterable[Scenario] | None = None,
    *,
    executor: Executor | None = None,
    workers: int = 2,
    duration_s: float = 10.0,
    progress: Callable[[int, int], None] | None = None,
) -> EnvelopeResult:
    """Run every scenario (default :func:`default_scenarios`) through ``executor`` (default: a
    ProcessPoolExecutor with ``workers`` processes, shut down afterwards; a passed executor is
    left running). ``progress(done, total)`` is called as results arrive, in order."""
    todo = list(scenarios) if scenarios is not None else default_scenarios(spec)
    own = executor is None
    ex: Any = make_executor("process", workers) if own else executor
    t0 = time.perf_counter()
    try:
        futures = [
            ex.submit(run_scenario, str(spec.path), str(Path(lib).resolve()), s, duration_s)
            for s in todo
        ]
        results = []
        for i, fut in enumerate(futures):
            results.append(fut.result())
            if progress is not None:
                progress(i + 1, len(futures))
    finally:
        if own:
            ex.shutdown(wait=True)
    name = type(ex).__name__ + (f"({workers} workers)" if own else "")
    return EnvelopeResult(spec.name, results, duration_s, name, time.perf_counter() - t0)


def plot_envelope(spec: RobotSpec, env: EnvelopeResult, path: Path) -> Path:
    """Final force error against stiffness factor, one panel per calibration error, one line per
    (noise, delay); filled markers converged, crosses not (diverged runs at the top)."""
    from phforce.core.extras import pyplot

    plt = pyplot("the envelope plot")

    offsets = sorted({r.scenario.force_offset_N for r in env.results})
    fig, axes = plt.subplots(1, len(offsets), figsize=(4.6 * len(offsets), 4.8), sharey=True)
    axes = np.atleast_1d(axes)
    band = 0.01 * float(np.linalg.norm(spec.f_star))
    finite = [r.force_error_final_N for r in env.results if math.isfinite(r.force_error_final_N)]
    top = max([band * 10, *finite]) * 3
    combos = sorted({(r.scenario.noise_N, r.scenario.delay_samples) for r in env.results})
    xs_all = sorted({r.scenario.stiffness_factor for r in env.results})
    for ax, d in zip(axes, offsets, strict=True):
        for c, (noise, delay) in enumerate(combos):
            rows = sorted(
                (
                    r
                    for r in env.results
                    if r.scenario.force_offset_N == d
                    and (r.scenario.noise_N, r.scenario.delay_samples) == (noise, delay)
                ),
                key=lambda r: r.scenario.stiffness_factor,
            )
            if not rows:
                continue
            xs = [r.scenario.stiffness_factor for r in rows]
            ys = [
                r.force_error_final_N if math.isfinite(r.force_error_final_N) else top for r in rows
            ]
            color = f"C{c % 10}"
            ax.plot(xs, ys, "-", color=color, lw=0.8, label=f"noise {noise:g} N, delay {delay}")
            for r, x, y in zip(rows, xs, ys, strict=True):
                ax.plot(x, y, "o" if r.converged else "x", color=color, ms=5)
        ax.axhline(band, color="k", ls=":", lw=0.8)
        ax.axhline(top, color="0.6", ls="--", lw=0.6)
        ax.text(xs_all[0], top * 1.15, "diverged", fontsize=7, color="0.4")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"d = {d:g} N")
        ax.set_xlabel("stiffness / nominal")
    axes[0].set_ylabel("final |f - f*| (N, mean of last 1 s)")
    handles, labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=min(3, len(labels)))
    fig.suptitle(
        f"{spec.name}: robustness envelope ({env.results[0].scenario.law} law, "
        f"{env.duration_s:g} s runs; o converged, x not; dotted: 1 % of f*)"
    )
    fig.tight_layout(rect=(0.0, 0.1, 1.0, 1.0))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
