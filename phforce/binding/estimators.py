"""ctypes binding of the runtime's force-rate estimators (phf_estimator_*, runtime/phforce.h)."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from phforce.binding.controller import CEstimatorConfig, CEstimatorState, load_library
from phforce.core import estimator_kinds
from phforce.core.errors import PhforceError
from phforce.reference.estimators import EstimatorConfig

_DP = ctypes.POINTER(ctypes.c_double)
#: The ctypes mirrors of phf_estimator_config and phf_estimator (built from
# phforce/core/records.py).
_Config = CEstimatorConfig
_State = CEstimatorState


def config_struct(cfg: EstimatorConfig) -> _Config:
    """The phf_estimator_config of ``cfg`` (its kind's enum value from phforce.core.estimator_kinds;
    :class:`KeyError` for an unknown kind)."""
    c = _Config(
        kind=estimator_kinds.by_name(cfg.kind).value,
        m=cfg.m,
        cutoff_hz=cfg.cutoff_hz,
        gamma=cfg.gamma,
        dr_reg=cfg.dr_reg,
        k_eta=cfg.k_eta,
        w_reg=cfg.w_reg,
    )
    for i, v in enumerate(cfg.stiffness0[: cfg.m]):
        c.stiffness0[i] = v
    for i, v in enumerate(cfg.eta0[: 3 * cfg.m]):
        c.eta0[i] = v
    return c


def state_view(address: int, m: int) -> dict[str, object]:
    """Copies of a phf_estimator at ``address``: config (EstimatorConfig), fdot, S, eta."""
    st = _State.from_address(address)
    c = st.config
    cfg = EstimatorConfig(
        kind=estimator_kinds.by_value(c.kind).name,
        m=c.m,
        cutoff_hz=c.cutoff_hz,
        gamma=c.gamma,
        dr_reg=c.dr_reg,
        stiffness0=tuple(c.stiffness0[:m]),
        k_eta=c.k_eta,
        w_reg=c.w_reg,
        eta0=tuple(c.eta0[: 3 * m]),
    )
    return {
        "config": cfg,
        "fdot": np.array(st.fdot[:m]),
        "S": np.array(st.S[: m * m]).reshape(m, m),
        "eta": np.array(st.eta[: 3 * m]).reshape(m, 3),
    }


class CEstimator:
    """A runtime estimator in a compiled library that contains runtime/src/estimators.c."""

    def __init__(self, lib_path: Path, cfg: EstimatorConfig) -> None:
        self.lib = load_library(lib_path)
        self.lib.phf_estimator_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self.lib.phf_estimator_update.argtypes = [
            ctypes.c_void_p,
            _DP,
            _DP,
            _DP,
            ctypes.c_double,
            _DP,
        ]
        c = config_struct(cfg)
        self.state = _State()
        status = self.lib.phf_estimator_init(ctypes.byref(self.state), ctypes.byref(c))
        if status != 0:
            raise PhforceError(f"phf_estimator_init rejected {cfg} (status {status})")
        self.m = cfg.m
        self._out = np.zeros(self.m)

    def update(self, f: np.ndarray, r: np.ndarray, rdot: np.ndarray, dt: float) -> np.ndarray:
        """One update; returns the estimate of fdot."""
        arrs = [np.ascontiguousarray(a, dtype=np.float64) for a in (f, r, rdot)]
        status = self.lib.phf_estimator_update(
            ctypes.byref(self.state),
            *(a.ctypes.data_as(_DP) for a in arrs),
            float(dt),
            self._out.ctypes.data_as(_DP),
        )
        if status != 0:
            raise PhforceError(f"phf_estimator_update returned {status}")
        return self._out.copy()
