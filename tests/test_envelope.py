"""Robustness envelope: small sweeps on 2 processes, pluggable executors, the plot."""

from __future__ import annotations

import importlib.util
from concurrent.futures import ThreadPoolExecutor

import pytest

from phforce import envelope as en
from phforce.errors import PhforceError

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
    assert stiff.diverged and not stiff.converged
    assert not far.reachable and not far.converged and "out of reach" in far.message
    assert delayed.diverged
    assert [r.scenario for r in sweep.results] == SCENARIOS


def test_any_executor_with_submit_gives_the_same_results(spec, lib, sweep):
    serial = en.run_envelope(spec, lib, SCENARIOS[:2], executor=en.SerialExecutor(),
                             duration_s=3.0)
    with ThreadPoolExecutor(max_workers=1) as pool:
        threaded = en.run_envelope(spec, lib, SCENARIOS[:1], executor=pool, duration_s=3.0)
    for a, b in zip([*serial.results, *threaded.results], [*sweep.results[:2], sweep.results[0]],
                    strict=True):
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


@pytest.mark.skipif(importlib.util.find_spec("distributed") is not None, reason="dask installed")
def test_cluster_executors_are_optional_extras():
    with pytest.raises(PhforceError, match=r"phforce\[dask\]"):
        en.make_executor("dask")
    with pytest.raises(PhforceError, match="unknown executor"):
        en.make_executor("slurm")


def test_plot(spec, sweep, tmp_path):
    path = en.plot_envelope(spec, sweep, tmp_path / "env.png")
    assert path.stat().st_size > 10_000
