"""A thin ctypes binding of the compiled controller (generated robot + C runtime, phforce.h).

The binding allocates the controller object and its work buffer once; each call passes NumPy
buffers straight to C. Libraries are loaded by content (:func:`load_library`): a library
rebuilt at the same path in one process is the new one, not the one loaded before.

Why one module of this size: :class:`CController` wraps every public function of phforce.h that
a controller object takes (law, step, terms, energy, limits, monitor, estimator, wrench), each a
few lines over the same library handle and buffers.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import shutil
import tempfile
from pathlib import Path

import numpy as np

from phforce.core.errors import LayoutError, PhforceError
from phforce.core.records import CONSTANTS, PHF_ABI_VERSION, LayoutEntry, layout_mismatches, mirror
from phforce.reference.estimators import EstimatorConfig

_DP = ctypes.POINTER(ctypes.c_double)

STATUS = {
    0: "PHF_OK",
    -1: "PHF_ERR_ARG",
    -2: "PHF_ERR_WORK",
    -3: "PHF_ERR_NONFINITE",
    -4: "PHF_ERR_EVAL",
    -5: "PHF_ERR_FORCE_RANGE",
    -6: "PHF_ERR_SINGULAR",
    -7: "PHF_ERR_ABI",
}
#: Positive status flags (OR-ed): phf_step's limits and the monitor's flag.
LIMIT_FLAGS = {1: "PHF_LIMIT_TAU", 2: "PHF_LIMIT_RATE", 4: "PHF_LIMIT_SIGMA", 8: "PHF_MONITOR_FLAG"}

PHF_MAX_N = CONSTANTS["PHF_MAX_N"]
PHF_MAX_M = CONSTANTS["PHF_MAX_M"]


def status_name(status: int) -> str:
    """A status code's name; positive flags as ``PHF_LIMIT_TAU|PHF_LIMIT_RATE``."""
    if status > 0:
        return "|".join(v for k, v in LIMIT_FLAGS.items() if status & k) or str(status)
    return STATUS.get(status, str(status))


# The ctypes mirrors of phforce.h's records: their fields come from phforce/core/records.py (the
# header's typedefs are rendered from the same source), in the order the nested ones need.


@mirror("phf_limits")
class Limits(ctypes.Structure):
    """phf_limits (phforce.h): cond_J_max, force_range, sigma_max, tau_max, tau_rate_max and the
    safe damping D."""


@mirror("phf_monitor_config")
class MonitorConfig(ctypes.Structure):
    """phf_monitor_config (phforce.h): k_hat, d_hat and the monitor's tolerances."""


@mirror("phf_estimator_config")
class CEstimatorConfig(ctypes.Structure):
    """phf_estimator_config (phforce.h): a force-rate estimator's settings
    (phforce.binding.estimators converts it from and to
    :class:`~phforce.reference.estimators.EstimatorConfig`)."""


@mirror("phf_estimator")
class CEstimatorState(ctypes.Structure):
    """phf_estimator (phforce.h): an estimator's settings and state."""


@mirror("phf_model")
class _Model(ctypes.Structure):
    """phf_model (phforce.h): a generated robot's descriptor."""


@mirror("phf_sensor_mount")
class SensorMount(ctypes.Structure):
    """phf_sensor_mount (phforce.h): the wrist sensor's origin and axes (3 x 3 column-major) in
    the end-effector frame."""


@mirror("phf_payload")
class Payload(ctypes.Structure):
    """phf_payload (phforce.h): mass (kg), centre of mass (m) and bias wrench, sensor frame."""


@mirror("phf_monitor")
class Monitor(ctypes.Structure):
    """phf_monitor (phforce.h): the passivity monitor's state."""


class _RecordField(ctypes.Structure):
    """phf_record_field (phforce.h): one entry of phf_record_layout()'s table."""

    _fields_ = [
        ("record", ctypes.c_char_p),
        ("field", ctypes.c_char_p),
        ("offset", ctypes.c_size_t),
        ("size", ctypes.c_size_t),
    ]


