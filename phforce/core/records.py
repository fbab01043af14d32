"""The records that cross Python and C, each described once.

Every struct of the runtime's public headers that Python reads or writes, or that generated C
initialises, is a :class:`Record` here: its C name, its fields in order (name, C type, array
length as a number or an expression of the ``PHF_MAX_*`` constants, doc comment). From this one
description come

* the typedefs in the marked blocks of ``runtime/include/phforce.h`` and
  ``runtime/include/phforce_kernels.h`` (:func:`render_block`; ``python -m phforce.core.records``
  rewrites them, ``--check`` exits 1 where a header differs), with a field list per header
  (``PHF_RECORD_FIELDS``, ``PHF_KERNELS_RECORD_FIELDS``) from which ``runtime/src/layout.c``
  builds the table ``phf_record_layout()`` returns: each record's ``sizeof`` and each field's
  ``offsetof`` and size, as the compiler laid them out;
* the ctypes mirrors of the Python binding (:func:`mirror`), which the binding compares with
  that table when it loads a library (:func:`layout_mismatches`);
* the designated initialisers the emitters write into generated C (:func:`c_initializer`).

Only the standard library is imported, so that every layer (codegen, binding, tests) may import
this module. Why one module of this size: the record table and its three renderings (header,
ctypes, initialisers) are one definition; split, a field added in one place could miss another.
"""

from __future__ import annotations

import argparse
import ctypes
import re
import sys
import textwrap
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

#: PHF_ABI_VERSION of runtime/include/phforce.h: the binary layout these records describe (and
#: the calling convention of the phf_model functions). Change it with the header's when a
#: record's layout changes.
PHF_ABI_VERSION = 3

#: The array-size constants of runtime/include/phforce.h that field lengths may name.
CONSTANTS: dict[str, int] = {"PHF_MAX_N": 8, "PHF_MAX_M": 8}


@dataclass(frozen=True)
class Field:
    """One field of a record: ``ctype`` is its C type (``"double"``, ``"const double *"``,
    another record's name, ...), ``length`` its array length (None: not an array), ``doc`` its
    doc comment, ``default`` the C expression an emitter writes where it gives no value (None:
    the emitter must give one)."""

    name: str
    ctype: str
    doc: str
    length: int | str | None = None
    default: str | None = None


@dataclass(frozen=True)
class Record:
    """A C struct (``typedef struct { ... } name;``) declared in ``header``."""

    name: str
    header: str
    doc: str
    fields: tuple[Field, ...]

    def field(self, name: str) -> Field:
        """The field called ``name``; KeyError naming the record otherwise."""
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"{self.name} has no field {name!r}")


_H = "phforce.h"
_K = "phforce_kernels.h"
_FN = "phf_casadi_fn"

