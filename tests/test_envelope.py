"""Robustness envelope: small sweeps on 2 processes, pluggable executors, the plot."""

from __future__ import annotations

import importlib.util
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from helpers import RateLimited

from phforce.binding import controller as binding
from phforce.check import envelope as en
from phforce.check.verify import verdict
from phforce.core.errors import PhforceError

SCENARIOS = [
    en.Scenario(1.0, 0.0, 0, 4.0),  # nominal: converges
    en.Scenario(10.0, 0.0, 0, 4.0),  # 10x stiffer chain: unstable at 4 ms
    en.Scenario(0.1, 0.0, 0, 4.0),  # f* out of reach
    en.Scenario(2.0, 0.0, 1, 4.0),  # one-sample delay on a 2x stiffer chain: unstable
]


@pytest.fixture(scope="module")
def sweep(spec, lib):
    return en.run_envelope(spec, lib, SCENARIOS, workers=2, duration_s=3.0)


def test_small_sweep_on_two_processes(spec, sweep):
    assert "ProcessPoolExecutor(2 workers)" == sweep.executor
    nominal, stiff, far, delayed = sweep.results
    assert nominal.converged and nominal.force_error_final_N <= 0.01 * spec.f_star[0]
    # the law alone diverges; the torque bound keeps the run bounded, but not converged
    assert not stiff.converged_without_limits and np.isnan(stiff.force_error_final_without_limits_N)
    assert not stiff.converged and stiff.limited_steps > 0
    assert en.limits_regressions(sweep.results) == []
    assert not far.reachable and not far.converged and "out of reach" in far.message
    assert not delayed.converged and not delayed.converged_without_limits
    assert [r.scenario for r in sweep.results] == SCENARIOS


def test_any_executor_with_submit_gives_the_same_results(spec, lib, sweep):
    serial = en.run_envelope(spec, lib, SCENARIOS[:2], executor=en.SerialExecutor(), duration_s=3.0)
    with ThreadPoolExecutor(max_workers=1) as pool:
        threaded = en.run_envelope(spec, lib, SCENARIOS[:1], executor=pool, duration_s=3.0)
    for a, b in zip(
        [*serial.results, *threaded.results], [*sweep.results[:2], sweep.results[0]], strict=True
    ):
        assert _outcome(a) == _outcome(b)


def _outcome(r):
    """A result without its timing, NaN made comparable."""
    d = r.as_dict()
    d.pop("wall_s")
    return {k: ("nan" if isinstance(v, float) and v != v else v) for k, v in d.items()}


def test_noise_is_seeded_and_degrades_the_final_error(spec, lib):
    noisy = en.Scenario(1.0, 0.5, 0, 4.0, seed=5)
    a = en.run_scenario(str(spec.path), str(lib), noisy, 2.0)
    b = en.run_scenario(str(spec.path), str(lib), noisy, 2.0)
    clean = en.run_scenario(str(spec.path), str(lib), en.Scenario(1.0, 0.0, 0, 4.0), 2.0)
    assert a.force_error_final_N == b.force_error_final_N
    assert a.force_error_final_N > 2 * clean.force_error_final_N


def test_default_grid_spans_the_issue_s_ranges(spec):
    grid = en.default_scenarios(spec)
    ks = {s.stiffness_factor for s in grid}
    assert min(ks) == 0.1 and max(ks) == 10.0
    assert {s.delay_samples for s in grid} == {0, 1}
    assert max(s.noise_N for s in grid) > 0 and 4.0 in {s.force_offset_N for s in grid}
    assert len({s.seed for s in grid}) == len(grid)
    assert {s.damping_factor for s in grid} == {0.25, 0.5, 1.0, 2.0, 4.0}
    pushes = {(s.push_N, s.push_duration_s) for s in grid if s.push_N > 0}
    push0 = float(np.linalg.norm(spec.simulation.push_force))
    assert pushes == {(f * push0, d) for f, d in en.PUSHES}
    assert {s.damping_factor for s in grid if s.push_N > 0} == {0.25, 0.5, 1.0, 2.0, 4.0}


def test_full_grid_spans_the_robustness_ranges(spec):
    grid = en.full_scenarios(spec)
    assert len(grid) >= 200 and len({s.seed for s in grid}) == len(grid)
    ks = {s.stiffness_factor for s in grid}
    assert min(ks) == 0.1 and max(ks) == 10.0 and 1.0 in ks
    assert {s.damping_factor for s in grid} == {0.25, 0.5, 1.0, 2.0, 4.0}
    assert {(s.push_N, s.push_duration_s) for s in grid} == {(0.0, 0.0), (60.0, 0.1)}
    assert {s.delay_samples for s in grid} == {0, 1}
    assert {s.noise_N for s in grid} == {0.0, 0.1}
    assert all(s.compare_without_limits for s in grid)
    assert en.ENVELOPES["full"] is en.full_scenarios
    # every combination once
    keys = {(s.stiffness_factor, s.damping_factor, s.push_N, s.delay_samples, s.noise_N)
            for s in grid}  # fmt: skip
    assert len(keys) == len(grid)


