"""The compiled runtime and generated C, object by object: strict C99, nothing that allocates or
prints reachable from phf_step, and no global symbol without the robot's or the runtime's prefix;
and the shared library linked from them exports the public API only (PHF_API in the headers, the
generated ``<robot>_*`` functions), binds its own calls to itself (-Bsymbolic) and hides the
runtime's internals.

Every object of the runtime (runtime/src/*.c) and of each generated robot is compiled with the
strict flags; the symbols the objects leave undefined (``nm -u``), less those another phforce
object defines, are what the controller needs from the C library: they must be memory and math
functions only. That covers everything reachable from phf_step and more.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from phforce.codegen.build import (
    SHARED_LINK_FLAGS,
    STRICT_FLAGS,
    VISIBILITY_FLAGS,
    compiler,
    exported_symbols,
)
from phforce.core.paths import PACKAGE_DIR, generated_dir, runtime_dir

#: Never allowed: allocation, I/O, process control.
FORBIDDEN = {
    "malloc", "calloc", "realloc", "free", "aligned_alloc", "posix_memalign", "alloca",
    "printf", "fprintf", "sprintf", "snprintf", "vprintf", "vfprintf", "puts", "fputs", "putchar",
    "fwrite", "write", "abort", "exit", "_exit", "__assert_fail", "__printf_chk",
    "__fprintf_chk", "__sprintf_chk", "__snprintf_chk",
}  # fmt: skip
#: What the controller may take from the C library: memory and <math.h> functions.
ALLOWED = {
    "memcpy", "memmove", "memset", "memcmp",
    "sqrt", "cbrt", "hypot", "fabs", "fmin", "fmax", "copysign", "floor", "ceil", "round",
    "sin", "cos", "tan", "sincos", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
    "exp", "expm1", "log", "log1p", "log2", "log10", "pow", "fmod", "erf", "erfc",
}  # fmt: skip
#: The ifunc resolvers of the kernels' target_clones (codegen/emit.py, CLONES_PROLOGUE): libgcc's
#: CPU feature detection (cpuid), run once when the library is loaded, never in a step; and the
#: linker's GOT symbol they reference.
ALLOWED |= {"__cpu_indicator_init", "__cpu_features2", "_GLOBAL_OFFSET_TABLE_"}


def robots_with_generated_c() -> list[str]:
    """Robots that have a generated folder with a model descriptor."""
    return sorted(p.parent.name for p in generated_dir().glob("*/*_model.c"))


def _nm(args: list[str]) -> str:
    nm = shutil.which("nm")
    if nm is None:
        pytest.fail("nm (binutils) is needed for the symbol scan")
    return subprocess.run([nm, *args], capture_output=True, text=True, check=True).stdout


@pytest.fixture(scope="module", params=robots_with_generated_c())
def objects(request, tmp_path_factory) -> tuple[str, list[Path]]:
    """(robot, objects): runtime + generated C compiled one by one, strict flags, -O2, hidden
    visibility (as codegen/build.py compiles them)."""
    robot = request.param
    gen = generated_dir() / robot
    out = tmp_path_factory.mktemp(f"obj_{robot}")
    rt = runtime_dir()
    objs = []
    for src in [*sorted((rt / "src").glob("*.c")), *sorted(gen.glob("*.c"))]:
        obj = out / (src.stem + ".o")
        cmd = [compiler(), *STRICT_FLAGS, "-O2", "-fPIC", *VISIBILITY_FLAGS]
        cmd += ["-I", str(rt / "include"), "-I"]
        cmd += [str(gen), "-c", str(src), "-o", str(obj)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, f"strict compile of {src.name} failed:\n{proc.stderr}"
        objs.append(obj)
    return robot, objs


def _names(text: str, kinds: str | None = None) -> set[str]:
    out = set()
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 2 and (kinds is None or parts[-2] in kinds):
            out.add(parts[-1])
    return out


def test_nothing_allocates_or_prints(objects):
    _, objs = objects
    undefined = _names(_nm(["-u", *map(str, objs)]))
    defined = _names(_nm(["-g", "--defined-only", *map(str, objs)]))
    external = {s.split("@")[0] for s in undefined - defined}
    assert not external & FORBIDDEN, f"allocation or I/O reachable: {sorted(external & FORBIDDEN)}"
    assert external <= ALLOWED, f"unexpected libc symbols: {sorted(external - ALLOWED)}"


def test_every_global_symbol_is_prefixed(objects):
    robot, objs = objects
    defined = _names(_nm(["-g", "--defined-only", *map(str, objs)]), kinds="TDBRCGSV")
    assert "phf_step" in defined and f"{robot}_model" in defined
    stray = sorted(s for s in defined if not s.startswith(("phf_", f"{robot}_")))
    assert stray == [], f"symbols without the phf_ or {robot}_ prefix: {stray}"


def public_api() -> set[str]:
    """The functions the runtime's headers mark PHF_API."""
    names = set()
    for header in ("phforce.h", "phforce_kernels.h"):
        text = (runtime_dir() / "include" / header).read_text()
        names |= set(re.findall(r"^PHF_API [^;(]*?\b(phf_\w+)\(", text, re.M))
    return names


def binding_calls() -> set[str]:
    """The runtime functions the Python binding calls by name (``lib.phf_*``)."""
    text = "".join(
        (PACKAGE_DIR / f).read_text() for f in ("binding/controller.py", "binding/kernels.py")
    )
    return set(re.findall(r"\b(?:lib|L)\.(phf_\w+)", text))


@pytest.fixture(scope="module")
def shared(objects, tmp_path_factory) -> tuple[str, Path, list[Path]]:
    """(robot, library, objects): the objects linked as codegen/build.py links them."""
    robot, objs = objects
    lib = tmp_path_factory.mktemp(f"so_{robot}") / f"lib{robot}.so"
    cmd = [compiler(), *SHARED_LINK_FLAGS, *map(str, objs), "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return robot, lib, objs


def test_the_library_exports_the_public_api_only(shared):
    robot, lib, objs = shared
    api = public_api()
    assert {"phf_init", "phf_step", "phf_work_size", "phf_kernels_law"} <= api
    assert binding_calls() <= api, f"called by the binding, not PHF_API: {binding_calls() - api}"
    exported = set(exported_symbols(lib))
    runtime = {s for s in exported if s.startswith("phf_")}
    assert runtime == api, f"exported {sorted(runtime - api)}, missing {sorted(api - runtime)}"
    assert f"{robot}_model" in exported
    assert exported - runtime == {s for s in exported if s.startswith(f"{robot}_")}
    # internals: global in their objects (called across files), hidden in the library
    defined = _names(_nm(["-g", "--defined-only", *map(str, objs)]), kinds="T")
    hidden = {s for s in defined if s.startswith("phf_")} - api
    assert "phf_la_chol" in hidden and not hidden & exported


def test_the_library_binds_its_own_calls_to_itself(shared):
    _, lib, _ = shared
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.fail("readelf (binutils) is needed to read the dynamic section")
    dyn = subprocess.run([readelf, "-d", str(lib)], capture_output=True, text=True, check=True)
    assert re.search(r"\(FLAGS\)\s+.*\bSYMBOLIC\b", dyn.stdout), dyn.stdout
