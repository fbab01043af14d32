"""Export the MuJoCo validation plant as a self-contained MJCF file for C programs.

The file is the model :class:`phforce.sim.plant.Plant` builds (the URDF's arm, joint damping,
gravity, the tool site with its force and torque sensors, the elastic chain as a spatial tendon when
the task has one, the physics step and flags), written with ``MjSpec.to_xml``. What the Python plant
applies at run time rather than through the model travels as MuJoCo ``<custom><numeric>`` fields
(``m->numeric_data`` in C), so that a C program (examples/rt_loop) can reproduce the plant with
``mj_loadXML`` alone:

============================  =================================================================
``phf_force_offset`` (m)      calibration error d (eq 22): joint torque d J_r' added every substep
``phf_q0`` (n)                initial configuration (the target configuration x* = [L0 + f*/k; s*])
``phf_push`` (5)              push: start (s), duration (s), world-frame force (N) at the tool body
``phf_period`` (1)            the spec's servo period, s
``phf_dims`` (2 or 3)         chain only: world axes the distance r is measured in (polar: the
                              task plane)
``phf_spring`` (4)            axis springs only: k (N/m), L0 (m), k2, k3: the force along each
                              constrained axis is -(k e + k2 e^2 + k3 e^3) g_i, e = r_i - L0
``phf_axes`` (3 m)            axis springs only: the world-frame unit vectors g_i of the
                              constrained axes (the task frame's columns), r_i = g_i' (p - o)
``phf_origin`` (3)            axis springs only: o, the task frame's origin in the world
============================  =================================================================

Which task kinds export is each kind's ``exports_c`` (phforce/tasks/). The environment is told
apart by the model: a tendon ``phf_chain`` is the elastic chain (``polar``/``spherical`` tasks,
m = 1, MuJoCo applies it; the kind's ``chain_dims``); ``phf_spring`` means ideal springs along
position axes (``cartesian``/``pose`` tasks, e.g. ur5 and jaco2), which the C program
applies as an external wrench at the tool site every physics substep, as ``Plant._apply`` does
(force along the axis, the torque (p_site - p_com) x F about the tool body's centre of mass, in
``xfrc_applied``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from phforce import tasks
from phforce.core.errors import PhforceError
from phforce.core.spec import RobotSpec, load_spec

if TYPE_CHECKING:
    from phforce.sim.plant import Plant


def plant_numerics(
    spec: RobotSpec, q0: np.ndarray, plant: Plant | None = None
) -> dict[str, list[float]]:
    """The ``<custom><numeric>`` fields of the exported plant (see the module docstring).

    ``plant`` (the spec's :class:`~phforce.sim.plant.Plant`) is needed for axis-spring plants (the
    task frame's placement and the stiffness polynomial come from it).
    """
    from phforce.sim.plant import environment_kind

    sim = spec.simulation
    offset = list(sim.force_offset) if sim is not None else [0.0] * spec.m
    push = [0.0, 0.0, 0.0, 0.0, 0.0]
    if sim is not None and sim.push_duration_s > 0 and any(v != 0 for v in sim.push_force):
        push = [sim.push_time_s, sim.push_duration_s, *sim.push_force]
    out = {
        "phf_force_offset": [float(v) for v in offset],
        "phf_q0": [float(v) for v in q0],
        "phf_push": [float(v) for v in push],
        "phf_period": [float(spec.period_s)],
    }
    if environment_kind(spec) == "chain":
        dims = tasks.get(spec.task.kind).chain_dims(spec.task)
        out["phf_dims"] = [float(v) for v in dims]
        return out
    env = spec.environment
    if plant is None or env is None:
        raise PhforceError(f"spec '{spec.name}': axis-spring numerics need the plant")
    rot = np.asarray(plant.data.xmat[plant.frame_body], dtype=float).reshape(3, 3)
    axes = [rot[:, tasks.AXES[c]] for c in spec.task.names[: spec.m]]
    out["phf_spring"] = [float(env.stiffness), float(env.rest_length), *plant.stiffness_poly]
    out["phf_axes"] = [float(v) for a in axes for v in a]
    out["phf_origin"] = [float(v) for v in plant.data.xpos[plant.frame_body]]
    return out


@contextmanager
def _capturing_specs() -> Iterator[list]:
    """Record every MjSpec that ``mujoco.MjSpec.from_file`` makes inside the block.

    The plant builds its MjSpec locally and keeps only the compiled model; this gets the spec
    itself (for ``to_xml``) without duplicating the plant's construction.
    """
    from phforce.core.extras import require

    mujoco = require("mujoco", "the MuJoCo plant")

    made: list = []
    original = mujoco.MjSpec.from_file

    def from_file(*args: object, **kwargs: object) -> object:
        made.append(original(*args, **kwargs))
        return made[-1]

    mujoco.MjSpec.from_file = staticmethod(from_file)
    try:
        yield made
    finally:
        mujoco.MjSpec.from_file = original


def plant_xml(spec: RobotSpec, q0: np.ndarray | None = None) -> str:
    """The MJCF text of the spec's plant with the numerics; q0 defaults to the target config."""
    from phforce.sim.plant import Plant, environment_kind

    if not tasks.get(spec.task.kind).exports_c:
        exportable = [k for k in tasks.kinds() if tasks.get(k).exports_c]
        raise PhforceError(
            f"spec '{spec.name}': only elastic-chain and axis-spring plants "
            f"({', '.join(exportable)} tasks) can be exported as MJCF, not task "
            f"'{spec.task.kind}'"
        )
    if environment_kind(spec) == "surface":  # PhforceError for environments it cannot model
        raise PhforceError(
            f"spec '{spec.name}': its environment has rotational springs (constrained "
            f"{', '.join(spec.task.constrained)}); the exported plant carries axis springs "
            "(phf_spring) and elastic chains only, and examples/rt_loop applies no rotational "
            "spring: simulate it in Python (phforce demo / phforce verify) instead"
        )
    if q0 is None:
        from phforce.reference.model import Reference, target_configuration

        q0 = target_configuration(spec, Reference(spec))
    q0 = np.asarray(q0, dtype=float).reshape(-1)
    if q0.shape != (spec.n,) or not np.all(np.isfinite(q0)):
        raise PhforceError(f"q0 must be {spec.n} finite numbers, got {q0}")
    with _capturing_specs() as made:
        plant = Plant(spec)
    mspec = getattr(plant, "mjspec", None) or (made[-1] if made else None)
    if mspec is None:
        raise PhforceError("the MuJoCo plant did not come from MjSpec.from_file; cannot export")
    for name, data in plant_numerics(spec, q0, plant).items():
        mspec.add_numeric(name=name, size=len(data), data=data)
    mspec.compile()
    return mspec.to_xml()


def export_plant_xml(spec: RobotSpec, path: Path, q0: np.ndarray | None = None) -> Path:
    """Write :func:`plant_xml` to ``path`` (folders created); return ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(plant_xml(spec, q0))
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m phforce.sim.export SPEC FILE.xml``: the same as ``phforce export-plant``."""
    p = argparse.ArgumentParser(prog="python -m phforce.sim.export", description=__doc__)
    p.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    p.add_argument("out", help="MJCF file to write")
    args = p.parse_args(argv)
    try:
        export_plant_xml(load_spec(args.spec), Path(args.out))
    except PhforceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
