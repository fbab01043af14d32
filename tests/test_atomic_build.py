"""Builds replace their outputs only when they succeed (pipeline.build_robot, regenerate), one at a
time per output folder (its lock file); spec names and derived limits the C cannot take are
refused by the spec loader."""

from __future__ import annotations

import fcntl
from pathlib import Path
from typing import Any

import pytest
from conftest import copy_spec

from phforce.apps.cli import main
from phforce.core.errors import BuildError, SpecError
from phforce.core.spec import load_spec
from phforce.toolchain import pipeline
from phforce.toolchain.pipeline import (
    LOCK_NAME,
    build_robot,
    cached_build,
    regenerate,
    stale_reason,
)


def snapshot(folder: Path) -> dict[str, tuple[int, int, bytes]]:
    """Every file under ``folder``: (size, mtime in ns, contents), by relative path."""
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns, p.read_bytes())
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """my_elbow built once into a folder; the spec and the folder."""
    d = tmp_path_factory.mktemp("atomic")
    spec = load_spec(copy_spec(d / "spec"))
    out = d / "out"
    build_robot(spec, out)
    return spec, out


def _failing_compile(gen_dir: Path, out: Path, opt: str = "-O2", **kw: object) -> Path:
    out.write_bytes(b"half a library")
    raise BuildError(f"compiling {gen_dir.name} failed (test)")


def test_a_failed_build_leaves_the_folder_as_it_was(built, monkeypatch):
    spec, out = built
    before = snapshot(out)
    monkeypatch.setattr(pipeline, "compile_shared", _failing_compile)
    with pytest.raises(BuildError):
        build_robot(spec, out)
    with pytest.raises(BuildError):
        cached_build(
            load_spec(copy_spec(out.parent / "gain", edits={"ks = 500.0": "ks = 4.0"})), out
        )
    assert snapshot(out) == before
    assert stale_reason(spec, out) is None


def test_a_failed_first_build_writes_nothing(built, tmp_path, monkeypatch):
    spec, _ = built
    monkeypatch.setattr(pipeline, "compile_shared", _failing_compile)
    out = tmp_path / "new" / "out"
    with pytest.raises(BuildError):
        build_robot(spec, out)
    assert not out.exists()


def test_cli_derive_failure_exits_2_and_keeps_the_build(built, monkeypatch, capsys):
    spec, out = built
    before = snapshot(out)
    monkeypatch.setattr(pipeline, "compile_shared", _failing_compile)
    assert main(["derive", str(spec.path), "--out", str(out)]) == 2
    assert "failed (test)" in capsys.readouterr().err
    assert snapshot(out) == before


def test_the_build_holds_the_folder_lock(built, tmp_path, monkeypatch):
    spec, _ = built
    out = tmp_path / "out"
    seen: list[str] = []
    compile_shared = pipeline.compile_shared

    def probing_compile(gen_dir: Path, lib: Path, opt: str = "-O2", **kw: Any) -> Path:
        with open(out / LOCK_NAME) as fh:  # another open file: flock must refuse it
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                seen.append("free")
            except BlockingIOError:
                seen.append("held")
        assert not (out / "generated").exists()  # nothing is in place before the build ends
        return compile_shared(gen_dir, lib, opt, **kw)

    monkeypatch.setattr(pipeline, "compile_shared", probing_compile)
    result = build_robot(spec, out)
    assert seen == ["held"]
    assert result.library == out / "libmy_elbow.so" and result.library.is_file()
    assert all(
        f.parent == out / "generated" / "my_elbow" and f.is_file() for f in result.emitted.files
    )
    assert sorted(p.name for p in out.iterdir()) == [
        LOCK_NAME, "cmake", "generated", "include", "libmy_elbow.a", "libmy_elbow.so",
        "libmy_elbow.so.build.json", "libphforce_runtime.a", "pkgconfig",
    ]  # fmt: skip


def test_derive_into_a_file_is_refused(built, tmp_path, capsys):
    spec, _ = built
    target = tmp_path / "a_file"
    target.write_text("keep me")
    assert main(["derive", str(spec.path), "--out", str(target)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert target.read_text() == "keep me"


def test_a_failed_regenerate_keeps_the_robot_folder(tmp_path, monkeypatch):
    regenerate(["planar_elbow"], dest=tmp_path)
    before = snapshot(tmp_path / "planar_elbow")

    def failing_emit(*args, **kwargs):
        raise BuildError("emit failed (test)")

    monkeypatch.setattr(pipeline, "emit_any", failing_emit)
    with pytest.raises(BuildError):
        regenerate(["planar_elbow"], dest=tmp_path)
    assert snapshot(tmp_path / "planar_elbow") == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [LOCK_NAME, "planar_elbow"]


def test_a_non_finite_limit_is_refused(tmp_path):
    # the rate limit is off by default (inf, emitted as INFINITY); one given must be finite
    for line in ("tau_rate_max = [inf, inf]", "tau_max = [inf, 20.0]"):
        path = copy_spec(tmp_path, edits={"[safety]": f"[safety]\n{line}"})
        with pytest.raises(SpecError) as err:
            load_spec(path)
        assert err.value.field == f"safety.{line.split()[0]}", line


@pytest.mark.parametrize(
    "name",
    [
        "phf",
        "phf_arm",
        "PHF_ARM",
        "Phf_arm",
        "int",
        "while",
        "restrict",
        "_Bool",
        "inline",
        "_arm",
        "arm_",
        "my__arm",
        "bras_é",
        "a" * 65,
        "9lives",
        "my-arm",
        "",
    ],
)
def test_names_the_c_or_the_runtime_cannot_take_are_refused(tmp_path, name):
    with pytest.raises(SpecError) as err:
        load_spec(copy_spec(tmp_path, name=name))
    assert err.value.field == "name"
    assert len(str(err.value)) < 300


def test_a_64_character_name_is_accepted(tmp_path):
    assert load_spec(copy_spec(tmp_path, name="a" * 64)).name == "a" * 64


def test_a_failed_cached_compile_keeps_the_library(built, monkeypatch):
    _, out = built
    gen, lib = out / "generated" / "my_elbow", out / "libmy_elbow.so"
    before = snapshot(out)
    runtime = pipeline.runtime_dir()
    monkeypatch.setattr(pipeline, "build_stamp", lambda g: {"changed": str(runtime)})
    monkeypatch.setattr(pipeline, "compile_shared", _failing_compile)
    with pytest.raises(BuildError):
        pipeline.cached_compile(gen, lib)
    assert snapshot(out) == before


def test_an_interrupted_builds_staging_folder_is_removed(tmp_path):
    left = tmp_path / f"{pipeline.STAGING_PREFIX}interrupted"
    (left / "generated").mkdir(parents=True)
    regenerate(["planar_elbow"], dest=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [LOCK_NAME, "planar_elbow"]
