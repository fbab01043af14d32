"""phf_step's conditioning check for n > 2 (controller.c, cond2_jacobi) on the checked-in UR5:
the reported cond_J is the 2-norm condition number of J (to 1e-10 up to cond 1e3, relative
eps cond^2 beyond) and never below it (an upper bound by Weyl's inequality), the limit refuses
exactly the poses above cond_J_max, and the stretched elbow is refused."""

from __future__ import annotations

import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.codegen.build import compile_shared
from phforce.core.errors import PhforceError
from phforce.core.paths import generated_dir
from phforce.core.spec import load_spec

SINGULAR = -6


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    spec = load_spec("ur5")
    lib = compile_shared(generated_dir() / "ur5", tmp_path_factory.mktemp("ur5c") / "libur5.so")
    return spec, lib


def _poses(spec, count, seed=0):
    """Workspace poses, and poses driven towards the elbow singularity (q3 -> 0)."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        q = rng.uniform(spec.q_min, spec.q_max)
        if k % 2:
            q[2] = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-4.0, -0.5)
        yield q


def test_cond_J_is_the_2_norm_condition_number(ur5):
    spec, lib = ur5
    ctl = CController(lib, spec.name, "robust")
    ctl.unlimited()  # cond_J_max = inf: every pose reaches the check and reports its cond
    checked = 0
    for q in _poses(spec, 400):
        try:
            J = ctl.terms(q, np.zeros(spec.n))["J"]
        except PhforceError:
            continue  # the law's own refusal near the singularity; cond is checked below
        ctl.step_status(q, np.zeros(spec.n), np.array(spec.f_star), spec.period_s)
        exact = np.linalg.cond(J)
        if exact > 1e5:
            continue
        # J'J squares the condition: relative rounding eps cond(J)^2 (1e-10 at cond_J_max 1e3)
        assert ctl.cond_J == pytest.approx(exact, rel=max(1e-10, 5e-16 * exact**2))
        # an upper bound, up to the rounding of G = J'J (relative eps cond(J)^2)
        assert ctl.cond_J >= exact * (1.0 - 1e-12 - 2.3e-16 * exact**2)
        checked += 1
    assert checked > 300


def test_the_limit_refuses_exactly_above_cond_J_max(ur5):
    spec, lib = ur5
    ctl = CController(lib, spec.name, "robust")
    bound = ctl.limits.cond_J_max
    above = below = 0
    for q in _poses(spec, 300, seed=1):
        ref = CController(lib, spec.name, "robust")
        ref.unlimited()
        ref.step_status(q, np.zeros(spec.n), np.array(spec.f_star), spec.period_s)
        cond = ref.cond_J
        status, tau = ctl.step_status(q, np.zeros(spec.n), np.array(spec.f_star), spec.period_s)
        assert np.all(np.isfinite(tau))
        if cond > bound * (1 + 1e-6):
            assert status == SINGULAR
            above += 1
        elif cond < bound * (1 - 1e-6):
            assert status != SINGULAR
            below += 1
    assert above > 20 and below > 20


def test_stretched_elbow_is_refused(ur5):
    spec, lib = ur5
    ctl = CController(lib, spec.name, "robust")
    q = np.array([0.0, -1.2, 0.0, -1.5, -1.5, 0.0])
    status, tau = ctl.step_status(q, np.zeros(6), np.array(spec.f_star), spec.period_s)
    assert status == SINGULAR and np.all(np.isfinite(tau))
    assert ctl.cond_J > 1e6
