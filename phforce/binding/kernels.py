"""The general-n (kernels) path seen from Python: its descriptor, and the off-line convergence check
of the runtime eigensolver over a spec's workspace.

A kernels-path library exports ``<robot>_kernels()`` (runtime/include/phforce_kernels.h) besides
``<robot>_model()``. :class:`KernelsHandle` mirrors the ``phf_kernels`` struct and calls the
runtime entry points directly, with a copy of the descriptor whose sweep count can be changed:
that is how :func:`check_jacobi_convergence` measures how many sweeps each sampled state needs.
"""

from __future__ import annotations

import ctypes
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from phforce.binding.controller import load_library
from phforce.core.errors import PhforceError
from phforce.core.records import mirror
from phforce.core.spec import RobotSpec

_DP = ctypes.POINTER(ctypes.c_double)

#: Return codes of the phf_kernels_* entry points (phforce_kernels.h).
KERNEL_STATUS = {
    0: "PHF_KERNELS_OK",
    1: "PHF_KERNELS_EKERNEL",
    2: "PHF_KERNELS_EMASS",
    3: "PHF_KERNELS_EJAC",
    4: "PHF_KERNELS_EEIG",
    5: "PHF_KERNELS_EARG",
}
#: PHF_KERNELS_WORK (doubles of runtime scratch after the kernels' own work).
KERNELS_WORK = 2048


@mirror("phf_kernels")
class Kernels(ctypes.Structure):
    """phf_kernels (runtime/include/phforce_kernels.h), its fields from phforce/core/records.py."""


class KernelsHandle:
    """A kernels-path robot's descriptor in a compiled library, and direct runtime calls."""

    def __init__(self, lib_path: Path, robot: str) -> None:
        self.lib = load_library(lib_path)
        try:
            get = getattr(self.lib, f"{robot}_kernels")
        except AttributeError:
            raise PhforceError(
                f"{lib_path} has no {robot}_kernels(): not a kernels-path robot"
            ) from None
        get.restype = ctypes.POINTER(Kernels)
        self.desc = get().contents
        self.n, self.m = self.desc.n, self.desc.m
        self.sweeps, self.tol = self.desc.jacobi_sweeps, self.desc.jacobi_tol
        self._copy = Kernels()
        # a mutable copy of the descriptor (same kernels and damping), for other sweep counts
        ctypes.memmove(ctypes.byref(self._copy), ctypes.byref(self.desc), ctypes.sizeof(Kernels))
        L = self.lib
        L.phf_kernels_residual.argtypes = [
            ctypes.POINTER(Kernels),
            _DP,
            ctypes.c_void_p,
            _DP,
            _DP,
        ]
        L.phf_kernels_law.argtypes = [
            ctypes.POINTER(Kernels),
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
            _DP,
        ]
        self._w = np.zeros(self.desc.sz_w + KERNELS_WORK)
        self._iw = np.zeros(64, dtype=np.int64)
        self._res = np.zeros(1)

    def residual(self, q: np.ndarray, sweeps: int | None = None) -> tuple[int, float]:
        """(status, relative off-diagonal residual) of the eigensolver at q after ``sweeps``."""
        self._copy.jacobi_sweeps = self.sweeps if sweeps is None else int(sweeps)
        qa = np.ascontiguousarray(q, dtype=np.float64)
        st = self.lib.phf_kernels_residual(
            ctypes.byref(self._copy),
            qa.ctypes.data_as(_DP),
            self._iw.ctypes.data,
            self._w.ctypes.data_as(_DP),
            self._res.ctypes.data_as(_DP),
        )
        return int(st), float(self._res[0])

    def law(
        self,
        q: np.ndarray,
        qdot: np.ndarray,
        f: np.ndarray,
        fdot: np.ndarray,
        sigma: np.ndarray,
        params: np.ndarray,
        sweeps: int | None = None,
    ) -> tuple[int, np.ndarray, np.ndarray]:
        """The run-time-n robust law with ``sweeps``: (status, tau, sigma_dot)."""
        self._copy.jacobi_sweeps = self.sweeps if sweeps is None else int(sweeps)
        ins = [np.ascontiguousarray(v, dtype=np.float64) for v in (q, qdot, f, fdot, sigma, params)]
        tau, sdot = np.zeros(self.n), np.zeros(self.m)
        arg = (ctypes.c_void_p * 8)(*[a.ctypes.data for a in ins], None, None)
        res = (ctypes.c_void_p * 8)(tau.ctypes.data, sdot.ctypes.data, *([None] * 6))
        st = self.lib.phf_kernels_law(
            ctypes.byref(self._copy), arg, res, self._iw.ctypes.data, self._w.ctypes.data_as(_DP)
        )
        return int(st), tau, sdot


@dataclass(frozen=True)
class ConvergenceReport:
    """The eigensolver over sampled workspace states (see :func:`check_jacobi_convergence`)."""

    samples: int
    sweeps: int
    tolerance: float
    worst_residual: float
    sweeps_needed: int
    margin_sweeps: int
    failures: int

    @property
    def passed(self) -> bool:
        """Every sampled state converged within the fixed sweep count."""
        return self.failures == 0 and self.worst_residual <= self.tolerance

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {**asdict(self), "passed": self.passed}


def check_jacobi_convergence(
    spec: RobotSpec, lib_path: Path, samples: int = 1000, seed: int = 0
) -> ConvergenceReport:
    """Sample q uniformly in the spec's workspace; report the worst residual with the model's fixed
    sweep count and the most sweeps any sample needed to reach the tolerance.

    ``margin_sweeps`` = fixed sweeps - sweeps needed (the slack; convergence is quadratic, so one
    spare sweep squares the residual). ``failures`` counts states where the runtime would report
    PHF_KERNELS_EEIG (or A, M, J failed).
    """
    h = KernelsHandle(lib_path, spec.name)
    rng = np.random.default_rng(seed)
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    worst, needed, failures = 0.0, 0, 0
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        st, r = h.residual(q)
        if st != 0 or not r <= h.tol:
            failures += 1
        worst = max(worst, r if np.isfinite(r) else np.inf)
        k = 1
        while k < h.sweeps:
            st_k, r_k = h.residual(q, k)
            if st_k == 0 and r_k <= h.tol:
                break
            k += 1
        needed = max(needed, k)
    return ConvergenceReport(
        samples=samples,
        sweeps=h.sweeps,
        tolerance=h.tol,
        worst_residual=float(worst),
        sweeps_needed=needed,
        margin_sweeps=h.sweeps - needed,
        failures=failures,
    )
