"""Emit a kernels-path robot (``[derive] law = "kernels"``, any n): CasADi kernels plus wrappers.

``<robot>_laws.c/.h`` hold the CasADi kernels k0, kda and jacobian (derive/general.py);
``<robot>_model.c`` holds the ``phf_kernels`` descriptor (runtime/include/phforce_kernels.h) and
small wrappers with CasADi's signature around the runtime's general-n laws
(``phf_kernels_law`` and friends), so that the ``phf_model`` descriptor -- and therefore the
controller, phf_step, phf_law, phf_terms and the ctypes binding -- are the same for both paths.
``<robot>_step.c`` holds phf_step's first stage (``<robot>_step_factor``: the factorisation
with the warm-started eigensolver and its cold fallback) with its own copy of the
``phf_kernels`` descriptor, so that the compiler sees its constants in both files. The dense
algebra instantiated for the compile-time n, twice over (PHF_CLONES), is most of a build's
compile time, and the first stage is the largest part of it; in two files it compiles on two
processes at once (codegen/build.py).
The descriptors are written with designated initialisers only, their field names from
phforce/core/records.py (independent of the field order).
"""

from __future__ import annotations

from pathlib import Path

import casadi as cs

from phforce.codegen import emit as base
from phforce.core.records import c_initializer
from phforce.core.spec import RobotSpec
from phforce.derive.general import KernelDerivation
from phforce.derive.law import PARAM_NAMES, Derivation
from phforce.derive.wrench import tool_function

#: PHF_KERNELS_WORK of runtime/include/phforce_kernels.h (doubles of runtime scratch).
KERNELS_WORK = 2048
#: Size of the wrappers' local argument/result pointer arrays (law_general.c).
KERNEL_PTRS = 8


#: wrappers whose runtime function is instantiated here for the compile-time n
#: (phforce_kernels_law.h): the robust law and phf_step's two stages of it
_INLINE_N = {"law": "law_i", "step_factor": "step_factor_i", "step_law": "law_finish_i"}


#: the wrappers in <robot>_step.c (the rest are in <robot>_model.c)
_STEP_STAGES = ("step_factor",)


def _signature(name: str, what: str) -> str:
    """A wrapper's C signature (CasADi's), for its definition and the declarations."""
    return (
        f"int {name}_{what}(const double **arg, double **res, phf_int *iw,\n    double *w, int mem)"
    )


def _wrapper(name: str, what: str, n: int) -> str:
    inline = _INLINE_N.get(what)
    call = f"phf_kernels_{inline}({n}, " if inline else f"phf_kernels_{what}("
    clones = "PHF_CLONES " if inline else ""  # the dense algebra's wrappers: built twice
    static = "" if what in _STEP_STAGES else "static "  # called from <robot>_model.c
    return (
        f"{clones}{static}{_signature(name, what)} {{\n"
        f"    (void)mem;\n"
        f"    return {call}&{name}_kernels_desc, arg, res, iw, w);\n"
        "}\n\n"
    )


#: The wrappers that instantiate the law's dense algebra (law, step_factor, step_law) carry
#: PHF_CLONES (codegen/emit.py's CLONES_PROLOGUE): GCC builds them for x86-64-v3 and the
#: baseline and the loader picks one per process, as for the kernels (the instruction counts:
#: `python benchmarks/bench_step.py --robots ur5 --callgrind`). No FMA under -std=c99, so both
#: builds compute the same bits. valgrind 3.19 cannot decode a register-to-register vmovq, which
#: GCC's AVX vectoriser makes of `b1[i] -= b2[i] + (i < m ? sigma[i] : 0.0)`: phforce_kernels_law.h
#: writes that as two loops; bench_step.py --callgrind runs the v3 builds under valgrind.

#: unrolled inner loops in the compile-time-n instantiation of the law (GCC only)
_UNROLL = (
    "#if defined(__GNUC__) && !defined(__clang__)\n"
    '#pragma GCC optimize("O3") /* the dense algebra of the law: vectorised */\n'
    '#define PHF_LA_UNROLL _Pragma("GCC unroll 8")\n'
    "#endif\n"
)


def _kernel_work(funcs: dict[str, cs.Function]) -> int:
    """Doubles of work k0 and kda need (the ``phf_kernels`` descriptor's ``sz_w``)."""
    return max(funcs[k].sz_w() for k in ("k0", "kda"))