RECORDS: tuple[Record, ...] = (
    Record(
        "phf_limits",
        _H,
        'Safety limits applied inside phf_step() (see "Safety" above). The generated model '
        "carries the spec's [safety] values; phf_set_limits() replaces them. +INFINITY disables "
        "a limit (not D).",
        (
            Field("cond_J_max", "double", "bound on the 2-norm condition number of J (> 1)"),
            Field(
                "force_range",
                "double",
                "|f_i| <= force_range[i], N (> 0): the sensor's range",
                "PHF_MAX_M",
            ),
            Field(
                "sigma_max",
                "double",
                "anti-windup box |sigma_i| <= sigma_max[i], N (> 0)",
                "PHF_MAX_M",
            ),
            Field(
                "tau_max", "double", "|tau_i| <= tau_max[i] (vector scaled), N m (> 0)", "PHF_MAX_N"
            ),
            Field(
                "tau_rate_max",
                "double",
                "|tau_i - tau_prev_i| <= tau_rate_max[i] dt, N m/s (> 0)",
                "PHF_MAX_N",
            ),
            Field(
                "damping",
                "double",
                "D of the safe torque -D qdot, N m s/rad (finite, >= 0)",
                "PHF_MAX_N",
            ),
        ),
    ),
    Record(
        "phf_monitor_config",
        _H,
        "Defaults of the passivity monitor (the spec's [monitor] table).",
        (
            Field(
                "k_hat",
                "double",
                "environment stiffness estimate in the online Jcl, N/m (> 0)",
                "PHF_MAX_M",
            ),
            Field(
                "d_hat", "double", "calibration-offset estimate in the online Jcl, N", "PHF_MAX_M"
            ),
            Field(
                "tol_abs", "double", "absolute tolerance of the per-step increase bound, J (>= 0)"
            ),
            Field("tol_rel", "double", "tolerance relative to |Jcl| of the previous step (>= 0)"),
        ),
    ),
    Record(
        "phf_estimator_config",
        _H,
        "Estimator settings (all used kinds' fields must be valid; see phf_estimator_init).",
        (
            Field("kind", "phf_estimator_kind", "which estimator"),
            Field("m", "int", "constrained directions (1..PHF_MAX_M)"),
            Field("cutoff_hz", "double", "secant: low-pass cutoff, Hz (> 0)"),
            Field("gamma", "double", "Broyden: gain, 0 < gamma <= 1"),
            Field("dr_reg", "double", "Broyden: denominator dr'dr + dr_reg^2, m (> 0)"),
            Field("stiffness0", "double", "Broyden: initial diagonal of S, N/m", "PHF_MAX_M"),
            Field("k_eta", "double", "gradient: normalised step, 0 < k_eta < 2 (stability)"),
            Field("w_reg", "double", "gradient: denominator |W|^2 + w_reg^2, m (> 0)"),
            Field(
                "eta0",
                "double",
                "gradient: initial cubic coefficients per direction",
                "3 * PHF_MAX_M",
            ),
        ),
    ),
    Record(
        "phf_estimator",
        _H,
        "Estimator state. Treat as opaque.",
        (
            Field("config", "phf_estimator_config", "the settings it was initialised with"),
            Field("f_prev", "double", "the previous sample's force", "PHF_MAX_M"),
            Field("r_prev", "double", "the previous sample's r", "PHF_MAX_M"),
            Field("fdot", "double", "the last estimate", "PHF_MAX_M"),
            Field(
                "S",
                "double",
                "Broyden: stiffness estimate (row-major m x m)",
                "PHF_MAX_M * PHF_MAX_M",
            ),
            Field(
                "eta", "double", "gradient: cubic coefficients, 3 per direction", "3 * PHF_MAX_M"
            ),
            Field("have_prev", "double", "0 before the first update, 1 after"),
        ),
    ),
    Record(
        "phf_model",
        _H,
        "A generated robot: sizes, compiled laws and defaults. Filled by generated code; "
        "read-only.",
        (
            Field(
                "abi_version",
                "int",
                "PHF_ABI_VERSION of the runtime it was emitted for",
                default="PHF_ABI_VERSION",
            ),
            Field("name", "const char *", "robot name (the prefix of every generated symbol)"),
            Field("n", "int", "joints = task coordinates"),
            Field("m", "int", "constrained task coordinates r"),
            Field("n_params", "int", "length of the parameter vector"),
            Field(
                "law",
                _FN,
                "law(q, qdot, f, fdot, sigma, params) -> (tau, sigma_dot): robust law, eqs 27-34.",
            ),
            Field(
                "law_standard",
                _FN,
                "law_standard(q, qdot, f, params) -> tau: standard energy shaping, eq 16.",
            ),
            Field(
                "terms",
                _FN,
                "terms(q, qdot) -> (x, J, M, T, pi, C_skew, C_sym): the model, for checks.",
            ),
            Field("sz_arg", "size_t", "work size: argument pointers (max over functions)"),
            Field("sz_res", "size_t", "work size: result pointers (max over functions)"),
            Field("sz_iw", "size_t", "work size: integer work (max over functions)"),
            Field("sz_w", "size_t", "work size: real work (max over functions)"),
            Field("default_params", "const double *", "the spec's gains and targets"),
            Field("period_s", "double", "the spec's servo period"),
            Field("fdot_cutoff_hz", "double", "the spec's secant force-rate low-pass cutoff, Hz"),
            Field(
                "jacobian",
                _FN,
                "jacobian(q) -> (J (n*n, column-major), x (n)): the task Jacobian, for the "
                "conditioning check, and the task coordinates x = [r; s] (the estimators' "
                "r = x[:m], rdot = (J qdot)[:m]).",
            ),
            Field(
                "energy",
                _FN,
                "energy(q, qdot, f, sigma, params, k_hat, d_hat) -> (Jcl, parts (3), y (n)): "
                "monitor.",
            ),
            Field("limits", "const phf_limits *", "the spec's [safety] limits"),
            Field("monitor", "const phf_monitor_config *", "the spec's [monitor] defaults"),
            Field(
                "estimator",
                "const phf_estimator_config *",
                "The spec's force-rate estimator ([servo] fdot_estimator and its parameters; "
                "m = this m). NULL: the secant with fdot_cutoff_hz (phf_init fills the other "
                "fields with defaults).",
            ),
            Field(
                "step_factor",
                _FN,
                "Optional (NULL: phf_step() evaluates jacobian, computes the conditioning "
                "bound and then calls law): phf_step()'s robust law in two stages that share "
                "one evaluation and factorisation of the model at q (kernels-path models, "
                "phforce_kernels_law.h). step_factor(q, basis0) -> (J (n*n, column-major), "
                "x (n), cond (1), basis) writes what jacobian writes and the same bound on "
                "cond_2(J) that phf_step() computes otherwise (bit-identical where the "
                "compiler fuses no multiply-adds, as under -std=c99, when basis0 is NULL), "
                "keeps the factors in the work and returns PHF_FACTOR_*. basis0 (2 n^2 "
                "doubles, or NULL for the cold solve) is the previous call's basis: the "
                "eigenvectors of A = J M^-1 J' and of J'J there, from which the eigensolver "
                "is warm-started (PHF_WARM_SWEEPS sweeps; the cold fixed-sweep solve where "
                "that leaves a residual above PHF_WARM_TOL: phforce_kernels_law.h); basis "
                "(2 n^2 + 1 doubles, or NULL) gets this call's, then 1.0 where the warm "
                "result was kept, 0.0 where the cold solve ran; both may be the same buffer. "
                "A warm-started bound and law agree with the cold ones to rounding, not bit "
                "for bit.",
                default="NULL",
            ),
            Field(
                "step_law",
                _FN,
                "law's signature and result, finished from step_factor's factors: call it "
                "only right after a PHF_FACTOR_READY step_factor at the same q, with the same "
                "work and nothing evaluated in between (NULL with step_factor).",
                default="NULL",
            ),
            Field(
                "tool",
                _FN,
                "tool(q) -> (p (3), R (9, column-major), Jg (6*n, column-major), g_tool (3)): "
                "the end-effector frame's origin p and orientation R in the task frame, its "
                "geometric Jacobian [v; omega] = Jg qdot (task frame) and the spec's gravity "
                "vector in the end-effector frame (derive/wrench.py), for "
                "phf_wrench_force().",
            ),
        ),
    ),
    Record(
        "phf_sensor_mount",
        _H,
        "Where a wrist force/torque sensor sits on the tool link (the end-effector frame, "
        "ee_frame): its origin and axes in the end-effector frame. Fixed; set once with "
        "phf_set_sensor_mount().",
        (
            Field("position", "double", "sensor origin in the end-effector frame, m", 3),
            Field(
                "rotation",
                "double",
                "sensor axes in the end-effector frame (3 x 3 column-major, det +1)",
                9,
            ),
        ),
    ),
    Record(
        "phf_payload",
        _H,
        "What the sensor carries beyond its measuring plane (the tool), in the sensor frame, and "
        "its bias: set once with phf_set_payload() (phforce.reference.payload identifies them from "
        "static poses).",
        (
            Field("mass", "double", "payload mass, kg (>= 0)"),
            Field("com", "double", "payload centre of mass in the sensor frame, m", 3),
            Field(
                "bias_force",
                "double",
                "the sensor's force reading with no load, N (sensor frame)",
                3,
            ),
            Field(
                "bias_torque",
                "double",
                "the sensor's torque reading with no load, N m (sensor frame)",
                3,
            ),
        ),
    ),
    Record(
        "phf_monitor",
        _H,
        "State of the runtime passivity monitor (phf_monitor_init(), phf_monitor_update(): see "
        '"Runtime passivity monitor" below).',
        (
            Field(
                "config",
                "phf_monitor_config",
                "k_hat, d_hat, tolerances (from the model; may be edited)",
            ),
            Field("jcl", "double", "Jcl at the last update"),
            Field("parts", "double", "its terms: 1/2 z.z, U, 1/(2 ksigma) |sigma - d_hat|^2", 3),
            Field("increase", "double", "Jcl - Jcl_prev at the last update (0 on the first)"),
            Field("bound", "double", "the bound it was compared with"),
            Field("worst_excess", "double", "largest increase - bound over the flagged updates"),
            Field("updates", "unsigned long", "updates since init"),
            Field("flagged", "unsigned long", "updates that returned PHF_MONITOR_FLAG"),
            Field("y", "double", "passive output J^-1 T z at the last update", "PHF_MAX_N"),
            Field("tau_prev", "double", "tau at the last update", "PHF_MAX_N"),
            Field("have_prev", "double", "0 before the first update, 1 after"),
        ),
    ),
    Record(
        "phf_kernels",
        _K,
        "A kernels-path robot: filled by generated code; read-only.",
        (
            Field("n", "int", "joints = task coordinates"),
            Field("m", "int", "constrained task coordinates r (the first m entries of x)"),
            Field("k0", _FN, "k0(q, cos q, sin q) -> (x, J, M, g)"),
            Field("kda", _FN, "kda(q, cos q, sin q, u, GJ, GM) -> (dJ[u], dM[u], grad)"),
            Field("sz_w", "size_t", "real work of the kernels; the runtime scratch follows it"),
            Field("damping", "const double *", "B, n x n column-major"),
            Field("jacobi_sweeps", "int", "fixed number of cyclic Jacobi sweeps"),
            Field("jacobi_tol", "double", "largest accepted relative off-diagonal residual"),
            Field(
                "cond_A_max", "double", "largest accepted cond(A) = l_max / l_min (near-singular J)"
            ),
        ),
    ),
)

