"""The build cache (pipeline.cached_build): `simulate` and `verify` reuse a current build of a
user's spec and rebuild when the spec, the manifest, the stamp or the runtime changes."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import copy_spec

from phforce.apps.cli import main
from phforce.check.verify import VerifyOptions, resolve_library
from phforce.core.errors import IntegrityError
from phforce.core.spec import load_spec
from phforce.sim.simulate import run
from phforce.toolchain import pipeline
from phforce.toolchain.pipeline import cached_build, cached_compile, stale_reason, stamp_path


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    """my_elbow (a copied planar_elbow) built by a first `simulate` run; its log."""
    d = tmp_path_factory.mktemp("cache")
    spec = load_spec(copy_spec(d / "spec"))
    out = d / "out"
    logs: list[str] = []
    run(spec, "robust", "c", out, duration_s=0.1, log=logs.append)
    return spec, out, logs


def clone(out: Path, tmp_path: Path) -> Path:
    """A copy of the build folder (each test tampers with its own)."""
    return Path(shutil.copytree(out, tmp_path / "out"))


def test_first_simulate_builds_and_stamps(first):
    spec, out, logs = first
    assert logs[0] == "building: no library libmy_elbow.so"
    assert stamp_path(out / "libmy_elbow.so").is_file()
    assert stale_reason(spec, out) is None


def test_second_simulate_reuses_the_build(first, capsys):
    spec, out, _ = first
    lib = out / "libmy_elbow.so"
    mtime = lib.stat().st_mtime_ns
    code = main(["simulate", str(spec.path), "--duration", "0.1", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert f"reusing the build in {out} (spec hash and library versions match)" in text
    assert "building" not in text
    assert lib.stat().st_mtime_ns == mtime


def test_verify_reuses_the_build(first):
    spec, out, _ = first
    logs: list[str] = []
    lib = resolve_library(spec, VerifyOptions(out_dir=out), logs.append)
    assert lib["path"] == str((out / "libmy_elbow.so").resolve())
    assert logs == [f"reusing the build in {out} (spec hash and library versions match)"]


def test_a_changed_gain_rebuilds(first, tmp_path):
    spec, out, _ = first
    out = clone(out, tmp_path)
    changed = load_spec(copy_spec(tmp_path / "spec", edits={"ks = 500.0": "ks = 400.0"}))
    assert stale_reason(changed, out) == "the spec hash differs from the manifest's"
    logs: list[str] = []
    build = cached_build(changed, out, logs.append)
    assert not build.reused and logs[0] == "building: the spec hash differs from the manifest's"
    manifest = json.loads((build.gen_dir / "manifest.json").read_text())
    assert manifest["spec_sha256"] == changed.digest() != spec.digest()
    assert stale_reason(changed, out) is None and stale_reason(spec, out) is not None


def test_a_missing_manifest_rebuilds(first, tmp_path):
    spec, out, _ = first
    out = clone(out, tmp_path)
    (out / "generated" / "my_elbow" / "manifest.json").unlink()
    logs: list[str] = []
    build = cached_build(spec, out, logs.append)
    assert not build.reused and logs[0].startswith("building: no readable manifest in ")
    assert stale_reason(spec, out) is None


@pytest.mark.parametrize("missing", ["libmy_elbow.a", "pkgconfig/phforce_my_elbow.pc"])
def test_a_build_without_its_c_package_rebuilds(first, tmp_path, missing):
    spec, out, _ = first
    out = clone(out, tmp_path)
    (out / missing).unlink()
    assert stale_reason(spec, out) == f"no {missing} (the C package)"
    logs: list[str] = []
    build = cached_build(spec, out, logs.append)
    assert not build.reused and (out / missing).is_file()
    assert stale_reason(spec, out) is None


def _edit_json(path: Path, key: str, value: object) -> None:
    doc = json.loads(path.read_text())
    doc[key] = value
    path.write_text(json.dumps(doc))


def test_tampering_makes_the_build_stale(first, tmp_path):
    spec, out, _ = first
    out = clone(out, tmp_path)
    gen, lib = out / "generated" / "my_elbow", out / "libmy_elbow.so"
    manifest = gen / "manifest.json"
    original = manifest.read_text()
    _edit_json(manifest, "spec_sha256", "0" * 64)
    assert stale_reason(spec, out) == "the spec hash differs from the manifest's"
    _edit_json(manifest, "spec_sha256", spec.digest())
    _edit_json(manifest, "libraries", {"casadi": "0.0", "adam-robotics": "0.0"})
    assert stale_reason(spec, out).startswith("the library versions differ")
    manifest.write_text("{not json")
    assert stale_reason(spec, out).startswith("no readable manifest")
    manifest.write_text(original)
    assert stale_reason(spec, out) is None
    # a file beside the manifest's (not compiled) still counts as a change to the build
    (gen / "notes.txt").write_text("x\n")
    assert stale_reason(spec, out) == "changed since the last build: generated"
    (gen / "notes.txt").unlink()
    stamp = stamp_path(lib)
    stamp.unlink()
    assert stale_reason(spec, out) == "no readable build stamp libmy_elbow.so.build.json"


def test_a_changed_runtime_makes_the_build_stale(first, tmp_path, monkeypatch):
    spec, out, _ = first
    runtime = Path(shutil.copytree(pipeline.runtime_dir(), tmp_path / "runtime"))
    monkeypatch.setattr(pipeline, "runtime_dir", lambda: runtime)
    assert stale_reason(spec, out) is None
    header = runtime / "include" / "phforce.h"
    header.write_text(header.read_text() + "/* changed */\n")
    assert stale_reason(spec, out) == "changed since the last build: runtime"


def test_cached_compile_reuses_the_same_generated_c(first, tmp_path):
    _, out, _ = first
    gen = out / "generated" / "my_elbow"
    lib = tmp_path / "libmy_elbow.so"
    logs: list[str] = []
    cached_compile(gen, lib, logs.append)
    mtime = lib.stat().st_mtime_ns
    cached_compile(gen, lib, logs.append)
    assert logs == [
        f"compiled {gen} into {lib}",
        f"reusing {lib} (compiled from the same my_elbow C and runtime)",
    ]
    assert lib.stat().st_mtime_ns == mtime


def test_derive_always_builds_and_reuses_with_reuse(first, tmp_path, capsys):
    spec, out, _ = first
    out = clone(out, tmp_path)
    lib = out / "libmy_elbow.so"
    mtime = lib.stat().st_mtime_ns
    assert main(["derive", str(spec.path), "--out", str(out)]) == 0
    assert "reusing" not in capsys.readouterr().out and lib.stat().st_mtime_ns != mtime
    assert stale_reason(spec, out) is None  # build_robot stamps its build
    mtime = lib.stat().st_mtime_ns
    assert main(["derive", str(spec.path), "--out", str(out), "--reuse"]) == 0
    assert f"reusing the build in {out}" in capsys.readouterr().out
    assert lib.stat().st_mtime_ns == mtime


def test_edited_generated_c_is_refused_not_rebuilt(first, tmp_path, capsys):
    """A file of the build's current manifest edited or deleted after the build: derive --reuse
    (the build cache) refuses with one line naming the file and exit 2, and leaves it as it is."""
    spec, out, _ = first
    out = clone(out, tmp_path)
    src = out / "generated" / "my_elbow" / "my_elbow_model.c"
    edited = src.read_text().replace(".cond_J_max = 100.0", ".cond_J_max = 1000.0")
    src.write_text(edited)
    with pytest.raises(IntegrityError, match="my_elbow_model.c: content differs from manifest"):
        stale_reason(spec, out)
    capsys.readouterr()
    assert main(["derive", str(spec.path), "--out", str(out), "--reuse"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{src}: content differs" in err
    assert src.read_text() == edited
    src.unlink()
    with pytest.raises(IntegrityError, match="my_elbow_model.c: listed in manifest.json but mis"):
        cached_build(spec, out)


def test_a_manifest_without_digests_rebuilds(first, tmp_path):
    spec, out, _ = first
    out = clone(out, tmp_path)
    manifest = out / "generated" / "my_elbow" / "manifest.json"
    doc = json.loads(manifest.read_text())
    del doc["sha256"]
    manifest.write_text(json.dumps(doc))
    reason = stale_reason(spec, out)
    assert reason == "the manifest has no file digests (written by an older phforce)"
    logs: list[str] = []
    assert not cached_build(spec, out, logs.append).reused
    assert stale_reason(spec, out) is None
