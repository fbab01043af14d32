"""The general-n (kernels) law compiled to C: against the NumPy reference and the proof identities
on UR5 (6-D pose task, gravity) and on planar_elbow through the general path, the eigensolver's
run-time check, the code budgets, and a singular configuration."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.binding.kernels import KERNEL_STATUS, KernelsHandle, check_jacobi_convergence
from phforce.check.proofcheck import compare_laws_and_terms, law_comparison, run_checks
from phforce.core.errors import PhforceError
from phforce.core.paths import generated_dir
from phforce.core.spec import ROBOTS_DIR, load_spec
from phforce.reference.model import Reference
from phforce.toolchain.pipeline import build_robot

HERE = Path(__file__).resolve().parent
UR5_SPEC = HERE / "specs" / "ur5_pose.toml"


def _rel(a, b):
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    spec = load_spec(UR5_SPEC)
    built = build_robot(spec, tmp_path_factory.mktemp("ur5k"))
    return spec, built


@pytest.fixture(scope="module")
def planar_k(tmp_path_factory):
    """planar_elbow with [derive] law = "kernels" (same URDF, gains and workspace)."""
    d = tmp_path_factory.mktemp("pek")
    shutil.copy(ROBOTS_DIR / "planar_elbow" / "planar_elbow.urdf", d / "planar_elbow.urdf")
    text = (ROBOTS_DIR / "planar_elbow" / "planar_elbow.toml").read_text()
    text = text.replace('name = "planar_elbow"', 'name = "planar_elbow_k"')
    (d / "planar_elbow_k.toml").write_text(text + '\n[derive]\nlaw = "kernels"\n')
    spec = load_spec(d / "planar_elbow_k.toml")
    return spec, build_robot(spec, d / "out")


def test_ur5_c_matches_reference_on_1000_states(ur5):
    spec, built = ur5
    cmp = law_comparison(spec, built.library, 1000)
    assert max(cmp.worst.values()) <= 1e-8, cmp.worst
    # judged per state against max(1e-8, c cond(A) eps): well inside at UR5's conditioning
    assert cmp.passed and cmp.margin < 0.1, cmp
    assert cmp.rule.startswith("max(1e-08") and 100 < cmp.cond_max < 1e4
    assert cmp.worst == compare_laws_and_terms(spec, built.library, 1000)


def test_ur5_proof_checks(ur5):
    spec, built = ur5
    ctrl = CController(built.library, spec.name, "robust")
    checks = run_checks(spec, ctrl, Reference(spec), samples=1000, seed=1)
    failed = {k: c.worst for k, c in checks.items() if not c.passed}
    assert not failed, failed


def test_planar_elbow_through_the_general_path(planar_k, lib):
    """The kernels path on planar_elbow equals the reference and the shipped closed form."""
    spec, built = planar_k
    worst = compare_laws_and_terms(spec, built.library, 1000, seed=2)
    assert max(worst.values()) <= 1e-8, worst
    closed = CController(lib, "planar_elbow", "robust")
    general = CController(built.library, spec.name, "robust")
    rng = np.random.default_rng(4)
    for _ in range(200):
        q = rng.uniform(spec.q_min, spec.q_max)
        args = (
            q,
            rng.normal(size=2),
            rng.uniform(0, 20, 1),
            rng.normal(size=1),
            rng.normal(size=1),
        )
        (ta, sa), (tb, sb) = closed.law(*args), general.law(*args)
        assert _rel(tb, ta) < 1e-11 and _rel(sb, sa) < 1e-10
    checks = run_checks(spec, general, Reference(spec), samples=300, seed=3)
    assert all(c.passed for c in checks.values()), {k: c.worst for k, c in checks.items()}


def test_ur5_budgets_and_manifest(ur5):
    """UR5's code size (its build time is measured by `phforce bench step`, not here); the
    manifest names x's order."""
    spec, built = ur5
    gen = built.gen_dir
    c_bytes = sum(p.stat().st_size for p in gen.iterdir() if p.suffix in (".c", ".h"))
    assert c_bytes <= 300_000, c_bytes
    assert sum(built.emitted.instructions.values()) < 20_000
    manifest = json.loads((gen / "manifest.json").read_text())
    assert manifest["law"] == "kernels"
    assert manifest["task"]["x"] == ["z", "x", "y", "rx", "ry", "rz"]
    assert manifest["task"]["r"] == ["z"] and manifest["task"]["x_from_natural"] == [
        2,
        0,
        1,
        3,
        4,
        5,
    ]
    assert manifest["kernels"]["jacobi_sweeps"] == 6
    assert set(manifest["functions"]) == {"k0", "kda", "jacobian", "tool"}


