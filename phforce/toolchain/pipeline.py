"""The build pipeline of one robot, in explicit stages: validate the spec, derive, emit, compile.

Each stage reports through an optional ``log`` callback, so the command line can show progress.
:func:`cached_build` reuses a previous build of the same content (see :func:`stale_reason`).
"""

from __future__ import annotations

import fcntl
import filecmp
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from phforce.codegen.build import compile_shared, compiler
from phforce.codegen.emit import EmitResult, library_versions
from phforce.codegen.kernels import emit_any
from phforce.codegen.manifest import check_generated
from phforce.core.errors import BuildError, SpecError
from phforce.core.paths import PACKAGE_DIR, checkout_dir, runtime_dir
from phforce.core.spec import (
    DEFAULT_COND_J_MAX,
    RobotSpec,
    check_against_urdf,
    load_spec,
    shipped_robots,
)
from phforce.derive.general import derive_any
from phforce.derive.model import build_rigid_body_model, crosscheck_with_pinocchio
from phforce.reference.model import Reference
from phforce.toolchain.cpackage import RUNTIME_ARCHIVE, package_files, write_package

Log = Callable[[str], None]


def _quiet(_: str) -> None:
    return None


@dataclass
class BuildResult:
    """Outputs of :func:`build_robot`: generated folder, shared library, op counts, stage times."""

    spec: RobotSpec
    gen_dir: Path
    library: Path
    emitted: EmitResult
    model_check: dict[str, float]
    seconds: dict[str, float] = field(default_factory=dict)
    #: True when :func:`cached_build` reused an earlier build (``model_check`` is then empty)
    reused: bool = False


def validate_for_build(spec: RobotSpec) -> None:
    """Stage 1: the checks every command runs before it builds, simulates or samples a spec:
    the spec against its URDF (:func:`~phforce.core.spec.check_against_urdf`) and the task's rank
    (:func:`check_task_rank`)."""
    check_against_urdf(spec)
    check_task_rank(spec)


def emit_spec(
    spec: RobotSpec,
    gen_dir: Path,
    log: Log = _quiet,
    validated: bool = False,
    shown: Path | None = None,
) -> tuple[EmitResult, dict, dict]:
    """Stages 1-3: check the spec (unless ``validated``: :func:`validate_for_build` ran), derive
    (with a Pinocchio cross-check), emit into ``gen_dir`` (logged as ``shown``, default
    ``gen_dir``)."""
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    if not validated:
        validate_for_build(spec)
    log(f"spec {spec.path.name}: valid ({spec.n} joints, m = {spec.m}, task {spec.task.kind})")
    rb = build_rigid_body_model(spec)
    model_check = crosscheck_with_pinocchio(spec, rb)
    derivation = derive_any(spec, rb)  # closed form (n = 2) or kernels ([derive] law)
    seconds["derive"] = time.perf_counter() - t0
    log(
        (
            "derived the kernels k0 (x, J, M, g) and kda (their derivatives); T, pi and C run in "
            "the C runtime "
            if spec.law == "kernels"
            else "derived M(q), x(q), J, T, pi, C_skew, C_sym and both laws "
        )
        + f"(model matches Pinocchio to {max(model_check.values()):.1e})"
    )
    t0 = time.perf_counter()
    emitted = emit_any(spec, derivation, gen_dir)
    seconds["emit"] = time.perf_counter() - t0
    ops = ", ".join(f"{k} {v}" for k, v in emitted.instructions.items())
    log(f"emitted C into {shown or gen_dir} (SX instructions: {ops})")
    return emitted, model_check, seconds


#: Configurations of the workspace sampled by :func:`check_task_rank`.
RANK_SAMPLES = 64
#: :func:`check_task_rank` refuses a task whose J is above cond_J_max on more than this fraction.
SINGULAR_FRACTION_MAX = 0.5


