"""The cylindrical task kind on a 3-DOF arm: spec keys, the CasADi kernels against the NumPy
reference, the reference against finite differences, its batch form, the MuJoCo plant's
measurement and environment, and (radius or height constrained) derive, compile, the closed loop
and verify's proof checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_task_derivatives_match_finite_differences
from rich.console import Console
from test_tasks import _k0, _kda, arm3_spec_text, arm3_urdf, write

from phforce.check import proofcheck as pc
from phforce.check.verify import VerifyOptions, run_verify
from phforce.core.errors import PhforceError, SpecError
from phforce.core.spec import check_against_urdf, load_spec
from phforce.derive.general import derive_kernels
from phforce.reference.batch import reference_batch
from phforce.reference.model import Reference
from phforce.sim.metrics import run_metrics
from phforce.sim.plant import Plant, environment_kind
from phforce.sim.simulate import run

ANCHOR = (0.1, 0.05, 0.0)
#: (radius, angle, height) of the tool at the arm3 spec's seed about ANCHOR's z axis
#: (Reference.task at q_seed, rounded).
SEED_X = {"radius": 0.3327, "angle": 0.4392, "height": 0.4194}
F_STAR, STIFFNESS = 5.0, 2000.0


def cylinder_text(urdf: Path, constrained: str, plane: str = "xy") -> str:
    """The arm3 spec with a cylindrical task, ``constrained`` held by a spring whose target
    stretch f*/k puts x* at the seed, and a calibration error d = 2 N."""
    free = [c for c in ("radius", "angle", "height") if c != constrained]
    s = ", ".join(str(SEED_X[c]) for c in free)
    rest = SEED_X[constrained] - F_STAR / STIFFNESS
    task = (
        f'[task]\ntype = "cylindrical"\nanchor = {list(ANCHOR)}\nplane = "{plane}"\n'
        f'constrained = ["{constrained}"]'
    )
    return arm3_spec_text(urdf, task, f"f = [{F_STAR}]\ns = [{s}]") + (
        f"[environment]\nstiffness = {STIFFNESS}\nrest_length = {rest}\n"
        "[simulation]\nduration_s = 4.0\nphysics_dt_s = 0.001\nforce_offset = [2.0]\n"
    )


@pytest.fixture(scope="module")
def urdf(tmp_path_factory):
    return arm3_urdf(tmp_path_factory.mktemp("cyl"))


@pytest.fixture(scope="module", params=["radius", "height"])
def spec(request, urdf, tmp_path_factory):
    path = write(tmp_path_factory.mktemp(request.param), cylinder_text(urdf, request.param))
    return load_spec(path)


def test_spec_keys_and_layout(spec, urdf, tmp_path):
    check_against_urdf(spec)
    t = spec.task
    assert t.kind == "cylindrical" and t.coordinates == ("radius", "angle", "height")
    assert t.anchor == ANCHOR and t.plane == "xy" and spec.m == 1
    assert t.free == tuple(c for c in t.coordinates if c != t.constrained[0])
    text = cylinder_text(urdf, "radius")
    for bad, field in (
        (text.replace("anchor = [0.1, 0.05, 0.0]\n", ""), "task.anchor"),
        (text.replace('plane = "xy"', 'plane = "xz"'), "task.plane"),
        (text.replace('plane = "xy"', 'axes = ["x"]'), "task.axes"),
        (text.replace('["radius"]', '["distance"]'), "task.constrained"),
    ):
        with pytest.raises(SpecError) as info:
            load_spec(write(tmp_path, bad))
        assert info.value.field == field


def test_the_seed_coordinates_are_the_targets(spec):
    x = Reference(spec).task(np.array(spec.q_seed))[0]
    want = dict(zip(spec.task.names, x, strict=True))
    assert all(abs(want[c] - SEED_X[c]) < 1e-4 for c in SEED_X)


def test_kernels_match_the_reference(spec):
    """CasADi's chart (k0: x, J; kda: dJ[u]) against the NumPy chart at 15 configurations."""
    ref = Reference(spec)
    f = derive_kernels(spec).functions()
    rng = np.random.default_rng(11)
    for _ in range(15):
        q = rng.uniform(spec.q_min, spec.q_max)
        x, J, _, _ = (np.array(v) for v in _k0(f, q))
        xr, Jr, dJr = ref.task(q)
        np.testing.assert_allclose(x.ravel(), xr, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, Jr, rtol=0, atol=1e-12)
        u = rng.normal(size=spec.n)
        gj, gm = rng.normal(size=(spec.n, spec.n)), rng.normal(size=(spec.n, spec.n))
        dju = np.array(_kda(f, q, u, gj, gm)[0])
        np.testing.assert_allclose(dju, np.einsum("abj,j->ab", dJr, u), rtol=0, atol=1e-11)


def test_reference_derivatives_match_finite_differences(spec):
    ref = Reference(spec)
    assert_task_derivatives_match_finite_differences(spec, ref)


def test_batch_form_equals_the_per_sample_reference(spec):
    ref = Reference(spec)
    states = pc.sample_batch(spec, 20, seed=3)
    bt = reference_batch(ref, states.q, states.qdot)
    for i in range(0, 20, 3):
        t = ref.terms(states.q[i], states.qdot[i])
        for name in ("x", "J", "dJ", "T", "C_skew"):
            want = getattr(t, name)
            np.testing.assert_allclose(
                getattr(bt, name)[i], want, rtol=1e-10, atol=1e-10 * np.abs(want).max()
            )


def test_plant_measures_the_reference_coordinates(spec):
    plant = Plant(spec)
    assert environment_kind(spec) == "axis"
    ref = Reference(spec)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(spec.q_min, spec.q_max)
        plant.reset(q)
        np.testing.assert_allclose(plant.task_coordinates(), ref.task(q)[0], atol=1e-9)


def test_an_angle_spring_is_refused(urdf, tmp_path):
    text = cylinder_text(urdf, "radius").replace('["radius"]', '["angle"]')
    text = text.replace("s = [0.4392, 0.4194]", "s = [0.3327, 0.4194]")
    spec = load_spec(write(tmp_path, text))
    with pytest.raises(PhforceError, match="radius, height"):
        environment_kind(spec)


def test_closed_loop_and_proof_checks(spec, tmp_path):
    """The compiled robust law holds f* within 1 % against a 2 N calibration error in MuJoCo,
    and verify's proof checks pass on the compiled controller."""
    sim = run(spec, "robust", "c", tmp_path / "build", console=Console(quiet=True))
    metrics = run_metrics(spec, sim)
    assert metrics.force_error_final_N <= 0.01 * F_STAR, metrics
    assert math.isfinite(float(np.max(np.abs(sim.x))))
    lib = next((tmp_path / "build").rglob("libarm3.so"))
    opts = VerifyOptions(
        samples=300,
        lib=lib,
        out_dir=tmp_path / "verify",
        skip=frozenset({"symbolic", "audit", "discrete", "envelope"}),
    )
    doc = run_verify(spec, opts, Console(quiet=True))
    assert doc["passed"], doc["failed"]
    assert doc["checks"], "the proof checks did not run"
