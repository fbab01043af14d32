"""The records that cross Python and C (phforce/core/records.py): the header blocks, the ctypes
mirrors and the emitted initialisers come from one definition, and a library compiled with another
layout or ABI is refused."""

from __future__ import annotations

import ctypes
import json
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from phforce.binding.controller import CController, check_layout, library_layout, load_library
from phforce.codegen.build import compile_shared
from phforce.core import records
from phforce.core.errors import LayoutError
from phforce.core.paths import PACKAGE_DIR, generated_dir, runtime_dir

UPDATE = "python -m phforce.core.records"
ROBOT = "planar_elbow"


def test_header_blocks_are_rendered_from_the_records():
    stale = records.stale_headers(runtime_dir() / "include")
    assert not stale, f"{[p.name for p in stale]} differ from phforce/core/records.py: run {UPDATE}"


def test_header_constants_and_abi_version_are_the_records():
    header = (runtime_dir() / "include" / "phforce.h").read_text()
    for name, value in records.CONSTANTS.items():
        assert re.search(rf"^#define {name} {value}$", header, re.M), name
    (abi,) = re.findall(r"^#define PHF_ABI_VERSION (\d+)$", header, re.M)
    assert int(abi) == records.PHF_ABI_VERSION


def test_the_check_command_names_a_header_edited_by_hand(tmp_path, capsys):
    inc = tmp_path / "include"
    shutil.copytree(runtime_dir() / "include", inc)
    assert records.main(["--check", "--include", str(inc)]) == 0
    path = inc / "phforce.h"
    path.write_text(path.read_text().replace("double tol_rel;", "float tol_rel;"))
    assert records.main(["--check", "--include", str(inc)]) == 1
    assert f"{path}: record block differs" in capsys.readouterr().err
    assert records.main(["--include", str(inc)]) == 0
    assert records.stale_headers(inc) == []
    assert path.read_text() == (runtime_dir() / "include" / "phforce.h").read_text()


def test_the_mirrors_have_the_records_fields_and_no_hand_written_ones():
    import phforce.binding.controller as binding
    import phforce.binding.estimators as cest
    import phforce.binding.kernels as kernels

    mirrors = {
        "phf_limits": binding.Limits,
        "phf_monitor_config": binding.MonitorConfig,
        "phf_estimator_config": cest._Config,
        "phf_estimator": cest._State,
        "phf_model": binding._Model,
        "phf_sensor_mount": binding.SensorMount,
        "phf_payload": binding.Payload,
        "phf_monitor": binding.Monitor,
        "phf_kernels": kernels.Kernels,
    }
    assert set(mirrors) == {r.name for r in records.RECORDS}
    for name, cls in mirrors.items():
        assert [f[0] for f in cls._fields_] == [f.name for f in records.record(name).fields]
        assert records.mirror_class(name) is cls
    for module in ("binding/controller.py", "binding/kernels.py", "binding/estimators.py"):
        # the only hand-written _fields_ left is phf_record_field's, the layout table's row
        text = (PACKAGE_DIR / module).read_text()
        assert text.count("_fields_ = [") == (1 if module == "binding/controller.py" else 0), module


def test_the_library_reports_the_layout_of_the_mirrors(lib):
    layout = library_layout(load_library(lib))
    assert layout == records.python_layout()
    got = {(e.record, e.field): e for e in layout}
    assert got[("phf_model", None)].size == ctypes.sizeof(records.mirror_class("phf_model"))
    assert got[("phf_model", "tool")].offset == records.mirror_class("phf_model").tool.offset
    check_layout(load_library(lib))


def test_a_difference_is_named(lib):
    layout = library_layout(load_library(lib))
    edited = [
        records.LayoutEntry(e.record, e.field, e.offset + 8, e.size)
        if (e.record, e.field) == ("phf_limits", "damping")
        else e
        for e in layout
        if (e.record, e.field) != ("phf_payload", "com")
    ]
    edited.append(records.LayoutEntry("phf_payload", "spare", 80, 8))
    diffs = records.layout_mismatches(edited)
    assert diffs == [
        "phf_payload.com: not in the library",
        "phf_payload.spare: in the library, not here",
        "phf_limits.damping at offset 272 (64 bytes) in the library, 264 (64 bytes) here",
    ]