def check_task_rank(spec: RobotSpec, samples: int = RANK_SAMPLES) -> None:
    """Refuse a task whose Jacobian J = dx/dq is singular (cond_2(J) above ``safety.cond_J_max``,
    where phf_step refuses to run) at the seed configuration or over most of the workspace: a
    controller derived for it could never run (e.g. an ``ee_frame`` on a joint axis)."""
    from phforce.reference.workspace import sample_workspace

    ref = Reference(spec)
    limit = spec.safety.cond_J_max if spec.safety is not None else DEFAULT_COND_J_MAX
    conds = []
    with np.errstate(all="ignore"):  # an overflowing J reads as singular, without warnings
        for q in sample_workspace(spec, samples, seed=0):
            jac = ref.task(q)[1]
            if not np.all(np.isfinite(jac)):
                conds.append(math.inf)
                continue
            s = np.linalg.svd(jac, compute_uv=False)
            conds.append(s[0] / s[-1] if s[-1] > 0 else math.inf)
    where = str(spec.path)
    if not conds[0] <= limit:
        raise SpecError(
            "workspace.q_seed",
            f"the task Jacobian of '{spec.ee_frame}' is singular at the seed configuration "
            f"(cond_2(J) = {conds[0]:.3g} > safety.cond_J_max = {limit:g}): check ee_frame and "
            "the task type, or move q_seed",
            where,
        )
    bad = sum(not c <= limit for c in conds) / len(conds)
    if bad > SINGULAR_FRACTION_MAX:
        raise SpecError(
            "workspace",
            f"the task Jacobian of '{spec.ee_frame}' is singular (cond_2(J) > {limit:g}) on "
            f"{100 * bad:.0f} % of {len(conds)} sampled workspace configurations: shrink "
            "[workspace] away from the singularity or check ee_frame and the task",
            where,
        )


#: The lock file in an output folder: builds into one folder take turns (fcntl.flock).
LOCK_NAME = ".phforce.lock"
#: Prefix of the staging folders a build writes into before it moves its outputs into place.
STAGING_PREFIX = ".phforce-staging-"


