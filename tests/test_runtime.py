"""The C runtime as a component: its own C unit tests, and the compiled robot via the binding."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import run_runtime_c_test

from phforce.binding.controller import CController
from phforce.core.errors import PhforceError
from phforce.core.paths import generated_dir, runtime_dir


def test_runtime_unit_tests_in_c(tmp_path):
    """runtime/tests/test_controller.c (fake model) under ASan/UBSan, strict warnings."""
    run_runtime_c_test("test_controller", tmp_path)


def test_step_integrates_sigma_and_matches_pure_law(lib, spec):
    c = CController(lib, spec.name, "robust")
    c.unlimited()  # the random forces below drive the torque far past the spec's [safety] limits
    pure = CController(lib, spec.name, "robust")
    rng = np.random.default_rng(1)
    dt = spec.period_s
    q, qd = np.array([-0.2, 1.6]), np.array([0.1, -0.3])
    sigma = np.zeros(1)
    for _ in range(5):
        f = rng.uniform(5, 15, 1)
        fdot_before = c.fdot
        tau = c.step(q, qd, f, dt)
        # step used the estimator's new value; reproduce it with the pure law
        tau_pure, sdot = pure.law(q, qd, f, c.fdot, sigma)
        np.testing.assert_allclose(tau, tau_pure, rtol=1e-14, atol=1e-14)
        sigma = sigma + dt * sdot
        np.testing.assert_allclose(c.sigma, sigma, rtol=1e-14, atol=1e-14)
        assert np.all(np.isfinite(fdot_before))


def test_nonfinite_input_gives_zero_torque_and_status(lib, spec):
    c = CController(lib, spec.name, "robust")
    status, tau = c.step_status([np.nan, 1.6], [0, 0], [10.0], spec.period_s)
    assert status == -3 and np.all(tau == 0)
    with pytest.raises(PhforceError, match="PHF_ERR_NONFINITE"):
        c.step([0.0, 1.6], [0, 0], [np.inf], spec.period_s)


def test_default_params_come_from_spec(lib, spec):
    c = CController(lib, spec.name, "standard")
    np.testing.assert_array_equal(c.default_params, spec.params_vector())
    assert c.period_s == spec.period_s
    assert (c.n, c.m) == (spec.n, spec.m)


def test_the_binding_reads_the_headers_abi_and_refuses_another(lib, spec, monkeypatch):
    import re

    import phforce.binding.controller as binding

    header = (runtime_dir() / "include" / "phforce.h").read_text()
    (abi,) = re.findall(r"#define PHF_ABI_VERSION (\d+)", header)
    assert binding.PHF_ABI_VERSION == int(abi)
    assert binding.STATUS[-7] == "PHF_ERR_ABI" and "PHF_ERR_ABI = -7" in header
    for robot in ("planar_elbow", "ur5", "jaco2"):  # every emitted model stores it
        model_c = (generated_dir() / robot / f"{robot}_model.c").read_text()
        assert ".abi_version = PHF_ABI_VERSION," in model_c
    assert CController(lib, spec.name).robot == "planar_elbow"
    monkeypatch.setattr(binding, "PHF_ABI_VERSION", int(abi) + 1)
    with pytest.raises(PhforceError, match=f"generated for runtime ABI {abi}, this phforce reads"):
        CController(lib, spec.name)


def test_phf_status_str_names_every_status_and_flag_combination(lib):
    """phf_status_str() gives each phf_status enumerator of phforce.h its own name, every OR of
    the positive flags the names joined by '|' (as the binding's status_name), and
    PHF_UNKNOWN_STATUS otherwise."""
    import ctypes
    import re

    from phforce.binding.controller import status_name

    fn = ctypes.CDLL(str(lib)).phf_status_str
    fn.restype, fn.argtypes = ctypes.c_char_p, [ctypes.c_int]
    header = (runtime_dir() / "include" / "phforce.h").read_text()
    body = header[: header.index("} phf_status;")].rsplit("typedef enum {", 1)[1]
    codes = {name: int(value) for name, value in re.findall(r"(PHF_\w+) = (-?\d+)", body)}
    assert len(codes) == 12
    for name, value in codes.items():
        assert fn(value).decode() == name
    for value in range(-7, 16):
        assert fn(value).decode() == status_name(value)
    for value in (-8, 16, 1 << 20, -(1 << 20)):
        assert fn(value).decode() == "PHF_UNKNOWN_STATUS"
