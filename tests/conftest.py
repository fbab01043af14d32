"""Shared fixtures: the shipped spec, the reference, and the compiled checked-in controller."""

from __future__ import annotations

from pathlib import Path

import pytest

from phforce.codegen.build import compile_shared
from phforce.paths import generated_dir
from phforce.reference import Reference
from phforce.spec import RobotSpec, load_spec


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
