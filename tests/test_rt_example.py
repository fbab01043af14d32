"""examples/rt_loop: the generated controller in a fixed-period C loop against MuJoCo's C library.

Builds the example with its own Makefile (strict C99, the one-folder bundle, libmujoco from the
mujoco wheel, rpath), runs it 2 s at 1 ms and at 4 ms in real time, checks the control result
against the Python plant, and runs it under valgrind memcheck and with ASan/UBSan.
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

from phforce.binding import CController
from phforce.demo import target_configuration
from phforce.paths import REPO_ROOT
from phforce.plant import Plant, simulate

EXAMPLE = REPO_ROOT / "examples" / "rt_loop"
MUJOCO_DIR = Path(mujoco.__file__).parent
SANITIZE = "-fsanitize=address,undefined -fno-sanitize-recover=all"


def make_example(build: Path, robot: str = "planar_elbow", san: str = "", opt: str = "-O2"):
    """Build examples/rt_loop into ``build``; return (program, plant xml)."""
    if shutil.which("make") is None:
        pytest.fail("make is needed to build examples/rt_loop")
    cmd = [
        "make",
        "-C",
        str(EXAMPLE),
        f"ROBOT={robot}",
        f"BUILD={build}",
        f"PHFORCE={REPO_ROOT}",
        f"PYTHON={sys.executable}",
        f"MUJOCO_DIR={MUJOCO_DIR}",
        f"SAN={san}",
        f"OPT={opt}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return build / "rt_loop", build / f"{robot}_plant.xml"


@pytest.fixture(scope="module")
def example(tmp_path_factory) -> tuple[Path, Path]:
    return make_example(tmp_path_factory.mktemp("rt_loop"))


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
def test_loop_runs_in_real_time_and_reports_latency(example, period):
    prog, xml = example
    res = run_loop(prog, xml, "--period", str(period), "--duration", "2")
    assert res["steps"] == round(2 / period) and res["period_s"] == period
    assert res["status"]["fault"] == 0
    for key in ("latency_us", "wakeup_lateness_us", "period_jitter_us", "monitor_latency_us"):
        s = res[key]
        assert 0 <= s["median"] <= s["p99"] <= s["max"] < 1e6, (key, s)
    assert 0 < res["latency_us"]["median"] < 0.1 * period * 1e6  # far below the period
    assert res["force_error_final_N"] < 0.2  # converging to f* = 10 N (robust law)
    assert res["monitor"]["flagged"] == 0 and res["monitor"]["jcl_final"] < 0.5


def test_c_loop_matches_the_python_plant(example, spec, ref, lib):
    """Same plant (exported MJCF) and controller: the C loop reproduces the Python closed loop."""
    prog, xml = example
    res = run_loop(prog, xml, "--period", "0.004", "--duration", "2", "--free-run")
    c = CController(lib, spec.name, "robust")
    q0 = target_configuration(spec, ref)
    sim = simulate(Plant(spec), lambda t, q, qd, f: c.step(q, qd, f, 0.004), q0, 2.0, 0.004)
    last = sim.t >= 1.0 - 1e-9
    py = float(np.mean(np.abs(sim.f[last, 0] - spec.f_star[0])))
    # the exported MJCF writes q0 with 6 significant digits: agreement to about 1e-5 relative
    assert res["force_error_final_N"] == pytest.approx(py, rel=1e-3)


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


def test_asan_ubsan_build_is_clean(tmp_path):
    prog, xml = make_example(tmp_path / "asan", san=SANITIZE, opt="-O1")
    for period in ("0.001", "0.004"):
        res = run_loop(prog, xml, "--period", period, "--duration", "2", "--free-run")
        assert "runtime error" not in res["stderr"] and res["status"]["fault"] == 0
