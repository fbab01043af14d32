"""The task kinds: one module per ``[task] type``, each a :class:`~phforce.tasks.base.TaskKind`.

A kind holds everything phforce knows about its task coordinates, in one place:

* its natural coordinate names, which of them are angles (rad) and which a rotational spring
  may constrain;
* the ``[task]`` keys it reads and their validation (:meth:`TaskKind.parse`; the spec's key check
  takes the union of every kind's keys, and a key of another kind is refused by name);
* its CasADi chart (:meth:`casadi_coordinates`, :meth:`casadi_jacobian`), used by derive/task.py;
* its NumPy chart (:meth:`reference_chart`, with exact J and dJ/dq), used by
  phforce/reference/model.py, an implementation of its own: the reference stays independent of
  CasADi;
* its vectorised batch form (:meth:`batch_chart`, phforce/check/proofcheck.py) when it has one;
* what the MuJoCo plant needs (:meth:`measure`, :meth:`environment`, :meth:`chain_length` or
  :meth:`spring_length`), used by phforce/sim/plant.py;
* whether ``phforce export-plant`` (and so examples/rt_loop and benchmarks/bench_rt_loop.py)
  carries its plant (:attr:`exports_c`; phforce/sim/export.py asks :meth:`chain_dims`).
* whether and how ``phforce new`` writes a spec of the kind (:attr:`authorable`; the
  ``authoring_*`` methods, phforce/apps/new.py, whose ``--task`` choices are the authorable
  kinds).

Where the CasADi chart lives: in the kind's module, with ``import casadi`` inside the methods
derive/task.py calls. The registry is read by the spec loader (phforce/core/spec.py), which derive/
itself imports; a registry under derive/ would make the bottom layer (spec) import the layer
above it. With the lazy import, ``import phforce`` (and the spec loader, the reference, the
plant) builds no symbolic expression and needs no CasADi; the charts' shared CasADi helpers (the
rotation vector, the SO(3) left Jacobian) stay in derive/task.py and are imported from there
inside the methods. The NumPy chart and the environment import the reference's and the plant's
helpers the same way: this package sits in the bottom layer with :mod:`phforce.core`, and its
functions are the one place that reaches up into derive/, the reference and the plant
(tests/test_layers.py holds the layers and this exception).

Every consumer asks :func:`get` for the kind (``get`` raises a SpecError on ``task.type`` naming
the known kinds), and a method a kind does not support raises PhforceError naming the kind: an
unknown or unsupported kind fails loudly, nowhere falls through to another kind's formulas.

Adding a kind (the registry finds every module of this package; nothing else is edited):

1. a new module ``phforce/tasks/<kind>.py`` with a ``@register`` subclass of TaskKind: ``name``,
   ``coordinates``, ``angular``, ``rotations``, ``keys`` (reuse existing ``[task]`` keys where
   they mean the same; a new key is added to the spec's key check by declaring it here),
   ``summary``, ``key_docs``, ``environment_docs``, ``vectorised``, ``exports_c``;
2. :meth:`parse` (the fields it sets on TaskSpec: coordinates, anchor, plane, reference_rpy);
3. the two charts: :meth:`casadi_coordinates` (and :meth:`casadi_jacobian` unless the chart is
   a function of the tool position alone) and :meth:`reference_chart`, written independently;
   :meth:`batch_chart` with ``vectorised = True`` if proofcheck should not loop per sample;
4. the plant: :meth:`measure` and :meth:`environment`, with :meth:`chain_length` or
   :meth:`spring_length` for the environment it returns; :meth:`chain_dims` if it exports;
5. tests (tests/test_tasks.py's style): the CasADi and NumPy charts and Jacobians agree, the
   reference against finite differences, derive and compile a small spec, the closed loop in
   MuJoCo, the proof sections of verify;
6. ``python -m phforce.tasks --write`` regenerates the task-kinds table of docs/spec.md
   (tests/test_tasks.py fails while it differs).
7. for ``phforce new`` to write it (else leave ``authorable = False``: new refuses it by name):
   ``authorable = True``, ``default_constrained`` and ``constrainable`` (the one coordinate new
   constrains, among those the plant's environment supports), ``default_joints`` (the joint
   count it is the default for, equal to its number of coordinates, one kind per count; or
   None) and ``redundant`` (whether self-motion coordinates complete it on more joints), and
   the methods :meth:`authoring_rows`, :meth:`authoring_direction`, :meth:`authoring_anchor`,
   :meth:`authoring_jacobian`, :meth:`authoring_values`, :meth:`authoring_task_lines`
   (:func:`register` refuses an authorable kind without them); then a case in
   tests/test_new.py.
"""

from __future__ import annotations

import importlib
import pkgutil

from phforce.tasks.base import (
    AXES,
    NORMALS,
    PLANES,
    ROTATION_VECTOR,
    Chart,
    TaskKind,
    authorable_kinds,
    default_joint_counts,
    get,
    kinds,
    register,
    rpy_matrix,
    spec_keys,
)

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    if _module not in ("base", "docs", "__main__"):
        importlib.import_module(f"{__name__}.{_module}")


def angular_names() -> tuple[str, ...]:
    """Every kind's angular coordinate names (rad)."""
    return tuple(dict.fromkeys(c for k in kinds() for c in get(k).angular))


def rotation_names() -> tuple[str, ...]:
    """Every kind's coordinates that a rotational spring may constrain."""
    return tuple(dict.fromkeys(c for k in kinds() for c in get(k).rotations))


__all__ = [
    "AXES",
    "NORMALS",
    "PLANES",
    "ROTATION_VECTOR",
    "Chart",
    "TaskKind",
    "angular_names",
    "authorable_kinds",
    "default_joint_counts",
    "get",
    "kinds",
    "register",
    "rotation_names",
    "rpy_matrix",
    "spec_keys",
]
