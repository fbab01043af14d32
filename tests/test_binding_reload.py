"""The binding loads a library by its content: a library rebuilt at the same path in one process
is the rebuilt one (the dynamic loader alone would hand back the first)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from phforce.binding.controller import CController, load_library
from phforce.codegen.build import compile_shared
from phforce.codegen.manifest import sha256_hex
from phforce.core.paths import generated_dir


def _with_default_kf(tmp_path: Path, kf: str) -> Path:
    """A copy of generated/planar_elbow whose default kf is ``kf`` (manifest digest rewritten)."""
    gen = Path(shutil.copytree(generated_dir() / "planar_elbow", tmp_path / f"kf{kf}" / "g"))
    model = gen / "planar_elbow_model.c"
    model.write_text(model.read_text().replace("{25.0, 500.0,", "{" + kf + ", 500.0,", 1))
    doc = json.loads((gen / "manifest.json").read_text())
    doc["sha256"][model.name] = sha256_hex(model.read_bytes())
    (gen / "manifest.json").write_text(json.dumps(doc))
    return gen


def test_a_library_rebuilt_at_the_same_path_is_reloaded(tmp_path):
    lib = tmp_path / "libplanar_elbow.so"
    compile_shared(_with_default_kf(tmp_path, "11.0"), lib, opt="-O0")
    first = CController(lib, "planar_elbow")
    assert first.default_params[0] == 11.0
    rebuilt = compile_shared(_with_default_kf(tmp_path, "12.0"), tmp_path / "new.so", opt="-O0")
    os.replace(rebuilt, lib)  # as a build installs it
    second = CController(lib, "planar_elbow")
    assert second.default_params[0] == 12.0
    assert first.default_params[0] == 11.0  # the first controller keeps its own library
    assert first.descriptor.default_params[0] == 11.0


def test_the_same_content_shares_one_handle(lib, tmp_path):
    elsewhere = Path(shutil.copy(lib, tmp_path / "copy.so"))
    assert load_library(lib) is load_library(elsewhere)