def check_out_dir(out_dir: Path) -> None:
    """Refuse an output folder that is an existing non-folder or cannot be created (BuildError)."""
    probe = out_dir
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise BuildError(f"output folder {out_dir}: {probe} exists and is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise BuildError(f"output folder {out_dir}: {probe} is not writable")


@contextmanager
def locked_out_dir(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out_dir/.phforce.lock`` (creating ``out_dir``): concurrent
    builds into one folder run one after the other. A folder this call created is removed again
    when it holds nothing but the lock file afterwards (a failed first build leaves nothing)."""
    check_out_dir(out_dir)
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fh = open(out_dir / LOCK_NAME, "a")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise BuildError(f"cannot create output folder {out_dir}: {exc.strerror}") from None
    try:
        fcntl.flock(fh, fcntl.LOCK_EX)
        yield
    finally:
        if created and {p.name for p in out_dir.iterdir()} == {LOCK_NAME}:
            (out_dir / LOCK_NAME).unlink(missing_ok=True)
            try:
                out_dir.rmdir()
            except OSError:
                pass
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()


def _replace_dir(new: Path, target: Path, trash: Path) -> None:
    """Move folder ``new`` to ``target``, an existing ``target`` first moved to ``trash``."""
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.exists() or target.is_symlink():
        os.rename(target, trash)
    os.rename(new, target)


def build_robot(spec: RobotSpec, out_dir: Path, log: Log = _quiet) -> BuildResult:
    """Derive, emit into ``out_dir/generated/<robot>`` and compile ``out_dir/lib<robot>.so``, with
    its build stamp (:func:`build_stamp`) beside it, and the C package
    (:mod:`phforce.toolchain.cpackage`: the static libraries, ``include/``, ``cmake/`` and
    ``pkgconfig/``).

    The spec is validated before anything is written; the build runs in a staging folder inside
    ``out_dir`` under its lock (:func:`locked_out_dir`), and its outputs replace the earlier ones
    only when emit and compile both succeeded: a failed build leaves ``out_dir`` as it was.
    """
    validate_for_build(spec)
    with locked_out_dir(out_dir):
        return _build_locked(spec, out_dir, log)


def _staging_dir(out_dir: Path) -> Path:
    """A new staging folder in ``out_dir`` (locked), after removing those an interrupted build
    left (under the lock no other build is using one)."""
    for old in out_dir.glob(f"{STAGING_PREFIX}*"):
        shutil.rmtree(old, ignore_errors=True)
    try:
        return Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out_dir))
    except OSError as exc:
        raise BuildError(f"cannot write into {out_dir}: {exc.strerror}") from None


def _version() -> str:
    from phforce import __version__

    return str(__version__)


def _install_package(pkg: Path, out_dir: Path) -> None:
    """Move the C package's files (:mod:`phforce.toolchain.cpackage`) from ``pkg`` into ``out_dir``,
    one file at a time (``include/`` may hold the headers of other robots built into
    ``out_dir``)."""
    for path in sorted(p for p in pkg.rglob("*") if p.is_file()):
        target = out_dir / path.relative_to(pkg)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, target)


def _build_locked(spec: RobotSpec, out_dir: Path, log: Log) -> BuildResult:
    """:func:`build_robot` once the spec is validated and ``out_dir`` locked."""
    gen = out_dir / "generated" / spec.name
    lib = out_dir / f"lib{spec.name}.so"
    staging = _staging_dir(out_dir)
    try:
        gen_tmp = staging / "generated" / spec.name
        emitted, model_check, seconds = emit_spec(spec, gen_tmp, log, validated=True, shown=gen)
        t0 = time.perf_counter()
        pkg_tmp = staging / "package"
        archives = (pkg_tmp / f"lib{spec.name}.a", pkg_tmp / RUNTIME_ARCHIVE)
        pkg_tmp.mkdir()
        lib_tmp = compile_shared(gen_tmp, staging / lib.name, static=archives)
        seconds["compile"] = time.perf_counter() - t0
        stamp = build_stamp(gen_tmp)
        write_package(spec.name, gen_tmp, pkg_tmp, stamp["runtime_sha256"], _version())
        stamp_tmp = stamp_path(lib_tmp)
        stamp_tmp.write_text(json.dumps(stamp, indent=2, sort_keys=True) + "\n")
        # install: the stamp goes first and comes back last, so that an interrupted install
        # reads as stale (stale_reason) and is rebuilt
        stamp_path(lib).unlink(missing_ok=True)
        _replace_dir(gen_tmp, gen, staging / "previous")
        os.replace(lib_tmp, lib)
        _install_package(pkg_tmp, out_dir)
        os.replace(stamp_tmp, stamp_path(lib))
    except OSError as exc:
        raise BuildError(f"cannot write the build into {out_dir}: {exc}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    log(f"compiled {lib} (C99, -Wall -Wextra -Werror -pedantic) in {seconds['compile']:.1f} s")
    files = tuple(gen / f.name for f in emitted.files)
    emitted = EmitResult(gen, files, emitted.instructions)
    return BuildResult(spec, gen, lib, emitted, model_check, seconds)


def tree_sha256(*dirs: Path) -> str:
    """SHA-256 over the files under ``dirs`` (their paths relative to each folder and contents)."""
    h = hashlib.sha256()
    for d in dirs:
        for path in sorted(p for p in d.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            h.update(f"{d.name}/{path.relative_to(d).as_posix()}\0".encode())
            h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def _generator_sha256() -> str:
    """SHA-256 of the Python code that writes the C (derive/, codegen/, phforce/core/spec.py and
    phforce/core/records.py)."""
    import phforce.codegen
    import phforce.derive

    packages = (Path(phforce.derive.__file__).parent, Path(phforce.codegen.__file__).parent)
    h = hashlib.sha256(tree_sha256(*packages).encode())
    h.update((PACKAGE_DIR / "core" / "spec.py").read_bytes())
    h.update((PACKAGE_DIR / "core" / "records.py").read_bytes())
    return h.hexdigest()


def stamp_path(library: Path) -> Path:
    """The build stamp written beside ``library``: ``lib<robot>.so.build.json``."""
    return library.with_name(library.name + ".build.json")


def build_stamp(gen_dir: Path) -> dict[str, str]:
    """What a library compiled from ``gen_dir`` depends on besides its spec: the hashes of the
    generated C, of runtime/include and runtime/src, and of the code generator, and the compiler."""
    rt = runtime_dir()
    return {
        "generated_sha256": tree_sha256(gen_dir),
        "runtime_sha256": tree_sha256(rt / "include", rt / "src"),
        "generator_sha256": _generator_sha256(),
        "compiler": compiler(),
    }


def _read_json(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def stale_reason(spec: RobotSpec, out_dir: Path) -> str | None:
    """Why the build of ``spec`` in ``out_dir`` cannot be reused; None when it can.

    Reusable: ``out_dir/lib<robot>.so``, ``out_dir/generated/<robot>`` and the C package's files
    (:func:`~phforce.toolchain.cpackage.package_files`) exist, the manifest's
    ``spec_sha256`` is ``spec.digest()``, its ``libraries`` are the installed versions, and the
    build stamp beside the library equals :func:`build_stamp` of the generated folder now.
    A current manifest whose files are not there as it records them (a file edited or deleted
    after the build) is not a reason to rebuild over them: IntegrityError, naming the file
    (:func:`~phforce.codegen.manifest.check_generated`).
    """
    gen = out_dir / "generated" / spec.name
    lib = out_dir / f"lib{spec.name}.so"
    if not lib.is_file():
        return f"no library {lib.name}"
    missing = [name for name in package_files(spec.name) if not (out_dir / name).exists()]
    if missing:
        return f"no {missing[0]} (the C package)"
    manifest = _read_json(gen / "manifest.json")
    if manifest is None:
        return f"no readable manifest in {gen}"
    if manifest.get("spec_sha256") != spec.digest():
        return "the spec hash differs from the manifest's"
    if manifest.get("libraries") != library_versions():
        return f"the library versions differ ({manifest.get('libraries')} -> {library_versions()})"
    if "sha256" not in manifest:
        return "the manifest has no file digests (written by an older phforce)"
    check_generated(gen)
    stamp = _read_json(stamp_path(lib))
    if stamp is None:
        return f"no readable build stamp {stamp_path(lib).name}"
    now = build_stamp(gen)
    changed = [k.removesuffix("_sha256") for k in now if stamp.get(k) != now[k]]
    if changed:
        return f"changed since the last build: {', '.join(changed)}"
    return None


def cached_compile(gen_dir: Path, library: Path, log: Log = _quiet) -> Path:
    """``compile_shared(gen_dir, library)``, unless ``library`` exists with a build stamp equal to
    :func:`build_stamp` of ``gen_dir`` (the same generated C, runtime, generator and compiler).
    Either way ``gen_dir`` must match its manifest first (IntegrityError naming the file)."""
    check_generated(gen_dir)
    stamp = build_stamp(gen_dir)
    if library.is_file() and _read_json(stamp_path(library)) == stamp:
        log(f"reusing {library} (compiled from the same {gen_dir.name} C and runtime)")
        return library
    library.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{library.name}.", suffix=".tmp", dir=library.parent)
    os.close(fd)
    try:  # compiled beside it and moved into place: a failed compile keeps the old library
        compile_shared(gen_dir, Path(tmp))
        stamp_path(library).unlink(missing_ok=True)
        os.replace(tmp, library)
    finally:
        Path(tmp).unlink(missing_ok=True)
    stamp_path(library).write_text(json.dumps(stamp, indent=2, sort_keys=True) + "\n")
    log(f"compiled {gen_dir} into {library}")
    return library


def _instructions(manifest: dict) -> dict[str, int]:
    return {k: int(f["instructions"]) for k, f in manifest.get("functions", {}).items()}


def cached_build(spec: RobotSpec, out_dir: Path, log: Log = _quiet) -> BuildResult:
    """:func:`build_robot`, or the earlier build in ``out_dir`` when :func:`stale_reason` finds
    it current (both under the folder's lock; the spec is validated first either way).
    IntegrityError when the build's generated files differ from its current manifest."""
    validate_for_build(spec)
    gen = out_dir / "generated" / spec.name
    lib = out_dir / f"lib{spec.name}.so"
    with locked_out_dir(out_dir):
        reason = stale_reason(spec, out_dir)
        if reason is None:
            log(f"reusing the build in {out_dir} (spec hash and library versions match)")
            files = tuple(sorted(p for p in gen.iterdir() if p.is_file()))
            emitted = EmitResult(gen, files, _instructions(_read_json(gen / "manifest.json") or {}))
            return BuildResult(spec, gen, lib, emitted, {}, reused=True)
        log(f"building: {reason}")
        return _build_locked(spec, out_dir, log)


def differing_files(a: Path, b: Path) -> list[str]:
    """Names of files that differ between two generated folders (missing on either side too)."""
    names = sorted({p.name for p in a.glob("*")} | {p.name for p in b.glob("*")})
    out = []
    for name in names:
        pa, pb = a / name, b / name
        if not (pa.is_file() and pb.is_file() and filecmp.cmp(pa, pb, shallow=False)):
            out.append(name)
    return out


def regenerate(
    robots: list[str] | None = None, dest: Path | None = None, log: Log = _quiet
) -> list[Path]:
    """Re-emit the shipped robots' C into ``dest`` (default: the repository's generated/; an
    installed phforce has none, and PhforceError says so), each robot's folder replaced whole
    once its emit succeeded (in a staging folder, under the lock)."""
    dest = dest if dest is not None else checkout_dir("phforce regenerate") / "generated"
    out = []
    for name in robots or shipped_robots():
        spec = load_spec(name)
        validate_for_build(spec)
        target = dest / name
        with locked_out_dir(dest):
            staging = _staging_dir(dest)
            try:
                emit_spec(spec, staging / name, log, validated=True, shown=target)
                _replace_dir(staging / name, target, staging / "previous")
            except OSError as exc:
                raise BuildError(f"cannot write {target}: {exc}") from None
            finally:
                shutil.rmtree(staging, ignore_errors=True)
        out.append(target)
    return out
