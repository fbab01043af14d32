"""The version of the JSON documents that the ``phforce`` commands write.

Every document (demo, simulate, verify, workspace, estimators, bench) carries
``"schema_version": SCHEMA_VERSION``; the number changes when a key is renamed or removed or its
meaning changes, not when one is added.
"""

from __future__ import annotations

import json
from pathlib import Path

SCHEMA_VERSION = 1


def versioned(doc: dict) -> dict:
    """``doc`` with ``"schema_version"`` first (a new dict; ``doc`` is not changed)."""
    rest = {k: v for k, v in doc.items() if k != "schema_version"}
    return {"schema_version": SCHEMA_VERSION, **rest}


def dump(doc: dict, path: str | Path | None = None) -> str:
    """``doc`` as JSON text indented by 2; when ``path`` is given, also written there (with a
    final newline, its folder created). The benchmark scripts write their documents with it."""
    text = json.dumps(doc, indent=2)
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    return text
