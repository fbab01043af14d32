"""phforce as an installed package: the wheel carries the C runtime, the shipped robots and their
generated C, and installed with ``pip install --no-deps`` into a fresh venv (``python -m venv``;
the dependencies reach it by a .pth file, the checkout and the editable install do not) it runs
outside the checkout: ``phforce --version``, ``phforce derive ur5 --out DIR`` (and planar_elbow),
a Python API round trip (``build`` + ``Controller.law`` against the NumPy reference and the
shipped C), examples/cpp_controller configured with CMake against the derive folders;
``regenerate`` and ``bench`` refuse, exit 2.

Marked ``package`` (``pytest -m package``): the wheel, the venv and the two derivations are
module fixtures shared by the tests (about 2 minutes in all).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from phforce.core.paths import REPO_ROOT, generated_dir, runtime_dir
from phforce.core.spec import ROBOTS_DIR, shipped_robots
from phforce.toolchain.cpackage import package_files
from phforce.toolchain.pipeline import differing_files

pytestmark = pytest.mark.package

#: What the wheel is built from: the files pyproject.toml packages (nothing else is needed).
SOURCES = (
    "pyproject.toml",
    "README.md",
    "LICENSE",
    "phforce",
    "derive",
    "codegen",
    "runtime",
    "generated",
)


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


@dataclass(frozen=True)
class Venv:
    """A fresh virtual environment with the wheel installed."""

    root: Path
    python: Path
    site: Path  # its site-packages, where the wheel's phforce lies


def _dependency_paths() -> list[str]:
    """This interpreter's site-packages folders (and those their .pth files add, e.g. cmeel's
    prefix for pin) without the checkout and without the editable install's finder: the
    dependencies, for a fresh venv that must not see phforce's sources."""
    probe = subprocess.run(
        [sys.executable, "-c", "import json, sys; print(json.dumps(sys.path))"],
        capture_output=True, text=True, cwd=Path(sys.prefix), env=_clean_env(), check=True,
    )  # fmt: skip
    paths = sysconfig.get_paths()
    stdlib = {Path(paths["stdlib"]), Path(paths["platstdlib"])}
    out = []
    for entry in json.loads(probe.stdout):
        path = Path(entry) if entry else None
        if path is None or not path.is_dir() or path in stdlib or "site-packages" not in entry:
            continue
        if path.resolve() == REPO_ROOT.resolve():
            continue
        out.append(str(path))
    return out


def _clean_env() -> dict[str, str]:
    """The environment without PYTHONPATH (nothing of the checkout leaks into a child)."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Venv:
    """``python -m venv`` (no network: its dependencies are this interpreter's site-packages, by
    a .pth file), the wheel installed there with ``pip install --no-deps``."""
    root = tmp_path_factory.mktemp("venv") / "fresh"
    base = Path(getattr(sys, "_base_executable", sys.executable))
    subprocess.run([str(base), "-m", "venv", str(root)], check=True, capture_output=True)
    python = root / "bin" / "python"
    site = Path(subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True, text=True, check=True, env=_clean_env(),
    ).stdout.strip())  # fmt: skip
    (site / "phforce_test_dependencies.pth").write_text("\n".join(_dependency_paths()) + "\n")
    proc = subprocess.run(
        [str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)],
        capture_output=True, text=True, env=_clean_env(),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return Venv(root, python, site)


def _run(venv: Venv, cwd: Path, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """The fresh venv's interpreter, outside the checkout, without PYTHONPATH."""
    return subprocess.run(
        [str(venv.python), *args], capture_output=True, text=True, cwd=cwd, env=_clean_env(),
        timeout=timeout,
    )  # fmt: skip