def test_initialisers_are_designated_with_the_records_names():
    text = records.c_initializer(
        "phf_monitor_config",
        "x",
        {"k_hat": ["1.0"], "d_hat": "{0.0}", "tol_abs": "1e-9", "tol_rel": "0.0"},  # fmt: skip
    )
    assert text == (
        "static const phf_monitor_config x = {\n    .k_hat = {1.0},\n    .d_hat = {0.0},\n"
        "    .tol_abs = 1e-9,\n    .tol_rel = 0.0\n};\n"
    )
    with pytest.raises(KeyError, match=r"phf_monitor_config has no field\(s\) \['tol'\]"):
        records.c_initializer("phf_monitor_config", "x", {"tol": "1"})
    with pytest.raises(KeyError, match="no value for phf_monitor_config.tol_rel"):
        records.c_initializer("phf_monitor_config", "x", {"k_hat": "{1}", "d_hat": "{0}",
                                                          "tol_abs": "0"})  # fmt: skip
    required = [f.name for f in records.record("phf_model").fields if f.default is None]
    model = records.c_initializer("phf_model", "m", dict.fromkeys(required, "0"))
    assert "    .abi_version = PHF_ABI_VERSION,\n" in model and ".step_law = NULL,\n" in model
    # every initialiser in generated/ is designated: no positional value after a '{' line
    for robot in ("planar_elbow", "ur5"):
        model_c = (generated_dir() / robot / f"{robot}_model.c").read_text()
        for rec in ("phf_limits", "phf_monitor_config", "phf_estimator_config", "phf_model"):
            (body,) = re.findall(rf"static const {rec} \w+ = \{{\n(.*?)\n\}};", model_c, re.S)
            names = re.findall(r"^    \.(\w+) = ", body, re.M)
            assert names == [f.name for f in records.record(rec).fields], (robot, rec)
            assert len(body.splitlines()) == len(names)


def _runtime_without_layout(tmp_path: Path) -> Path:
    """A copy of the runtime as it was before phf_record_layout(): no layout.c."""
    rt = tmp_path / "old_runtime"
    shutil.copytree(runtime_dir(), rt)
    (rt / "src" / "layout.c").unlink()
    return rt


def test_a_library_without_the_layout_table_is_refused(tmp_path, monkeypatch):
    import phforce.codegen.build as build

    old_runtime = _runtime_without_layout(tmp_path)
    monkeypatch.setattr(build, "runtime_dir", lambda: old_runtime)
    old = compile_shared(generated_dir() / ROBOT, tmp_path / f"lib{ROBOT}.so")
    with pytest.raises(LayoutError, match=r"has no phf_record_layout\(\): it was built from an"):
        CController(old, ROBOT)


# A second interpreter in which the single source is changed before anything reads it: a field
# inserted into phf_limits and one into phf_model (every later offset moves), and the ABI version
# bumped, as a layout change requires. Everything downstream must follow: the header block, the
# ctypes mirrors, the emitted initialisers, the compiled runtime.
_CHANGED = textwrap.dedent(
    """
    import ctypes, dataclasses, json, shutil, sys
    from pathlib import Path
    from phforce.core import records

    out = Path(sys.argv[1])
    new = []
    for r in records.RECORDS:
        spare = records.Field("spare", "double", "a field added by the test", default="0.25")
        after = {"phf_limits": "cond_J_max", "phf_model": "n_params"}.get(r.name)
        if after is not None:
            fields = []
            for f in r.fields:
                fields.append(f)
                if f.name == after:
                    fields.append(spare)
            r = dataclasses.replace(r, fields=tuple(fields))
        new.append(r)
    records.RECORDS = tuple(new)
    records.PHF_ABI_VERSION = 4

    rt = out / "runtime"
    shutil.copytree(sys.argv[2], rt)
    h = rt / "include" / "phforce.h"
    h.write_text(h.read_text().replace("#define PHF_ABI_VERSION 3", "#define PHF_ABI_VERSION 4"))
    records.write_headers(rt / "include")

    import phforce.binding.controller as binding  # its mirrors are built from the changed records
    import phforce.codegen.build as build
    from phforce.binding.controller import CController, load_library, load_model
    from phforce.core.errors import LayoutError, PhforceError
    from phforce.toolchain.pipeline import regenerate

    build.runtime_dir = lambda: rt
    (gen,) = regenerate([sys.argv[3]], dest=out / "generated")
    lib = build.compile_shared(gen, out / "libnew.so")
    c = CController(lib, sys.argv[3])
    doc = {
        "header": h.read_text(),
        "model_c": (gen / (sys.argv[3] + "_model.c")).read_text(),
        "sizeof_model": ctypes.sizeof(binding._Model),
        "sizeof_limits": ctypes.sizeof(binding.Limits),
        "spare": [c.descriptor.spare, c.limits.spare],
        "period_s": c.period_s,
        "params": c.default_params.tolist(),
        "tau_max": list(c.limits.tau_max[: c.n]),
        "tau": c.step([0.3, 1.6], [0.1, -0.2], [9.0], c.period_s).tolist(),
        "sigma": c.sigma.tolist(),
    }
    try:
        load_library(Path(sys.argv[4]))  # a library built from the unchanged tree
    except LayoutError as exc:
        doc["old_refused"] = str(exc)
    # the unchanged tree's generated C (ABI 3), compiled against its own headers, linked with
    # the runtime compiled against the changed ones (ABI 4)
    import subprocess
    cc = [build.compiler(), *build.STRICT_FLAGS, "-O1", "-fPIC", "-c"]
    old_gen = Path(sys.argv[5])
    objs = []
    for inc, src in [
        *((Path(sys.argv[2]) / "include", s) for s in sorted(old_gen.glob("*.c"))),
        *((rt / "include", s) for s in sorted((rt / "src").glob("*.c"))),
    ]:
        objs.append(out / f"{len(objs):02d}_{src.stem}.o")
        subprocess.run([*cc, "-I", str(inc), "-I", str(old_gen), str(src), "-o", str(objs[-1])],
                       check=True)
    mixed = out / "libmixed.so"
    subprocess.run([build.compiler(), "-shared", *map(str, objs), "-o", str(mixed), "-lm"],
                   check=True)
    load_library(mixed)  # the runtime's records are the binding's: the layout check passes
    try:
        load_model(mixed, sys.argv[3])
    except PhforceError as exc:
        doc["mixed_refused"] = str(exc)
    L = load_library(mixed)
    L.phf_controller_size.restype = ctypes.c_size_t
    ctrl = ctypes.create_string_buffer(L.phf_controller_size())
    get = getattr(L, sys.argv[3] + "_model")
    get.restype = ctypes.c_void_p
    work = ctypes.create_string_buffer(1 << 16)
    L.phf_init.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_size_t]
    doc["mixed_init"] = L.phf_init(ctrl, get(), 0, work, len(work))
    doc["mixed_init_name"] = binding.status_name(doc["mixed_init"])
    (out / "result.json").write_text(json.dumps(doc))
    """
)


