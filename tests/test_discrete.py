"""Sampled-data loop: the robust law is stable at the paper's 4 ms, long periods are not, the
storage functions are zero at their equilibria, and the bisection brackets the boundary."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phforce import discrete as ds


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
