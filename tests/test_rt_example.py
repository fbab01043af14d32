"""examples/rt_loop: the generated controller in a fixed-period C loop against MuJoCo's C library.

Builds the example with its own Makefile (strict C99, the one-folder bundle, libmujoco from the
mujoco wheel, rpath) for planar_elbow (the elastic chain) and ur5 (the axis spring applied as a
wrench at the tool site), runs each 2 s at 1 ms and at 4 ms in real time, checks the control
result against the Python plant, runs planar_elbow under valgrind memcheck and with
ASan/UBSan, and ur5 briefly under memcheck; builds a user's spec (a copied planar_elbow) with
`make SPEC=`. The ur5 build takes about 15 s (its 200 kB of
generated laws at -O2, built twice: see codegen/emit.py's target clones).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import copy_spec

from phforce.binding.controller import CController
from phforce.codegen.build import compiler
from phforce.core.paths import REPO_ROOT
from phforce.core.spec import load_spec
from phforce.sim.plant import Plant, simulate

EXAMPLE = REPO_ROOT / "examples" / "rt_loop"
MUJOCO_DIR = Path(mujoco.__file__).parent
SANITIZE = "-fsanitize=address,undefined -fno-sanitize-recover=all"
#: The robots the loop tests run: the chain plant and the axis-spring plant.
ROBOTS = ("planar_elbow", "ur5")
#: The robots whose C loop is compared with the Python one: those, and the redundant arm.
MATCHED = (*ROBOTS, "panda")


def make_example(
    build: Path,
    robot: str = "planar_elbow",
    san: str = "",
    opt: str = "-O2",
    spec: Path | None = None,
    log: list[str] | None = None,
):
    """Build examples/rt_loop into ``build`` (position-independent objects, in parallel) for the
    shipped ``robot``, or with ``spec`` for that spec file (``robot``: its name); return (program,
    plant xml). ``log`` receives make's output."""
    if shutil.which("make") is None:
        pytest.fail("make is needed to build examples/rt_loop")
    cmd = [
        "make",
        f"-j{os.cpu_count() or 1}",
        "-C",
        str(EXAMPLE),
        f"SPEC={spec}" if spec is not None else f"ROBOT={robot}",
        f"BUILD={build}",
        f"PHFORCE={REPO_ROOT}",
        f"PYTHON={sys.executable}",
        f"MUJOCO_DIR={MUJOCO_DIR}",
        f"SAN={san}",
        f"OPT={opt}",
        "EXTRA_CFLAGS=-fPIC",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    if log is not None:
        log.append(proc.stdout + proc.stderr)
    return build / "rt_loop", build / f"{robot}_plant.xml"


def shared_library(prog: Path, robot: str) -> Path:
    """The example's controller objects (the ones rt_loop links) as a shared library for ctypes."""
    out = prog.parent / f"lib{robot}.so"
    if not out.is_file():
        objs = sorted(str(o) for o in (prog.parent / "obj").glob("*.o"))
        cmd = [compiler(), "-shared", *objs, "-o", str(out), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
    return out


_BUILT: dict[str, tuple[Path, Path]] = {}


def built(robot: str, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The example for ``robot``, built once per session."""
    if robot not in _BUILT:
        _BUILT[robot] = make_example(tmp_path_factory.mktemp(f"rt_loop_{robot}"), robot)
    return _BUILT[robot]


@pytest.fixture(scope="module")
def example(tmp_path_factory) -> tuple[Path, Path]:
    return built("planar_elbow", tmp_path_factory)


@pytest.fixture(scope="module", params=ROBOTS)
def robot_example(request, tmp_path_factory) -> tuple[str, Path, Path]:
    return (request.param, *built(request.param, tmp_path_factory))


@pytest.fixture(scope="module", params=MATCHED)
def matched_example(request, tmp_path_factory) -> tuple[str, Path, Path]:
    return (request.param, *built(request.param, tmp_path_factory))


def run_loop(prog: Path, xml: Path, *args: str, wrapper: list[str] | None = None) -> dict:
    out = xml.parent / f"run_{os.getpid()}_{abs(hash(args))}.json"
    cmd = [*(wrapper or []), str(prog), str(xml), "--quiet", "--json", str(out), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return {**json.loads(out.read_text()), "stderr": proc.stderr}


def test_the_binary_needs_no_library_path(example):
    prog, _ = example
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    ldd = subprocess.run(["ldd", str(prog)], capture_output=True, text=True, env=env)
    assert "libmujoco" in ldd.stdout and "not found" not in ldd.stdout


@pytest.mark.parametrize("period", [0.001, 0.004])
def test_loop_runs_in_real_time_and_reports_latency(robot_example, period):
    robot, prog, xml = robot_example
    res = run_loop(prog, xml, "--period", str(period), "--duration", "2")
    assert res["robot"] == robot
    assert res["steps"] == round(2 / period) and res["period_s"] == period
    assert res["status"]["fault"] == 0
    for key in ("latency_us", "wakeup_lateness_us", "period_jitter_us", "monitor_latency_us"):
        s = res[key]
        assert 0 <= s["median"] <= s["p99"] <= s["max"] < 1e6, (key, s)
    assert res["latency_us"]["median"] > 0  # how far below the period: benchmarks/bench_rt_loop.py
    # converging to f* = 10 N (robust law; ur5: still settling from the 6-digit q0 at 2 s)
    assert res["force_error_final_N"] < 0.2
    assert res["monitor"]["flagged"] == 0 and res["monitor"]["jcl_final"] < 0.5


def test_c_loop_matches_the_python_plant(matched_example):
    """Same plant (exported MJCF) and controller: the C loop reproduces the Python closed loop.

    Both start from the q0 the MJCF holds (6 significant digits); the MJCF's body placements and
    inertias are rounded to 6 digits too (the Python plant's come from the URDF), and the ur5
    spring is applied by each side's own code. The controller is the same objects (the
    example's, linked into a shared library for ctypes). Measured: the final force errors agree
    to 2e-10 relative on ur5 (1e-7 on jaco2, 2.4e-5 on panda: 7 joints, the swivel angle, the
    hand's fused inertia in the rounded MJCF).
    """
    robot, prog, xml = matched_example
    spec = load_spec(robot)
    period = spec.period_s
    res = run_loop(prog, xml, "--period", str(period), "--duration", "2", "--free-run")
    c = CController(shared_library(prog, robot), spec.name, "robust")
    q0 = np.array(mujoco.MjModel.from_xml_path(str(xml)).numeric("phf_q0").data)
    sim = simulate(Plant(spec), lambda t, q, qd, f: c.step(q, qd, f, period), q0, 2.0, period)
    last = sim.t >= 1.0 - 1e-9
    py = float(np.mean(np.abs(sim.f[last, 0] - spec.f_star[0])))
    assert res["force_error_final_N"] == pytest.approx(py, rel=1e-4 if robot == "panda" else 1e-6)
    assert res["status"]["fault"] == 0


def test_valgrind_memcheck_is_clean(example):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        if os.environ.get("CI"):
            pytest.fail("valgrind is missing (.ci/run installs it)")
        pytest.skip("valgrind not installed")
    prog, xml = example
    wrapper = [valgrind, "-q", "--error-exitcode=99", "--leak-check=full"]
    wrapper += ["--errors-for-leak-kinds=definite,indirect"]
    res = run_loop(prog, xml, "--duration", "0.5", "--free-run", wrapper=wrapper)
    assert res["status"]["fault"] == 0


def test_valgrind_runs_the_kernels_path(tmp_path_factory):
    """ur5 (the kernels path) under memcheck for 20 steps. Its CasADi kernels are target clones
    (codegen/emit.py), and valgrind runs the x86-64-v3 one where the CPU has AVX2: valgrind
    3.19 does not decode every AVX instruction GCC can emit (a clone of the law itself was
    reverted for that), so this keeps the shipped build runnable under valgrind."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        if os.environ.get("CI"):
            pytest.fail("valgrind is missing (.ci/run installs it)")
        pytest.skip("valgrind not installed")
    prog, xml = built("ur5", tmp_path_factory)
    wrapper = [valgrind, "-q", "--error-exitcode=99", "--leak-check=full"]
    wrapper += ["--errors-for-leak-kinds=definite,indirect"]
    res = run_loop(prog, xml, "--duration", "0.02", "--free-run", wrapper=wrapper)
    assert res["status"]["fault"] == 0


def test_asan_ubsan_build_is_clean(tmp_path):
    prog, xml = make_example(tmp_path / "asan", san=SANITIZE, opt="-O1")
    for period in ("0.001", "0.004"):
        res = run_loop(prog, xml, "--period", period, "--duration", "2", "--free-run")
        assert "runtime error" not in res["stderr"] and res["status"]["fault"] == 0


def test_make_spec_builds_and_runs_a_users_spec(example, tmp_path):
    """`make SPEC=` derives the spec, names the program's robot from it, exports its plant; the
    loop behaves as the shipped robot's (same model and gains under another name); a second make
    reuses the derived build and relinks nothing."""
    spec = copy_spec(tmp_path / "spec")
    build = tmp_path / "build"
    log: list[str] = []
    prog, xml = make_example(build, "my_elbow", spec=spec, log=log)
    assert "building: no library libmy_elbow.so" in log[0]
    assert (build / "derived" / "generated" / "my_elbow" / "manifest.json").is_file()
    args = ("--period", "0.004", "--duration", "2", "--free-run")
    res = run_loop(prog, xml, *args)
    assert res["robot"] == "my_elbow" and res["status"]["fault"] == 0
    assert res["steps"] == 500 and res["monitor"]["flagged"] == 0
    shipped = run_loop(*example, *args)
    assert shipped["robot"] == "planar_elbow"
    assert res["force_error_final_N"] == pytest.approx(shipped["force_error_final_N"], rel=1e-9)
    assert res["force_error_final_N"] < 0.2
    mtime = prog.stat().st_mtime_ns
    make_example(build, "my_elbow", spec=spec, log=log)
    assert f"reusing the build in {build / 'derived'}" in log[1]
    assert prog.stat().st_mtime_ns == mtime
