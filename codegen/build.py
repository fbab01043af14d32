"""Compile a robot's generated C together with the runtime into a shared library.

The C is compiled as C99 with strict warnings as errors. The compiler is ``$CC`` or ``cc``; the
command is run as an argument list (no shell).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from phforce.codegen.manifest import check_generated
from phforce.core.errors import BuildError
from phforce.core.paths import runtime_dir

#: Flags every phforce C file must compile cleanly with.
STRICT_FLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror")

#: Symbol visibility of the libraries: only what phforce.h marks PHF_API (the runtime's public
#: functions, the generated ``<robot>_model``) and CasADi's exported functions (the generated
#: ``<robot>_*`` laws the Python binding calls by name) are exported; every other function of
#: the runtime and of the generated code is hidden.
VISIBILITY_FLAGS = (
    "-fvisibility=hidden",
    '-DCASADI_SYMBOL_EXPORT=__attribute__((visibility("default")))',
)

#: Link flags of the shared libraries: a library's calls into its own exported functions bind to
#: its own copy, so libraries of different robots loaded into one process (with RTLD_GLOBAL, or
#: as two controller plugins) each run their own runtime.
SHARED_LINK_FLAGS = ("-shared", "-Wl,-Bsymbolic")


#: Extra flags of the sanitizer builds of the C tests: ASan and UBSan, stop at the first report.
SANITIZE_FLAGS = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all")


def compile_sanitized_executable(
    sources: list[Path], out: Path, include_dirs: list[Path], defines: tuple[str, ...] = ()
) -> Path:
    """Compile a C program (strict flags plus SANITIZE_FLAGS) into ``out``; return ``out``."""
    cmd = [compiler(), *STRICT_FLAGS, *SANITIZE_FLAGS]
    for d in include_dirs:
        cmd += ["-I", str(d)]
    cmd += [*defines, *map(str, sources), "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiling {out.name} failed:\n{proc.stderr.strip()}")
    return out


def compiler() -> str:
    """The C compiler: ``$CC`` if set, else ``cc``."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler '{cc}' not found (set CC or install gcc)")
    return cc


def runtime_sources() -> list[Path]:
    """The runtime's C sources."""
    return sorted((runtime_dir() / "src").glob("*.c"))


def generated_sources(gen_dir: Path) -> list[Path]:
    """The generated C sources of one robot folder: the ``.c`` files its manifest lists, once
    :func:`~phforce.codegen.manifest.check_generated` found them as the manifest records."""
    return sorted(gen_dir / name for name in check_generated(gen_dir) if name.endswith(".c"))


def archiver() -> str:
    """The static archiver: ``$AR`` if set, else ``ar``."""
    ar = os.environ.get("AR", "ar")
    if shutil.which(ar) is None:
        raise BuildError(f"archiver '{ar}' not found (set AR or install binutils)")
    return ar


def _archive(objs: list[Path], out: Path) -> None:
    out.unlink(missing_ok=True)
    proc = subprocess.run(
        [archiver(), "rcs", str(out), *map(str, objs)], capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise BuildError(f"archiving {out.name} failed:\n{proc.stderr.strip()}")


#: what a generated file that instantiates the runtime's dense algebra for its compile-time n
#: includes (<robot>_model.c and <robot>_step.c of the kernels path): a few kB of source, but
#: the longest compiles of a build (measured: docs/design-general-n.md)
_DENSE_ALGEBRA = b'#include "phforce_kernels_law.h"'


def _compile_cost(src: Path) -> tuple[bool, int]:
    """The sort key of the parallel compiles, the longest first so that they end together: the
    dense algebra's files, then by size."""
    data = src.read_bytes()
    return _DENSE_ALGEBRA not in data, -len(data)


def compile_shared(
    gen_dir: Path,
    out: Path,
    opt: str = "-O2",
    static: tuple[Path, Path] | None = None,
) -> Path:
    """Compile ``gen_dir``'s C with the runtime into the shared library ``out``; return ``out``.

    Only the files ``gen_dir``'s manifest lists take part, with the content it records
    (:func:`~phforce.codegen.manifest.check_generated`; IntegrityError otherwise): they are
    copied into the build's own folder and compiled there, so that a file the manifest does not
    list is neither compiled nor found by an ``#include``. Each translation unit is compiled on
    its own, on up to one process per CPU at once (the CasADi kernels are by far the largest:
    most of the time of a 6-DOF build), then linked.

    Everything is compiled with VISIBILITY_FLAGS and linked with SHARED_LINK_FLAGS. With
    ``static = (robot_archive, runtime_archive)`` the same objects also go into two static
    libraries: the generated code's and the runtime's (see docs/c-api.md, C and C++ packages).
    """
    listed = check_generated(gen_dir)
    if not any(name.endswith(".c") for name in listed):
        raise BuildError(f"no generated C in {gen_dir}")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="phforce-build-") as tmp:
        src_dir = Path(tmp) / gen_dir.name
        src_dir.mkdir()
        for name, data in listed.items():
            (src_dir / name).write_bytes(data)
        srcs = sorted(src_dir / name for name in listed if name.endswith(".c"))
        includes = ["-I", str(runtime_dir() / "include"), "-I", str(src_dir)]
        flags = [*STRICT_FLAGS, opt, "-fPIC", *VISIBILITY_FLAGS, *includes]
        units = [*srcs, *runtime_sources()]
        objs = [Path(tmp) / f"{i:02d}_{src.stem}.o" for i, src in enumerate(units)]
        jobs = [
            [compiler(), *flags, "-c", str(src), "-o", str(obj)]
            for src, obj in zip(units, objs, strict=True)
        ]
        order = sorted(range(len(units)), key=lambda i: _compile_cost(units[i]))
        workers = max(1, min(len(jobs), os.cpu_count() or 1))
        with ThreadPoolExecutor(max_workers=workers) as pool:
            procs = list(
                pool.map(lambda i: subprocess.run(jobs[i], capture_output=True, text=True), order)
            )
        for i, proc in zip(order, procs, strict=True):
            if proc.returncode != 0:
                raise BuildError(
                    f"compiling {gen_dir.name} failed at {units[i].name} "
                    f"({' '.join(jobs[i][:6])} ...):\n{proc.stderr.strip()}"
                )
        link = [compiler(), *SHARED_LINK_FLAGS, *map(str, objs), "-o", str(out), "-lm"]
        proc = subprocess.run(link, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"linking {out.name} failed:\n{proc.stderr.strip()}")
        if static is not None:
            _archive(objs[: len(srcs)], static[0])
            _archive(objs[len(srcs) :], static[1])
    return out


def exported_symbols(lib: Path) -> list[str]:
    """Defined global symbols of a shared library (``nm -D --defined-only``)."""
    nm = shutil.which("nm")
    if nm is None:
        raise BuildError("nm not found (binutils)")
    proc = subprocess.run([nm, "-D", "--defined-only", str(lib)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"nm failed on {lib}: {proc.stderr.strip()}")
    syms = []
    for line in proc.stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in "TDBR":
            syms.append(parts[2])
    return sorted(syms)
