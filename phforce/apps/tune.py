"""``phforce tune``: gains for the largest sampled-data stability margin at a servo period.

The margin of a gain set is the largest period at which both laws are still stable in the
sampled-data study of ``phforce verify`` (phforce/check/discrete.py: the MuJoCo plant, the compiled
``phf_step`` under a zero-order hold, the storage function decreasing over the horizon), divided
by the servo period. The search runs the law alone (``phf_step`` without its safety limits, the
study's second row in ``verify``); the closed-loop check of the chosen gains runs the step as
shipped, limits on. The gains are runtime parameters of the compiled controller, so one library
serves every trial (:func:`phforce.check.discrete.simulate_storage` sets the trial's gains).

The search is greedy, from the spec's gains: while the margin is below :data:`MARGIN_TARGET`,
try each move of :data:`MOVES` (a softer force loop, kf / 2; softer free springs, ks / 4;
softer rotation springs only, their weights / 4; more damping injection, kpi x 2) and keep
the one with the largest :attr:`Trial.score` (the margin, then the sum of both laws' largest
stable periods, then the stiffer gains), at most ``max_steps`` times.
Softer gains are stabler but slower and, for the standard law, less accurate (its steady force
error is d / (kf + 1), eq 23), so the search stops at the first gains that reach the target.
The chosen gains are then run in closed loop (robust law, the spec's scenario with the push):
the force goal is |f - f*| within 1 % of f* over the last second.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from phforce.core.errors import PhforceError
from phforce.core.spec import Gains, RobotSpec, is_angular

#: Stop when both laws are stable up to this multiple of the servo period.
MARGIN_TARGET = 2.0


def _soften_rotations(g: Gains, rotation: tuple[bool, ...]) -> Gains:
    """ks / 4 on the free rotation coordinates only (their weights), when there are also free
    positions (else it is the same move as ks / 4)."""
    if all(rotation) or not any(rotation):
        return g
    w = g.ks_weights or (1.0,) * len(rotation)
    return dataclasses.replace(
        g, ks_weights=tuple(v / 4 if r else v for v, r in zip(w, rotation, strict=True))
    )


#: The greedy moves: (name, new gains from the old ones and which free coordinates are angles).
MOVES: tuple[tuple[str, Callable[[Gains, tuple[bool, ...]], Gains]], ...] = (
    ("kf / 2", lambda g, r: dataclasses.replace(g, kf=max(1.0, g.kf / 2))),
    ("ks / 4", lambda g, r: dataclasses.replace(g, ks=g.ks / 4)),
    ("ks rot / 4", _soften_rotations),
    ("kpi x 2", lambda g, r: dataclasses.replace(g, kpi=min(1.0, g.kpi * 2))),
)
#: Bisection tolerance of the largest stable period in a trial (relative).
TRIAL_REL_TOL = 0.05


@dataclass
class Trial:
    """One gain set tried: the largest stable period of each law (None: unstable at any
    period tried) and the margin min(standard, robust) / period."""

    move: str
    gains: Gains
    standard_s: float | None
    robust_s: float | None
    period_s: float

    @property
    def margin(self) -> float:
        """min over both laws of largest stable period / servo period (0 when one is never
        stable)."""
        if self.standard_s is None or self.robust_s is None:
            return 0.0
        return min(self.standard_s, self.robust_s) / self.period_s

    @property
    def score(self) -> tuple[float, float, float]:
        """What the search maximises: the margin, then (to move on while one law is never
        stable) the sum of both laws' largest stable periods over the servo period, then (among
        equals) the stiffer gains, kf + the free coordinates' mean spring ks mean(w)."""
        total = sum(v for v in (self.standard_s, self.robust_s) if v is not None)
        g = self.gains
        weights = g.ks_weights or (1.0,)
        return self.margin, total / self.period_s, g.kf + g.ks * sum(weights) / len(weights)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {
            "move": self.move,
            "gains": dataclasses.asdict(self.gains),
            "standard_largest_stable_s": self.standard_s,
            "robust_largest_stable_s": self.robust_s,
            "margin": self.margin,
        }


