"""`phforce simulate`: the C and NumPy backends give the same closed loop; plot and JSON written."""

from __future__ import annotations

import json

import numpy as np

from phforce.apps.cli import main
from phforce.sim.simulate import run
from tests.conftest import copy_spec


def test_c_and_numpy_backends_agree(spec, tmp_path):
    c = run(spec, "robust", "c", tmp_path / "build", duration_s=1.5, limits=False)
    n = run(spec, "robust", "numpy", tmp_path / "build", duration_s=1.5)
    assert c.t.size == n.t.size
    np.testing.assert_allclose(c.tau, n.tau, rtol=1e-7, atol=1e-9 * np.abs(n.tau).max())
    np.testing.assert_allclose(c.f, n.f, rtol=1e-9, atol=1e-9)


def test_cli_writes_plot_and_json(tmp_path):
    plot, js = tmp_path / "run.png", tmp_path / "run.json"
    code = main(
        [
            "simulate",
            "planar_elbow",
            "--controller",
            "standard",
            "--backend",
            "numpy",
            "--duration",
            "1",
            "--plot",
            str(plot),
            "--json",
            str(js),
        ]
    )
    assert code == 0
    doc = json.loads(js.read_text())
    assert doc["schema_version"] == 1
    assert doc["controller"] == "standard" and doc["backend"] == "numpy"
    assert doc["samples"] == 250
    assert doc["metrics"]["force_error_final_N"] >= 0
    assert plot.stat().st_size > 10_000


def test_cli_rejects_bad_duration(capsys):
    assert main(["simulate", "planar_elbow", "--backend", "numpy", "--duration", "-1"]) == 2
    assert "--duration must be > 0" in capsys.readouterr().err


def test_a_fault_is_an_outcome_and_the_loop_goes_on(tmp_path, capsys):
    # a sensor range below the push's force: phf_step faults (PHF_ERR_FORCE_RANGE) during it
    path = copy_spec(tmp_path / "spec", edits={
        "force_range_N = [80.0]": "force_range_N = [12.0]",
        "push_time_s = 10.0": "push_time_s = 1.0",
    })  # fmt: skip
    js = tmp_path / "run.json"
    code = main(["simulate", str(path), "--duration", "3", "--out", str(tmp_path / "build"),
                 "--json", str(js)])  # fmt: skip
    assert code == 1
    assert "goal missed: phf_step faulted" in capsys.readouterr().out
    doc = json.loads(js.read_text())
    faults = doc["faults"]
    assert doc["passed"] is False and doc["samples"] == 750  # the run went on to the end
    assert faults["faults"] > 0 and faults["counts"]["PHF_ERR_FORCE_RANGE"] > 0
    assert faults["first_fault_status"] == "PHF_ERR_FORCE_RANGE"
    assert 1.0 <= faults["first_fault_time_s"] < 1.2  # during or just after the push


def test_a_run_without_faults_says_so(tmp_path):
    js = tmp_path / "run.json"
    assert main(["simulate", "planar_elbow", "--duration", "0.2", "--out",
                 str(tmp_path / "build"), "--json", str(js)]) == 0  # fmt: skip
    doc = json.loads(js.read_text())
    assert doc["passed"] is True and doc["faults"]["faults"] == 0
    assert doc["faults"]["first_fault_time_s"] is None
