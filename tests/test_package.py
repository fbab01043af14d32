"""phforce as an installed package: the wheel carries the C runtime, the shipped robots and their
generated C, and a copy installed with ``pip install --target`` runs outside the checkout
(``--version``, ``get_include()``, ``derive ur5``; ``regenerate`` and ``bench`` refuse, exit 2).

Marked ``package`` (``pytest -m package``): it builds a wheel with pip (about 40 s in all).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from phforce.cpackage import package_files
from phforce.paths import REPO_ROOT, generated_dir, runtime_dir
from phforce.pipeline import differing_files
from phforce.spec import ROBOTS_DIR, shipped_robots

pytestmark = pytest.mark.package

#: What the wheel is built from: the files pyproject.toml packages (nothing else is needed).
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "phforce", "derive", "codegen", "runtime",
           "generated")


def _can_build_without_isolation() -> bool:
    """setuptools with a bdist_wheel of its own (>= 70.1) or the wheel package is importable."""
    if importlib.util.find_spec("wheel") is not None:
        return importlib.util.find_spec("setuptools") is not None
    try:
        from setuptools.command import bdist_wheel  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built by ``pip wheel --no-deps`` from a copy of the packaged sources."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.so", "*.o", "*.egg-info")
    for name in SOURCES:
        path = REPO_ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, src / name)
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist")]
    if _can_build_without_isolation():
        cmd.append("--no-build-isolation")
    proc = subprocess.run([*cmd, str(src)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (whl,) = (tmp / "dist").glob("phforce-*.whl")
    return whl


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    """The wheel installed with ``pip install --no-deps --target DIR``; returns DIR."""
    target = tmp_path_factory.mktemp("site") / "target"
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
         str(wheel)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return target


def _run(installed: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    """The current interpreter with only ``installed`` added to its path, outside the checkout."""
    env = {**os.environ, "PYTHONPATH": str(installed)}
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300
    )


def test_the_wheel_carries_the_runtime_robots_and_generated_c(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {"phforce/_runtime/include/phforce.h"}
    rt = runtime_dir()
    expected |= {f"phforce/_runtime/include/{p.name}" for p in (rt / "include").glob("*.h")}
    expected |= {f"phforce/_runtime/src/{p.name}" for p in (rt / "src").glob("*.[ch]")}
    robots = shipped_robots()
    assert {"planar_elbow", "ur5", "jaco2"} <= set(robots)
    for robot in robots:
        gen = generated_dir() / robot
        assert gen.is_dir(), robot
        expected |= {f"phforce/_generated/{robot}/{p.name}" for p in gen.iterdir() if p.is_file()}
        expected |= {f"phforce/robots/{robot}/{p.name}" for p in (ROBOTS_DIR / robot).iterdir()
                     if p.suffix in (".toml", ".urdf", ".md")}
    assert expected - names == set()
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE")
               for n in names)
    assert "phforce/__main__.py" in names and "phforce/derive/general.py" in names


def test_the_installed_copy_runs_outside_the_checkout(installed, tmp_path):
    probe = _run(installed, tmp_path, "-c", (
        "import json, phforce\n"
        "print(json.dumps([phforce.__file__, phforce.get_include(), phforce.runtime_sources()]))"
    ))
    assert probe.returncode == 0, probe.stderr
    init, include, sources = json.loads(probe.stdout)
    assert Path(init).is_relative_to(installed)
    assert Path(include).is_relative_to(installed) and (Path(include) / "phforce.h").is_file()
    assert sorted(Path(s).name for s in sources) == sorted(
        p.name for p in (runtime_dir() / "src").glob("*.c")
    )

    version = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]["version"]
    proc = _run(installed, tmp_path, "-m", "phforce", "--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"phforce {version}"

    for command in (["regenerate"], ["bench", "--json", str(tmp_path / "b.json")]):
        proc = _run(installed, tmp_path, "-m", "phforce", *command)
        assert proc.returncode == 2, proc.stderr
        assert "needs a source checkout" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_the_installed_copy_derives_and_compiles_ur5(installed, tmp_path):
    out = tmp_path / "out"
    proc = _run(installed, tmp_path, "-m", "phforce", "derive", "ur5", "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "libur5.so").is_file()
    # and the C package, its headers from the installed runtime
    assert all((out / name).exists() for name in package_files("ur5"))
    assert (out / "include" / "phforce.h").read_bytes() == (
        installed / "phforce" / "_runtime" / "include" / "phforce.h"
    ).read_bytes()
    # what the installed generator emits is the C the wheel ships
    shipped = installed / "phforce" / "_generated" / "ur5"
    assert differing_files(out / "generated" / "ur5", shipped) == []