def test_eigensolver_convergence_is_checked(ur5):
    """Off-line: every workspace sample converges with margin. Run time: too few sweeps is an
    error status (PHF_KERNELS_EEIG), not a silently wrong torque."""
    spec, built = ur5
    report = check_jacobi_convergence(spec, built.library, samples=300)
    assert report.passed and report.margin_sweeps >= 1, report
    h = KernelsHandle(built.library, spec.name)
    q = np.array(spec.q_seed) + 0.1
    args = (q, np.full(6, 0.3), np.array([8.0]), np.array([1.0]), np.array([2.0]))
    params = np.array(spec.params_vector())
    st, tau, _ = h.law(*args, params)
    assert st == 0
    tau_c, _ = CController(built.library, spec.name).law(*args)
    np.testing.assert_allclose(tau, tau_c, rtol=1e-13, atol=1e-12)
    st1, _, _ = h.law(*args, params, sweeps=1)
    assert KERNEL_STATUS[st1] == "PHF_KERNELS_EEIG"
    assert h.residual(q, 1)[1] > h.tol


def test_singular_configuration_is_an_error(ur5):
    """Elbow stretched (q3 = 0): J is singular, the law reports an error instead of a torque."""
    spec, built = ur5
    ctrl = CController(built.library, spec.name, "robust")
    q = np.array([0.0, -1.2, 0.0, -1.5, -1.5, 0.0])
    with pytest.raises(PhforceError, match="PHF_ERR_EVAL"):
        ctrl.law(q, np.zeros(6), np.array([10.0]), np.zeros(1), np.zeros(1))
    status, tau = ctrl.step_status(q, np.zeros(6), np.array([10.0]), spec.period_s)
    assert status < 0 and np.all(np.isfinite(tau))


def test_step_runs_the_general_law(ur5):
    """phf_step on the kernels path: finite torques within the limits, status OK or limit flags;
    once the torque settles inside the limits, sigma integrates."""
    spec, built = ur5
    ctrl = CController(built.library, spec.name, "robust")
    ref = Reference(spec)
    # a configuration at the targets (small law torque: gravity plus the force terms)
    x_star = np.concatenate([[0.35 + 0.02], spec.s_star])
    q = ref.inverse_task(x_star, np.array(spec.q_seed))
    tau_max = np.array(spec.safety.tau_max)
    for _ in range(40):
        status, tau = ctrl.step_status(q, np.zeros(6), np.array([9.5]), spec.period_s)
        assert status >= 0 and np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= tau_max)
    assert status == 0 and ctrl.sigma[0] != 0.0


def test_shipped_kernels_robots_are_generated_with_this_path():
    for name in ("ur5", "jaco2"):
        path = generated_dir() / name / "manifest.json"
        if not path.is_file():
            pytest.skip(f"generated/{name} not present")
        manifest = json.loads(path.read_text())
        assert manifest["law"] == "kernels" and manifest["n"] == 6


def test_energy_of_the_general_path_equals_the_closed_form(planar_k, lib):
    """phf_energy (the monitor's online Jcl, derive/monitor.py) on the kernels path: the runtime's
    phf_kernels_energy equals the CasADi closed form on planar_elbow."""
    spec, built = planar_k
    closed = CController(lib, "planar_elbow", "robust")
    general = CController(built.library, spec.name, "robust")
    rng = np.random.default_rng(8)
    for _ in range(100):
        q = rng.uniform(spec.q_min, spec.q_max)
        args = (q, rng.normal(size=2), rng.uniform(0, 20, 1), rng.normal(size=1))
        k_hat, d_hat = rng.uniform(100, 500, 1), rng.normal(size=1)
        ja, pa, ya = closed.energy(*args, k_hat, d_hat)
        jb, pb, yb = general.energy(*args, k_hat, d_hat)
        assert abs(jb - ja) <= 1e-11 * abs(ja)
        np.testing.assert_allclose(pb, pa, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(yb, ya, rtol=1e-10, atol=1e-12)
