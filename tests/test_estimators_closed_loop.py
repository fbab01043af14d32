"""The robust law with each runtime estimator (phf_step, not the true fdot) on the
nonlinear chain with 0.05 N force noise and the spec's 4 N calibration error reaches <= 1 % of f*
(mean over the last second); eq 47 without regularisation does not."""

from __future__ import annotations

import pytest

from phforce.apps.estimators_study import closed_loop, estimator_configs

DURATION_S = 8.0


@pytest.mark.parametrize("index", [0, 1, 2], ids=["secant", "broyden", "gradient"])
def test_robust_law_with_each_estimator(lib, spec, index):
    label, cfg = list(estimator_configs(spec).items())[index]
    res = closed_loop(spec, lib, label, cfg, duration_s=DURATION_S)
    assert res.diverged is None
    assert res.force_error_final_N <= 0.01 * spec.f_star[0], res
    assert res.angle_error_final_deg < 0.5


def test_unregularised_broyden_misses_the_band(lib, spec):
    label = "broyden, Gamma 0.2, unregularised"
    res = closed_loop(spec, lib, label, estimator_configs(spec)[label], duration_s=DURATION_S)
    assert res.force_error_final_N > 0.01 * spec.f_star[0]
