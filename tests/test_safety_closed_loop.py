"""The step as shipped on a lightly damped plant: planar_elbow's links with B = diag(0.5, 0.5),
the 300 N/m chain anchored outside the reach, a 4 ms servo, d = 2 N and a (15, 10) N push for
0.1 s (tests/specs/planar_elbow_light.toml). The robust law converges without limits; with the
default limits (the URDF's 200 N m bound, no rate limit) phf_step must converge as well."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from phforce.core.spec import load_spec
from phforce.sim.metrics import run_metrics
from phforce.sim.simulate import run

SPEC = Path(__file__).parent / "specs" / "planar_elbow_light.toml"


@pytest.fixture(scope="module")
def light():
    return load_spec(SPEC)


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    return tmp_path_factory.mktemp("light")


def test_the_spec_keeps_the_default_limits(light):
    assert light.safety.tau_max == (200.0, 200.0)  # the URDF's effort
    assert light.safety.tau_rate_max == (np.inf, np.inf)


@pytest.mark.parametrize("limits", [False, True])
def test_robust_law_converges_after_the_push(light, build, limits):
    sim = run(light, "robust", "c", build, limits=limits)
    m = run_metrics(light, sim)
    band = 0.01 * float(np.linalg.norm(light.f_star))
    assert m.force_error_final_N < band
    assert m.recovery_time_s is not None and m.recovery_time_s < 3.0
    if limits:  # the law asks for about 550 N m during the push: the bound acts
        assert np.max(np.abs(sim.tau)) == pytest.approx(200.0, abs=1e-9)
