"""A failed phf_init leaves a controller that every call refuses with PHF_ERR_ARG, and valgrind's
memcheck finds no read of memory the failed init left uninitialised (runtime/tests/failed_init.c,
with the generated planar_elbow)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from phforce.codegen.build import STRICT_FLAGS, compiler, generated_sources
from phforce.core.paths import generated_dir, runtime_dir

VALGRIND = shutil.which("valgrind")


def build_failed_init(out: Path, runtime: Path | None = None) -> Path:
    """runtime/tests/failed_init.c with the runtime (``runtime``: another copy of it) and the
    generated planar_elbow, unoptimised with debug information (what memcheck reports best)."""
    rt = runtime or runtime_dir()
    gen = generated_dir() / "planar_elbow"
    srcs = [rt / "tests" / "failed_init.c", *sorted((rt / "src").glob("*.c")),
            *generated_sources(gen)]  # fmt: skip
    cmd = [compiler(), *STRICT_FLAGS, "-O0", "-g", "-DPHF_NO_CLONES", "-I", str(rt / "include"),
           "-I", str(gen), *map(str, srcs), "-o", str(out), "-lm"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


def memcheck(exe: Path) -> subprocess.CompletedProcess:
    """``exe`` under valgrind's memcheck (exit 3 on any error it reports, leaks included)."""
    assert VALGRIND is not None
    return subprocess.run(
        [VALGRIND, "--error-exitcode=3", "--track-origins=yes", "--leak-check=full",
         "--errors-for-leak-kinds=definite", "-q", str(exe)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_a_failed_init_refuses_every_call_without_uninitialised_reads(tmp_path):
    proc = memcheck(build_failed_init(tmp_path / "failed_init"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert " 0 failed" in proc.stdout and "uninitialised" not in proc.stderr


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_memcheck_sees_a_controller_a_failed_init_left_uninitialised(tmp_path):
    """The harness can fail: with phf_init's clearing of the controller removed, memcheck reports
    the uninitialised model pointer the next call reads."""
    rt = Path(shutil.copytree(runtime_dir(), tmp_path / "runtime"))
    src = rt / "src" / "controller.c"
    text = src.read_text()
    guard = "    if (model == NULL || work == NULL) return PHF_ERR_ARG;"
    clear = "    memset(c, 0, sizeof(*c));\n" + guard
    assert text.count(clear) == 1
    src.write_text(text.replace(clear, guard))
    proc = memcheck(build_failed_init(tmp_path / "failed_init", rt))
    assert proc.returncode != 0
    assert "uninitialised" in proc.stderr
