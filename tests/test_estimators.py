"""Force-rate estimators (Appendix C): the C runtime matches the NumPy references, and each
estimates the force rate of a nonlinear chain under sensor noise."""

from __future__ import annotations

import numpy as np
import pytest

from phforce.binding.estimators import CEstimator
from phforce.core.errors import PhforceError
from phforce.reference.estimators import EstimatorConfig, make_estimator

DT = 0.004
CONFIGS = {
    "secant": EstimatorConfig(kind="secant", cutoff_hz=20.0),
    "broyden": EstimatorConfig(kind="broyden", gamma=0.2, dr_reg=1e-4, stiffness0=(100.0,)),
    "gradient": EstimatorConfig(kind="gradient", k_eta=0.5, w_reg=1e-4),
}


def recorded(seed: int = 0, noise: float = 0.05):
    """A Fig. 8-like sequence: r moves on two sines; f of a cubic chain plus sensor noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 10.0, DT)
    r = 0.3 + 0.05 * np.sin(2 * np.pi * 0.3 * t) + 0.02 * np.sin(2 * np.pi * 1.1 * t)
    rdot = 0.05 * 2 * np.pi * 0.3 * np.cos(2 * np.pi * 0.3 * t) + 0.02 * 2 * np.pi * 1.1 * np.cos(
        2 * np.pi * 1.1 * t
    )
    dl = r - 0.25
    f = 300 * dl + 2000 * dl**3 + rng.normal(0, noise, t.size)
    fdot_true = (300 + 6000 * dl**2) * rdot
    return t, r, rdot, f, fdot_true


def run(est, r, rdot, f):
    return np.array(
        [est.update(f[i : i + 1], r[i : i + 1], rdot[i : i + 1], DT)[0] for i in range(r.size)]
    )


@pytest.mark.parametrize("kind", sorted(CONFIGS))
def test_c_matches_numpy_reference(kind, lib):
    _, r, rdot, f, _ = recorded()
    ref = run(make_estimator(CONFIGS[kind]), r, rdot, f)
    c = run(CEstimator(lib, CONFIGS[kind]), r, rdot, f)
    assert np.max(np.abs(c - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("kind", sorted(CONFIGS))
def test_estimate_tracks_true_rate_under_noise(kind, lib):
    t, r, rdot, f, true = recorded(seed=1)
    est = run(CEstimator(lib, CONFIGS[kind]), r, rdot, f)
    late = t > 2.0
    rms_err = np.sqrt(np.mean((est - true)[late] ** 2))
    rms_true = np.sqrt(np.mean(true[late] ** 2))
    assert rms_err < 0.3 * rms_true, (kind, rms_err, rms_true)


def test_unregularised_broyden_is_worse_under_noise(lib):
    """The guard matters: a near-zero regulariser lets noise through the small dr steps."""
    t, r, rdot, f, true = recorded(seed=2)
    good = run(CEstimator(lib, CONFIGS["broyden"]), r, rdot, f)
    bad_cfg = EstimatorConfig(kind="broyden", gamma=0.2, dr_reg=1e-12, stiffness0=(100.0,))
    bad = run(CEstimator(lib, bad_cfg), r, rdot, f)
    late = t > 2.0
    err = lambda e: np.sqrt(np.mean((e - true)[late] ** 2))  # noqa: E731
    assert err(bad) > 3 * err(good)


def test_rejects_bad_config_and_nonfinite_input(lib):
    with pytest.raises(PhforceError):
        CEstimator(lib, EstimatorConfig(kind="broyden", gamma=1.5))
    est = CEstimator(lib, CONFIGS["secant"])
    est.update(np.array([1.0]), np.array([0.3]), np.array([0.0]), DT)
    with pytest.raises(PhforceError, match="-3"):
        est.update(np.array([np.nan]), np.array([0.3]), np.array([0.0]), DT)
