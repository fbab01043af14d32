"""The manifest's file digests: every reader of a generated folder (the build, verify) refuses a
folder whose files differ from the manifest, lack a listed file or are stale, with one line
naming the file; the build compiles only the files the manifest lists."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import copy_spec

from phforce.apps.cli import main
from phforce.check.verify import VerifyOptions, resolve_library
from phforce.codegen.build import compile_shared, exported_symbols
from phforce.codegen.manifest import check_generated, sha256_hex
from phforce.core.errors import IntegrityError
from phforce.core.paths import generated_dir
from phforce.core.spec import load_spec, shipped_robots

ONLY_GENERATED = ["--skip", "checks", "--skip", "casadi", "--skip", "symbolic", "--skip", "audit",
                  "--skip", "discrete", "--skip", "envelope"]  # fmt: skip


def copy_generated(tmp_path: Path, robot: str = "planar_elbow") -> Path:
    """A copy of the checked-in generated/<robot>."""
    return Path(shutil.copytree(generated_dir() / robot, tmp_path / "gen" / robot))


@pytest.mark.parametrize("robot", shipped_robots())
def test_the_manifest_lists_the_digest_of_every_other_file(robot):
    gen = generated_dir() / robot
    manifest = json.loads((gen / "manifest.json").read_text())
    others = sorted(p.name for p in gen.iterdir() if p.name != "manifest.json")
    assert sorted(manifest["sha256"]) == sorted(manifest["files"]) == others
    for name, digest in manifest["sha256"].items():
        assert sha256_hex((gen / name).read_bytes()) == digest
    assert set(check_generated(gen, load_spec(robot).digest())) == set(others)


def test_an_edited_file_is_refused_naming_it(tmp_path, capsys):
    gen = copy_generated(tmp_path)
    src = gen / "planar_elbow_laws.h"
    src.write_text(src.read_text() + "/* edited */\n")
    with pytest.raises(IntegrityError, match="planar_elbow_laws.h: content differs from manifest"):
        compile_shared(gen, tmp_path / "lib.so", opt="-O0")
    assert not (tmp_path / "lib.so").exists()
    code = main(["verify", "planar_elbow", "--generated", str(gen), "--out", str(tmp_path / "o"),
                 *ONLY_GENERATED])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and f"{src}: content differs from manifest.json" in err


def test_a_missing_listed_file_is_refused(tmp_path, capsys):
    gen = copy_generated(tmp_path)
    (gen / "spec.json").unlink()
    code = main(["verify", "planar_elbow", "--generated", str(gen), "--out", str(tmp_path / "o"),
                 *ONLY_GENERATED])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and f"{gen / 'spec.json'}: listed in manifest.json but missing" in err


def test_a_stamp_of_another_spec_is_refused(tmp_path):
    gen = copy_generated(tmp_path)
    manifest = gen / "manifest.json"
    doc = json.loads(manifest.read_text())
    doc["spec_sha256"] = "0" * 64
    manifest.write_text(json.dumps(doc))
    with pytest.raises(IntegrityError, match="planar_elbow_laws.c: its stamp names spec sha256"):
        check_generated(gen)


def test_a_stale_folder_is_refused(tmp_path, capsys):
    """--generated with a spec whose digest is not the one the folder was emitted for."""
    gen = copy_generated(tmp_path)
    edits = {"ks = 500.0": "ks = 400.0"}
    spec_path = copy_spec(tmp_path / "spec", name="planar_elbow", edits=edits)
    code = main(["verify", str(spec_path), "--generated", str(gen), "--out", str(tmp_path / "o"),
                 *ONLY_GENERATED])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and f"{gen / 'manifest.json'}: stale: stamped for spec sha256" in err


def test_a_stale_checked_in_folder_of_a_shipped_robot_is_refused(tmp_path, monkeypatch):
    """The shipped robot's spec changed without `phforce regenerate`: verify says so instead of
    verifying something else."""
    import phforce.check.verify as verify

    spec = load_spec(copy_spec(tmp_path / "spec", name="planar_elbow",
                               edits={"kf = 25.0": "kf = 20.0"}))  # fmt: skip
    monkeypatch.setattr(verify, "is_shipped", lambda _spec: True)
    with pytest.raises(IntegrityError, match="stale: .*phforce regenerate planar_elbow"):
        resolve_library(spec, VerifyOptions(out_dir=tmp_path / "o"), lambda _m: None)


def test_only_the_listed_files_are_compiled(tmp_path):
    """A stray .c is not compiled and a stray header does not shadow the runtime's."""
    gen = copy_generated(tmp_path)
    (gen / "stray.c").write_text('#error "stray.c was compiled"\nint stray_symbol;\n')
    (gen / "phforce.h").write_text('#error "the stray phforce.h was included"\n')
    lib = compile_shared(gen, tmp_path / "libplanar_elbow.so", opt="-O0")
    syms = exported_symbols(lib)
    assert "planar_elbow_model" in syms and "stray_symbol" not in syms


