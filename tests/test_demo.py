"""`phforce demo` end to end: goals met, the documented JSON keys written, the plot made; a user's
spec (not a shipped robot) runs too, with the generated/ goal skipped."""

from __future__ import annotations

import json
import shutil

from conftest import copy_spec

from phforce.apps.cli import main
from phforce.apps.demo import compare_with_generated
from phforce.core.paths import generated_dir
from phforce.core.spec import load_spec


def test_demo_writes_json_and_plot(tmp_path):
    out = tmp_path / "demo"
    js = tmp_path / "demo.json"
    code = main(["demo", "--out", str(out), "--json", str(js), "--samples", "200"])
    doc = json.loads(js.read_text())
    assert code == 0, doc["goals"]
    assert doc["schema_version"] == 1
    for key in ("force_error_final_N",):
        assert key in doc["standard"] and key in doc["robust"]
    for key in ("angle_error_final_deg", "recovery_time_s"):
        assert key in doc["robust"]
    assert doc["c_vs_numpy_max_rel"] <= 1e-8
    assert set(doc["proof_checks"]) >= {
        "cskew_skew",
        "TT_minus_A",
        "xdot_minus_T_pi",
        "KE_minus_half_pi_sq",
        "closed_loop_residual",
        "max_eig_symQ",
    }
    assert doc["wall_s"] > 0
    assert all(doc["symbolic_proofs"].values()) and doc["symbolic_proofs"]
    assert (out / "planar_elbow_force_error.png").stat().st_size > 10_000
    assert doc["emitted_matches_generated"]
    assert doc["goals"]["emitted C equals generated/"] and doc["goals_skipped"] == {}


def test_demo_runs_a_users_spec(tmp_path, capsys):
    path = copy_spec(tmp_path / "spec")
    out, js = tmp_path / "demo", tmp_path / "demo.json"
    code = main(
        ["demo", "--robot", str(path), "--out", str(out), "--json", str(js), "--samples", "50"]
    )
    doc = json.loads(js.read_text())
    assert code == 0, doc["goals"]
    assert "generated/ goal: skipped (my_elbow is not a shipped robot)" in capsys.readouterr().out
    assert doc["robot"] == "my_elbow" and doc["emitted_matches_generated"] is None
    goal = "emitted C equals generated/"
    assert doc["goals_skipped"] == {goal: "my_elbow is not a shipped robot"}
    assert goal not in doc["goals"]
    assert doc["robust"]["force_error_final_N"] <= 0.1
    assert (out / "my_elbow_force_error.png").is_file()


def test_the_generated_goal_applies_to_shipped_specs_only(spec, tmp_path):
    shipped = generated_dir() / "planar_elbow"
    assert compare_with_generated(spec, shipped, shipped).matches is True
    edited = tmp_path / "edited"
    shutil.copytree(shipped, edited)
    (edited / "planar_elbow_laws.c").write_text("/* edited */\n")
    res = compare_with_generated(spec, edited, shipped)
    assert res.applies and res.matches is False and res.diff == ("planar_elbow_laws.c",)
    assert compare_with_generated(spec, edited, tmp_path / "none").diff == ("(missing)",)
    # the same name from another file is a user's spec: generated/planar_elbow is not its C
    same_name = load_spec(copy_spec(tmp_path / "spec", name="planar_elbow"))
    res = compare_with_generated(same_name, edited, shipped)
    assert not res.applies and res.matches is None
    assert res.reason == "planar_elbow is not a shipped robot"