@pytest.fixture(scope="module")
def derived(venv, tmp_path_factory) -> dict[str, Path]:
    """robot -> the folder ``phforce derive ROBOT --out DIR`` wrote, run by the venv's
    ``phforce`` script (ur5, and planar_elbow for the C++ example's second robot)."""
    root = tmp_path_factory.mktemp("derived")
    out = {}
    for robot in ("ur5", "planar_elbow"):
        proc = subprocess.run(
            [str(venv.root / "bin" / "phforce"), "derive", robot, "--out", str(root / robot)],
            capture_output=True, text=True, cwd=root, env=_clean_env(), timeout=900,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
        out[robot] = root / robot
    return out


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
        expected |= {
            f"phforce/robots/{robot}/{p.name}"
            for p in (ROBOTS_DIR / robot).iterdir()
            if p.suffix in (".toml", ".urdf", ".md")
        }
    assert expected - names == set()
    assert any(
        n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names
    )
    assert "phforce/__main__.py" in names and "phforce/derive/general.py" in names


def test_the_installed_copy_runs_outside_the_checkout(venv, tmp_path):
    probe = _run(
        venv,
        tmp_path,
        "-c",
        (
            "import json, sys, phforce\n"
            "print(json.dumps([phforce.__file__, phforce.get_include(), phforce.runtime_sources(),"
            " sys.path, [type(f).__module__ for f in sys.meta_path]]))"
        ),
    )
    assert probe.returncode == 0, probe.stderr
    init, include, sources, path, finders = json.loads(probe.stdout)
    assert Path(init).is_relative_to(venv.site)
    assert Path(include).is_relative_to(venv.site) and (Path(include) / "phforce.h").is_file()
    # neither the checkout nor the editable install of phforce is reachable from the venv
    others = [p for p in path if p and Path(p).resolve() != venv.site.resolve()]
    assert not [p for p in others if (Path(p) / "phforce" / "__init__.py").exists()]
    assert REPO_ROOT.resolve() not in {Path(p).resolve() for p in others}
    assert not [f for f in finders if "editable" in f], finders
    assert sorted(Path(s).name for s in sources) == sorted(
        p.name for p in (runtime_dir() / "src").glob("*.c")
    )

    version = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]["version"]
    proc = _run(venv, tmp_path, "-m", "phforce", "--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"phforce {version}"
    script = subprocess.run(
        [str(venv.root / "bin" / "phforce"), "--version"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=_clean_env(),
    )
    assert script.returncode == 0 and script.stdout.strip() == f"phforce {version}"

    for command in (["regenerate"], ["bench", "--json", str(tmp_path / "b.json")]):
        proc = _run(venv, tmp_path, "-m", "phforce", *command)
        assert proc.returncode == 2, proc.stderr
        assert "needs a source checkout" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_the_installed_copy_derives_and_compiles_ur5(venv, derived):
    out = derived["ur5"]
    assert (out / "libur5.so").is_file()
    # and the C package, its headers from the installed runtime
    assert all((out / name).exists() for name in package_files("ur5"))
    assert (out / "include" / "phforce.h").read_bytes() == (
        venv.site / "phforce" / "_runtime" / "include" / "phforce.h"
    ).read_bytes()
    # what the installed generator emits is the C the wheel ships
    shipped = venv.site / "phforce" / "_generated" / "ur5"
    assert differing_files(out / "generated" / "ur5", shipped) == []


def test_the_installed_api_builds_and_calls_the_law(venv, derived, tmp_path):
    """build (the derive folder is current: reused) + Controller.law against the NumPy reference
    and against the shipped controller (the wheel's generated C, compiled), in the venv."""
    code = f"""
import json, numpy as np, phforce
from phforce.reference.model import Reference
built = phforce.build("ur5", {str(derived["ur5"])!r})
ctrl = phforce.Controller(built.library, "ur5")
shipped = phforce.Controller.shipped("ur5", out_dir="shipped")
rng = np.random.default_rng(1)
worst = [0.0, 0.0]
spec = phforce.load_spec("ur5")
ref = Reference(spec)
for _ in range(20):
    q = np.asarray(spec.q_seed, dtype=float) + rng.uniform(-0.2, 0.2, ctrl.n)
    qdot, f = rng.uniform(-0.5, 0.5, ctrl.n), rng.uniform(0.0, 20.0, ctrl.m)
    fdot, sigma = rng.uniform(-1, 1, ctrl.m), rng.uniform(-1, 1, ctrl.m)
    tau, _ = ctrl.law(q, qdot, f, fdot=fdot, sigma=sigma)
    tau_ref, _ = ref.law_robust(q, qdot, f, fdot, sigma, ctrl.params)
    tau_shipped, _ = shipped.law(q, qdot, f, fdot=fdot, sigma=sigma)
    scale = max(1.0, float(np.abs(tau_ref).max()))
    worst[0] = max(worst[0], float(np.abs(tau - tau_ref).max()) / scale)
    worst[1] = max(worst[1], float(np.abs(tau - tau_shipped).max()))
print(json.dumps({{"file": phforce.__file__, "lib": str(built.library), "worst": worst}}))
"""
    proc = _run(venv, tmp_path, "-c", code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads(proc.stdout.splitlines()[-1])
    assert Path(doc["file"]).is_relative_to(venv.site)
    assert Path(doc["lib"]) == derived["ur5"] / "libur5.so"
    assert doc["worst"][0] < 1e-9, doc  # the compiled law is the reference's
    assert doc["worst"][1] == 0.0, doc  # and the wheel's shipped C is the same C


def test_the_cpp_example_builds_against_the_installed_derive(derived, tmp_path):
    """examples/cpp_controller (copied out of the checkout) configured with cmake against the
    venv's derive folders, built and run: both robots step without a fault."""
    cmake = shutil.which("cmake") or shutil.which("cmake", path=str(Path(sys.executable).parent))
    if cmake is None:
        pytest.fail("cmake (>= 3.25) is needed: `pip install cmake` (in the dev extra)")
    src = tmp_path / "cpp_controller"
    shutil.copytree(REPO_ROOT / "examples" / "cpp_controller", src)
    build = tmp_path / "build"
    prefix = ";".join(str(derived[r]) for r in ("planar_elbow", "ur5"))
    env = {**_clean_env(), "CXX": os.environ.get("CXX", "g++")}
    for cmd in (
        [cmake, "-S", str(src), "-B", str(build), f"-DCMAKE_PREFIX_PATH={prefix}"],
        [cmake, "--build", str(build)],
    ):
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    proc = subprocess.run(
        [str(build / "cpp_controller"), "200"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    docs = {d["robot"]: d for d in map(json.loads, proc.stdout.splitlines())}
    assert sorted(docs) == ["planar_elbow", "ur5"]
    for robot, doc in docs.items():
        assert doc["steps"] == 200 and doc["faults"] == 0, (robot, doc)
        assert all(math.isfinite(t) and t != 0.0 for t in doc["tau"]), (robot, doc)
