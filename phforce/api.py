"""phforce's Python API: spec -> compiled controller -> simulation and verification.

The names are re-exported by the package (``phforce.build``, ``phforce.Controller``, ...), which
imports this module only when one of them is first used. Output folders default to those of the
matching command (``phforce-out/<robot>`` and so on, relative to the working directory); pass
``out_dir`` to put a build elsewhere. Builds are cached: a build in ``out_dir`` whose spec,
generated C, runtime, generator and compiler are unchanged is reused
(:func:`phforce.toolchain.pipeline.cached_build`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from phforce.binding.controller import CController
from phforce.core.errors import PhforceError

if TYPE_CHECKING:
    import numpy as np

    from phforce.check.verify import VerifyOptions
    from phforce.core.console import Console
    from phforce.core.spec import RobotSpec
    from phforce.sim.plant import SimResult
    from phforce.toolchain.pipeline import BuildResult


def load_spec(spec: RobotSpec | str | Path) -> RobotSpec:
    """The validated spec: a :class:`~phforce.core.spec.RobotSpec` as given, a TOML file's path, or
    the name of a shipped robot (``"planar_elbow"``, ``"ur5"``, ``"jaco2"``)."""
    from phforce.core.spec import RobotSpec
    from phforce.core.spec import load_spec as _load

    return spec if isinstance(spec, RobotSpec) else _load(spec)


def _quiet_console() -> Console:
    from phforce.core.console import Console

    return Console(quiet=True)


def build(
    spec: RobotSpec | str | Path,
    out_dir: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> BuildResult:
    """Derive, emit and compile the controller of ``spec`` into ``out_dir`` (default
    ``phforce-out/<robot>``): ``out_dir/generated/<robot>`` and ``out_dir/lib<robot>.so``, or the
    build already there when it is current. ``log`` receives the pipeline's progress lines."""
    from phforce.toolchain.pipeline import cached_build

    s = load_spec(spec)
    out = Path(out_dir) if out_dir is not None else Path("phforce-out") / s.name
    return cached_build(s, out, log or (lambda _msg: None))


class Controller(CController):
    """A compiled controller (the ctypes binding of phforce.h): ``law``, ``step``, ``terms``,
    ``energy`` and the rest of :class:`~phforce.binding.controller.CController`.

    ``Controller(library, robot, mode)`` opens a library already compiled; :meth:`shipped` and
    :meth:`from_spec` compile one first. ``mode`` is ``"robust"`` (eqs 27-34) or ``"standard"``
    (eq 16). ``spec`` is the spec it was made from (None when opened from a library).
    """

    spec: RobotSpec | None = None

    @classmethod
    def shipped(
        cls, robot: str, mode: str = "robust", out_dir: str | Path | None = None
    ) -> Controller:
        """The controller of a shipped robot, compiled from its checked-in generated C into
        ``out_dir`` (default ``phforce-out/shipped/<robot>``; reused while current). The
        generated C must match its manifest and the robot's spec (IntegrityError otherwise)."""
        from phforce.codegen.manifest import check_generated
        from phforce.core.paths import generated_dir
        from phforce.core.spec import shipped_robots
        from phforce.toolchain.pipeline import cached_compile

        if robot not in shipped_robots():
            raise PhforceError(
                f"{robot!r} is not a shipped robot (shipped: {', '.join(shipped_robots())}); "
                "use Controller.from_spec for a spec file"
            )
        out = Path(out_dir) if out_dir is not None else Path("phforce-out") / "shipped" / robot
        spec = load_spec(robot)
        check_generated(generated_dir() / robot, spec.digest(), robot=robot)
        lib = cached_compile(generated_dir() / robot, out / f"lib{robot}.so")
        ctrl = cls(lib, robot, mode)
        ctrl.spec = spec
        return ctrl

    @classmethod
    def from_spec(
        cls, spec: RobotSpec | str | Path, mode: str = "robust", out_dir: str | Path | None = None
    ) -> Controller:
        """The controller of ``spec`` (a path, a shipped robot's name or a RobotSpec), built by
        :func:`build` into ``out_dir``."""
        s = load_spec(spec)
        ctrl = cls(build(s, out_dir).library, s.name, mode)
        ctrl.spec = s
        return ctrl