@dataclass
class TuneResult:
    """The trials in order, the chosen one, and its closed-loop force error (robust law)."""

    spec: RobotSpec
    period_s: float
    trials: list[Trial] = field(default_factory=list)
    chosen: Trial | None = None
    force_error_final_N: float | None = None

    @property
    def force_goal_met(self) -> bool:
        """Robust law within 1 % of f* over the last second of the closed-loop run."""
        if self.force_error_final_N is None:
            return False
        return self.force_error_final_N <= 0.01 * max(abs(v) for v in self.spec.f_star)

    @property
    def margin_goal_met(self) -> bool:
        """Both laws stable at the servo period (margin >= 1)."""
        return self.chosen is not None and self.chosen.margin >= 1.0


def with_gains(spec: RobotSpec, gains: Gains, period_s: float) -> RobotSpec:
    """``spec`` with other gains and servo period (the physics step divides the period)."""
    sim = spec.simulation
    if sim is not None and not _divides(sim.physics_dt_s, period_s):
        sim = dataclasses.replace(sim, physics_dt_s=_divisor(period_s))
    return dataclasses.replace(spec, gains=gains, period_s=period_s).with_scenario(simulation=sim)


def _divides(dt: float, period: float) -> bool:
    ratio = period / dt
    return dt <= period and abs(ratio - round(ratio)) < 1e-9


def _divisor(period: float) -> float:
    return period / max(1, math.ceil(period / 1e-3 - 1e-9))


def evaluate(
    spec: RobotSpec, lib: Path, move: str, period_s: float, horizon_s: float = 2.0
) -> Trial:
    """The largest stable period of both laws for ``spec``'s gains (one :class:`Trial`), from
    runs of ``horizon_s`` (the sampled-data study's criterion, phforce/check/discrete.py)."""
    from phforce.check.discrete import largest_stable_period

    res = {
        law: largest_stable_period(
            spec, lib, law, start_s=period_s, horizon_s=horizon_s, rel_tol=TRIAL_REL_TOL
        )
        for law in ("standard", "robust")
    }
    return Trial(
        move, spec.gains, res["standard"].largest_stable_s, res["robust"].largest_stable_s,
        period_s,
    )  # fmt: skip


def tune(
    spec: RobotSpec,
    lib: Path,
    *,
    period_s: float | None = None,
    max_steps: int = 5,
    horizon_s: float = 2.0,
    closed_loop: bool = True,
    log: Callable[[Trial], None] | None = None,
) -> TuneResult:
    """Search gains for ``spec`` at ``period_s`` (default: the spec's) from its own (module
    docstring); ``lib`` is the spec's compiled controller (any gains)."""
    period = spec.period_s if period_s is None else float(period_s)
    if not (math.isfinite(period) and period > 0):
        raise PhforceError(f"--period must be > 0, got {period}")
    if spec.simulation is None or spec.environment is None:
        raise PhforceError(f"spec {spec.name} needs [simulation] and [environment] to tune")
    result = TuneResult(spec, period)

    def record(trial: Trial) -> Trial:
        result.trials.append(trial)
        if log is not None:
            log(trial)
        return trial

    def trial(gains: Gains, move: str) -> Trial:
        return record(evaluate(with_gains(spec, gains, period), lib, move, period, horizon_s))

    rotation = tuple(is_angular(c) for c in spec.task.free)
    best = trial(spec.gains, "spec's gains")
    for _ in range(max_steps):
        if best.margin >= MARGIN_TARGET:
            break
        moves = [(name, move(best.gains, rotation)) for name, move in MOVES]
        tried = [trial(gains, name) for name, gains in moves if gains != best.gains]
        step = max(tried, key=lambda t: t.score, default=None)
        if step is None or step.score <= best.score:
            break
        best = step
    result.chosen = best
    if closed_loop:
        result.force_error_final_N = closed_loop_error(with_gains(spec, best.gains, period), lib)
    return result


