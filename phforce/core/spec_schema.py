"""The spec's schema, written once: every table and key of a spec file, its type and the
documentation row of docs/spec.md that explains it.

From this one source come
* the key and type check of the loader (:data:`TYPES`, read by ``phforce.core.spec._check_keys``;
  the values' ranges and cross-field rules stay in ``phforce.core.spec``; the ``[task]`` keys of
  each task kind come from its module in phforce/tasks/, which documents them in the Task kinds
  table),
* the key table of docs/spec.md (:func:`markdown_rows`) and
* a JSON Schema (:func:`json_schema`, written to docs/spec.schema.json) for editor completion
  and validation of TOML files (e.g. by taplo or Even Better TOML).

``python -m phforce.core.spec_schema`` rewrites both files; tests/test_spec_schema.py fails when the
committed ones differ. A new key is one :class:`Row` entry here (and its value check in
``phforce.core.spec``). The ``[servo] fdot_*`` row is rendered from the estimator table
(phforce.core.estimator_kinds).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from phforce.core import estimator_kinds

#: Kinds of value a key takes (the loader checks the type; values are checked by phforce.core.spec).
STR, INT, FLOAT, BOOL = "string", "integer", "number", "boolean"
STRINGS = "list of strings"
NUMBERS = "list of numbers"
MATRIX = "list of numbers or of rows of numbers"
NAME_NUMBERS = "table of names to numbers"
NUMBER_OR_NUMBERS = "number or table of names to numbers"
#: a list a task kind checks itself (phforce/tasks/)
LIST = "list"


@dataclass(frozen=True)
class Row:
    """One row of the spec table: the keys of one table (``""``: the top level, ``"a.b"``: the
    sub-table ``[a.b]``) that share a description, each with its kind."""

    table: str
    keys: tuple[tuple[str, str], ...]
    doc: str
    #: the admissible values of a string key (the JSON Schema's ``enum``), key -> values
    choices: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def heading(self) -> str:
        """The row's first cell: ```name```, or ```[table] key`, `other```."""
        first, *rest = (k for k, _ in self.keys)
        return ", ".join([f"`[{self.table}] {first}`" if self.table else f"`{first}`"]
                         + [f"`{k}`" for k in rest])  # fmt: skip


def _estimator_param_doc(p: estimator_kinds.Param) -> str:
    """One estimator key as the docs say it: name, meaning, unit, range, size and default."""
    size = {estimator_kinds.PER_DIRECTION: "m entries", estimator_kinds.CUBIC: "3 per direction"}
    rng = p.interval() if p.interval() == "> 0" else f"in {p.interval()}"
    parts = [
        p.unit,
        rng if p.shape == estimator_kinds.SCALAR else "",
        size.get(p.shape, ""),
        f"default {p.default_text()}",
    ]
    return f"`{p.key}`, {p.doc} ({'; '.join(x for x in parts if x)})"


def _estimator_row() -> Row:
    """The ``[servo] fdot_*`` row, from the estimator table (phforce.core.estimator_kinds)."""
    kinds = []
    for i, k in enumerate(estimator_kinds.KINDS):
        keys = "; ".join(_estimator_param_doc(estimator_kinds.param(key)) for key in k.keys)
        default = "default; " if i == 0 else ""
        kinds.append(f'`"{k.name}"` ({default}{k.equation}, {k.doc}: {keys})')
    listed = ", ".join(kinds[:-1]) + " or " + kinds[-1] if len(kinds) > 1 else kinds[0]
    return Row(
        "servo",
        (("fdot_estimator", STR),)
        + tuple(
            (p.key, FLOAT if p.shape == estimator_kinds.SCALAR else NUMBERS)
            for p in estimator_kinds.PARAMS
        ),
        f"the force-rate estimator `phf_step` runs (Appendix C): {listed}. See [Force-rate "
        "estimators](estimators.md)",
        choices=(("fdot_estimator", estimator_kinds.NAMES),),
    )