def library_layout(lib: ctypes.CDLL, name: str = "the library") -> list[LayoutEntry]:
    """The records' layout ``lib`` was compiled with (its phf_record_layout() table);
    LayoutError when it has no such function (a runtime older than the layout check)."""
    try:
        fn = lib.phf_record_layout
    except AttributeError:
        raise LayoutError(
            f"{name} has no phf_record_layout(): it was built from an older phforce runtime, "
            "whose records this phforce cannot check: rebuild it (phforce derive)"
        ) from None
    fn.restype = ctypes.POINTER(_RecordField)
    fn.argtypes = [ctypes.POINTER(ctypes.c_size_t)]
    count = ctypes.c_size_t()
    table = fn(ctypes.byref(count))
    out = []
    for i in range(count.value):
        e = table[i]
        out.append(
            LayoutEntry(e.record.decode(), e.field.decode() if e.field else None, e.offset, e.size)
        )
    return out


def check_layout(lib: ctypes.CDLL, name: str = "the library") -> None:
    """LayoutError naming every difference between ``lib``'s records (sizeof, offsetof) and
    this binding's ctypes mirrors of them."""
    diffs = layout_mismatches(library_layout(lib, name))
    if diffs:
        shown = "; ".join(diffs[:6]) + (f"; and {len(diffs) - 6} more" if len(diffs) > 6 else "")
        raise LayoutError(
            f"{name}: its records differ from this phforce's (phforce/core/records.py): {shown}. "
            "It was built from another phforce.h: rebuild it (phforce derive)"
        )


#: The libraries this process loaded, by the SHA-256 of their content.
_LOADED: dict[str, ctypes.CDLL] = {}
#: The folder of their content-addressed copies (removed when the process exits).
_COPIES: list[Path] = []


def _copies_dir() -> Path:
    if not _COPIES:
        path = Path(tempfile.mkdtemp(prefix="phforce-libs-"))
        atexit.register(shutil.rmtree, path, True)
        _COPIES.append(path)
    return _COPIES[0]


def load_library(lib_path: Path) -> ctypes.CDLL:
    """The shared library at ``lib_path``, loaded by its content.

    The dynamic loader hands back the library it already loaded under a path, even when the
    file there was replaced since (a rebuild). So the file is read, its SHA-256 computed, and a
    copy named by that digest (in a private temporary folder) is what is loaded: the same
    content shares one handle, new content at the same path is loaded anew.

    Before it is handed out, the library's record layout (phf_record_layout()) is compared with
    this binding's ctypes mirrors (:func:`check_layout`): LayoutError names each record or field
    whose sizeof, offset or size differs."""
    try:
        data = Path(lib_path).read_bytes()
    except OSError as exc:
        raise OSError(f"{lib_path}: {exc.strerror}") from None
    key = hashlib.sha256(data).hexdigest()
    lib = _LOADED.get(key)
    if lib is None:
        copy = _copies_dir() / f"{key[:32]}-{Path(lib_path).name}"
        if not copy.is_file():
            tmp = copy.with_name(copy.name + ".part")
            tmp.write_bytes(data)
            tmp.replace(copy)
        lib = ctypes.CDLL(str(copy))
        check_layout(lib, Path(lib_path).name)
        _LOADED[key] = lib
    return lib


def load_model(lib_path: Path, robot: str) -> tuple[ctypes.CDLL, ctypes._Pointer]:
    """The library at ``lib_path`` and a pointer to its model descriptor ``<robot>_model()``
    (``phf_model``), without a controller; PhforceError when the descriptor's ABI version is not
    the one this binding reads (checked before any other field is read)."""
    lib = load_library(lib_path)
    get_model = getattr(lib, f"{robot}_model")
    get_model.restype = ctypes.POINTER(_Model)
    ptr = get_model()
    model = ptr.contents
    if model.abi_version != PHF_ABI_VERSION:
        raise PhforceError(
            f"{Path(lib_path).name}: the model '{robot}' was generated for runtime ABI "
            f"{model.abi_version}, this phforce reads ABI {PHF_ABI_VERSION} (PHF_ABI_VERSION):"
            " rebuild the library from the spec (phforce derive)"
        )
    return lib, ptr