def simulate(
    spec: RobotSpec | str | Path,
    controller: str = "robust",
    backend: str = "c",
    out_dir: str | Path | None = None,
    duration_s: float | None = None,
    limits: bool = True,
    console: Console | None = None,
    library: str | Path | None = None,
) -> SimResult:
    """One closed-loop MuJoCo run of ``spec`` (as ``phforce simulate``): the ``controller`` law
    (``"robust"`` or ``"standard"``) on the ``backend`` (``"c"``: the compiled phf_step, built
    into ``out_dir``, default ``phforce-out/simulate/<robot>``, or the compiled ``library`` when
    given, e.g. ``Controller.shipped(robot).lib_path``; ``"numpy"``: the reference law) for
    ``duration_s`` (default the spec's), from :func:`target_configuration`, with the spec's
    calibration error and push. Returns the servo-rate samples (t, q, qdot, f, x, tau).
    ``console`` shows a progress bar. Needs ``phforce[sim]``."""
    from phforce.sim.simulate import run

    s = load_spec(spec)
    out = Path(out_dir) if out_dir is not None else Path("phforce-out") / "simulate" / s.name
    lib = Path(library) if library is not None else None
    return run(s, controller, backend, out, duration_s, limits, console or _quiet_console(),
               library=lib)  # fmt: skip


def simulate_laws(
    spec: RobotSpec | str | Path,
    laws: tuple[str, ...] = ("standard", "robust"),
    library: str | Path | None = None,
    out_dir: str | Path | None = None,
    duration_s: float | None = None,
) -> dict[str, SimResult]:
    """law -> its :func:`simulate` run (C backend, the spec's limits) for each of ``laws``, on the
    same plant, start, calibration error and push: the paper's standard/robust comparison
    (Fig. 4). ``library``, ``out_dir`` and ``duration_s`` as for :func:`simulate` (the library is
    built once and shared). Needs ``phforce[sim]``."""
    s = load_spec(spec)
    lib = library if library is not None else build(s, out_dir).library
    return {law: simulate(s, law, library=lib, duration_s=duration_s) for law in laws}


def target_configuration(spec: RobotSpec | str | Path) -> np.ndarray:
    """The joint configuration at the spec's target x* = [r0 + f*/k; s*]: zero force and
    free-coordinate errors (where :func:`simulate` and :func:`closed_loop` start)."""
    from phforce.reference.model import Reference
    from phforce.reference.model import target_configuration as _target

    s = load_spec(spec)
    return _target(s, Reference(s))


def closed_loop(
    spec: RobotSpec | str | Path,
    law: Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    duration_s: float | None = None,
    q0: np.ndarray | None = None,
    **plant_options: Any,
) -> SimResult:
    """The spec's MuJoCo plant driven by your own ``law(t, q, qdot, f) -> tau``, called once per
    servo period (the spec's ``period_s``) and held in between, for ``duration_s`` (default the
    spec's) from ``q0`` (default :func:`target_configuration`). ``plant_options`` go to
    :class:`~phforce.sim.plant.Plant` (``force_noise_std``, ``seed``, ``force_offset``, ``push``,
    ``stiffness_poly``, ...). Needs ``phforce[sim]``."""
    from phforce.sim.plant import Plant
    from phforce.sim.plant import simulate as _simulate

    s = load_spec(spec)
    if s.simulation is None:
        raise PhforceError(f"spec {s.name} has no [simulation]")
    start = target_configuration(s) if q0 is None else q0
    duration = s.simulation.duration_s if duration_s is None else float(duration_s)
    return _simulate(Plant(s, **plant_options), law, start, duration, s.period_s)


def verify(
    spec: RobotSpec | str | Path,
    options: VerifyOptions | None = None,
    console: Console | None = None,
    **option_fields: Any,
) -> dict:
    """Check the passivity proof on the compiled controller of ``spec`` (as ``phforce verify``);
    returns the JSON document (``doc["passed"]``, ``doc["checks"]``, ...). ``options`` (a
    :class:`~phforce.check.verify.VerifyOptions`) or its fields as keywords (``samples=1000``,
    ``skip=frozenset({"envelope"})``) say what runs; ``console`` shows the tables."""
    from dataclasses import replace

    from phforce.check.report import print_summary
    from phforce.check.verify import VerifyOptions, run_verify

    opts = replace(options or VerifyOptions(), **option_fields)
    doc = run_verify(load_spec(spec), opts, console or _quiet_console())
    if console is not None:
        print_summary(doc, console)
    return doc