def _prologue(name: str) -> str:
    """The pragmas, PHF_CLONES and includes both files of the dense algebra open with."""
    return (
        _UNROLL
        + base.CLONES_PROLOGUE
        + '#include "phforce.h"\n#include "phforce_kernels_law.h"\n'
        + f'#include "{name}_laws.h"\n\n'
    )


def _kernels_c(spec: RobotSpec, kd: KernelDerivation, funcs: dict[str, cs.Function]) -> str:
    """The joint damping and the ``phf_kernels`` descriptor (static, in both files)."""
    name, n = spec.name, spec.n
    kernel_w = _kernel_work(funcs)
    damping = ", ".join(
        base._c_double(spec.damping[i][j]) for j in range(n) for i in range(n)
    )  # column-major
    return (
        "/* joint damping B (column-major) */\n"
        + f"static const double {name}_damping[{n * n}] = {{{damping}}};\n\n"
        + c_initializer(
            "phf_kernels",
            f"{name}_kernels_desc",
            {
                "n": str(n),
                "m": str(spec.m),
                "k0": funcs["k0"].name(),
                "kda": funcs["kda"].name(),
                "sz_w": str(kernel_w),
                "damping": f"{name}_damping",
                "jacobi_sweeps": str(kd.sweeps),
                "jacobi_tol": base._c_double(kd.tol),
                "cond_A_max": base._c_double(kd.cond_max),
            },
        )
        + "\n"
    )


def _stage_prototypes(name: str) -> str:
    return "".join(f"{_signature(name, w)};\n" for w in _STEP_STAGES) + "\n"


def _step_c(
    spec: RobotSpec, kd: KernelDerivation, funcs: dict[str, cs.Function], stamp: str
) -> str:
    """phf_step's first stage of the robust law for the compile-time n (module docstring)."""
    name = spec.name
    return (
        stamp
        + _prologue(name)
        + _stage_prototypes(name)
        + _kernels_c(spec, kd, funcs)
        + "".join(_wrapper(name, w, spec.n) for w in _STEP_STAGES).rstrip("\n")
        + "\n"
    )


def _model_c(
    spec: RobotSpec, kd: KernelDerivation, funcs: dict[str, cs.Function], stamp: str
) -> str:
    name, n = spec.name, spec.n
    for f in funcs.values():
        if f.sz_arg() > KERNEL_PTRS or f.sz_res() > KERNEL_PTRS:
            raise ValueError(f"{f.name()}: more than {KERNEL_PTRS} argument/result pointers")
    kernel_w = _kernel_work(funcs)
    sz_arg = max(7, *(f.sz_arg() for f in funcs.values()))
    sz_res = max(7, *(f.sz_res() for f in funcs.values()))
    sz_iw = max(f.sz_iw() for f in funcs.values())
    sz_w = max(kernel_w + KERNELS_WORK, funcs["jacobian"].sz_w(), funcs["tool"].sz_w())
    params = ", ".join(base._c_double(v) for v in spec.params_vector())
    n_params = len(spec.params_vector())
    return (
        stamp
        + _prologue(name)
        + f"static const double {name}_default_params[{n_params}] = {{{params}}};\n\n"
        + _kernels_c(spec, kd, funcs)
        + "".join(
            _wrapper(name, w, n) for w in ("law", "law_standard", "terms", "energy", "step_law")
        )
        + f"/* phf_step's first stage: {name}_step.c */\n"
        + _stage_prototypes(name)
        + base._safety_c(spec)
        + base._estimator_c(spec)
        + c_initializer(
            "phf_model",
            f"{name}_model_desc",
            {
                "name": f'"{name}"',
                "n": str(n),
                "m": str(spec.m),
                "n_params": str(n_params),
                "law": f"{name}_law",
                "law_standard": f"{name}_law_standard",
                "terms": f"{name}_terms",
                "sz_arg": str(sz_arg),
                "sz_res": str(sz_res),
                "sz_iw": str(sz_iw),
                "sz_w": str(sz_w),
                "default_params": f"{name}_default_params",
                "period_s": base._c_double(spec.period_s),
                "fdot_cutoff_hz": base._c_double(spec.fdot_cutoff_hz),
                "jacobian": funcs["jacobian"].name(),
                "energy": f"{name}_energy",
                "limits": f"&{name}_limits",
                "monitor": f"&{name}_monitor",
                "estimator": f"&{name}_estimator",
                "step_factor": f"{name}_step_factor",
                "step_law": f"{name}_step_law",
                "tool": funcs["tool"].name(),
            },  # abi_version: the record's default, PHF_ABI_VERSION
            comments={"sz_w": "kernels' work + PHF_KERNELS_WORK"},
        )
        + "\n"
        + f"PHF_API const phf_model *{name}_model(void) {{ return &{name}_model_desc; }}\n\n"
        + f"PHF_API const phf_kernels *{name}_kernels(void) {{ return &{name}_kernels_desc; }}\n"
    )