#: The top-level keys a spec must have.
REQUIRED = (
    "name",
    "urdf",
    "joints",
    "base_frame",
    "ee_frame",
    "task",
    "dynamics",
    "gains",
    "targets",
    "servo",
    "workspace",
)

ROWS: tuple[Row, ...] = (
    Row(
        "",
        (("name", STR),),
        (
            "robot name, an ASCII C identifier of at most 64 characters: the prefix of every "
            "generated symbol. Refused: C99 keywords, the runtime's names (`phf`, `phf_*`, `PHF_*`)"
            " and leading, trailing or double underscores"
        ),
    ),
    Row(
        "",
        (("urdf", STR),),
        (
            "URDF path, relative to the spec. A raw URDF is fine: every command reads the model "
            "URDF prepared from it (`phforce/core/model_urdf.py`: visuals, collisions, meshes, "
            "materials, gazebo, transmission and ros2_control elements and vendor `<dynamics>` "
            "attributes removed, `locked` joints fixed, continuous joints revolute with +-4 pi "
            "limits, a MuJoCo compiler block), kept once per content in `$PHFORCE_CACHE_DIR` "
            "(default `~/.cache/phforce`); a URDF that needs none of this (the shipped ones) is "
            "read as it is"
        ),
    ),
    Row(
        "",
        (("joints", STRINGS),),
        ("the joints used (revolute; n of them)"),
    ),
    Row(
        "",
        (("locked", NAME_NUMBERS),),
        (
            "joints of the URDF held fixed, `{ joint = value, ... }` (rad or m): each becomes a "
            "fixed joint at that value in the model every command reads; every movable joint of the"
            " URDF must be in `joints` or `locked`"
        ),
    ),
    Row(
        "",
        (
            ("base_frame", STR),
            ("ee_frame", STR),
        ),
        (
            "URDF links, distinct (a joint of the same name does not count): the task is expressed "
            "in the base frame at the end-effector frame's origin. The `ee_frame` link, with the "
            "links fixed to it, may carry at most 0.1 % of the robot's mass (the simulated force "
            "sensor sits at its origin and would measure the rest's inertia): put a massless tool "
            "link beyond a wrist link (`phforce new` does)"
        ),
    ),
    Row(
        "task",
        (("type", STR),),
        (
            "task coordinates of the end-effector frame (origin and, for `pose`, orientation), "
            "each with named coordinates: one of the task kinds in [Task kinds](#task-kinds) "
            "below, with the `[task]` keys each kind reads (a key of another kind is refused)"
        ),
    ),
    Row(
        "task",
        (
            ("constrained", STRINGS),
            ("m", INT),
        ),
        (
            "the names of the constrained coordinates r (any subset, m = their number); x is "
            "reordered as [r (in this order); s (the rest, in natural order)], and the manifest's "
            "`task.x` lists the order. `m` alone (legacy) constrains the first m natural "
            "coordinates"
        ),
    ),
    Row(
        "task",
        (("self_motion", STRINGS),),
        (
            "redundant arms (n joints > the task's coordinates): the coordinates that complete x to"
            " n, appended to the free s (after the task's own) and held by ks like them: "
            '`"joint:NAME"` (a revolute joint\'s angle) or `"swivel"` (the elbow\'s swivel angle, '
            "with `[task.swivel]`). See [Redundant arms](robots.md)"
        ),
    ),
    Row(
        "task.swivel",
        (
            ("shoulder", STR),
            ("elbow", STR),
            ("wrist", STR),
            ("reference", NUMBERS),
        ),
        (
            "the swivel angle's three links (their origins: S, E, W) and its reference axis (task "
            "frame, any non-zero length; default `[0, 0, 1]`)"
        ),
    ),
    Row(
        "task",
        (("frame", STR),),
        ("the URDF frame (fixed to the base) the task is expressed in; default `base_frame`"),
    ),
    Row(
        "dynamics",
        (("damping", MATRIX),),
        ("joint damping B (diagonal list or full symmetric positive definite matrix), N m s/rad"),
    ),
    Row(
        "dynamics",
        (
            ("gravity", NUMBERS),
            ("gravity_compensation", BOOL),
        ),
        (
            "gravity (m/s^2, URDF root frame; default `[0, 0, -9.81]`) and whether the laws add "
            "g(q) from the same model (u = J' v + g; default `true`). planar_elbow's joint axes are"
            " vertical: its g is identically 0"
        ),
    ),
    Row(
        "derive",
        (
            ("law", STR),
            ("jacobi_sweeps", INT),
        ),
        (
            "`auto` (default: `closed_form` for n = 2, else `kernels`), `closed_form` (n = 2: the "
            "whole law in CasADi with the closed-form 2x2 square root) or `kernels` (any n: CasADi "
            "kernels of x, J, M, g and their derivatives; T = sqrt(A), T^-1 and C(x, pi) in the C "
            "runtime, see docs/design-general-n.md); the runtime eigensolver's fixed sweep count "
            "(default max(4, n))"
        ),
    ),
    Row(
        "gains",
        (
            ("kf", FLOAT),
            ("ks", NUMBER_OR_NUMBERS),
            ("kpi", FLOAT),
            ("ksigma", FLOAT),
        ),
        (
            "gains of eqs 16, 27 and 34 (all > 0 and at most 1e12). `ks` is one number for every "
            "free coordinate, or `{ position = N/m, rotation = N m/rad }` per group; the runtime "
            "parameter vector is `[kf, ks, kpi, ksigma, f*, s*, w]`, the free coordinate i's spring"
            " ks w_i"
        ),
    ),
    Row(
        "targets",
        (
            ("f", NUMBERS),
            ("s", NUMBERS),
            ("s_deg", NUMBERS),
        ),
        (
            "f* (m entries, in the order of `constrained`; N, or N m for a constrained rotation "
            "coordinate) and s* (n - m entries, in x's order; `s_deg` in degrees, only when every "
            "free coordinate is an angle)"
        ),
    ),
    Row("servo", (("period_s", FLOAT),), "servo period (at most 1 s)"),
    _estimator_row(),
    Row(
        "workspace",
        (
            ("q_min", NUMBERS),
            ("q_max", NUMBERS),
            ("q_seed", NUMBERS),
        ),
        (
            "the joint region the checks sample; a seed for finding the target configuration (all "
            "within +-1000 rad)"
        ),
    ),
    Row(
        "environment",
        (
            ("stiffness", FLOAT),
            ("rest_length", FLOAT),
        ),
        (
            "simulation only: V = k (r - L0)^2 / 2 along each constrained r: the elastic chain "
            "(polar/spherical, r = the distance to the anchor) or an ideal spring along a position "
            "axis (cartesian/pose, relaxed at r = L0)"
        ),
    ),
    Row(
        "environment",
        (("stiffness_poly", NUMBERS),),
        (
            "simulation only: [k2, k3] (default [0, 0]): the force becomes f = k d + k2 d^2 + k3 "
            "d^3, d = r - L0 (MuJoCo 4's polynomial tendon stiffness [k, k2, k3] for the chain)"
        ),
    ),
    Row(
        "environment",
        (
            ("rotational_stiffness", FLOAT),
            ("rotational_rest", NUMBERS),
        ),
        (
            "simulation only, required exactly when a `pose` task constrains orientation "
            "coordinates (`rx`, `ry`, `rz`) and refused otherwise: a rotational spring on each, V ="
            " k_r (theta_j - theta0_j)^2 / 2 with k_r in N m/rad and theta0 (rad, one entry per "
            "constrained orientation coordinate in the order of `constrained`, within +-pi; default"
            " 0) on the rotation-vector components theta of R_ref' R; f_j is then the torque "
            'conjugate to theta_j (N m). See "A compliant surface" in [robots.md](robots.md)'
        ),
    ),
    Row(
        "simulation",
        (
            ("force_noise_std", FLOAT),
            ("seed", INT),
        ),
        (
            "simulation only: Gaussian noise (N, default 0) added to the force the plant reports, "
            "not to the physics, drawn once per servo sample from `numpy.random.default_rng(seed)` "
            "(default seed 0)"
        ),
    ),
    Row(
        "simulation",
        (
            ("duration_s", FLOAT),
            ("physics_dt_s", FLOAT),
            ("force_offset", NUMBERS),
            ("push_time_s", FLOAT),
            ("push_duration_s", FLOAT),
            ("push_force", NUMBERS),
        ),
        (
            "simulation only: horizon, MuJoCo step (the servo period must be a multiple), the "
            "calibration error d (applied task force = commanded + [d; 0], eq 22), and the push (a "
            "world-frame force on the tool; finite times). At most 1e8 physics steps (duration_s / "
            "physics_dt_s); `seed` >= 0"
        ),
    ),
    Row(
        "safety",
        (
            ("cond_J_max", FLOAT),
            ("force_range_N", NUMBERS),
            ("sigma_max", NUMBERS),
            ("tau_max", NUMBERS),
            ("tau_rate_max", NUMBERS),
            ("safe_damping", NUMBERS),
        ),
        (
            "limits enforced inside `phf_step` (all optional): the bound on cond_2(J) (default "
            "1e3), the force sensor's range (m entries, default 1000 N), the anti-windup box on "
            "sigma (default = force_range_N), the joint torque bound (default: the URDF's `effort` "
            "limits; the whole torque vector is scaled into it), an optional torque-rate limit (N "
            "m/s; default `inf`: off, see docs/safety-limits.md), and the diagonal D of the safe "
            "torque -D qdot (default diag(B)); every limit given must be finite"
        ),
    ),
    Row(
        "monitor",
        (
            ("stiffness", NUMBERS),
            ("force_offset", NUMBERS),
            ("tol_abs", FLOAT),
            ("tol_rel", FLOAT),
        ),
        (
            "defaults of the runtime passivity monitor (optional): k_hat, the controller's own "
            "estimate of the environment's stiffness (the shipped specs and `phforce new` state it,"
            " so that no scenario value reaches the C; when absent it falls back to each "
            "constrained coordinate's `environment.stiffness` or, for an orientation coordinate, "
            "`rotational_stiffness`, else 1000 N/m, and then an `[environment]` edit changes the "
            "stamp), d_hat (default 0) and the tolerances of the per-step bound (default 1e-3 J and"
            " 1e-3)"
        ),
    ),
)