def _ptr(a: np.ndarray) -> ctypes._Pointer:
    return a.ctypes.data_as(_DP)


class CController:
    """A compiled controller: ``mode`` is ``"robust"`` (eqs 27-34) or ``"standard"`` (eq 16)."""

    def __init__(self, lib_path: Path, robot: str, mode: str = "robust") -> None:
        if mode not in ("robust", "standard"):
            raise PhforceError(f"unknown controller mode {mode!r} (robust or standard)")
        self.lib_path = Path(lib_path)
        self.lib, self._model_ptr = load_model(self.lib_path, robot)
        model = self._model_ptr.contents
        self.robot = model.name.decode()
        self.n, self.m, self.n_params = model.n, model.m, model.n_params
        self.period_s = model.period_s
        self.default_params = np.array(model.default_params[: self.n_params])
        self.params = self.default_params.copy()  # the vector last given to phf_set_params
        L = self.lib
        L.phf_controller_size.restype = ctypes.c_size_t
        L.phf_work_size.restype = ctypes.c_size_t
        L.phf_work_size.argtypes = [ctypes.c_void_p]
        L.phf_init.argtypes = [
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_void_p,
            ctypes.c_size_t,
        ]
        L.phf_step.argtypes = [ctypes.c_void_p, _DP, _DP, _DP, ctypes.c_double, _DP]
        L.phf_law.argtypes = [ctypes.c_void_p, _DP, _DP, _DP, _DP, _DP, _DP, _DP]
        L.phf_law_standard.argtypes = [ctypes.c_void_p, _DP, _DP, _DP, _DP]
        L.phf_terms.argtypes = [ctypes.c_void_p, _DP, _DP, _DP, _DP, _DP, _DP, _DP, _DP, _DP]
        L.phf_set_params.argtypes = [ctypes.c_void_p, _DP]
        L.phf_set_fdot_cutoff.argtypes = [ctypes.c_void_p, ctypes.c_double]
        L.phf_reset.argtypes = [ctypes.c_void_p]
        L.phf_sigma.argtypes = [ctypes.c_void_p]
        L.phf_sigma.restype = _DP
        L.phf_fdot.argtypes = [ctypes.c_void_p]
        L.phf_fdot.restype = _DP
        L.phf_set_limits.argtypes = [ctypes.c_void_p, ctypes.POINTER(Limits)]
        L.phf_get_limits.argtypes = [ctypes.c_void_p]
        L.phf_get_limits.restype = ctypes.POINTER(Limits)
        L.phf_set_estimator.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        L.phf_get_estimator.argtypes = [ctypes.c_void_p]
        L.phf_get_estimator.restype = ctypes.c_void_p
        L.phf_cond_J.argtypes = [ctypes.c_void_p]
        L.phf_cond_J.restype = ctypes.c_double
        L.phf_eig_warm_steps.argtypes = [ctypes.c_void_p]
        L.phf_eig_warm_steps.restype = ctypes.c_longlong
        L.phf_energy.argtypes = [ctypes.c_void_p, _DP, _DP, _DP, _DP, _DP, _DP, _DP, _DP, _DP]
        L.phf_monitor_init.argtypes = [ctypes.POINTER(Monitor), ctypes.c_void_p]
        L.phf_monitor_update.argtypes = [
            ctypes.POINTER(Monitor),
            ctypes.c_void_p,
            _DP,
            _DP,
            _DP,
            _DP,
            ctypes.c_double,
        ]
        L.phf_set_sensor_mount.argtypes = [ctypes.c_void_p, ctypes.POINTER(SensorMount)]
        L.phf_set_payload.argtypes = [ctypes.c_void_p, ctypes.POINTER(Payload)]
        L.phf_get_sensor_mount.argtypes = [ctypes.c_void_p]
        L.phf_get_sensor_mount.restype = ctypes.POINTER(SensorMount)
        L.phf_get_payload.argtypes = [ctypes.c_void_p]
        L.phf_get_payload.restype = ctypes.POINTER(Payload)
        L.phf_wrench_force.argtypes = [ctypes.c_void_p, _DP, _DP, _DP, _DP, _DP]
        L.phf_step_wrench.argtypes = [
            ctypes.c_void_p,
            _DP,
            _DP,
            _DP,
            _DP,
            ctypes.c_double,
            _DP,
            _DP,
        ]
        self._ctrl = ctypes.create_string_buffer(L.phf_controller_size())
        work_bytes = L.phf_work_size(ctypes.cast(self._model_ptr, ctypes.c_void_p))
        self._work = np.zeros(max(1, -(-work_bytes // 8)), dtype=np.float64)
        self._check(
            L.phf_init(
                self._ctrl,
                ctypes.cast(self._model_ptr, ctypes.c_void_p),
                0 if mode == "robust" else 1,
                self._work.ctypes.data,
                work_bytes,
            ),
            "phf_init",
        )
        self.mode = mode
        n, m = self.n, self.m
        self._tau = np.zeros(n)
        self._sdot = np.zeros(m)

    @property
    def descriptor(self) -> _Model:
        """The compiled model descriptor (``phf_model`` of ``<robot>_model.c``), read in place."""
        return self._model_ptr.contents

    @staticmethod
    def _check(status: int, what: str) -> None:
        if status != 0:
            raise PhforceError(f"{what} returned {status_name(status)}")

    @staticmethod
    def _vec(v: object, size: int) -> np.ndarray:
        a = np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
        if a.size != size:
            raise PhforceError(f"expected {size} values, got {a.size}")
        return a

    def set_params(self, params: np.ndarray) -> None:
        """Set [kf, ks, kpi, ksigma, f*, s*]."""
        vec = self._vec(params, self.n_params)
        self._check(self.lib.phf_set_params(self._ctrl, _ptr(vec)), "phf_set_params")
        self.params = vec.copy()

    def set_fdot_cutoff(self, cutoff_hz: float) -> None:
        """Set the low-pass cutoff of the secant force-rate estimate."""
        self._check(
            self.lib.phf_set_fdot_cutoff(self._ctrl, float(cutoff_hz)), "phf_set_fdot_cutoff"
        )

    def set_estimator(self, cfg: EstimatorConfig) -> None:
        """Replace the force-rate estimator (phf_set_estimator; Appendix C, eqs 46-48): any kind,
        ``cfg.m`` must be the model's m; the estimator restarts from cfg's initial state."""
        from phforce.binding.estimators import config_struct

        self._check(
            self.lib.phf_set_estimator(self._ctrl, ctypes.byref(config_struct(cfg))),
            "phf_set_estimator",
        )

    @property
    def estimator(self) -> dict[str, object]:
        """The controller's estimator (phf_get_estimator): ``config`` (EstimatorConfig),
        ``fdot`` (the last estimate), ``S`` (Broyden's m x m stiffness) and ``eta`` (the
        gradient's m x 3 cubic coefficients); copies."""
        from phforce.binding.estimators import state_view

        return state_view(self.lib.phf_get_estimator(self._ctrl), self.m)

    def reset(self) -> None:
        """Reset sigma and the estimator."""
        self._check(self.lib.phf_reset(self._ctrl), "phf_reset")

    def step(self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, dt: float) -> np.ndarray:
        """One servo step (phf_step): returns tau; sigma and the estimator advance.

        Raises PhforceError on a fault (a negative status: the safe torque was output); a
        positive status (a limit acted) is not an error: see :meth:`step_status`.
        """
        status, tau = self.step_status(q, qdot, f, dt)
        if status < 0:
            self._check(status, "phf_step")
        return tau

    def step_status(
        self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, dt: float
    ) -> tuple[int, np.ndarray]:
        """Like :meth:`step` but returns (status, tau) instead of raising."""
        n, m = self.n, self.m
        status = self.lib.phf_step(
            self._ctrl,
            _ptr(self._vec(q, n)),
            _ptr(self._vec(qdot, n)),
            _ptr(self._vec(f, m)),
            float(dt),
            _ptr(self._tau),
        )
        return int(status), self._tau.copy()

    def set_sensor_mount(self, position: np.ndarray, rotation: np.ndarray) -> None:
        """Set the wrist sensor's origin (3) and axes (3 x 3, sensor to end-effector frame) on
        the tool link (phf_set_sensor_mount); PhforceError for a rotation that is not one."""
        mount = SensorMount()
        mount.position[:] = self._vec(position, 3)
        rot = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
        mount.rotation[:] = rot.reshape(-1, order="F")
        self._check(
            self.lib.phf_set_sensor_mount(self._ctrl, ctypes.byref(mount)), "phf_set_sensor_mount"
        )

    def set_payload(
        self,
        mass: float,
        com: np.ndarray,
        bias_force: np.ndarray | None = None,
        bias_torque: np.ndarray | None = None,
    ) -> None:
        """Set the payload (mass, kg; centre of mass, m) and the bias wrench (N, N m), all in
        the sensor frame (phf_set_payload); the bias defaults to 0."""
        pl = Payload()
        pl.mass = float(mass)
        pl.com[:] = self._vec(com, 3)
        pl.bias_force[:] = self._vec(np.zeros(3) if bias_force is None else bias_force, 3)
        pl.bias_torque[:] = self._vec(np.zeros(3) if bias_torque is None else bias_torque, 3)
        self._check(self.lib.phf_set_payload(self._ctrl, ctypes.byref(pl)), "phf_set_payload")

    @property
    def sensor_mount(self) -> tuple[np.ndarray, np.ndarray]:
        """The sensor mount (position (3), rotation (3 x 3)) phf_wrench_force uses (copies)."""
        mount = self.lib.phf_get_sensor_mount(self._ctrl).contents
        return np.array(mount.position[:]), np.array(mount.rotation[:]).reshape(3, 3, order="F")

    @property
    def payload(self) -> dict[str, object]:
        """The payload phf_wrench_force compensates: mass, com, bias_force, bias_torque."""
        pl = self.lib.phf_get_payload(self._ctrl).contents
        return {
            "mass": float(pl.mass),
            "com": np.array(pl.com[:]),
            "bias_force": np.array(pl.bias_force[:]),
            "bias_torque": np.array(pl.bias_torque[:]),
        }

    def wrench_force(
        self, q: np.ndarray, force: np.ndarray, torque: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(f (m), w (6)) from a raw sensor wrench (phf_wrench_force): f = (J^-T Jg' w)[:m]
        for w the bias- and payload-compensated wrench at the tool origin, task frame."""
        f = np.zeros(self.m)
        w = np.zeros(6)
        status = self.lib.phf_wrench_force(
            self._ctrl,
            _ptr(self._vec(q, self.n)),
            _ptr(self._vec(force, 3)),
            _ptr(self._vec(torque, 3)),
            _ptr(f),
            _ptr(w),
        )
        self._check(status, "phf_wrench_force")
        return f, w

    def step_wrench_status(
        self, q: np.ndarray, qdot: np.ndarray, force: np.ndarray, torque: np.ndarray, dt: float
    ) -> tuple[int, np.ndarray, np.ndarray]:
        """One servo step from a raw sensor wrench (phf_step_wrench): (status, tau, f used)."""
        n = self.n
        f = np.zeros(self.m)
        status = self.lib.phf_step_wrench(
            self._ctrl,
            _ptr(self._vec(q, n)),
            _ptr(self._vec(qdot, n)),
            _ptr(self._vec(force, 3)),
            _ptr(self._vec(torque, 3)),
            float(dt),
            _ptr(self._tau),
            _ptr(f),
        )
        return int(status), self._tau.copy(), f

    def law(
        self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, fdot: np.ndarray, sigma: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pure robust law: (tau, sigma_dot)."""
        n, m = self.n, self.m
        status = self.lib.phf_law(
            self._ctrl,
            _ptr(self._vec(q, n)),
            _ptr(self._vec(qdot, n)),
            _ptr(self._vec(f, m)),
            _ptr(self._vec(fdot, m)),
            _ptr(self._vec(sigma, m)),
            _ptr(self._tau),
            _ptr(self._sdot),
        )
        self._check(status, "phf_law")
        return self._tau.copy(), self._sdot.copy()

    def law_standard(self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Pure standard law: tau."""
        n, m = self.n, self.m
        status = self.lib.phf_law_standard(
            self._ctrl,
            _ptr(self._vec(q, n)),
            _ptr(self._vec(qdot, n)),
            _ptr(self._vec(f, m)),
            _ptr(self._tau),
        )
        self._check(status, "phf_law_standard")
        return self._tau.copy()

    def terms(self, q: np.ndarray, qdot: np.ndarray) -> dict[str, np.ndarray]:
        """x, J, M, T, pi, C_skew, C_sym from the compiled model (matrices as n x n arrays)."""
        n = self.n
        out = {k: np.zeros(n) for k in ("x", "pi")}
        out.update({k: np.zeros((n, n), order="F") for k in ("J", "M", "T", "C_skew", "C_sym")})
        status = self.lib.phf_terms(
            self._ctrl,
            _ptr(self._vec(q, n)),
            _ptr(self._vec(qdot, n)),
            *(out[k].ctypes.data_as(_DP) for k in ("x", "J", "M", "T", "pi", "C_skew", "C_sym")),
        )
        self._check(status, "phf_terms")
        return {k: np.ascontiguousarray(v) for k, v in out.items()}

    @property
    def limits(self) -> Limits:
        """A copy of the limits phf_step applies (phf_get_limits)."""
        return Limits.from_buffer_copy(self.lib.phf_get_limits(self._ctrl).contents)

    def set_limits(self, limits: Limits) -> None:
        """Replace the limits (phf_set_limits); PhforceError when one is out of range."""
        self._check(self.lib.phf_set_limits(self._ctrl, ctypes.byref(limits)), "phf_set_limits")

    def torque_terms(
        self, q: np.ndarray, qdot: np.ndarray, f: np.ndarray, fdot: np.ndarray, sigma: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """tau_1 .. tau_5 of the corrected eq 40 (an n x 5 array) and g(q), from the generated
        ``<robot>_torque_terms``; the columns plus g sum to the robust law's torque."""
        sym = f"{self.robot}_torque_terms"
        if not hasattr(self.lib, sym):
            raise PhforceError(
                f"{self.robot}: no {sym} in the library (eq 40 is emitted for the "
                "closed-form path only)"
            )
        n, m = self.n, self.m
        ins = [
            self._vec(q, n),
            self._vec(qdot, n),
            self._vec(f, m),
            self._vec(fdot, m),
            self._vec(sigma, m),
            np.ascontiguousarray(self.params, dtype=np.float64),
        ]
        terms = np.zeros((n, 5), order="F")
        grav = np.zeros(n)
        call_casadi(self.lib, sym, ins, [terms, grav])
        return np.ascontiguousarray(terms), grav

    def unlimited(self) -> None:
        """Disable every limit (+inf) except the safe damping: phf_step returns the plain law."""
        lim = self.limits
        lim.cond_J_max = np.inf
        for i in range(self.m):
            lim.force_range[i] = lim.sigma_max[i] = np.inf
        for i in range(self.n):
            lim.tau_max[i] = lim.tau_rate_max[i] = np.inf
        self.set_limits(lim)

    @property
    def cond_J(self) -> float:
        """cond_2(J) at the last step's q (phf_cond_J)."""
        return float(self.lib.phf_cond_J(self._ctrl))

    @property
    def eig_warm_steps(self) -> int:
        """Steps since init/reset that kept the warm-started eigensolver (phf_eig_warm_steps)."""
        return int(self.lib.phf_eig_warm_steps(self._ctrl))

    def energy(
        self,
        q: np.ndarray,
        qdot: np.ndarray,
        f: np.ndarray,
        sigma: np.ndarray,
        k_hat: np.ndarray,
        d_hat: np.ndarray,
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """Online closed-loop energy (phf_energy): (Jcl, parts (3), y = J^-1 T z (n))."""
        n, m = self.n, self.m
        jcl = np.zeros(1)
        parts = np.zeros(3)
        y = np.zeros(n)
        status = self.lib.phf_energy(
            self._ctrl,
            _ptr(self._vec(q, n)),
            _ptr(self._vec(qdot, n)),
            _ptr(self._vec(f, m)),
            _ptr(self._vec(sigma, m)),
            _ptr(self._vec(k_hat, m)),
            _ptr(self._vec(d_hat, m)),
            _ptr(jcl),
            _ptr(parts),
            _ptr(y),
        )
        self._check(status, "phf_energy")
        return float(jcl[0]), parts, y

    def monitor(self) -> Monitor:
        """A passivity monitor initialised with the model's [monitor] defaults."""
        mon = Monitor()
        self._check(
            self.lib.phf_monitor_init(
                ctypes.byref(mon), ctypes.cast(self._model_ptr, ctypes.c_void_p)
            ),
            "phf_monitor_init",
        )
        return mon

    def monitor_update(
        self,
        mon: Monitor,
        q: np.ndarray,
        qdot: np.ndarray,
        f: np.ndarray,
        tau: np.ndarray,
        dt: float,
    ) -> int:
        """phf_monitor_update after a step: PHF_OK (0), PHF_MONITOR_FLAG (8) or an error code."""
        n, m = self.n, self.m
        return int(
            self.lib.phf_monitor_update(
                ctypes.byref(mon),
                self._ctrl,
                _ptr(self._vec(q, n)),
                _ptr(self._vec(qdot, n)),
                _ptr(self._vec(f, m)),
                _ptr(self._vec(tau, n)),
                float(dt),
            )
        )

    @property
    def sigma(self) -> np.ndarray:
        """The integral state sigma."""
        return np.ctypeslib.as_array(self.lib.phf_sigma(self._ctrl), shape=(self.m,)).copy()

    @property
    def fdot(self) -> np.ndarray:
        """The current force-rate estimate."""
        return np.ctypeslib.as_array(self.lib.phf_fdot(self._ctrl), shape=(self.m,)).copy()


def call_casadi(
    lib: ctypes.CDLL, symbol: str, inputs: list[np.ndarray], outputs: list[np.ndarray]
) -> None:
    """Call a CasADi-generated function ``symbol`` of ``lib`` (work sizes from ``symbol_work``);
    inputs and outputs are float64 arrays in CasADi's column-major layout, outputs written."""
    sizes = [ctypes.c_longlong() for _ in range(4)]
    getattr(lib, f"{symbol}_work")(*(ctypes.byref(v) for v in sizes))
    sz_arg, sz_res, sz_iw, sz_w = (max(1, v.value) for v in sizes)
    arg = (ctypes.c_void_p * sz_arg)(*(a.ctypes.data for a in inputs))
    res = (ctypes.c_void_p * sz_res)(*(o.ctypes.data for o in outputs))
    iw = (ctypes.c_longlong * sz_iw)()
    w = (ctypes.c_double * sz_w)()
    fn = getattr(lib, symbol)
    if fn(arg, res, iw, w, 0) != 0:
        raise PhforceError(f"{symbol} reported an error")
