"""Exception types of phforce. Every user-facing failure is one of these."""

from __future__ import annotations

#: Longest value quoted in an error message (longer ones are cut, see :func:`cut`).
SHOWN_MAX = 200


def cut(text: str, limit: int = SHOWN_MAX) -> str:
    """``text`` for a message: control characters escaped (``\\x00``), cut to ``limit``
    characters with a note of how many were left out."""
    if not text.isprintable():
        text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


class PhforceError(Exception):
    """Base class of every error phforce reports to a user (exit code 2 on the command line)."""


class SpecError(PhforceError):
    """A robot spec is invalid. ``field`` names the offending key (dotted path)."""

    def __init__(self, field: str, message: str, spec_path: str | None = None) -> None:
        self.field = field
        self.message = message
        self.spec_path = spec_path
        where = f"{spec_path}: " if spec_path else ""
        super().__init__(f"{where}spec field '{field}': {message}")


class BuildError(PhforceError):
    """The C compiler or the code generator failed."""


class ModelMismatchError(PhforceError):
    """Two models of the same robot (derived, Pinocchio, MuJoCo) disagree."""


class CheckFailed(PhforceError):
    """A numerical or symbolic check did not meet its tolerance."""


class IntegrityError(PhforceError):
    """A generated folder does not match its manifest (a file edited, missing or stale)."""


class LayoutError(PhforceError):
    """A compiled library's records (phf_record_layout(): sizeof, offsetof) differ from the
    binding's ctypes mirrors of them (phforce/core/records.py): it was built from another
    phforce.h."""