def _python_type(kind: str) -> Any:
    """The loader's type tag of a kind (phforce.core.spec._check_keys)."""
    return {
        STR: str,
        INT: int,
        FLOAT: float,
        BOOL: bool,
        STRINGS: list,
        NUMBERS: list,
        MATRIX: list,
        LIST: list,
        NAME_NUMBERS: "numbers",
        NUMBER_OR_NUMBERS: "number or numbers",
    }[kind]


def _kind_keys() -> dict[str, str]:
    """The task kinds' own ``[task]`` keys (phforce/tasks/: each kind declares its keys and
    documents them in docs/spec.md's Task kinds table), key -> kind of value."""
    from phforce import tasks

    by_type = {str: STR, int: INT, float: FLOAT, bool: BOOL, list: LIST}
    return {key: by_type[t] for key, t in tasks.spec_keys().items()}


def _tables() -> dict[str, dict[str, str]]:
    """Table path -> {key: kind}: ROWS in order, then the task kinds' keys in ``task``."""
    out: dict[str, dict[str, str]] = {}
    for row in ROWS:
        table = out.setdefault(row.table, {})
        for key, kind in row.keys:
            if key in table:
                raise ValueError(f"spec schema: [{row.table}] {key} appears twice")
            table[key] = kind
    for key, kind in _kind_keys().items():
        if key in out["task"]:
            raise ValueError(f"spec schema: [task] {key} is a task kind's key and a row's")
        out["task"][key] = kind
    return out