def test_a_crafted_manifest_cannot_name_a_file_outside_the_folder(tmp_path):
    gen = copy_generated(tmp_path)
    (tmp_path / "gen" / "outside.c").write_text("int outside;\n")
    manifest = gen / "manifest.json"
    doc = json.loads(manifest.read_text())
    doc["files"].append("../outside.c")
    doc["sha256"]["../outside.c"] = sha256_hex(b"int outside;\n")
    manifest.write_text(json.dumps(doc))
    with pytest.raises(IntegrityError, match="'../outside.c' is not a plain file name"):
        check_generated(gen)


def test_controller_shipped_refuses_a_stale_checked_in_folder(tmp_path, monkeypatch):
    """A coherent folder (stamps, manifest and digests agree) emitted for another spec digest."""
    import phforce
    import phforce.core.paths

    gen = copy_generated(tmp_path)
    manifest = json.loads((gen / "manifest.json").read_text())
    old, new = manifest["spec_sha256"], "1" * 64
    for name in manifest["files"]:
        path = gen / name
        path.write_text(path.read_text().replace(old, new))
        manifest["sha256"][name] = sha256_hex(path.read_bytes())
    manifest["spec_sha256"] = new
    (gen / "manifest.json").write_text(json.dumps(manifest))
    check_generated(gen)  # coherent in itself
    monkeypatch.setattr(phforce.core.paths, "generated_dir", lambda: gen.parent)
    with pytest.raises(IntegrityError, match="stale: .*phforce regenerate planar_elbow"):
        phforce.Controller.shipped("planar_elbow", out_dir=tmp_path / "o")
    assert not (tmp_path / "o").exists()


def _make_dry_run(gen: Path, build: Path) -> subprocess.CompletedProcess:
    """``make -n`` of examples/rt_loop with GEN = ``gen`` (the commands, nothing built)."""
    if shutil.which("make") is None:
        pytest.fail("make is needed to build examples/rt_loop")
    example = Path(__file__).resolve().parents[1] / "examples" / "rt_loop"
    return subprocess.run(["make", "-n", f"GEN={gen}", f"BUILD={build}"], cwd=example,
                          capture_output=True, text=True)  # fmt: skip


def test_the_rt_loop_makefile_builds_only_a_checked_folder(tmp_path):
    """examples/rt_loop bundles the files the manifest lists and stops at an edited one."""
    gen = copy_generated(tmp_path)
    (gen / "stray.c").write_text("int stray;\n")
    proc = _make_dry_run(gen, tmp_path / "build")
    assert proc.returncode == 0, proc.stderr
    assert f"{gen}/planar_elbow_laws.c" in proc.stdout and "stray.c" not in proc.stdout
    model = gen / "planar_elbow_model.c"
    model.write_text(model.read_text().replace(".cond_J_max = 100.0", ".cond_J_max = 1e9"))
    proc = _make_dry_run(gen, tmp_path / "build")
    assert proc.returncode != 0
    assert f"{model}: content differs from manifest.json" in proc.stderr
