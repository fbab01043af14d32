"""The Python API of phforce/__init__.py: the example of docs/python-api.md runs as written, the
names are imported lazily, phforce.simulate/phforce.verify are the API functions whatever else is
imported, and Controller.shipped/from_spec compile controllers that agree with the NumPy
reference."""

from __future__ import annotations

import doctest
import json
import re
import subprocess
import sys

import numpy as np
import pytest

import phforce
from phforce.core.errors import PhforceError
from phforce.core.paths import REPO_ROOT
from phforce.reference.model import Reference


def readme_example() -> str:
    """The ```python block of docs/python-api.md (the README links it)."""
    text = (REPO_ROOT / "docs" / "python-api.md").read_text()
    return re.search(r"```python\n(.*?)```", text, re.S).group(1)


def test_the_readme_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the example builds into phforce-out/api
    test = doctest.DocTestParser().get_doctest(
        readme_example(), {}, "python-api", "docs/python-api.md", 0
    )
    runner = doctest.DocTestRunner()
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted >= 10 and result.failed == 0
    assert (tmp_path / "phforce-out" / "api" / "libplanar_elbow.so").is_file()


def test_import_is_lazy():
    code = (
        "import sys, json, phforce\n"
        "heavy = ('numpy', 'casadi', 'mujoco', 'rich', 'phforce.api', 'phforce.core.spec')\n"
        "before = [m for m in heavy if m in sys.modules]\n"
        "phforce.load_spec\n"
        "print(json.dumps([before, 'phforce.api' in sys.modules, phforce.__version__]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    before, api_loaded, version = json.loads(out.stdout)
    assert before == [] and api_loaded
    from importlib.metadata import version as dist_version

    assert version == dist_version("phforce")


def test_unknown_names_raise_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        phforce.nope  # noqa: B018
    assert {"build", "Controller", "simulate", "verify", "get_include"} <= set(dir(phforce))


def test_simulate_and_verify_are_the_api_functions_after_their_modules_are_imported():
    import phforce.api
    import phforce.check.verify as verify_module
    import phforce.sim.simulate as sim_module

    # the modules sit in subpackages, so importing them does not rebind phforce.simulate/verify
    assert phforce.simulate is phforce.api.simulate and phforce.verify is phforce.api.verify
    assert sim_module is not phforce.simulate and verify_module is not phforce.verify
    assert verify_module.VerifyOptions is phforce.VerifyOptions


def _matches_reference(ctrl: phforce.Controller) -> bool:
    spec = ctrl.spec
    ref = Reference(spec)
    rng = np.random.default_rng(0)
    q = rng.uniform(spec.q_min, spec.q_max)
    qdot, f = rng.normal(size=spec.n), np.array(spec.f_star) * 0.9
    fdot, sigma = rng.normal(size=spec.m), rng.normal(size=spec.m)
    tau, sdot = ctrl.law(q, qdot, f, fdot, sigma)
    tau_ref, sdot_ref = ref.law_robust(q, qdot, f, fdot, sigma, ctrl.params)
    return bool(np.allclose(tau, tau_ref, rtol=1e-9, atol=1e-12)) and bool(
        np.allclose(sdot, sdot_ref, rtol=1e-9, atol=1e-12)
    )


def test_controller_shipped_and_from_spec(tmp_path):
    shipped = phforce.Controller.shipped("planar_elbow", out_dir=tmp_path / "shipped")
    assert shipped.spec.name == "planar_elbow" and shipped.mode == "robust"
    assert shipped.lib_path == tmp_path / "shipped" / "libplanar_elbow.so"
    assert _matches_reference(shipped)
    built = phforce.Controller.from_spec(
        REPO_ROOT / "phforce" / "robots" / "planar_elbow" / "planar_elbow.toml",
        mode="standard",
        out_dir=tmp_path / "built",
    )
    assert built.mode == "standard" and (tmp_path / "built" / "generated" / "planar_elbow").is_dir()
    q, qdot, f = np.array([0.3, 1.6]), np.zeros(2), np.array([9.0])
    assert np.allclose(
        built.law_standard(q, qdot, f),
        Reference(built.spec).law_standard(q, qdot, f, built.params),
        rtol=1e-9,
    )
    with pytest.raises(PhforceError, match="not a shipped robot"):
        phforce.Controller.shipped("no_such_robot")


def test_verify_takes_option_fields(tmp_path):
    from phforce.check.verify import SECTIONS

    skip = frozenset(s for s in SECTIONS if s != "checks")
    doc = phforce.verify("planar_elbow", samples=200, skip=skip, out_dir=tmp_path)
    assert doc["passed"] and doc["samples"] == 200 and doc["sections"] == ["checks"]
    assert doc["library"]["source"] == "generated/planar_elbow (checked in)"


def test_simulate_laws_and_closed_loop_reproduce_simulate(tmp_path):
    """simulate_laws is simulate once per law on one library; closed_loop driven by the same
    compiled step (from target_configuration, the spec's plant) gives simulate's run."""
    spec = phforce.load_spec("planar_elbow")
    lib = phforce.Controller.shipped(spec.name, out_dir=tmp_path).lib_path
    runs = phforce.simulate_laws(spec, library=lib, duration_s=0.3)
    assert list(runs) == ["standard", "robust"]
    robust = phforce.simulate(spec, "robust", library=lib, duration_s=0.3)
    np.testing.assert_array_equal(runs["robust"].tau, robust.tau)
    assert not np.array_equal(runs["standard"].tau, robust.tau)

    ctrl = phforce.Controller(lib, spec.name, "robust")
    sim = phforce.closed_loop(
        spec, lambda t, q, qdot, f: ctrl.step(q, qdot, f, spec.period_s), duration_s=0.3
    )
    np.testing.assert_array_equal(sim.q[0], phforce.target_configuration(spec))
    np.testing.assert_array_equal(sim.tau, robust.tau)
    # plant options reach the plant: sensor noise changes the run (the controller restarted)
    ctrl.reset()
    noisy = phforce.closed_loop(
        spec,
        lambda t, q, qdot, f: ctrl.step(q, qdot, f, spec.period_s),
        duration_s=0.3,
        force_noise_std=0.05,
        seed=0,
    )
    assert not np.array_equal(noisy.f, sim.f)
