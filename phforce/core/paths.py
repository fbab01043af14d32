"""Where phforce's non-Python parts live: the C runtime and the generated C of the shipped robots.

In a source checkout they sit at the repository root (``runtime/``, ``generated/``, beside the
Python packages). An installed phforce (a wheel, ``pip install .``) carries them as package data:
``phforce/_runtime`` and ``phforce/_generated``. The functions below answer for either layout,
the checkout first.
"""

from __future__ import annotations

from pathlib import Path

from phforce.core.errors import PhforceError

#: The folder of the phforce package.
PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: The folder above the package: the repository root in a source checkout.
REPO_ROOT = PACKAGE_DIR.parent


def in_checkout() -> bool:
    """Whether phforce runs from a source checkout (the repository's pyproject.toml, runtime/,
    generated/, derive/ and codegen/ beside the package), not from an installed copy."""
    return (
        (REPO_ROOT / "pyproject.toml").is_file()
        and (REPO_ROOT / "runtime" / "include" / "phforce.h").is_file()
        and (REPO_ROOT / "generated").is_dir()
        and (REPO_ROOT / "derive").is_dir()
        and (REPO_ROOT / "codegen").is_dir()
    )


def runtime_dir() -> Path:
    """The C runtime component (include/, src/): ``runtime/`` of the checkout, else the installed
    package's ``_runtime``."""
    d = REPO_ROOT / "runtime" if in_checkout() else PACKAGE_DIR / "_runtime"
    if not (d / "include" / "phforce.h").is_file():
        raise PhforceError(
            f"the C runtime is not at {d}: reinstall phforce (pip install phforce, or "
            "pip install -e . in a source checkout)"
        )
    return d


def generated_dir() -> Path:
    """The generated C of the shipped robots: ``generated/`` of the checkout, else the installed
    package's ``_generated``."""
    return REPO_ROOT / "generated" if in_checkout() else PACKAGE_DIR / "_generated"


def checkout_dir(what: str) -> Path:
    """The repository root; PhforceError naming ``what`` needs it when phforce is installed
    rather than run from a source checkout."""
    if not in_checkout():
        raise PhforceError(
            f"{what} needs a source checkout of phforce (this one is installed at {PACKAGE_DIR}): "
            "clone the repository and pip install -e . there"
        )
    return REPO_ROOT


def get_include() -> str:
    """The folder with phforce.h (and the runtime's other public headers), for ``-I``."""
    return str(runtime_dir() / "include")


def runtime_sources() -> list[str]:
    """The C runtime's source files, to compile with a robot's generated C."""
    return [str(p) for p in sorted((runtime_dir() / "src").glob("*.c"))]