def test_a_changed_record_is_followed_everywhere_and_older_builds_are_refused(lib, tmp_path):
    work = tmp_path / "changed"
    work.mkdir()
    gen = generated_dir() / ROBOT
    proc = subprocess.run(
        [sys.executable, "-c", _CHANGED, str(work), str(runtime_dir()), ROBOT, str(lib), str(gen)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    doc = json.loads((work / "result.json").read_text())

    # the header block follows: the new fields in the typedefs and in the layout list
    assert re.search(r"double cond_J_max; +/\*\*< [^\n]*\*/\n +double spare; ", doc["header"])
    assert "int n_params; " in doc["header"] and "F(phf_model, spare)" in doc["header"]
    # the mirrors follow: each record is 8 bytes longer, and read in place correctly
    assert doc["sizeof_model"] == ctypes.sizeof(records.mirror_class("phf_model")) + 8
    assert doc["sizeof_limits"] == ctypes.sizeof(records.mirror_class("phf_limits")) + 8
    assert doc["spare"] == [0.25, 0.25]
    # the emitter follows: the new fields' defaults written by name, in the records' order
    assert "    .n_params = 7,\n    .spare = 0.25,\n    .law = " in doc["model_c"]
    assert (
        "    .cond_J_max = " in doc["model_c"]
        and "    .spare = 0.25,\n    .force_range" in (doc["model_c"])
    )
    # the controller compiled against the re-rendered header runs like the unchanged one
    ref = CController(lib, ROBOT)
    assert doc["period_s"] == ref.period_s
    assert doc["params"] == ref.default_params.tolist()
    assert doc["tau_max"] == list(ref.limits.tau_max[: ref.n])
    tau = ref.step([0.3, 1.6], [0.1, -0.2], [9.0], ref.period_s)
    np.testing.assert_array_equal(doc["tau"], tau)
    np.testing.assert_array_equal(doc["sigma"], ref.sigma)

    # a library of the unchanged layout, loaded by the changed binding: refused, named
    old = doc["old_refused"]
    assert "its records differ from this phforce's (phforce/core/records.py)" in old
    assert old.index("phf_limits.spare: not in the library") < old.index("sizeof(phf_limits)")
    assert "phf_model.spare: not in the library" in old
    assert "rebuild it (phforce derive)" in old
    # and the changed library, loaded by this (unchanged) binding: refused, named
    with pytest.raises(LayoutError, match=r"phf_limits.spare: in the library, not here"):
        load_library(work / "libnew.so")
    # generated code of ABI 3 with a runtime of ABI 4: the layout check passes (the runtime's
    # records are the binding's), then phf_init and the binding refuse the model by its ABI
    assert "generated for runtime ABI 3, this phforce reads ABI 4" in doc["mixed_refused"]
    assert doc["mixed_init"] == -7 and doc["mixed_init_name"] == "PHF_ERR_ABI"