def types() -> dict[str, Any]:
    """The nested key -> type tag mapping the loader checks a spec against (sub-tables are
    nested dicts)."""
    tables = _tables()
    root: dict[str, Any] = {}
    for path, keys in tables.items():
        node = root
        for part in [p for p in path.split(".") if p]:
            node = node.setdefault(part, {})
        node.update({k: _python_type(kind) for k, kind in keys.items()})
    return root


TYPES: dict[str, Any] = types()


def markdown_rows() -> list[str]:
    """The key table of docs/spec.md (header and one line per :class:`Row`)."""
    lines = ["| key | meaning |", "|---|---|"]
    lines += [f"| {row.heading()} | {row.doc} |" for row in ROWS]
    return lines


def _json_kind(kind: str) -> dict[str, Any]:
    number: dict[str, Any] = {"type": "number"}
    kinds: dict[str, dict[str, Any]] = {
        STR: {"type": "string"},
        INT: {"type": "integer"},
        FLOAT: number,
        BOOL: {"type": "boolean"},
        STRINGS: {"type": "array", "items": {"type": "string"}},
        NUMBERS: {"type": "array", "items": number},
        MATRIX: {
            "type": "array",
            "items": {"anyOf": [number, {"type": "array", "items": number}]},
        },
        NAME_NUMBERS: {"type": "object", "additionalProperties": number},
        LIST: {"type": "array"},
        NUMBER_OR_NUMBERS: {"anyOf": [number, {"type": "object", "additionalProperties": number}]},
    }
    return kinds[kind]