#: The headers with a block of records, and the name of each header's field list macro.
HEADERS: dict[str, str] = {_H: "PHF_RECORD_FIELDS", _K: "PHF_KERNELS_RECORD_FIELDS"}

BEGIN = (
    "/* BEGIN RECORDS: generated from phforce/core/records.py by\n"
    " * `python -m phforce.core.records`; do not edit by hand. */"
)
END = "/* END RECORDS */"
#: Column limit of the rendered C.
WIDTH = 100


def record(name: str) -> Record:
    """The record called ``name``; KeyError otherwise."""
    for r in RECORDS:
        if r.name == name:
            return r
    raise KeyError(f"no record {name!r} in phforce/core/records.py")


def length_value(length: int | str) -> int:
    """The value of an array length: a number, or a product of numbers and CONSTANTS names."""
    if isinstance(length, int):
        return length
    value = 1
    for term in length.split("*"):
        term = term.strip()
        value *= int(term) if term.isdigit() else CONSTANTS[term]
    return value


# ---- C -------------------------------------------------------------------------------------


def _declaration(f: Field) -> str:
    sep = "" if f.ctype.endswith("*") else " "
    arr = "" if f.length is None else f"[{f.length}]"
    return f"{f.ctype}{sep}{f.name}{arr};"


def _comment(text: str, indent: str, opener: str = "/**") -> list[str]:
    one = f"{indent}{opener} {text} */"
    if len(one) <= WIDTH:
        return [one]
    body = textwrap.wrap(text, WIDTH - len(indent) - 3)
    return [f"{indent}{opener}", *(f"{indent} * {line}" for line in body), f"{indent} */"]


