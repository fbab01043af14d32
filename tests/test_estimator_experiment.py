"""Estimator selection in the spec, the descriptor and phf_step; the nonlinear noisy
chain of the plant; the open-loop estimator comparison (Appendix C, Figs. 8-9)."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from phforce.apps.estimators_study import Scenario, estimator_configs, run_experiment
from phforce.binding.controller import CController
from phforce.core.errors import SpecError
from phforce.core.paths import generated_dir
from phforce.core.spec import ROBOTS_DIR, load_spec
from phforce.reference.estimators import EstimatorConfig
from phforce.reference.model import Reference
from phforce.sim.plant import Plant


def _write_spec(tmp_path, servo: dict, extra: str = "") -> str:
    """The shipped planar_elbow spec with [servo] entries replaced."""
    src = ROBOTS_DIR / "planar_elbow" / "planar_elbow.toml"
    raw = tomllib.loads(src.read_text())
    raw["urdf"] = str(src.parent / raw["urdf"])
    raw["servo"].update(servo)
    lines = []
    for key, value in raw.items():
        if not isinstance(value, dict):
            lines.append(f"{key} = {json.dumps(value)}")
    for key, value in raw.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in value.items()]
    path = tmp_path / "spec.toml"
    path.write_text("\n".join(lines) + "\n" + extra)
    return str(path)


def test_spec_estimator_defaults_and_errors(tmp_path):
    es = load_spec("planar_elbow").estimator
    assert es is not None and es.kind == "secant" and es.cutoff_hz == 80.0
    assert es.gamma == 0.2 and es.stiffness0 == (300.0,) and es.eta0 == (300.0, 0.0, 0.0)
    spec = load_spec(_write_spec(tmp_path, {"fdot_estimator": "broyden", "fdot_gamma": 0.5}))
    assert spec.estimator.kind == "broyden" and spec.estimator.gamma == 0.5
    for servo, field in (
        ({"fdot_estimator": "kalman"}, "servo.fdot_estimator"),
        ({"fdot_gamma": 1.5}, "servo.fdot_gamma"),
        ({"fdot_k_eta": 5e6}, "servo.fdot_k_eta"),
        ({"fdot_dr_reg": 0.0}, "servo.fdot_dr_reg"),
        ({"fdot_stiffness0": [1.0, 2.0]}, "servo.fdot_stiffness0"),
        ({"fdot_eta0": [1.0]}, "servo.fdot_eta0"),
    ):
        with pytest.raises(SpecError, match=field.replace(".", r"\.")):
            load_spec(_write_spec(tmp_path, servo))


def test_descriptor_carries_the_estimator_and_binding_switches_it(lib, spec):
    text = (generated_dir() / "planar_elbow" / "planar_elbow_model.c").read_text()
    assert "static const phf_estimator_config planar_elbow_estimator" in text
    manifest = json.loads((generated_dir() / "planar_elbow" / "manifest.json").read_text())
    assert manifest["fdot_estimator"]["kind"] == "secant"
    c = CController(lib, spec.name)
    assert c.estimator["config"].kind == "secant"
    cfg = EstimatorConfig(kind="gradient", m=1, eta0=(250.0, 0.0, 0.0), k_eta=0.1, w_reg=1e-3)
    c.set_estimator(cfg)
    assert c.estimator["config"] == cfg
    q, qd = np.array([0.3, 1.6]), np.array([0.2, -0.1])
    c.step(q, qd, np.array([10.0]), spec.period_s)
    rdot = (c.terms(q, qd)["J"] @ qd)[0]
    assert c.fdot[0] == pytest.approx(250.0 * rdot, rel=1e-12)  # eta1 rdot at the first step
    with pytest.raises(Exception, match="phf_set_estimator"):
        c.set_estimator(EstimatorConfig(kind="broyden", m=1, gamma=2.0))


def test_nonlinear_chain_and_force_noise(spec):
    ref = Reference(spec)
    q = ref.inverse_task(np.array([0.31, np.radians(65.0)]), np.array(spec.q_seed))
    env = Scenario().environment(spec)
    plant = Plant(spec, push=False, stiffness_poly=env.stiffness_poly, check=False)
    plant.reset(q)
    stretch = float(plant.data.ten_length[0]) - env.rest_length
    # MuJoCo's polynomial tendon stiffness [k, k2, k3]: f = k d + k2 d^2 + k3 d^3 (tool inertia: mN)
    assert plant.true_force()[0] == pytest.approx(env.force(stretch), abs=0.01)
    assert env.force(stretch) > 300.0 * stretch + 1.0
    assert env.stretch_at(env.force(stretch)) == pytest.approx(stretch, abs=1e-12)
    noisy = [Plant(spec, push=False, force_noise_std=0.05, seed=7, check=False) for _ in (0, 1)]
    samples = []
    for p in noisy:
        p.reset(q)
        f = []
        for _ in range(200):
            f.append(p.force()[0] - p.true_force()[0])
            p.step(np.zeros(2), 1)
        samples.append(np.array(f))
    np.testing.assert_array_equal(samples[0], samples[1])  # the seed fixes the noise
    assert 0.04 < samples[0].std() < 0.06


def test_estimator_comparison(lib, spec):
    """Open loop: Broyden and the normalised gradient follow the true rate closer than the
    filtered secant; the paper's raw k_eta = 5e6 diverges when r moves fast."""
    exp = run_experiment(spec, lib, Scenario(duration_s=5.0))
    res = {
        r.label.split(",")[0] + ("" if i < 3 else " literal"): r for i, r in enumerate(exp.results)
    }
    assert res["secant"].rms_vs_true_N < exp.measured_rms_vs_true_N
    for kind in ("broyden", "gradient"):
        assert res[kind].diverged_at_s is None
        assert res[kind].rms_vs_true_N < 0.6 * res["secant"].rms_vs_true_N
        assert abs(res[kind].lag_ms) < 10.0  # no low-pass lag (sign: bias of S, eta)
    assert res["broyden literal"].extra["peak_abs_stiffness_N_per_m"] > 3000.0  # noise spikes
    raw = estimator_configs(spec)["gradient, paper's raw k_eta 5e6"]
    fast = run_experiment(spec, lib, Scenario(duration_s=3.0, r_hz=(1.0, 2.0)))
    by_label = {r.label: r for r in fast.results}
    assert (
        raw.k_eta == 5e6 and by_label["gradient, paper's raw k_eta 5e6"].diverged_at_s is not None
    )