def json_schema() -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of a spec file: every table and key with its type and its
    documentation; unknown keys are refused, as the loader refuses them."""
    root: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "phforce robot spec",
        "type": "object",
        "properties": {},
        "required": list(REQUIRED),
        "additionalProperties": False,
    }
    for row in ROWS:
        node = root
        for part in [p for p in row.table.split(".") if p]:
            node = node["properties"].setdefault(
                part, {"type": "object", "properties": {}, "additionalProperties": False}
            )
        choices = dict(row.choices)
        for key, kind in row.keys:
            enum = {"enum": list(choices[key])} if key in choices else {}
            node["properties"][key] = {**_json_kind(kind), **enum, "description": row.doc}
    from phforce import tasks

    task = root["properties"]["task"]["properties"]
    for key, kind in _kind_keys().items():
        users = [name for name in tasks.kinds() if key in tasks.get(name).keys]
        task[key] = {
            **_json_kind(kind),
            "description": f"read by the task kinds {', '.join(users)} (docs/spec.md, Task kinds)",
        }
    return root


#: Where the generated files live, relative to the repository root.
DOC_PATH = Path("docs/spec.md")
SCHEMA_PATH = Path("docs/spec.schema.json")
#: The markers around the generated table in docs/spec.md.
BEGIN = "<!-- spec keys: generated by `python -m phforce.core.spec_schema`; do not edit by hand -->"
END = "<!-- end of spec keys -->"


def render_doc(text: str) -> str:
    """docs/spec.md's ``text`` with the table between :data:`BEGIN` and :data:`END` rendered
    anew."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"{DOC_PATH} lacks the markers of the generated spec table")
    before, rest = text.split(BEGIN, 1)
    _, after = rest.split(END, 1)
    return before + BEGIN + "\n" + "\n".join(markdown_rows()) + "\n" + END + after


def render_schema() -> str:
    """docs/spec.schema.json's content."""
    return json.dumps(json_schema(), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Rewrite docs/spec.md's key table and docs/spec.schema.json under the given root (default:
    the repository this module lies in)."""
    args = sys.argv[1:] if argv is None else argv
    root = Path(args[0]) if args else Path(__file__).resolve().parents[2]
    doc = root / DOC_PATH
    doc.write_text(render_doc(doc.read_text()))
    (root / SCHEMA_PATH).write_text(render_schema())
    print(f"wrote {doc} and {root / SCHEMA_PATH}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
