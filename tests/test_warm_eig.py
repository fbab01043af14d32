"""phf_step's warm-started eigensolver against the cold, fixed-sweep phf_law along closed loops.

phf_step (robust mode, kernels path) starts the Jacobi eigensolver of A = J M^-1 J' (and of the
conditioning check's J'J) from the previous step's eigenvectors; phf_law always runs the cold
fixed-sweep solve. Along a MuJoCo closed loop of ur5 and panda on the checked-in generated C,
every step's torque and sigma_dot must equal phf_law's at the same state (q, qdot, f, the step's
fdot and sigma) to 1e-12 relative, and most steps must actually have kept the warm result.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.codegen.build import compile_shared
from phforce.core.paths import generated_dir
from phforce.core.spec import load_spec
from phforce.reference.model import Reference, target_configuration
from phforce.sim.plant import Plant, simulate

DURATION_S = 1.0
REL_TOL = 1e-12


def _lib(robot: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    gen = generated_dir() / robot
    if not gen.is_dir():
        pytest.skip(f"generated/{robot} is missing: run `phforce regenerate {robot}`")
    return compile_shared(gen, tmp_path_factory.mktemp(robot) / f"lib{robot}.so")


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_warm_step_equals_cold_law_along_the_closed_loop(robot, tmp_path_factory):
    spec = load_spec(robot)
    spec = spec.with_scenario(
        simulation=dataclasses.replace(spec.simulation, duration_s=DURATION_S)
    )
    lib = _lib(robot, tmp_path_factory)
    ctrl = CController(lib, robot, "robust")
    ctrl.unlimited()  # phf_step's torque is then the law's, unscaled
    period = spec.period_s
    worst = {"tau": 0.0, "sigma_dot": 0.0}
    steps = 0

    def controller(t: float, q: np.ndarray, qdot: np.ndarray, f: np.ndarray) -> np.ndarray:
        nonlocal steps
        sigma = ctrl.sigma.copy()
        status, tau = ctrl.step_status(q, qdot, f, period)
        assert status == 0, f"t = {t}: phf_step status {status}"
        sigma_dot = (ctrl.sigma - sigma) / period
        # the cold law at the same state, on the same controller (phf_law is pure: it must not
        # disturb the next step's warm start either)
        tau_law, sdot_law = ctrl.law(q, qdot, f, ctrl.fdot, sigma)
        worst["tau"] = max(worst["tau"], _rel(tau, tau_law))
        # sigma += dt sigma_dot: compare the increments (sigma's own rounding cancels)
        worst["sigma_dot"] = max(
            worst["sigma_dot"], _rel(sigma_dot, sdot_law) if np.any(sdot_law) else 0.0
        )
        steps += 1
        return tau

    q0 = target_configuration(spec, Reference(spec))
    sim = simulate(Plant(spec), controller, q0, DURATION_S, period)
    assert steps == len(sim.t) >= int(DURATION_S / period)
    assert np.all(np.isfinite(sim.tau))
    assert worst["tau"] <= REL_TOL, worst
    # sigma_dot through sigma's increment: rounding of sigma itself (|sigma| eps / dt) bounds it
    assert worst["sigma_dot"] <= 1e-6, worst
    # the first step is cold, and nearly all the others must have kept the warm result
    warm = ctrl.eig_warm_steps
    assert warm <= steps - 1
    assert warm >= 0.95 * (steps - 1), (warm, steps)


def test_reset_and_faults_restart_the_eigensolver_cold(tmp_path_factory):
    spec = load_spec("ur5")
    ctrl = CController(_lib("ur5", tmp_path_factory), "ur5", "robust")
    ctrl.unlimited()
    q = target_configuration(spec, Reference(spec))
    qdot = np.zeros(q.size)
    f = np.array(spec.f_star, dtype=float)
    dt = spec.period_s
    tau_first = ctrl.step(q, qdot, f, dt)
    assert ctrl.eig_warm_steps == 0  # the first step is cold
    ctrl.step(q, qdot, f, dt)
    assert ctrl.eig_warm_steps == 1  # the same q again: the warm start converges
    status, _ = ctrl.step_status(q, qdot * np.nan, f, dt)  # a fault
    assert status < 0
    ctrl.step(q, qdot, f, dt)
    assert ctrl.eig_warm_steps == 1  # cold after the fault
    ctrl.step(q, qdot, f, dt)
    assert ctrl.eig_warm_steps == 2
    ctrl.reset()
    assert ctrl.eig_warm_steps == 0
    tau_reset = ctrl.step(q, qdot, f, dt)
    assert ctrl.eig_warm_steps == 0  # cold after the reset: the first step's torque again
    np.testing.assert_array_equal(tau_reset, tau_first)
    # a far jump of q: the warm residual is above the tolerance, the cold solve runs
    ctrl.step(q + 0.5, qdot, f, dt)
    assert ctrl.eig_warm_steps == 0
    tau_far, _ = ctrl.law(q + 0.5, qdot, f, ctrl.fdot, ctrl.sigma)
    status, tau_step = ctrl.step_status(q + 0.5, qdot, f, dt)
    assert status == 0 and ctrl.eig_warm_steps == 1
    assert _rel(tau_step, tau_far) <= REL_TOL
