"""The C and C++ packages `phforce derive` writes, used from outside: examples/cpp_controller
(two robots' static libraries in one C++17 program, found with CMake's find_package) gives the
Python binding's phf_step torques, a C program builds from the pkg-config file, and two robots'
shared libraries loaded into one process (RTLD_GLOBAL, after a library that defines every
runtime function name) each run their own runtime.

Slow: derives planar_elbow and ur5 once (module fixture), then builds with cmake.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from phforce.binding.controller import CController
from phforce.codegen.build import STRICT_FLAGS, compiler
from phforce.core.paths import REPO_ROOT
from phforce.core.spec import load_spec
from phforce.toolchain.cpackage import RUNTIME_ARCHIVE, package_files
from phforce.toolchain.pipeline import build_robot

ROBOTS = ("planar_elbow", "ur5")
EXAMPLE = REPO_ROOT / "examples" / "cpp_controller"
STEPS = 300


def _cmake() -> str:
    """cmake from PATH or beside this interpreter (the dev extra's `cmake` wheel)."""
    found = shutil.which("cmake") or shutil.which("cmake", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.fail(
            "cmake (>= 3.25) is needed to build examples/cpp_controller: install it "
            "(`pip install cmake`, in the dev extra) or put it on PATH"
        )
    return found


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, **kw)
    assert proc.returncode == 0, f"{' '.join(cmd[:4])} ... failed:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def derived(tmp_path_factory) -> dict[str, Path]:
    """robot -> its `phforce derive` folder (build_robot, what the command runs)."""
    root = tmp_path_factory.mktemp("derived")
    return {robot: build_robot(load_spec(robot), root / robot).library.parent for robot in ROBOTS}


@pytest.fixture(scope="module")
def example(derived, tmp_path_factory) -> Path:
    """examples/cpp_controller configured and built with cmake against the derive folders."""
    cmake = _cmake()
    build = tmp_path_factory.mktemp("cpp_build")
    prefix = ";".join(str(derived[r]) for r in ROBOTS)
    env = {**os.environ, "CXX": os.environ.get("CXX", "g++")}
    _run([cmake, "-S", str(EXAMPLE), "-B", str(build), f"-DCMAKE_PREFIX_PATH={prefix}"], env=env)
    _run([cmake, "--build", str(build)], env=env)
    exe = build / "cpp_controller"
    assert exe.is_file()
    return exe


def test_derive_writes_the_c_package(derived):
    for robot, out in derived.items():
        for name in package_files(robot):
            assert (out / name).exists(), f"{robot}: no {name}"
        for header in ("phforce.h", f"{robot}_model.h"):
            assert (out / "include" / header).is_file()
        nm = _run(["nm", "--defined-only", str(out / f"lib{robot}.a")]).stdout
        assert re.search(rf" T {robot}_model$", nm, re.M), f"{robot}_model not in lib{robot}.a"
        assert " T phf_step\n" not in nm, "the runtime belongs in its own archive"
        rt = _run(["nm", "--defined-only", str(out / RUNTIME_ARCHIVE)]).stdout
        assert re.search(r" T phf_step$", rt, re.M)


def _replay(lib: Path, robot: str, doc: dict) -> tuple[np.ndarray, np.ndarray, int, int]:
    """main.cpp's trajectory through the Python binding: (tau, sigma, faults, limited)."""
    c = CController(lib, robot)
    n, m = c.n, c.m
    q0 = doc["q0"]
    assert len(q0) == n and doc["dt"] == c.period_s
    faults = limited = 0
    tau = np.zeros(n)
    for k in range(doc["steps"]):
        q = np.array([q0[i] + 0.0005 * k * (i + 1) / 100.0 for i in range(n)])
        qdot = np.array([0.005 * (i + 1) - 0.00001 * k for i in range(n)])
        f = np.array([doc["force"] + 0.001 * k for _ in range(m)])
        status, tau = c.step_status(q, qdot, f, c.period_s)
        faults += status < 0
        limited += status > 0
    return tau, c.sigma, faults, limited


def test_cpp_example_runs_both_robots_as_the_binding_does(example, derived):
    proc = subprocess.run([str(example), str(STEPS)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    docs = {d["robot"]: d for d in map(json.loads, proc.stdout.splitlines())}
    assert sorted(docs) == sorted(ROBOTS)
    for robot, doc in docs.items():
        assert doc["steps"] == STEPS and doc["faults"] == 0
        tau, sigma, faults, limited = _replay(derived[robot] / f"lib{robot}.so", robot, doc)
        assert (faults, limited) == (doc["faults"], doc["limited"]), robot
        assert np.all(np.abs(tau) > 0), robot
        np.testing.assert_allclose(doc["tau"], tau, rtol=1e-12, atol=0, err_msg=robot)
        np.testing.assert_allclose(doc["sigma"], sigma, rtol=1e-12, atol=0, err_msg=robot)


def _pkg_flags(pc: Path) -> list[str]:
    """Cflags and Libs of a .pc file: with pkg-config when installed, else read directly."""
    tool = shutil.which("pkg-config") or shutil.which("pkgconf")
    if tool is not None:
        env = {**os.environ, "PKG_CONFIG_PATH": str(pc.parent)}
        return _run([tool, "--cflags", "--libs", pc.stem], env=env).stdout.split()
    variables = {"pcfiledir": str(pc.parent)}
    fields = {}
    for line in pc.read_text().splitlines():
        expanded = re.sub(r"\$\{(\w+)\}", lambda mt: variables[mt.group(1)], line)
        if re.match(r"^\w+=", expanded):
            key, value = expanded.split("=", 1)
            variables[key] = value
        elif ":" in expanded:
            key, value = expanded.split(":", 1)
            fields[key.strip()] = value.strip()
    return [*fields["Cflags"].split(), *fields["Libs"].split()]


def test_a_c_program_builds_from_the_pkgconfig_file(derived, tmp_path):
    out = derived["planar_elbow"]
    src = tmp_path / "main.c"
    src.write_text(
        textwrap.dedent("""\
        #include <stdio.h>
        #include "phforce.h"
        #include "planar_elbow_model.h"
        static double work[4096];
        int main(void) {
            phf_controller c;
            int status;
            const double q[2] = {0.3, 1.6}, qdot[2] = {0.0, 0.0}, f[1] = {9.5};
            double tau[2];
            if (phf_work_size(planar_elbow_model()) > sizeof work) return 3;
            if (phf_init(&c, planar_elbow_model(), PHF_ROBUST, work, sizeof work) != PHF_OK)
                return 2;
            status = phf_step(&c, q, qdot, f, 0.004, tau);
            printf("%d %.17g %.17g\\n", status, tau[0], tau[1]);
            return 0;
        }
        """)
    )
    exe = tmp_path / "main"
    flags = _pkg_flags(out / "pkgconfig" / "phforce_planar_elbow.pc")
    _run([compiler(), *STRICT_FLAGS, str(src), *flags, "-o", str(exe)])
    status, *tau = _run([str(exe)]).stdout.split()
    c = CController(out / "libplanar_elbow.so", "planar_elbow")
    ref_status, ref = c.step_status(np.array([0.3, 1.6]), np.zeros(2), np.array([9.5]), 0.004)
    assert int(status) == ref_status
    np.testing.assert_allclose([float(t) for t in tau], ref, rtol=1e-12, atol=0)


#: Run in a fresh interpreter: load the decoy, then both robots' libraries, all RTLD_GLOBAL, then
#: step each robot through the binding; print the torques and how often the decoy ran.
_PROBE = """
import ctypes, json, sys
import numpy as np
from phforce.binding.controller import CController
decoy = ctypes.CDLL(sys.argv[1], mode=ctypes.RTLD_GLOBAL)
out = {}
for lib, robot in zip(sys.argv[2::2], sys.argv[3::2]):
    ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
for lib, robot in zip(sys.argv[2::2], sys.argv[3::2]):
    c = CController(lib, robot)
    taus = [c.step_status(np.linspace(0.1, 0.3, c.n) + 0.01 * k, np.full(c.n, 0.01),
                          np.full(c.m, 3.0), c.period_s)[1].tolist() for k in range(20)]
    out[robot] = taus
print(json.dumps({"taus": out, "decoy_calls": ctypes.c_int.in_dll(decoy, "decoy_calls").value}))
"""


def _runtime_functions(derived: dict[str, Path]) -> list[str]:
    """Every global function the runtime archive defines (public and internal)."""
    nm = _run(["nm", "--defined-only", str(derived[ROBOTS[0]] / RUNTIME_ARCHIVE)]).stdout
    return sorted({line.split()[2] for line in nm.splitlines() if " T " in line})


def test_two_robots_in_one_process_each_run_their_own_runtime(derived, tmp_path):
    """A library loaded first with RTLD_GLOBAL defines every runtime function name (each one
    counts its calls and returns a bogus value): with hidden internals and -Bsymbolic, neither
    robot's library calls into it, nor into the other's runtime, and the torques are those of a
    process that loaded one robot alone."""
    names = _runtime_functions(derived)
    assert "phf_step" in names and len(names) > 20
    decoy_c = tmp_path / "decoy.c"
    decoy_c.write_text(
        "int decoy_calls = 0;\n"
        + "".join(f"int {name}(void) {{ ++decoy_calls; return -77; }}\n" for name in names)
    )
    decoy = tmp_path / "libdecoy.so"
    _run([compiler(), "-shared", "-fPIC", "-O0", str(decoy_c), "-o", str(decoy)])
    libs = [a for r in ROBOTS for a in (str(derived[r] / f"lib{r}.so"), r)]
    together = json.loads(_run([sys.executable, "-c", _PROBE, str(decoy), *libs]).stdout)
    assert together["decoy_calls"] == 0
    for i, robot in enumerate(ROBOTS):
        empty = tmp_path / f"empty{i}.so"
        (tmp_path / f"empty{i}.c").write_text("int decoy_calls = 0;\n")
        _run([compiler(), "-shared", "-fPIC", str(tmp_path / f"empty{i}.c"), "-o", str(empty)])
        alone = json.loads(
            _run([sys.executable, "-c", _PROBE, str(empty), *libs[2 * i : 2 * i + 2]]).stdout
        )
        assert together["taus"][robot] == alone["taus"][robot], robot
        assert np.all(np.isfinite(alone["taus"][robot]))


def test_the_cmake_packages_refuse_two_different_runtimes(derived, tmp_path):
    """phforce::runtime is defined once; a robot package built on another runtime stops the
    configure, naming both hashes."""
    other = tmp_path / "ur5"
    shutil.copytree(derived["ur5"] / "cmake", other / "cmake")
    config = other / "cmake" / "phforce_ur5Config.cmake"
    text = config.read_text()
    sha = re.search(r'_runtime_sha256 "([0-9a-f]{64})"', text)
    assert sha is not None
    config.write_text(text.replace(sha.group(1), "0" * 64))
    project = tmp_path / "project"
    project.mkdir()
    (project / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.16)\nproject(p LANGUAGES NONE)\n"
        "find_package(phforce_planar_elbow REQUIRED)\nfind_package(phforce_ur5 REQUIRED)\n"
    )
    prefix = f"{derived['planar_elbow']};{other}"
    cmd = [_cmake(), "-S", str(project), "-B", str(tmp_path / "b"), f"-DCMAKE_PREFIX_PATH={prefix}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    said = "".join(proc.stderr.split())  # cmake wraps and indents the message
    assert "differsfrom" in said and sha.group(1) in said and "0" * 64 in said