def render_struct(rec: Record) -> str:
    """The C typedef of ``rec``: each field's doc follows it on its line where that fits in
    WIDTH columns (aligned with the others where that fits too), and precedes it otherwise."""
    decls = [_declaration(f) for f in rec.fields]
    inline = [
        4 + len(d) + 1 + len(f"/**< {f.doc} */") <= WIDTH
        for d, f in zip(decls, rec.fields, strict=True)
    ]
    col = max((len(d) for d, ok in zip(decls, inline, strict=True) if ok), default=0)
    lines = _comment(rec.doc, "")
    lines.append("typedef struct {")
    for d, f, ok in zip(decls, rec.fields, inline, strict=True):
        if ok:
            note = f"/**< {f.doc} */"
            pad = d.ljust(col) if 4 + col + 1 + len(note) <= WIDTH else d  # aligned where it fits
            lines.append(f"    {pad} {note}")
        else:
            lines += _comment(f.doc, "    ")
            lines.append(f"    {d}")
    lines.append(f"}} {rec.name};")
    return "\n".join(lines) + "\n"


def render_block(header: str, records: Iterable[Record] | None = None) -> str:
    """The marked block of ``header`` (a name of HEADERS): its records' typedefs, in order, and
    the field list macro runtime/src/layout.c expands into phf_record_layout()'s table."""
    recs = [r for r in (RECORDS if records is None else records) if r.header == header]
    parts = [BEGIN + "\n"]
    for r in recs:
        parts.append("\n" + render_struct(r))
    macro = HEADERS[header]
    items = []
    for r in recs:
        items.append(f"R({r.name})")
        items += [f"F({r.name}, {f.name})" for f in r.fields]
    parts.append(
        "\n/** The records above for phf_record_layout(): R(record) then F(record, field) for "
        "each\n * field, in order. */\n"
        f"#define {macro}(R, F) \\\n" + " \\\n".join(f"    {it}" for it in items) + "\n"
    )
    parts.append("\n" + END)
    return "".join(parts)


