"""Where phforce's non-Python parts live: the C runtime and the checked-in generated code.

phforce is used from a source checkout (``pip install -e .``): the runtime and generated/ sit
beside the Python packages at the repository root.
"""

from __future__ import annotations

from pathlib import Path

from phforce.errors import PhforceError

REPO_ROOT = Path(__file__).resolve().parents[1]


def runtime_dir() -> Path:
    """The C runtime component (include/, src/)."""
    d = REPO_ROOT / "runtime"
    if not (d / "include" / "phforce.h").is_file():
        raise PhforceError(
            f"the C runtime is not at {d}; phforce must be installed from a source checkout "
            "with `pip install -e .`"
        )
    return d


def generated_dir() -> Path:
    """The checked-in generated C of the shipped robots."""
    return REPO_ROOT / "generated"
