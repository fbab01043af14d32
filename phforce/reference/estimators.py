"""NumPy references of the force-rate estimators of Appendix C (eqs 46-48).

Written from the equations, independently of runtime/src/estimators.c, which they check. Each
estimator is fed, once per servo period, the measured force f, the constrained coordinates r and
their rate rdot (m each) and returns its estimate of fdot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from phforce.core import estimator_kinds

if TYPE_CHECKING:
    from phforce.core.spec import EstimatorSpec


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings (phf_estimator_config); the kinds, the scalar defaults and the ranges are
    phforce.core.estimator_kinds' (the spec loader's and the runtime's). The initial stiffness and
    cubic coefficients default to 0 for m = 1 (the spec loader starts them from k_hat)."""

    kind: str = estimator_kinds.DEFAULT_KIND
    m: int = 1
    cutoff_hz: float = estimator_kinds.default("fdot_cutoff_hz")
    gamma: float = estimator_kinds.default("fdot_gamma")
    dr_reg: float = estimator_kinds.default("fdot_dr_reg")
    stiffness0: tuple[float, ...] = (0.0,)
    k_eta: float = estimator_kinds.default("fdot_k_eta")
    w_reg: float = estimator_kinds.default("fdot_w_reg")
    eta0: tuple[float, ...] = (0.0, 0.0, 0.0)


def config_of(es: EstimatorSpec, m: int) -> EstimatorConfig:
    """The EstimatorConfig of a spec's ``[servo] fdot_*`` settings for m constrained
    directions."""
    fields = {p.field: getattr(es, p.field) for p in estimator_kinds.PARAMS}
    return EstimatorConfig(kind=es.kind, m=m, **fields)


class ReferenceEstimator:
    """Base of the NumPy reference estimators: each subclass registers itself under its class
    name, the name phforce.core.estimator_kinds gives as a kind's ``reference``."""

    #: class name -> class, filled as the subclasses are defined
    registry: ClassVar[dict[str, type[ReferenceEstimator]]] = {}
    cfg: EstimatorConfig

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        ReferenceEstimator.registry[cls.__name__] = cls

    def __init__(self, cfg: EstimatorConfig) -> None:  # each subclass is a dataclass with its own
        self.cfg = cfg

    def update(self, f: np.ndarray, r: np.ndarray, rdot: np.ndarray, dt: float) -> np.ndarray:
        """One step; returns the estimate of fdot."""
        raise NotImplementedError


@dataclass
class SecantEstimator(ReferenceEstimator):
    """Eq 46, low-pass filtered: y += alpha ((f - f_prev)/dt - y), alpha = dt/(dt + 1/(2 pi fc))."""

    cfg: EstimatorConfig
    y: np.ndarray = field(init=False)
    f_prev: np.ndarray | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.y = np.zeros(self.cfg.m)

    def update(self, f: np.ndarray, r: np.ndarray, rdot: np.ndarray, dt: float) -> np.ndarray:
        """One step; returns the estimate of fdot."""
        raw = np.zeros(self.cfg.m) if self.f_prev is None else (f - self.f_prev) / dt
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * self.cfg.cutoff_hz))
        self.y = self.y + alpha * (raw - self.y)
        self.f_prev = np.array(f, dtype=float)
        return self.y.copy()


@dataclass
class BroydenEstimator(ReferenceEstimator):
    """Eq 47 on the stiffness S ~ df/dr with a regularised denominator; fdot = S rdot."""

    cfg: EstimatorConfig
    S: np.ndarray = field(init=False)
    f_prev: np.ndarray | None = field(init=False, default=None)
    r_prev: np.ndarray | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.S = np.diag(np.array(self.cfg.stiffness0[: self.cfg.m], dtype=float))

    def update(self, f: np.ndarray, r: np.ndarray, rdot: np.ndarray, dt: float) -> np.ndarray:
        """One step; returns the estimate of fdot."""
        if self.f_prev is not None:
            df, dr = f - self.f_prev, r - self.r_prev
            self.S = self.S + self.cfg.gamma * np.outer(df - self.S @ dr, dr) / (
                dr @ dr + self.cfg.dr_reg**2
            )
        self.f_prev, self.r_prev = np.array(f, dtype=float), np.array(r, dtype=float)
        return self.S @ rdot


@dataclass
class GradientEstimator(ReferenceEstimator):
    """Eq 48 with a cubic model f_i ~ eta1 r + eta2 r^2 + eta3 r^3 and a normalised step."""

    cfg: EstimatorConfig
    eta: np.ndarray = field(init=False)
    f_prev: np.ndarray | None = field(init=False, default=None)
    r_prev: np.ndarray | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.eta = np.array(self.cfg.eta0[: 3 * self.cfg.m], dtype=float).reshape(self.cfg.m, 3)

    def update(self, f: np.ndarray, r: np.ndarray, rdot: np.ndarray, dt: float) -> np.ndarray:
        """One step; returns the estimate of fdot."""
        if self.f_prev is not None and self.r_prev is not None:
            for i in range(self.cfg.m):
                r1, r0 = r[i], self.r_prev[i]
                # exact increment of the cubic basis over the step: df = W eta
                dr = r1 - r0  # factored differences: no cancellation for small dr
                w = dr * np.array([1.0, r1 + r0, r1 * r1 + r1 * r0 + r0 * r0])
                err = w @ self.eta[i] - (f[i] - self.f_prev[i])
                self.eta[i] = self.eta[i] - self.cfg.k_eta * w * err / (w @ w + self.cfg.w_reg**2)
        self.f_prev, self.r_prev = np.array(f, dtype=float), np.array(r, dtype=float)
        slope = self.eta[:, 0] + 2 * self.eta[:, 1] * r + 3 * self.eta[:, 2] * r**2
        return slope * rdot


def make_estimator(cfg: EstimatorConfig) -> ReferenceEstimator:
    """The reference estimator of ``cfg.kind`` (the class phforce.core.estimator_kinds names);
    :class:`KeyError` for a kind the table lacks."""
    name = estimator_kinds.by_name(cfg.kind).reference
    if name not in ReferenceEstimator.registry:
        raise KeyError(f"estimator kind {cfg.kind!r}: no reference class {name} in {__name__}")
    return ReferenceEstimator.registry[name](cfg)