_BLOCK = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)


def render_header(text: str, header: str, records: Iterable[Record] | None = None) -> str:
    """``text`` (the header ``header``) with its marked block replaced by :func:`render_block`;
    ValueError where the text has not exactly one block."""
    found = _BLOCK.findall(text)
    if len(found) != 1:
        raise ValueError(f"{header}: expected one block '{BEGIN[:40]}...{END}', found {len(found)}")
    block = render_block(header, records)
    return _BLOCK.sub(lambda _: block, text)


def _c_value(value: object) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (tuple, list)):
        return "{" + ", ".join(_c_value(v) for v in value) + "}"
    raise TypeError(f"a C initialiser value is a C expression (str) or a list of them: {value!r}")


def c_initializer(
    record_name: str,
    variable: str,
    values: Mapping[str, object],
    comments: Mapping[str, str] | None = None,
    storage: str = "static const",
) -> str:
    """``storage record_name variable = { .field = value, ... };``: one designated initialiser
    per field of the record, in its order. ``values`` maps field names to C expressions (str)
    or lists of them (an array); a field it leaves out takes the record's ``default`` (an error
    where the record has none), a name the record lacks is an error. ``comments`` adds a C
    comment after a field's line."""
    rec = record(record_name)
    unknown = set(values) - {f.name for f in rec.fields}
    if unknown:
        raise KeyError(f"{record_name} has no field(s) {sorted(unknown)} (phforce/core/records.py)")
    lines = []
    for i, f in enumerate(rec.fields):
        if f.name in values:
            v = _c_value(values[f.name])
        elif f.default is not None:
            v = f.default
        else:
            raise KeyError(f"no value for {record_name}.{f.name}, and it has no default")
        comma = "," if i < len(rec.fields) - 1 else ""
        note = f" /* {comments[f.name]} */" if comments and f.name in comments else ""
        lines.append(f"    .{f.name} = {v}{comma}{note}\n")
    return f"{storage} {record_name} {variable} = {{\n" + "".join(lines) + "};\n"


# ---- ctypes ---------------------------------------------------------------------------------

_SCALARS: dict[str, Any] = {
    "double": ctypes.c_double,
    "int": ctypes.c_int,
    "size_t": ctypes.c_size_t,
    "unsigned long": ctypes.c_ulong,
    "long long": ctypes.c_longlong,
    "phf_estimator_kind": ctypes.c_int,  # a C enum: int-sized on every supported ABI
    "phf_casadi_fn": ctypes.c_void_p,  # a function pointer, called from C only
    "const char *": ctypes.c_char_p,
    "const double *": ctypes.POINTER(ctypes.c_double),
}

#: The ctypes class of each record, once built (:func:`mirror`).
_MIRRORS: dict[str, type[ctypes.Structure]] = {}

S = TypeVar("S", bound=type[ctypes.Structure])


def _ctype(ctype: str) -> Any:
    if ctype in _SCALARS:
        return _SCALARS[ctype]
    pointer = re.fullmatch(r"const (phf_\w+) \*", ctype)
    name = pointer.group(1) if pointer else ctype
    if name not in _MIRRORS:
        raise KeyError(
            f"{ctype}: not a known C type, nor a record whose ctypes mirror is built yet"
        )
    return ctypes.POINTER(_MIRRORS[name]) if pointer else _MIRRORS[name]


def ctypes_fields(record_name: str) -> list[tuple[str, Any]]:
    """The ctypes ``_fields_`` of a record (its nested and pointed-to records' mirrors must be
    built first)."""
    out = []
    for f in record(record_name).fields:
        t = _ctype(f.ctype)
        out.append((f.name, t if f.length is None else t * length_value(f.length)))
    return out


