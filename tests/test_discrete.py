"""Sampled-data loop: the robust law is stable at the paper's 4 ms, long periods are not, the
storage functions are zero at their equilibria, and the bisection brackets the boundary."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import RateLimited

from phforce.check import discrete as ds


def test_robust_law_is_stable_at_the_papers_4_ms(spec, ref, lib):
    traj = ds.simulate_storage(spec, lib, "robust", 0.004, 1.5, ref=ref)
    assert not traj.diverged and traj.steps == 375
    assert ds.decreasing(traj)
    eb = ds.energy_balance(traj)
    assert eb.J_end < 0.05 * eb.J0
    assert eb.fraction_steps_increasing < 0.01
    assert eb.actual_change == pytest.approx(eb.J_end - eb.J0)


@pytest.mark.parametrize(("law", "period"), [("robust", 0.016), ("standard", 0.010)])
def test_too_long_a_period_is_flagged(spec, ref, lib, law, period):
    traj = ds.simulate_storage(spec, lib, law, period, 1.5, ref=ref)
    assert not ds.decreasing(traj)


def test_standard_law_on_the_light_plant_is_unstable_at_4_ms(spec, ref, lib):
    """Method notes: with B = 0.5 the standard law (which does not use B) is unstable at 4 ms."""
    light = dataclasses.replace(spec, damping=((0.5, 0.0), (0.0, 0.5)))
    assert not ds.decreasing(ds.simulate_storage(light, lib, "standard", 0.004, 2.0, ref=ref))
    assert ds.decreasing(ds.simulate_storage(spec, lib, "standard", 0.004, 2.0, ref=ref))


def test_storages_vanish_at_their_equilibria(spec):
    env, g = spec.environment, spec.gains
    f_star, d = spec.f_star[0], 4.0
    eye = np.eye(2)[None]
    sigma, dd = np.array([[d]]), np.array([d])
    r_star = env.rest_length + f_star / env.stiffness
    x = np.array([[r_star, spec.s_star[0]]])
    J, P = ds.storage(spec, "robust", x, np.zeros((1, 2)), eye, eye, sigma, dd)
    assert J[0] == pytest.approx(0.0, abs=1e-15) and P[0] == pytest.approx(0.0, abs=1e-15)
    # standard law: the biased equilibrium of eq 23, K (f - f*) = d
    r_bias = r_star + d / ((g.kf + 1) * env.stiffness)
    xb = np.array([[r_bias, spec.s_star[0]]])
    J, _ = ds.storage(spec, "standard", xb, np.zeros((1, 2)), eye, eye, sigma, dd)
    assert J[0] == pytest.approx(0.0, abs=1e-12)
    J2, _ = ds.storage(spec, "standard", xb + [[1e-3, 0.0]], np.zeros((1, 2)), eye, eye, sigma, dd)
    assert J2[0] > 0


def test_bisection_brackets_the_robust_boundary(spec, ref, lib):
    res = ds.largest_stable_period(
        spec, lib, "robust", start_s=0.008, horizon_s=1.5, rel_tol=0.1, ref=ref
    )
    assert res.largest_stable_s is not None and res.smallest_unstable_s is not None
    assert 0.008 <= res.largest_stable_s < res.smallest_unstable_s <= 0.016
    assert res.smallest_unstable_s - res.largest_stable_s <= 0.1 * res.largest_stable_s
    assert [e["stable"] for e in res.evaluations][:2] == [True, False]


#: A UR5 configuration with the elbow stretched (q3 = 0): J is singular, phf_terms and the
#: robust phf_step fail there (tests/test_general_law.py).
UR5_SINGULAR = np.array([0.0, -1.2, 0.0, -1.5, -1.5, 0.0])


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    from phforce.codegen.build import compile_shared
    from phforce.core.paths import generated_dir
    from phforce.core.spec import load_spec
    from phforce.reference.model import Reference

    spec = load_spec("ur5")
    lib = compile_shared(generated_dir() / "ur5", tmp_path_factory.mktemp("ur5") / "libur5.so")
    return spec, Reference(spec), lib


@pytest.mark.parametrize("law", ds.LAWS)
def test_a_run_whose_terms_fail_is_diverged_not_an_error(ur5, law):
    """The storage cannot be evaluated where phf_terms fails (here: a singular J): the run is
    reported diverged, with the reason, instead of raising through the binding."""
    spec, ref, lib = ur5
    traj = ds.simulate_storage(spec, lib, law, 0.004, 0.1, ref=ref, q0=UR5_SINGULAR)
    assert traj.diverged
    assert "phf_terms returned PHF_ERR_EVAL at t = 0.0000 s" in traj.message
    assert traj.steps == 0 and not ds.decreasing(traj)
    eb = ds.energy_balance(traj)
    assert eb.steps == 0 and np.isnan(eb.J0)


def test_a_diverging_search_ends_normally_and_verify_reports_it(ur5, monkeypatch, tmp_path):
    """Every trial period diverges: the search halves down to min_period_s and reports no stable
    period; verify's discrete section records the divergence, the verdict fails (exit 1, not
    an error) and the JSON and the report are written."""
    from rich.console import Console

    from phforce.check.report import markdown_report, write_json
    from phforce.check.verify import VerifyOptions, run_verify

    spec, ref, lib = ur5
    monkeypatch.setattr(ds, "initial_state", lambda spec, ref: UR5_SINGULAR.copy())
    res = ds.largest_stable_period(spec, lib, "robust", horizon_s=0.05, ref=ref)
    assert res.largest_stable_s is None and res.smallest_unstable_s is not None
    assert res.evaluations and all(e["diverged"] and not e["stable"] for e in res.evaluations)
    assert res.evaluations[-1]["period_s"] >= 1e-4 > res.evaluations[-1]["period_s"] / 2

    opts = VerifyOptions(
        samples=1,
        lib=lib,
        out_dir=tmp_path,
        discrete_horizon_s=0.05,
        skip=frozenset({"checks", "casadi", "symbolic", "audit", "envelope"}),
    )
    doc = run_verify(spec, opts, Console(file=open(tmp_path / "log", "w")))  # noqa: SIM115
    assert doc["failed"] == ["discrete:robust_stable_at_period"]
    rob = doc["discrete"]["laws"]["robust"]
    assert rob["diverged_at_period"] and "PHF_ERR" in rob["message_at_period"]
    assert rob["largest_stable_period_s"] is None
    write_json(doc, tmp_path / "v.json")
    assert (tmp_path / "v.json").stat().st_size > 0
    assert "diverged" in markdown_report(doc)


def test_the_study_runs_the_step_as_shipped_and_flags_limits_that_destabilise(
    spec, ref, lib, monkeypatch
):
    shipped = ds.simulate_storage(spec, lib, "robust", 0.004, 1.5, ref=ref)
    assert ds.decreasing(shipped)  # the default limits: stable as the law alone
    monkeypatch.setattr(ds, "CController", RateLimited)
    slow = ds.simulate_storage(spec, lib, "robust", 0.004, 1.5, ref=ref)
    alone = ds.simulate_storage(spec, lib, "robust", 0.004, 1.5, ref=ref, limits=False)
    assert not ds.decreasing(slow) and ds.decreasing(alone)
    monkeypatch.setattr(
        ds, "largest_stable_period", lambda *a, **k: ds.StabilityResult("robust", None, None)
    )
    out = ds.discrete_study(spec, lib, horizon_s=1.5, laws=("robust",))
    assert out["laws"]["robust"]["stable_at_period"] is False
    assert out["laws_without_limits"]["robust"]["stable_at_period"] is True
    assert out["limits_regressions"] == ["robust"]
    from phforce.check.verify import verdict

    assert "discrete:robust_destabilised_by_limits" in verdict({"discrete": out})
