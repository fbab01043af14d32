"""`phforce bench` (phforce.apps.bench) merging, and the Pinocchio harness's build configuration.

The C++ harness itself is built and timed only by the benchmark (about a minute to compile).
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import phforce.apps.bench as bench
from phforce.core.errors import CheckFailed, PhforceError
from phforce.core.paths import REPO_ROOT


def _load_benchmark(name: str):
    """benchmarks/<name>.py imported as the module ``name``."""
    path = REPO_ROOT / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _load_bench_pinocchio():
    return _load_benchmark("bench_pinocchio")


def _fake_part(folder: Path, part: str, body: str) -> None:
    (folder / f"bench_{part}.py").write_text(
        "import argparse, json, sys\n"
        "p = argparse.ArgumentParser(); p.add_argument('--json'); a = p.parse_args()\n" + body
    )


def test_parts_are_merged(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "bench_dir", lambda: tmp_path)
    _fake_part(tmp_path, "step", "json.dump({'ur5.step_ns_median': 900.0}, open(a.json, 'w'))\n")
    _fake_part(
        tmp_path,
        "pinocchio",
        "json.dump({'pinocchio.ur5.crba_jacobians_ns_median': 1100.0}, open(a.json, 'w'))\n",
    )
    out = tmp_path / "out" / "bench.json"
    doc = bench.run_bench(json_path=out)
    assert doc["ur5.step_ns_median"] == 900.0
    assert doc["pinocchio.ur5.crba_jacobians_ns_median"] == 1100.0
    assert doc["bench.parts"] == ["step", "pinocchio"] and doc["bench.missing"] == []
    assert doc["schema_version"] == 1
    assert doc["ratio.ur5.step_over_pinocchio"] == round(900.0 / 1100.0, 3)
    assert "ratio.panda.step_over_ur5" not in doc  # no panda figure in this run
    assert json.loads(out.read_text()) == doc


def test_ratios_use_figures_of_the_same_document():
    doc = {
        "ur5.step_ns_median": 4000.0,
        "panda.step_ns_median": 5000.0,
        "pinocchio.panda.crba_jacobians_ns_median": 1250.0,
        "pinocchio.ur5.other": 1.0,
    }
    assert bench.ratios(doc) == {
        "ratio.panda.step_over_pinocchio": 4.0, "ratio.panda.step_over_ur5": 1.25,
    }  # fmt: skip


def test_missing_and_failing_parts(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "bench_dir", lambda: tmp_path)
    _fake_part(tmp_path, "pinocchio", "print('no headers', file=sys.stderr); sys.exit(2)\n")
    with pytest.raises(CheckFailed, match="bench_pinocchio.py \\(exit 2\\): no headers"):
        bench.run_bench()
    with pytest.raises(PhforceError, match="unknown bench part"):
        bench.run_bench(["nope"])
    (tmp_path / "bench_pinocchio.py").unlink()
    doc = bench.run_bench()
    assert doc["bench.parts"] == [] and doc["bench.missing"] == [
        "bench_step.py",
        "bench_pinocchio.py",
    ]


def test_harness_flags_come_from_pinocchios_cmake_config():
    bp = _load_bench_pinocchio()
    prefix = bp.cmeel_prefix()
    defs = bp.compile_definitions(prefix)
    for d in (
        "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
        "-DPINOCCHIO_WITH_URDFDOM",
        "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    ):
        assert d in defs
    assert not any("$<" in d for d in defs)
    urdf, q_min, q_max, joints = bp.robot_setup("ur5")
    assert urdf.name == "ur5.urdf" and len(q_min) == len(q_max) == len(joints) == 6


def test_eigensolver_benchmark_runs(tmp_path):
    """benchmarks/bench_eig.py builds its harness on the shipped UR5 and writes the three
    medians (a smoke test: the figures themselves are the script's output, not asserted)."""
    path = REPO_ROOT / "benchmarks" / "bench_eig.py"
    spec = importlib.util.spec_from_file_location("bench_eig", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "eig.json"
    assert mod.main(["--iterations", "200", "--warmup", "20", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["n"] == 6 and doc["states"] == 1000
    for key in ("a", "g", "pair"):
        assert doc[key]["median_ns"] > 0.0 and doc[key]["p99_ns"] >= doc[key]["median_ns"]


def _load_bench_peer():
    return _load_benchmark("bench_peer")


def test_peer_is_an_optional_part(tmp_path, monkeypatch):
    """`phforce bench peer` runs the C++ peer only when named (its build takes minutes)."""
    assert "peer" in bench.OPTIONAL_PARTS and "peer" not in bench.PARTS
    assert (REPO_ROOT / "benchmarks" / "bench_peer.py").is_file()
    assert (REPO_ROOT / "benchmarks" / "peer" / "ur5_peer.cpp").is_file()
    monkeypatch.setattr(bench, "bench_dir", lambda: tmp_path)
    for part in ("step", "pinocchio"):
        _fake_part(tmp_path, part, "json.dump({}, open(a.json, 'w'))\n")
    _fake_part(tmp_path, "peer", "sys.exit(5)\n")
    assert bench.run_bench()["bench.parts"] == ["step", "pinocchio"]  # not run by default
    with pytest.raises(CheckFailed, match="bench_peer.py \\(exit 5\\)"):
        bench.run_bench(["peer"])


def test_peer_refuses_a_mismatching_result():
    """The driver times nothing unless both variants match phf_law to the tolerance; its ratios
    are the medians of the per-repetition ratios (no C++ is compiled here)."""
    bp = _load_bench_peer()
    times = {"peer_tuned": [20.0, 30.0, 40.0], "peer_textbook": [50.0, 60.0, 70.0],
             "law": [4.0, 5.0, 6.0], "step": [4.0, 6.0, 8.0], "crba_jacobians": [1.0, 1.0, 1.0],
             "clock_overhead": [0.0, 0.0, 0.0]}  # fmt: skip
    good = {"refused": False, "max_rel_diff_tuned": 1e-13, "max_rel_diff_textbook": 2e-13,
            "states_checked": 2000, "iterations": 10, "repetitions": 3, **times}  # fmt: skip
    doc = bp.summarise(good)
    assert doc["peer.ur5.max_rel_diff"] == 2e-13
    assert doc["peer.ur5.tuned_ns_median"] == 30.0 and doc["peer.ur5.tuned_ns_spread"] == 20.0
    assert doc["ratio.ur5.peer_tuned_over_step"] == 5.0  # median of 5, 5, 5
    assert doc["ratio.ur5.peer_textbook_over_step"] == 10.0  # median of 12.5, 10, 8.75
    for bad in (
        {**good, "max_rel_diff_textbook": 3e-8},
        {**good, "max_rel_diff_tuned": float("nan")},
        {**good, "refused": True},
        {"refused": True, "max_rel_diff_tuned": 1e-3, "max_rel_diff_textbook": 1e-3},
    ):
        with pytest.raises(bp.BenchError, match="not timed"):
            bp.summarise(bad)
    with pytest.raises(bp.BenchError, match="not timed"):
        bp.summarise(good, tolerance=1e-14)


def _load_flops():
    path = REPO_ROOT / "benchmarks" / "flops.py"
    spec = importlib.util.spec_from_file_location("flops", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["flops"] = module
    spec.loader.exec_module(module)
    return module


def test_flop_rule_per_instruction():
    """One flop per lane of add/sub/mul/div/sqrt, two per lane of an FMA; logic, compares,
    min/max and moves none."""
    fl = _load_flops()
    assert fl.instruction_flops("addsd", "%xmm1,%xmm0") == 1
    assert fl.instruction_flops("vmulsd", "%xmm2,%xmm1,%xmm0") == 1
    assert fl.instruction_flops("mulpd", "%xmm1,%xmm0") == 2
    assert fl.instruction_flops("vaddpd", "%ymm1,%ymm2,%ymm0") == 4
    assert fl.instruction_flops("vdivpd", "0x20(%rax),%zmm2,%zmm0") == 8
    assert fl.instruction_flops("sqrtsd", "%xmm1,%xmm0") == 1
    assert fl.instruction_flops("vfmadd231sd", "%xmm1,%xmm2,%xmm0") == 2
    assert fl.instruction_flops("vfnmadd213pd", "%ymm1,%ymm2,%ymm0") == 8
    assert fl.instruction_flops("vfmadd132pd", "%xmm1,%xmm2,%xmm0") == 4
    assert fl.instruction_flops("vaddps", "%ymm1,%ymm2,%ymm0") == 8
    for other in ("xorpd", "vandpd", "maxsd", "minpd", "ucomisd", "movsd", "vunpcklpd",
                  "cvtsi2sd", "vblendpd", "roundsd", "vpermpd", "add", "imul"):  # fmt: skip
        assert fl.instruction_flops(other, "%xmm1,%xmm0") == 0, other


def test_flop_bound_from_cpuinfo():
    """Flops per cycle from the ISA flags, the clock from cpufreq, the model name or cpu MHz."""
    fl = _load_flops()
    text = "model name\t: AMD EPYC\ncpu MHz\t\t: 2445.406\nflags\t\t: sse2 avx avx2 fma\n"
    b = fl.flop_bound(text, "")
    assert (b.flops_per_cycle, b.isa, b.clock_ghz, b.clock_source) == (
        16, "fma+avx2", 2.4454, "cpu MHz",
    )  # fmt: skip
    assert b.time_ns(16 * 2.4454 * 100) == pytest.approx(100.0)
    b = fl.flop_bound("model name : Intel Xeon @ 3.20GHz\nflags : avx avx512f fma avx2\n", "")
    assert (b.flops_per_cycle, b.clock_ghz, b.clock_source) == (32, 3.2, "model name")
    b = fl.flop_bound("model name : X\ncpu MHz : 1000\nflags : sse2 avx\n", "3500000\n")
    assert (b.flops_per_cycle, b.clock_ghz) == (8, 3.5)
    assert fl.flop_bound("flags : sse2\ncpu MHz : 2000\n", "").flops_per_cycle == 4
    with pytest.raises(fl.FlopError):
        fl.flop_bound("model name : X\n", "")


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind (callgrind)")
def test_flops_are_counted_from_the_executed_instructions(tmp_path):
    """A C function with a known operation count (scalar: 8 multiplies, 7 adds, 1 divide,
    1 square root = 17 flops), called 250 times from a loop that itself does arithmetic
    outside it: 17 flops per call, and the instruction count is callgrind's."""
    fl = _load_flops()
    src = tmp_path / "known.c"
    src.write_text(
        "#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n"
        "__attribute__((noinline)) double kernel(const double *a, const double *b) {\n"
        "  double s = 0.0; int i;\n"
        "  for (i = 0; i < 8; ++i) s = i ? s + a[i] * b[i] : a[i] * b[i];\n"
        "  return sqrt(s) / a[0];\n}\n"
        "int main(int argc, char **argv) {\n"
        "  double a[8], b[8], t = 0.0; long k, n = atol(argv[1]); int i;\n"
        "  for (i = 0; i < 8; ++i) { a[i] = 1.0 + i; b[i] = 2.0 * i + 0.5; }\n"
        "  for (k = 0; k < n; ++k) { t += kernel(a, b) * 1.5; a[0] += 1e-3; }\n"
        '  printf("%g\\n", t); return 0;\n}\n'
    )
    exe = tmp_path / "known"
    cc = shutil.which("cc") or "gcc"
    subprocess.run(
        [cc, "-O1", "-fno-tree-vectorize", "-ffp-contract=off", "-fno-math-errno",
         str(src), "-o", str(exe), "-lm"],
        check=True,
    )  # fmt: skip
    c = fl.count_flops([str(exe), "250"], "kernel", 250, tmp_path)
    assert c.flops_per_call == 17.0
    assert c.by_kind == {"arith sd": 17.0}
    assert 17 < c.instructions_per_call < 200


def test_runtime_comparison_runs(tmp_path):
    """benchmarks/compare_runtime.py builds the base revision's runtime and the working tree's
    into two libraries of the same generated C, loads both into one process and times them
    (a smoke test on planar_elbow against HEAD; the figures are the script's output)."""
    if shutil.which("git") is None or not (REPO_ROOT / ".git").exists():
        pytest.skip("needs a git checkout")
    path = REPO_ROOT / "benchmarks" / "compare_runtime.py"
    spec = importlib.util.spec_from_file_location("compare_runtime", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "compare.json"
    argv = ["--base", "HEAD", "--robots", "planar_elbow", "--iterations", "200", "--warmup",
            "20", "--repetitions", "2", "--no-count", "--json", str(out)]  # fmt: skip
    assert mod.main(argv) == 0
    doc = json.loads(out.read_text())
    assert len(doc["planar_elbow.step_new_over_base_by_repetition"]) == 2
    assert doc["planar_elbow.step_base_ns_median"] > 0 and doc["planar_elbow.law_new_ns_median"] > 0
    assert "planar_elbow.step_instructions_base" not in doc  # --no-count