def _model_h(spec: RobotSpec, stamp: str) -> str:
    text = base._model_h(spec, stamp)
    decl = f"PHF_API const phf_model *{spec.name}_model(void);\n"
    extra = (
        decl
        + "\n/** Its general-n kernels (phforce_kernels.h), for checks and benchmarks. */\n"
        + f"PHF_API const phf_kernels *{spec.name}_kernels(void);\n"
    )
    text = text.replace(decl, extra)
    return text.replace(
        '#include "phforce.h"\n', '#include "phforce.h"\n#include "phforce_kernels.h"\n'
    )


def task_manifest(spec: RobotSpec) -> dict[str, object]:
    """The task layout: x's entries by name (r first), and where each sits in the natural order."""
    t = spec.task
    return {
        "type": t.kind,
        "frame": t.frame or spec.base_frame,
        "natural": list(t.coordinates),
        "x": list(t.names),
        "r": list(t.constrained),
        "s": list(t.free),
        "x_from_natural": list(t.order),
        "note": "x = [r; s]: x[i] is natural coordinate x_from_natural[i] (constrained first)",
    }


def emit_kernels(spec: RobotSpec, kd: KernelDerivation, out_dir: Path) -> base.EmitResult:
    """Write the kernels-path C of ``spec`` into ``out_dir`` (created; phforce files replaced)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    funcs = {**kd.functions(), "tool": tool_function(spec, kd.rb)}
    name = spec.name
    ops = {k: f.n_instructions() for k, f in funcs.items()}
    digest = spec.digest()
    stamp, files = base.casadi_sources(name, funcs, digest)
    files.update(
        {
            f"{name}_model.c": _model_c(spec, kd, funcs, stamp),
            f"{name}_step.c": _step_c(spec, kd, funcs, stamp),
            f"{name}_model.h": _model_h(spec, stamp),
        }
    )
    manifest = {
        "robot": name,
        "generator": "phforce",
        "law": "kernels",
        "spec_sha256": digest,
        "libraries": base.library_versions(),
        "n": spec.n,
        "m": spec.m,
        "task": task_manifest(spec),
        "gravity_compensation": spec.gravity_compensation,
        "gravity": list(spec.gravity),
        "params": [
            *PARAM_NAMES,
            *[f"f_star[{c}]" for c in spec.task.constrained],
            *[f"s_star[{c}]" for c in spec.task.free],
            *[f"ks_weight[{c}]" for c in spec.task.free],
        ],
        "default_params": spec.params_vector(),
        "kernels": {
            "jacobi_sweeps": kd.sweeps,
            "jacobi_tol": kd.tol,
            "cond_A_max": kd.cond_max,
            "runtime_work_doubles": KERNELS_WORK,
            "runtime": "runtime/src/law_general.c",
        },
        "functions": {k: base._layout(f) for k, f in funcs.items()},
        "entry_point": f"const phf_model *{name}_model(void)",
        "safety": base._safety_manifest(spec),
        "fdot_estimator": base.estimator_manifest(spec),
    }
    return base.write_folder(spec, out_dir, files, manifest, ops)


def emit_any(
    spec: RobotSpec, derivation: KernelDerivation | Derivation, out_dir: Path
) -> base.EmitResult:
    """Emit either path: kernels (KernelDerivation) or the closed form (derive/law.Derivation)."""
    if isinstance(derivation, KernelDerivation):
        return emit_kernels(spec, derivation, out_dir)
    return base.emit_robot(spec, derivation, out_dir)