def mirror(record_name: str) -> Callable[[S], S]:
    """Class decorator: the ctypes Structure below becomes the mirror of ``record_name`` (its
    ``_fields_`` from the record, its ``__doc__`` kept or the record's)."""

    def make(cls: S) -> S:
        cls._fields_ = ctypes_fields(record_name)
        if not cls.__doc__:
            cls.__doc__ = f"{record_name} ({record(record_name).header})."
        _MIRRORS[record_name] = cls
        return cls

    return make


def mirror_class(record_name: str) -> type[ctypes.Structure]:
    """The ctypes mirror of ``record_name``: the class made with :func:`mirror`, or one built
    now from the record (not registered: a class made later with :func:`mirror` is the one)."""
    if record_name in _MIRRORS:
        return _MIRRORS[record_name]
    return type(record_name, (ctypes.Structure,), {"_fields_": ctypes_fields(record_name)})


@dataclass(frozen=True)
class LayoutEntry:
    """One row of phf_record_layout(): a record's sizeof (``field`` None) or a field's offset
    and size."""

    record: str
    field: str | None
    offset: int
    size: int


def python_layout(records: Iterable[Record] | None = None) -> list[LayoutEntry]:
    """The layout the ctypes mirrors give, in phf_record_layout()'s order."""
    out = []
    for r in RECORDS if records is None else records:
        cls = mirror_class(r.name)
        out.append(LayoutEntry(r.name, None, 0, ctypes.sizeof(cls)))
        for f in r.fields:
            desc = getattr(cls, f.name)
            out.append(LayoutEntry(r.name, f.name, desc.offset, desc.size))
    return out


def layout_mismatches(c_layout: Iterable[LayoutEntry]) -> list[str]:
    """How a library's phf_record_layout() differs from the ctypes mirrors (empty: it agrees):
    first the records and fields missing on either side, then each other sizeof, then each
    other field offset or size."""
    got = {(e.record, e.field): e for e in c_layout}
    want = {(e.record, e.field): e for e in python_layout()}
    known = {r for r, _ in want}
    missing, sizes, offsets = [], [], []
    for key, w in want.items():
        what = key[0] if key[1] is None else f"{key[0]}.{key[1]}"
        g = got.get(key)
        if g is None:
            missing.append(f"{what}: not in the library")
        elif key[1] is None and g.size != w.size:
            sizes.append(f"sizeof({what}) is {g.size} in the library, {w.size} here")
        elif key[1] is not None and (g.offset, g.size) != (w.offset, w.size):
            offsets.append(
                f"{what} at offset {g.offset} ({g.size} bytes) in the library, "
                f"{w.offset} ({w.size} bytes) here"
            )
    for key in got:
        if key[0] in known and key not in want:
            missing.append(f"{key[0]}.{key[1]}: in the library, not here")
    return missing + sizes + offsets


# ---- command line ---------------------------------------------------------------------------


def header_paths(include_dir: Path) -> dict[str, Path]:
    """The headers of HEADERS under ``include_dir``."""
    return {h: include_dir / h for h in HEADERS}


def stale_headers(include_dir: Path) -> list[Path]:
    """The headers under ``include_dir`` whose block differs from what RECORDS renders."""
    out = []
    for h, path in header_paths(include_dir).items():
        text = path.read_text()
        if render_header(text, h) != text:
            out.append(path)
    return out


def write_headers(include_dir: Path) -> list[Path]:
    """Re-render the block of every header under ``include_dir``; the headers changed."""
    changed = []
    for h, path in header_paths(include_dir).items():
        text = path.read_text()
        new = render_header(text, h)
        if new != text:
            path.write_text(new)
            changed.append(path)
    return changed


def main(argv: list[str] | None = None) -> int:
    """``python -m phforce.core.records [--check] [--include DIR]``: rewrite (or check) the record
    blocks of the runtime's headers."""
    from phforce.core.paths import runtime_dir

    ap = argparse.ArgumentParser(prog="python -m phforce.core.records", description=main.__doc__)
    ap.add_argument("--check", action="store_true", help="exit 1 where a header differs")
    ap.add_argument("--include", type=Path, default=None, help="default: the runtime's include/")
    args = ap.parse_args(argv)
    inc = args.include if args.include is not None else runtime_dir() / "include"
    if args.check:
        stale = stale_headers(inc)
        for p in stale:
            print(f"{p}: record block differs from phforce/core/records.py", file=sys.stderr)
        return 1 if stale else 0
    for p in write_headers(inc):
        print(f"rewrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
