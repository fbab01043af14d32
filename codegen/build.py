"""Compile a robot's generated C together with the runtime into a shared library.

The C is compiled as C99 with strict warnings as errors. The compiler is ``$CC`` or ``cc``; the
command is run as an argument list (no shell).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from phforce.errors import BuildError
from phforce.paths import runtime_dir

#: Flags every phforce C file must compile cleanly with.
STRICT_FLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror")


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
    """The generated C sources of one robot folder."""
    return sorted(gen_dir.glob("*.c"))


def compile_shared(gen_dir: Path, out: Path, opt: str = "-O2") -> Path:
    """Compile ``gen_dir``'s C with the runtime into the shared library ``out``; return ``out``."""
    srcs = generated_sources(gen_dir)
    if not srcs:
        raise BuildError(f"no generated C in {gen_dir}")
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [
        compiler(),
        *STRICT_FLAGS,
        opt,
        "-fPIC",
        "-shared",
        "-I",
        str(runtime_dir() / "include"),
        "-I",
        str(gen_dir),
        *map(str, srcs),
        *map(str, runtime_sources()),
        "-o",
        str(out),
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(
            f"compiling {gen_dir.name} failed ({' '.join(cmd[:6])} ...):\n{proc.stderr.strip()}"
        )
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
