"""The statement of docs/robots.md about the plant: with B = diag(0.5, 0.5) the standard law is
unstable at the 4 ms zero-order hold while the robust law is stable; the shipped B = diag(2, 2)
keeps both stable (tests/test_closed_loop.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phforce.core.errors import PhforceError
from phforce.reference.model import Reference, target_configuration
from phforce.sim.metrics import force_error, simulate_law
from phforce.toolchain.pipeline import build_robot


@pytest.fixture(scope="module")
def light(spec, tmp_path_factory):
    sim = dataclasses.replace(spec.simulation, duration_s=6.0, push_time_s=0.0, push_duration_s=0.0)
    variant = dataclasses.replace(spec, damping=((0.5, 0.0), (0.0, 0.5))).with_scenario(
        simulation=sim
    )
    build = build_robot(variant, tmp_path_factory.mktemp("light"))
    return variant, build.library


def test_standard_law_unstable_at_4ms_with_light_damping(light):
    variant, lib = light
    q0 = target_configuration(variant, Reference(variant))
    try:
        run = simulate_law(variant, lib, "standard", q0)
    except PhforceError:
        return  # diverged to non-finite: unstable
    err = force_error(variant, run)
    early, late = err[(run.t > 0.5) & (run.t < 1.5)].max(), err[run.t > 5.0].max()
    assert late > 10 * early and late > 1.0


def test_robust_law_stable_at_4ms_with_light_damping(light):
    variant, lib = light
    q0 = target_configuration(variant, Reference(variant))
    run = simulate_law(variant, lib, "robust", q0)
    err = force_error(variant, run)
    assert np.all(np.isfinite(err))
    assert err[run.t > 5.0].max() < 0.01 * variant.f_star[0]
