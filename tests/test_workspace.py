"""Singularity scan of the declared joint regions (phforce.reference.workspace) and `phforce
workspace`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from phforce.apps.cli import main
from phforce.core.errors import CheckFailed
from phforce.core.spec import load_spec
from phforce.reference.workspace import check_workspace, sample_workspace, scan_workspace


@pytest.mark.parametrize("robot", ["ur5", "jaco2"])
def test_arm_workspaces_are_well_conditioned(robot):
    spec = load_spec(robot)
    report = check_workspace(spec, samples=200)
    assert report.samples == 200 and report.passed
    assert 5 < report.cond_J_min <= report.cond_J_median <= report.cond_J_max < 20
    assert report.sigma_min_J > 0.1 and report.sigma_min_geometric > 0.1
    assert report.cond_A_max > 100  # mixed units and a light wrist (method notes)
    lo, hi = np.array(spec.q_min), np.array(spec.q_max)
    assert np.all(lo <= report.q_cond_J_max) and np.all(report.q_cond_J_max <= hi)


def test_samples_include_seed_and_corners():
    spec = load_spec("planar_elbow")
    qs = sample_workspace(spec, 10, seed=1)
    assert qs.shape == (10, 2)
    np.testing.assert_array_equal(qs[0], spec.q_seed)
    corners = {tuple(q) for q in qs[1:5]}
    assert corners == {
        (a, b) for a in (spec.q_min[0], spec.q_max[0]) for b in (spec.q_min[1], spec.q_max[1])
    }
    np.testing.assert_array_equal(qs, sample_workspace(spec, 10, seed=1))


def test_a_region_through_the_wrist_singularity_fails():
    """UR5 with q5 = 0 in the region: wrist_1 and wrist_3 axes align, J loses rank."""
    spec = load_spec("ur5")
    q_min, q_max, seed = list(spec.q_min), list(spec.q_max), list(spec.q_seed)
    q_min[4], q_max[4], seed[4] = -0.3, 0.3, 0.0
    bad = spec.with_scenario(q_min=tuple(q_min), q_max=tuple(q_max), q_seed=tuple(seed))
    report = scan_workspace(bad, samples=20)
    assert not report.passed and report.q_cond_J_max[4] == 0.0
    with pytest.raises(CheckFailed, match=r"cond\(J\) = .* at q = \[.*safety.cond_J_max"):
        check_workspace(bad, samples=20)


def test_cli_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "ws.json"
    assert main(["workspace", "jaco2", "--samples", "100", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "jaco2: cond(J)" in text and "sigma_min(J)" in text
    doc = json.loads(out.read_text())
    assert doc["schema_version"] == 1
    assert doc["passed"] and doc["samples"] == 100 and doc["cond_J_max"] < doc["cond_J_limit"]
