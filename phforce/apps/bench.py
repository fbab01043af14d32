"""``phforce bench``: run the benchmark scripts in ``benchmarks/`` and merge their JSON.

Each part is a script ``benchmarks/bench_<part>.py`` that accepts ``--json FILE`` and writes one
flat JSON object (dotted keys such as ``ur5.step_ns_median`` or
``pinocchio.ur5.crba_jacobians_ns_median``). The parts run one after another as subprocesses of
the same Python (so that timings do not share a process) and their objects are merged into one
document, with ``bench.parts`` (which ran), ``bench.missing`` (scripts not present) and
``bench.wall_s``. A part that fails makes the command fail (exit 1) after the others ran.

Ratios of figures measured in the same run are added (:func:`ratios`):
``ratio.<robot>.step_over_pinocchio`` (phf_step's median over Pinocchio's crba +
computeJointJacobians on the same robot) and ``ratio.panda.step_over_ur5`` (the redundant arm's
phf_step over the 6-DOF one's).

With valgrind installed, the "step" part also measures the flops per call of phf_step and
phf_law (``<robot>.flops_per_step``, ``<robot>.flops_per_law``: callgrind's executed
instructions weighted by the per-lane rule of ``benchmarks/flops.py``) and the distance of the
medians from the machine's flop bound (``<robot>.step_over_flop_bound``; the bound's terms in
``flops.*``); the "peer" part the same for the peers (``peer.ur5.<fn>_flops``). Without
valgrind they say so (``flops.skipped``, ``peer.flops_skipped``) and the rest runs.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from phforce.core.errors import CheckFailed, PhforceError
from phforce.core.paths import REPO_ROOT, checkout_dir
from phforce.core.schema import SCHEMA_VERSION

#: The parts run by default, in order: the phforce step time first, then the Pinocchio baseline.
PARTS = ("step", "pinocchio")
#: Parts run only when named (``phforce bench verify``): the throughput of ``phforce verify``'s
#: proof checks (``benchmarks/bench_verify.py``: 1e5 states per robot, a few minutes; keys
#: ``verify.<robot>.states_per_s`` and the rest, ``verify.goal_met``); the C++ peer of ur5's
#: phf_law on Pinocchio + Eigen (``benchmarks/bench_peer.py``: a build of a few minutes, checked
#: against phf_law to 1e-8 before it is timed; keys ``peer.ur5.*`` and
#: ``ratio.ur5.peer_tuned_over_step``).
OPTIONAL_PARTS = ("verify", "peer")


def bench_dir() -> Path:
    """The repository's benchmarks/ folder (a source checkout's; PhforceError when phforce is
    installed or the folder is missing)."""
    d = checkout_dir("phforce bench (the scripts in benchmarks/)") / "benchmarks"
    if not d.is_dir():
        raise PhforceError(f"no benchmarks/ folder at {d}: run phforce from a source checkout")
    return d


def ratios(doc: dict[str, object]) -> dict[str, float]:
    """The ratios of medians in ``doc`` (module docstring) that its keys allow."""
    out: dict[str, float] = {}
    for key, value in doc.items():
        if not key.endswith(".step_ns_median") or key.count(".") != 1:
            continue
        robot = key.split(".")[0]
        pin_ns = doc.get(f"pinocchio.{robot}.crba_jacobians_ns_median")
        if isinstance(pin_ns, int | float) and isinstance(value, int | float) and pin_ns > 0:
            out[f"ratio.{robot}.step_over_pinocchio"] = round(float(value) / float(pin_ns), 3)
    panda, ur5 = doc.get("panda.step_ns_median"), doc.get("ur5.step_ns_median")
    if isinstance(panda, int | float) and isinstance(ur5, int | float) and ur5 > 0:
        out["ratio.panda.step_over_ur5"] = round(float(panda) / float(ur5), 3)
    return out


def run_bench(
    parts: list[str] | None = None,
    json_path: Path | None = None,
    extra: dict[str, list[str]] | None = None,
    log: Callable[[str], None] = lambda _msg: None,
) -> dict[str, object]:
    """Run the named parts (default: those of PARTS whose script exists; OPTIONAL_PARTS only
    when named); return the merged JSON.

    ``extra`` maps a part to additional command-line arguments for its script.
    """
    chosen = parts or list(PARTS)
    known = PARTS + OPTIONAL_PARTS
    unknown = [p for p in chosen if p not in known]
    if unknown:
        raise PhforceError(f"unknown bench part(s) {unknown}; known: {', '.join(known)}")
    doc: dict[str, object] = {}
    ran, missing, failed = [], [], []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="phforce-bench-") as tmp:
        for part in chosen:
            script = bench_dir() / f"bench_{part}.py"
            if not script.is_file():
                missing.append(script.name)
                log(f"{script.name}: not present, skipped")
                continue
            out = Path(tmp) / f"{part}.json"
            cmd = [sys.executable, str(script), "--json", str(out), *(extra or {}).get(part, [])]
            log(f"running {script.name}")
            t_part = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT)
            if proc.returncode != 0 or not out.is_file():
                tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-10:])
                failed.append(f"{script.name} (exit {proc.returncode}): {tail}")
                log(f"{script.name} failed (exit {proc.returncode})")
                continue
            part_doc = json.loads(out.read_text())
            if not isinstance(part_doc, dict):
                failed.append(f"{script.name}: its JSON is not an object")
                continue
            doc.update(part_doc)
            ran.append(part)
            log(f"{script.name}: {len(part_doc)} keys in {time.perf_counter() - t_part:.1f} s")
    doc.update(ratios(doc))
    doc["schema_version"] = SCHEMA_VERSION
    doc["bench.parts"] = ran
    doc["bench.missing"] = missing
    doc["bench.wall_s"] = round(time.perf_counter() - t0, 2)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(doc, indent=2) + "\n")
    if failed:
        raise CheckFailed("benchmark part(s) failed:\n" + "\n".join(failed))
    return doc
