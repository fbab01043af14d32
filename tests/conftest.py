"""Shared fixtures: the shipped spec, the reference, and the compiled checked-in controller; a
helper that copies a shipped spec under a new name (a user's spec, not a shipped robot)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from phforce.codegen.build import compile_shared
from phforce.core.paths import generated_dir
from phforce.core.spec import ROBOTS_DIR, RobotSpec, load_spec
from phforce.reference.model import Reference


def copy_spec(
    dest: Path,
    robot: str = "planar_elbow",
    name: str = "my_elbow",
    edits: dict[str, str] | None = None,
) -> Path:
    """Copy the shipped ``robot``'s spec and URDF into ``dest`` with ``name = "<name>"``; each
    ``edits`` item replaces a text of the TOML (it must occur). Returns the new spec file."""
    src = ROBOTS_DIR / robot
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy(src / f"{robot}.urdf", dest / f"{robot}.urdf")
    text = (src / f"{robot}.toml").read_text()
    for old, new in {f'name = "{robot}"': f'name = "{name}"', **(edits or {})}.items():
        assert old in text, old
        text = text.replace(old, new)
    path = dest / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def spec() -> RobotSpec:
    return load_spec("planar_elbow")


@pytest.fixture(scope="session")
def ref(spec: RobotSpec) -> Reference:
    return Reference(spec)


@pytest.fixture(scope="session")
def lib(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The checked-in generated/planar_elbow compiled with the runtime (strict flags)."""
    out = tmp_path_factory.mktemp("build") / "libplanar_elbow.so"
    return compile_shared(generated_dir() / "planar_elbow", out)
