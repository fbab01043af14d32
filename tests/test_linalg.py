"""The runtime's dense linear algebra (runtime/src/linalg.c, phforce_linalg.h): its C unit tests
under sanitizers, and the same routines through ctypes against NumPy, including the sizing of
the eigensolver's fixed sweep count."""

from __future__ import annotations

import ctypes
import platform
import subprocess

import numpy as np
import pytest

from phforce.codegen.build import STRICT_FLAGS, compile_sanitized_executable, compiler
from phforce.core.paths import runtime_dir
from phforce.derive.general import JACOBI_TOL, default_sweeps

_DP = ctypes.POINTER(ctypes.c_double)


def _gcc() -> bool:
    """Whether the C compiler is GCC (the SSE2 pair is GCC-only), not clang posing as cc."""
    out = subprocess.run([compiler(), "-dM", "-E", "-x", "c", "/dev/null"], capture_output=True,
                         text=True).stdout  # fmt: skip
    return "__GNUC__" in out and "__clang__" not in out


@pytest.mark.parametrize("vector", [True, False], ids=["vector", "PHF_LA_NO_VECTOR"])
def test_linalg_unit_tests_in_c(tmp_path, vector):
    """runtime/tests/test_linalg.c under ASan/UBSan, strict warnings; with the SSE2 lockstep
    eigensolver pair where GCC on x86-64 builds it, and with the scalar fallback."""
    rt = runtime_dir()
    exe = compile_sanitized_executable(
        [rt / "tests" / "test_linalg.c", rt / "src" / "linalg.c"],
        tmp_path / "test_linalg",
        [rt / "include", rt / "src"],
        () if vector else ("-DPHF_LA_NO_VECTOR",),
    )
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert " 0 failed" in proc.stdout
    sse2 = vector and platform.machine() in ("x86_64", "AMD64") and _gcc()
    assert ("pair: sse2" if sse2 else "pair: scalar") in proc.stdout, proc.stdout


@pytest.fixture(scope="module")
def la(tmp_path_factory):
    rt = runtime_dir()
    out = tmp_path_factory.mktemp("la") / "liblinalg.so"
    subprocess.run(
        [
            compiler(),
            *STRICT_FLAGS,
            "-O2",
            "-fPIC",
            "-shared",
            "-I",
            str(rt / "include"),
            str(rt / "src" / "linalg.c"),
            "-o",
            str(out),
            "-lm",
        ],
        check=True,
        capture_output=True,
    )
    lib = ctypes.CDLL(str(out))
    lib.phf_la_jacobi.restype = ctypes.c_double
    return lib


def _f(a):
    return np.asfortranarray(a, dtype=np.float64)


def jacobi(la, a, sweeps):
    n = a.shape[0]
    w, v, lam = _f(a.copy()), np.zeros((n, n), order="F"), np.zeros(n)
    res = la.phf_la_jacobi(
        n, w.ctypes.data_as(_DP), v.ctypes.data_as(_DP), lam.ctypes.data_as(_DP), sweeps
    )
    return res, v, lam


def random_spd(rng, n, cond):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    lam = np.logspace(0, np.log10(cond), n)
    rng.shuffle(lam)
    a = (q * lam) @ q.T
    return 0.5 * (a + a.T)


@pytest.mark.parametrize("n", range(1, 9))
def test_jacobi_matches_eigh(la, n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = random_spd(rng, n, 1e3)
        res, v, lam = jacobi(la, a, default_sweeps(n))
        assert res <= JACOBI_TOL
        np.testing.assert_allclose(np.sort(lam), np.linalg.eigvalsh(a), rtol=1e-12)
        np.testing.assert_allclose((v * lam) @ v.T, a, atol=1e-12 * np.abs(a).max())
        np.testing.assert_allclose(v.T @ v, np.eye(n), atol=1e-13)


@pytest.mark.parametrize("n", [3, 6, 8])
def test_default_sweeps_suffice_for_bad_conditioning(la, n):
    """max(4, n) sweeps bring the relative residual below the tolerance for cond(A) up to 1e8
    (random eigenvectors: the hard case for Jacobi), and T = V sqrt(L) V' is as accurate as eigh's
    conditioning allows."""
    rng = np.random.default_rng(100 + n)
    for cond in (1e6, 1e8):
        for _ in range(40):
            a = random_spd(rng, n, cond)
            res, v, lam = jacobi(la, a, default_sweeps(n))
            assert res <= JACOBI_TOL, (cond, res)
            lt, vt = np.linalg.eigh(a)
            t_ref = (vt * np.sqrt(lt)) @ vt.T
            t = (v * np.sqrt(lam)) @ v.T
            assert np.linalg.norm(t - t_ref) / np.linalg.norm(t_ref) < 1e-11
    # and too few sweeps are visible in the residual (what the runtime checks)
    a = random_spd(rng, n, 1e6)
    assert jacobi(la, a, 1)[0] > JACOBI_TOL


def test_solvers_match_numpy(la):
    rng = np.random.default_rng(3)
    for n in range(1, 9):
        a = random_spd(rng, n, 1e4)
        b = rng.normal(size=(n, 2))
        low = np.zeros((n, n), order="F")
        assert la.phf_la_chol(n, _f(a).ctypes.data_as(_DP), low.ctypes.data_as(_DP)) == 0
        np.testing.assert_allclose(low, np.linalg.cholesky(a), rtol=1e-12, atol=1e-14)
        x = _f(b.copy())
        la.phf_la_chol_solve(n, low.ctypes.data_as(_DP), x.ctypes.data_as(_DP), 2)
        np.testing.assert_allclose(a @ x, b, atol=1e-10)
