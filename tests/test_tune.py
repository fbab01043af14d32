"""``phforce tune``: the greedy gain search and the spec rewrite."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys

import pytest

from phforce.apps.tune import MARGIN_TARGET, Trial, _set_key, tune, with_gains
from phforce.core.spec import ROBOTS_DIR, Gains, load_spec


def test_set_key_keeps_comments_and_other_tables():
    text = "[gains]\nkf = 25.0   # force gain\nks = 500\n\n[servo]\nperiod_s = 0.001\n"
    out = _set_key(_set_key(text, "gains", "kf", 5.0), "servo", "period_s", 0.004)
    assert "kf = 5.0   # force gain\n" in out and "period_s = 0.004\n" in out
    assert "ks = 500\n" in out
    assert _set_key(text, "gains", "ksigma", 2.0).startswith("[gains]\nksigma = 2.0\n")


def test_margin_is_the_weaker_law():
    g = Gains(1.0, 1.0, 1.0, 1.0)
    assert Trial("x", g, 0.008, 0.004, 0.002).margin == 2.0
    assert Trial("x", g, None, 0.004, 0.002).margin == 0.0


def test_with_gains_keeps_the_physics_step_a_divisor():
    spec = load_spec("planar_elbow")
    sp = with_gains(spec, spec.gains, 0.0025)
    ratio = sp.period_s / sp.simulation.physics_dt_s
    assert abs(ratio - round(ratio)) < 1e-9 and sp.simulation.physics_dt_s <= 1e-3


@pytest.fixture(scope="module")
def planar_lib(tmp_path_factory):
    from phforce.toolchain.pipeline import cached_build

    spec = load_spec("planar_elbow")
    return spec, cached_build(spec, tmp_path_factory.mktemp("tune")).library


def test_tune_softens_an_unstable_loop(planar_lib):
    spec, lib = planar_lib
    # a force gain too stiff for a 4 ms hold: the search moves to softer, stabler gains
    stiff = dataclasses.replace(spec, gains=dataclasses.replace(spec.gains, kf=100.0))
    result = tune(stiff, lib, period_s=0.004, max_steps=1, horizon_s=1.0)
    first, chosen = result.trials[0], result.chosen
    assert first.margin < MARGIN_TARGET
    assert len(result.trials) == 1 + 3  # the spec's gains, then each move once
    assert chosen is not first and chosen.score > first.score
    assert (chosen.gains.kf, chosen.gains.ks) < (100.0, spec.gains.ks) or chosen.gains.kpi > 0.05
    assert result.force_error_final_N is not None


def test_cli_tune_writes_the_spec(tmp_path):
    shutil.copy(ROBOTS_DIR / "planar_elbow" / "planar_elbow.urdf", tmp_path)
    path = tmp_path / "planar_elbow.toml"
    text = (ROBOTS_DIR / "planar_elbow" / "planar_elbow.toml").read_text()
    path.write_text(text.replace("kf = 25.0", "kf = 20.0"))
    proc = subprocess.run(
        [sys.executable, "-m", "phforce.apps.cli", "tune", str(path), "--period", "0.004",
         "--write", "--max-steps", "0",
         "--json", str(tmp_path / "t.json"), "--out", str(tmp_path / "build")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads((tmp_path / "t.json").read_text())
    tuned = load_spec(path)
    assert tuned.period_s == 0.004
    assert tuned.gains.kf == doc["chosen"]["gains"]["kf"] == 20.0
    assert len(doc["trials"]) == 1 and doc["chosen"]["margin"] >= 1.0
    assert "phforce tune" in proc.stdout and doc["force_goal_met"]


def test_rotation_move_and_ks_literal():
    from phforce.apps.tune import _soften_rotations, ks_literal

    g = Gains(25.0, 500.0, 0.05, 25.0)
    free = ("x", "y", "rx", "ry", "rz")
    soft = _soften_rotations(g, (False, False, True, True, True))
    assert soft.ks_free(5) == (500.0, 500.0, 125.0, 125.0, 125.0)
    assert ks_literal(soft, free) == "{ position = 500.0, rotation = 125.0 }"
    assert ks_literal(g, free) == "500.0"
    assert _soften_rotations(g, (True,)) == g  # only rotations: ks / 4 does it


def test_ties_go_to_the_stiffer_gains():
    g = Gains(6.25, 500.0, 0.05, 25.0)
    soft_all = Trial("ks / 4", dataclasses.replace(g, ks=125.0), 0.0095, 0.0165, 0.004)
    rot = dataclasses.replace(g, ks_weights=(1.0, 1.0, 0.0625, 0.0625, 0.0625))
    soft_rot = Trial("ks rot / 4", rot, 0.0095, 0.0165, 0.004)
    assert max([soft_all, soft_rot], key=lambda t: t.score) is soft_rot
