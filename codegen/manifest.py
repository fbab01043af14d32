"""The file digests of a generated folder's ``manifest.json``, and the check that reads them.

The emitter records the SHA-256 of every file it writes besides the manifest (the C, the headers
and ``spec.json``) under the manifest's ``sha256`` key. :func:`check_generated` is what every
reader of a generated folder runs first (the build, the build cache, ``phforce verify``): each
listed file must be there with that content, each C file's stamp must name the manifest's spec
digest and, when a spec is given, that digest must be the spec's. A folder that fails is
refused with one line naming the file (:class:`~phforce.core.errors.IntegrityError`).
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from phforce.core.errors import IntegrityError

#: The manifest's file name in a generated folder.
MANIFEST_NAME = "manifest.json"

#: The spec digest in a generated file's stamp (codegen/emit.py's STAMP).
_STAMP_DIGEST = re.compile(r"\(sha256 ([0-9a-f]{64})\)")


def sha256_hex(data: bytes) -> str:
    """The SHA-256 of ``data`` as 64 hex digits."""
    return hashlib.sha256(data).hexdigest()


def file_digests(files: dict[str, bytes]) -> dict[str, str]:
    """The manifest's ``sha256`` entry for the files (name -> content) an emitter writes."""
    return {name: sha256_hex(data) for name, data in sorted(files.items())}


def read_manifest(gen_dir: Path) -> dict:
    """The manifest of ``gen_dir``; IntegrityError when it is missing or not a JSON object."""
    path = gen_dir / MANIFEST_NAME
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise IntegrityError(f"{path}: missing (not a generated folder)") from None
    except (OSError, ValueError) as exc:
        raise IntegrityError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise IntegrityError(f"{path}: not a JSON object")
    return doc


def _listed(gen_dir: Path, manifest: dict) -> dict[str, str]:
    """The manifest's ``sha256`` map, checked against its ``files`` list (plain file names)."""
    path = gen_dir / MANIFEST_NAME
    digests = manifest.get("sha256")
    if not isinstance(digests, dict) or not digests:
        raise IntegrityError(
            f"{path}: no file digests ('sha256'): re-emit the folder with this phforce"
        )
    files = manifest.get("files")
    if not isinstance(files, list) or sorted(files) != sorted(digests):
        raise IntegrityError(f"{path}: 'files' and 'sha256' list different files")
    for name, digest in digests.items():
        if not isinstance(name, str) or Path(name).name != name or name.startswith("."):
            raise IntegrityError(f"{path}: {name!r} is not a plain file name")
        if name == MANIFEST_NAME or not (isinstance(digest, str) and len(digest) == 64):
            raise IntegrityError(f"{path}: bad digest entry for {name!r}")
    return digests


def check_generated(
    gen_dir: Path, spec_digest: str | None = None, robot: str | None = None
) -> dict[str, bytes]:
    """The content of every file ``gen_dir``'s manifest lists (name -> bytes), once checked.

    IntegrityError, naming the file, when a listed file is missing or its SHA-256 differs from
    the manifest's, when a C file's stamp names another spec digest than the manifest, and with
    ``spec_digest`` when the manifest's ``spec_sha256`` is not that digest (the folder is stale;
    ``robot`` names the regenerate command in the message). Files the manifest does not list are
    not read."""
    manifest = read_manifest(gen_dir)
    digests = _listed(gen_dir, manifest)
    stamped = manifest.get("spec_sha256")
    contents: dict[str, bytes] = {}
    for name, want in sorted(digests.items()):
        path = gen_dir / name
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise IntegrityError(f"{path}: listed in {MANIFEST_NAME} but missing") from None
        except OSError as exc:
            raise IntegrityError(f"{path}: cannot read ({exc.strerror})") from None
        got = sha256_hex(data)
        if got != want:
            raise IntegrityError(
                f"{path}: content differs from {MANIFEST_NAME} (sha256 {got[:16]}..., the "
                f"manifest has {want[:16]}...): the generated C was edited; re-emit it"
            )
        if name.endswith((".c", ".h")):
            found = _STAMP_DIGEST.search(data[:400].decode("utf-8", "replace"))
            if found is None or found.group(1) != stamped:
                raise IntegrityError(
                    f"{path}: its stamp names spec sha256 "
                    f"{found.group(1)[:16] + '...' if found else '(none)'}, {MANIFEST_NAME} "
                    f"{str(stamped)[:16]}..."
                )
        contents[name] = data
    if spec_digest is not None and stamped != spec_digest:
        fix = f"phforce regenerate {robot}" if robot else "re-emit it from the spec"
        raise IntegrityError(
            f"{gen_dir / MANIFEST_NAME}: stale: stamped for spec sha256 {str(stamped)[:16]}..., "
            f"the spec's digest is {spec_digest[:16]}... ({fix})"
        )
    return contents


def main(argv: list[str] | None = None) -> int:
    """``python -m phforce.codegen.manifest DIR``: print the paths of the files DIR's manifest
    lists (one line, space-separated) once :func:`check_generated` found them as recorded, for
    build tools (examples/rt_loop/Makefile); exit 2 with the refusal on stderr otherwise."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m phforce.codegen.manifest GENERATED_DIR", file=sys.stderr)
        return 2
    gen = Path(args[0])
    try:
        names = sorted(check_generated(gen))
    except IntegrityError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(" ".join(str(gen / name) for name in names))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
