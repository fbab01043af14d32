"""The shipped arms at a 4 ms servo period with the gains `phforce tune --period 0.004` found
(tests/specs/<arm>_4ms.toml): both laws stable in the sampled-data study, the robust law within
1 % of f* in closed loop with the push, the standard law at its bias d / (kf + 1) (eq 23)."""

from __future__ import annotations

from pathlib import Path

import pytest
from rich.console import Console

from phforce.check.discrete import decreasing, simulate_storage
from phforce.core.spec import load_spec
from phforce.sim.metrics import run_metrics
from phforce.sim.simulate import run
from phforce.toolchain.pipeline import cached_build

SPECS = Path(__file__).resolve().parent / "specs"
ARMS = ["jaco2_4ms", "ur5_4ms"]


@pytest.fixture(scope="module", params=ARMS)
def tuned(request, tmp_path_factory):
    spec = load_spec(SPECS / f"{request.param}.toml")
    assert spec.period_s == 0.004
    out = tmp_path_factory.mktemp(request.param)
    return spec, cached_build(spec, out).library


@pytest.mark.parametrize("law", ["standard", "robust"])
def test_both_laws_are_stable_at_4_ms(tuned, law):
    spec, lib = tuned
    traj = simulate_storage(spec, lib, law, spec.period_s, 2.0)
    assert not traj.diverged and decreasing(traj), traj.message


def test_closed_loop_at_4_ms(tuned):
    spec, lib = tuned
    quiet = Console(quiet=True)
    robust = run_metrics(spec, run(spec, "robust", "c", lib.parent, console=quiet))
    assert robust.force_error_final_N <= 0.01 * spec.f_star[0], robust
    assert robust.recovery_time_s is not None and robust.recovery_time_s < 3.0, robust
    standard = run_metrics(spec, run(spec, "standard", "c", lib.parent, console=quiet))
    bias = spec.simulation.force_offset[0] / (spec.gains.kf + 1)
    assert standard.force_error_final_N == pytest.approx(bias, rel=0.05), standard