def closed_loop_error(spec: RobotSpec, lib: Path) -> float:
    """Mean |f - f*| over the last second of the spec's scenario (robust law, ``lib`` with the
    spec's gains, the push on), N."""
    from phforce.binding.controller import CController
    from phforce.reference.model import Reference, target_configuration
    from phforce.sim.metrics import run_metrics
    from phforce.sim.plant import Plant, simulate

    assert spec.simulation is not None  # the scenario is the spec's [simulation]
    ctrl = CController(lib, spec.name, "robust")
    ctrl.set_params(np.array(spec.params_vector()))
    sim = simulate(
        Plant(spec),
        lambda t, q, qdot, f: ctrl.step(q, qdot, f, spec.period_s),
        target_configuration(spec, Reference(spec)),
        spec.simulation.duration_s,
        spec.period_s,
    )
    return run_metrics(spec, sim).force_error_final_N


_VALUE = r"(?:\{[^}]*\}|[-+0-9.eE_]+)"


def _set_key(text: str, table: str, key: str, value: float | str) -> str:
    """``text`` (TOML) with ``key = value`` in ``[table]`` (a number, or a TOML literal given as
    a string): the value replaced where the key is (its comment kept), else a line added under
    the table's header."""
    value = repr(value) if isinstance(value, float) else value
    lines = text.splitlines(keepends=True)
    start = next(
        (i for i, ln in enumerate(lines) if re.match(rf"\s*\[{re.escape(table)}\]", ln)), None
    )
    if start is None:
        raise PhforceError(f"the spec has no [{table}] table to write {key} into")
    end = next(
        (i for i in range(start + 1, len(lines)) if re.match(r"\s*\[", lines[i])), len(lines)
    )
    for i in range(start + 1, end):
        m = re.match(rf"(\s*{re.escape(key)}\s*=\s*){_VALUE}(.*)", lines[i], flags=re.S)
        if m:
            lines[i] = f"{m.group(1)}{value}{m.group(2)}"
            return "".join(lines)
    lines.insert(start + 1, f"{key} = {value}\n")
    return "".join(lines)


def ks_short(g: Gains, free: tuple[str, ...]) -> str:
    """``ks`` for a table cell: the number, or ``position/rotation`` springs."""
    springs = dict(zip(("rotation" if is_angular(c) else "position" for c in free),
                       g.ks_free(len(free)), strict=True))  # fmt: skip
    if len(set(springs.values())) <= 1:
        return f"{g.ks:.4g}"
    return f"{springs['position']:.4g}/{springs['rotation']:.4g}"


def ks_literal(g: Gains, free: tuple[str, ...]) -> str:
    """``[gains] ks`` as TOML: a number, or ``{ position = ..., rotation = ... }`` when the
    groups' springs differ."""
    springs = g.ks_free(len(free))
    groups: dict[str, float] = {}
    for c, k in zip(free, springs, strict=True):
        groups.setdefault("rotation" if is_angular(c) else "position", k)
    if len(set(springs)) <= 1:
        return repr(float(g.ks))
    return "{ " + ", ".join(f"{k} = {float(f'{v:.6g}')!r}" for k, v in groups.items()) + " }"


def write_spec(path: Path, tuned: RobotSpec) -> str:
    """Rewrite the spec file at ``path`` with ``tuned``'s gains, servo period and physics step
    (comments and layout kept); returns the new text."""
    text = path.read_text()
    g = tuned.gains
    for key in ("kf", "kpi", "ksigma"):
        text = _set_key(text, "gains", key, float(getattr(g, key)))
    text = _set_key(text, "gains", "ks", ks_literal(g, tuned.task.free))
    text = _set_key(text, "servo", "period_s", float(tuned.period_s))
    if tuned.simulation is not None and "simulation" in tuned.raw:
        text = _set_key(text, "simulation", "physics_dt_s", float(tuned.simulation.physics_dt_s))
    path.write_text(text)
    return text