def test_calibration_error_of_a_scenario_keeps_the_spec_s_proportions():
    assert en._offset((4.0, 0.1, -0.1), 10.0, 3) == pytest.approx((10.0, 0.25, -0.25))
    assert en._offset((0.0,), 4.0, 1) == (4.0,)
    assert en._offset((4.0,), 2.0, 1) == (2.0,)


def test_push_and_damping_axes_act_on_the_plant(spec, lib):
    quiet = en.run_scenario(str(spec.path), str(lib), en.Scenario(1.0, 0.0, 0, 4.0), 3.0)
    push = en.Scenario(1.0, 0.0, 0, 4.0, push_N=40.0, push_duration_s=0.05)
    pushed = en.run_scenario(str(spec.path), str(lib), push, 3.0)
    assert pushed.max_force_error_N > 2 * quiet.max_force_error_N  # the push moved the tool
    assert pushed.converged  # and the loop recovers
    light = en.run_scenario(
        str(spec.path), str(lib), en.Scenario(1.0, 0.0, 0, 4.0, damping_factor=0.25), 3.0
    )
    assert light.force_error_final_N != quiet.force_error_final_N


def test_limits_that_destabilise_a_converging_case_fail_verify(spec, lib, monkeypatch):
    monkeypatch.setattr(binding, "CController", RateLimited)
    env = en.run_envelope(spec, lib, SCENARIOS[:1], executor=en.SerialExecutor(), duration_s=3.0)
    (r,) = env.results
    assert not r.converged and r.converged_without_limits and r.limited_steps > 0
    assert r.saturated_fraction_without_limits <= en.SATURATED_FRACTION
    assert en.limits_regressions(env.results) == [r]
    doc = {"envelope": env.as_dict()}
    assert doc["envelope"]["limits_regressions"] == 1
    assert "envelope:destabilised_by_limits (1 runs)" in verdict(doc)


@pytest.mark.skipif(importlib.util.find_spec("distributed") is not None, reason="dask installed")
def test_cluster_executors_are_optional_extras():
    with pytest.raises(PhforceError, match=r"phforce\[dask\]"):
        en.make_executor("dask")


def test_unknown_executor_is_refused():
    with pytest.raises(PhforceError, match="unknown executor"):
        en.make_executor("slurm")


def test_dask_local_cluster_gives_the_process_pool_results(spec, lib, sweep):
    """The envelope on a distributed.LocalCluster of 2 worker processes (the dask extra, in the
    dev dependencies) equals the process pool's, scenario by scenario."""
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):  # fmt: skip
        env = en.run_envelope(spec, lib, SCENARIOS[:2], executor=client.get_executor(),
                              duration_s=3.0)  # fmt: skip
    assert [_outcome(r) for r in env.results] == [_outcome(r) for r in sweep.results[:2]]


def test_plot(spec, sweep, tmp_path):
    path = en.plot_envelope(spec, sweep, tmp_path / "env.png")
    assert path.stat().st_size > 10_000


def test_a_case_whose_law_alone_lives_beyond_tau_max_is_not_a_regression():
    def result(converged, alone, saturated):
        return en.ScenarioResult(en.Scenario(), converged, False, True, 0.0, 0.0, 0.0, 0.0,
                                 converged_without_limits=alone,
                                 saturated_fraction_without_limits=saturated)  # fmt: skip

    transient, beyond = result(False, True, 0.01), result(False, True, 0.4)
    rows = [transient, beyond, result(True, None, float("nan")), result(False, False, 0.0)]
    assert en.limits_regressions(rows) == [transient]


@pytest.mark.parametrize(("grid", "runs"), [("default", 120), ("full", 200)])
def test_verify_cli_runs_the_chosen_grid(monkeypatch, grid, runs):
    import phforce.check.report as verify_report
    import phforce.check.verify as verify_module
    from phforce.apps.cli import main

    seen = {}

    def fake_verify(spec, opts, console):
        seen["scenarios"] = opts.envelope_scenarios
        return {"passed": True}

    monkeypatch.setattr(verify_module, "run_verify", fake_verify)
    monkeypatch.setattr(verify_report, "print_summary", lambda doc, console: None)
    assert main(["verify", "planar_elbow", "--envelope", grid]) == 0
    assert len(seen["scenarios"]) == runs
