"""`phforce demo` end to end: goals met, the documented JSON keys written, the plot made."""

from __future__ import annotations

import json

from phforce.cli import main


def test_demo_writes_json_and_plot(tmp_path):
    out = tmp_path / "demo"
    js = tmp_path / "demo.json"
    code = main(["demo", "--out", str(out), "--json", str(js), "--samples", "200"])
    doc = json.loads(js.read_text())
    assert code == 0, doc["goals"]
    for key in ("force_error_final_N",):
        assert key in doc["standard"] and key in doc["robust"]
    for key in ("angle_error_final_deg", "recovery_time_s"):
        assert key in doc["robust"]
    assert doc["c_vs_numpy_max_rel"] <= 1e-8
    assert set(doc["proof_checks"]) >= {"cskew_skew", "TT_minus_A", "xdot_minus_T_pi",
                                        "KE_minus_half_pi_sq", "closed_loop_residual",
                                        "max_eig_symQ"}
    assert doc["wall_s"] > 0
    assert all(doc["symbolic_proofs"].values()) and doc["symbolic_proofs"]
    assert (out / "planar_elbow_force_error.png").stat().st_size > 10_000
    assert doc["emitted_matches_generated"]
