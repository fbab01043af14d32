"""A corpus of malformed specs and URDFs (generated here from planar_elbow): `phforce derive` on
each exits 2 with exactly one line on stderr, no traceback, and writes or changes nothing; a
sample goes through `simulate`, `verify`, `workspace` and `export-plant` too."""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from phforce.apps.cli import main
from phforce.core.spec import ROBOTS_DIR
from phforce.core.spec_schema import REQUIRED

SHIPPED = ROBOTS_DIR / "planar_elbow"
#: a numerical warning would be a second line on stderr outside pytest
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")
BASE: dict[str, Any] = tomllib.loads((SHIPPED / "planar_elbow.toml").read_text())
URDF = (SHIPPED / "planar_elbow.urdf").read_text()
DROP = object()  # a mutation value: remove the key


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan"
            if math.isnan(v)
            else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
        )
    if isinstance(v, str):  # a JSON string is a TOML basic string (control characters escaped)
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + " }"
    raise TypeError(v)


def dump(doc: dict[str, Any]) -> str:
    """TOML text of ``doc`` (top-level scalars, then one table per dict of the top level)."""
    lines = [f'"{k}" = {_toml_value(v)}' for k, v in doc.items() if not _is_table(k, v)]
    for k, v in doc.items():
        if _is_table(k, v):
            lines.append(f'\n["{k}"]')
            lines += [f'"{kk}" = {_toml_value(vv)}' for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def _is_table(key: str, value: Any) -> bool:
    return isinstance(value, dict) and key != "locked"


def mutate(*edits: tuple[str, Any]) -> Callable[[Path], bytes]:
    """Spec text of planar_elbow with ``edits`` (dotted key, new value or DROP) applied."""

    def make(_: Path) -> bytes:
        doc = copy.deepcopy(BASE)
        for key, value in edits:
            *parents, last = key.split(".")
            node = doc
            for p in parents:
                node = node.setdefault(p, {})
            if value is DROP:
                node.pop(last, None)
            else:
                node[last] = value
        return dump(doc).encode()

    return make


def raw(data: bytes) -> Callable[[Path], bytes]:
    return lambda _: data


def _spec_cases() -> list[tuple[str, Callable[[Path], bytes]]]:
    cases: list[tuple[str, Callable[[Path], bytes]]] = []

    def add(name: str, make: Callable[[Path], bytes]) -> None:
        cases.append((name, make))

    for key in REQUIRED:
        add(f"missing_{key}", mutate((key, DROP)))
    for i, bad in enumerate(
        [
            "phf",
            "phf_x",
            "PHF_X",
            "int",
            "_Bool",
            "_a",
            "a_",
            "a__b",
            "é",
            "a" * 65,
            "x" * 300,
            "1a",
            "a-b",
            "",
            "a b",
            "[bold]x[/bold]",
        ]
    ):
        add(f"name_{i}", mutate(("name", bad)))
    add("name_int", mutate(("name", 5)))
    for i, bad in enumerate(
        ["missing.urdf", ".", "", "planar_elbow.toml", 3, "x" * 300, "phforce[dask].urdf"]
    ):
        add(f"urdf_{i}", mutate(("urdf", bad)))
    for i, bad in enumerate(
        [
            [],
            ["nope"],
            ["joint2", "joint2"],
            [1, 2],
            "joint2",
            ["joint2"],
            ["tool_joint", "joint3"],
            ["joint2", "joint3", "nope"],
        ]
    ):
        add(f"joints_{i}", mutate(("joints", bad)))
    for i, bad in enumerate(["nope", "joint2", 5, "x" * 500]):
        add(f"base_frame_{i}", mutate(("base_frame", bad)))
    for i, bad in enumerate(["nope", "base_link", "link1", "joint3", ""]):
        add(f"ee_frame_{i}", mutate(("ee_frame", bad)))
    for i, bad in enumerate(
        [{"joint2": 0.1}, {"nope": 1.0}, {"joint2": "x"}, "x", {"tool_joint": math.nan}]
    ):
        add(f"locked_{i}", mutate(("locked", bad)))
    task_bad = [
        ("type", DROP),
        ("type", "conic"),
        ("type", 5),
        ("plane", "xz"),
        ("anchor", [0.2, 0.0]),
        ("anchor", [1e308, 0.0, 0.0]),
        ("anchor", [math.nan, 0.0, 0.0]),
        ("anchor", ["a", 0, 0]),
        ("anchor", DROP),
        ("m", 0),
        ("m", 5),
        ("m", -1),
        ("m", "1"),
        ("m", 1.5),
        ("constrained", ["nope"]),
        ("constrained", []),
        ("constrained", "distance"),
        ("frame", "nope"),
        ("frame", "link1"),
        ("axes", ["x"]),
        ("reference_rpy", [0, 0, 0]),
        ("extra", 1),
        ("m", 2),
    ]
    for i, (k, v) in enumerate(task_bad):
        add(f"task_{i}_{k}", mutate((f"task.{k}", v)))
    add("task_not_table", mutate(("task", 5)))
    add(
        "task_m_and_constrained", mutate(("task.constrained", ["angle", "distance"]), ("task.m", 1))
    )
    dyn_bad = [
        ("damping", DROP),
        ("damping", [2.0]),
        ("damping", [-2.0, 2.0]),
        ("damping", [[2.0, 1.0], [0.0, 2.0]]),
        ("damping", [[1.0, 2.0], [2.0, 1.0]]),
        ("damping", [math.nan, 2.0]),
        ("damping", ["a", "b"]),
        ("gravity", [0.0, 0.0]),
        ("gravity", [0.0, 0.0, math.inf]),
        ("gravity_compensation", "yes"),
        ("damping", [0.0, 0.0]),
    ]
    for i, (k, v) in enumerate(dyn_bad):
        add(f"dynamics_{i}_{k}", mutate((f"dynamics.{k}", v)))
    for i, (k, v) in enumerate(
        [
            ("law", "magic"),
            ("jacobi_sweeps", 0),
            ("jacobi_sweeps", 100),
            ("jacobi_sweeps", "4"),
            ("jacobi_sweeps", 1.5),
        ]
    ):
        add(f"derive_{i}_{k}", mutate((f"derive.{k}", v)))
    for gain in ("kf", "ks", "kpi", "ksigma"):
        for i, v in enumerate([DROP, 0.0, -1.0, math.nan, math.inf, 1e308, "25", True]):
            add(f"gains_{gain}_{i}", mutate((f"gains.{gain}", v)))
    tg_bad = [
        (("targets.f", DROP),),
        (("targets.f", [1.0, 2.0]),),
        (("targets.f", [math.nan]),),
        (("targets.s", [1.0]),),
        (("targets.s_deg", DROP),),
        (("targets.s_deg", [1.0, 2.0]),),
        (("targets.s_deg", DROP), ("targets.s", [math.inf])),
        (("targets.f", "10"),),
    ]
    for i, edits in enumerate(tg_bad):
        add(f"targets_{i}", mutate(*edits))
    sv_bad = [
        ("period_s", DROP),
        ("period_s", 0.0),
        ("period_s", -1.0),
        ("period_s", math.nan),
        ("period_s", 1e308),
        ("fdot_cutoff_hz", 0.0),
        ("fdot_estimator", "kalman"),
        ("fdot_gamma", 0.0),
        ("fdot_gamma", 1.5),
        ("fdot_k_eta", 2.0),
        ("fdot_k_eta", 0.0),
        ("fdot_dr_reg", 0.0),
        ("fdot_stiffness0", [1.0, 2.0]),
        ("fdot_eta0", [1.0]),
        ("fdot_w_reg", -1.0),
        ("extra", 1),
    ]
    for i, (k, v) in enumerate(sv_bad):
        add(f"servo_{i}_{k}", mutate((f"servo.{k}", v)))
    ws_bad = [
        ("q_min", DROP),
        ("q_max", [-1.0, 0.0]),
        ("q_min", [0.0]),
        ("q_max", [math.nan, 2.3]),
        ("q_seed", [0.3]),
        ("q_seed", [0.0, 0.0]),
        ("q_min", [-1e308, -1e308]),
        ("q_seed", [1e300, 1.6]),
    ]
    for i, (k, v) in enumerate(ws_bad):
        add(f"workspace_{i}_{k}", mutate((f"workspace.{k}", v)))
    env_bad = [
        ("stiffness", 0.0),
        ("stiffness", DROP),
        ("stiffness", math.nan),
        ("rest_length", -1.0),
        ("stiffness_poly", [1.0, 2.0, 3.0]),
    ]
    for i, (k, v) in enumerate(env_bad):
        add(f"environment_{i}_{k}", mutate((f"environment.{k}", v)))
    sim_bad = [
        ("duration_s", 0.0),
        ("duration_s", -1.0),
        ("duration_s", math.nan),
        ("duration_s", 1e12),
        ("physics_dt_s", 0.0),
        ("physics_dt_s", 1e-300),
        ("physics_dt_s", 0.003),
        ("physics_dt_s", 0.01),
        ("force_offset", [1.0, 2.0]),
        ("push_time_s", -1.0),
        ("push_time_s", 100.0),
        ("push_duration_s", -1.0),
        ("push_duration_s", math.nan),
        ("push_force", [0.0, 1.0]),
        ("force_noise_std", -1.0),
        ("force_noise_std", math.nan),
        ("seed", -1),
        ("seed", "0"),
        ("seed", 1.5),
    ]
    for i, (k, v) in enumerate(sim_bad):
        add(f"simulation_{i}_{k}", mutate((f"simulation.{k}", v)))
    safety_bad = [
        (("cond_J_max", 1.0),),
        (("cond_J_max", math.nan),),
        (("cond_J_max", math.inf),),
        (("force_range_N", [0.0]),),
        (("force_range_N", [-1.0]),),
        (("force_range_N", [1.0, 2.0]),),
        (("sigma_max", [0.0]),),
        (("tau_rate_max", [math.inf, math.inf]),),
        (("tau_max", [0.0, 1.0]),),
        (("tau_max", [1.0]),),
        (("tau_max", [math.nan, 1.0]),),
        (("tau_rate_max", [0.0, 0.0]),),
        (("safe_damping", [-1.0, 0.0]),),
        (("extra", 1),),
    ]
    for i, edits in enumerate(safety_bad):
        add(f"safety_{i}", mutate(*((f"safety.{k}", v) for k, v in edits)))
    mon_bad = [
        ("stiffness", [0.0]),
        ("stiffness", [-1.0]),
        ("tol_abs", -1.0),
        ("tol_rel", math.nan),
        ("force_offset", [1.0, 2.0]),
    ]
    for i, (k, v) in enumerate(mon_bad):
        add(f"monitor_{i}_{k}", mutate((f"monitor.{k}", v)))
    text = (SHIPPED / "planar_elbow.toml").read_text()
    add("not_toml", raw(b"name = \n"))
    add("latin1", raw(text.replace('"planar_elbow"', '"caf\xe9"', 1).encode("latin-1")))
    add("utf16", raw(text.encode("utf-16")))
    add("binary", raw(bytes(range(256)) * 4))
    add("nul_bytes", raw(b"\0" * 64))
    add("deep_nesting", raw(b"name = " + b"[" * 5000 + b"]" * 5000 + b"\n"))
    add("empty", raw(b""))
    add("unknown_key", mutate(("colour", "red")))
    add("key_in_wrong_table", raw((text + '\nname = "again"\n').encode()))
    add("markup_in_value", mutate(("task.type", "[red]phforce[dask][/red]")))
    add("long_value", mutate(("task.type", "t" * 5000)))
    add("nul_in_urdf", mutate(("urdf", "a\0b.urdf")))
    add("nul_in_frame", mutate(("base_frame", "a\0b")))
    add("duplicate_key", raw(('name = "a"\n' + text).encode()))
    return cases


def _urdf_cases() -> list[tuple[str, Callable[[str], str]]]:
    li = 'ixx="0.0025" ixy="0" ixz="0" iyy="0.0350417" iyz="0" izz="0.0350417"'
    j3 = '<origin xyz="0.29 0 0" rpy="0 0 0"/>'

    def sub(old: str, new: str, count: int = 1) -> Callable[[str], str]:
        def edit(t: str) -> str:
            assert old in t, old
            return t.replace(old, new, count)

        return edit

    def resub(pattern: str, new: str) -> Callable[[str], str]:
        def edit(t: str) -> str:
            out = re.sub(pattern, new, t, flags=re.S)
            assert out != t, pattern
            return out

        return edit

    extra_joint = """  <joint name="joint4" type="revolute">
    <parent link="link2"/><child link="finger"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
  </joint>
  <link name="finger"><inertial><mass value="0.1"/>
    <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
</robot>"""
    cases: list[tuple[str, Callable[[str], str]]] = [
        ("mass_nan", sub('<mass value="5.0"/>', '<mass value="nan"/>')),
        ("mass_inf", sub('<mass value="5.0"/>', '<mass value="1e400"/>')),
        ("mass_text", sub('<mass value="5.0"/>', '<mass value="five"/>')),
        ("mass_negative", sub('<mass value="5.0"/>', '<mass value="-5"/>')),
        ("mass_huge", sub('<mass value="5.0"/>', '<mass value="1e308"/>')),
        ("ixy_huge", sub('ixy="0" ixz="0" iyy="0.0350417"', 'ixy="1e308" ixz="0" iyy="0.0350417"')),
        ("origin_huge", sub(j3, '<origin xyz="1e300 0 0" rpy="0 0 0"/>')),
        ("limits_crossed", sub('upper="3.14159"', 'upper="-1e308"')),
        ("mass_missing_value", sub('<mass value="5.0"/>', "<mass/>")),
        ("izz_nan", sub('izz="0.024025"', 'izz="nan"')),
        ("ixx_inf", sub('ixx="0.0015"', 'ixx="inf"')),
        ("ixx_negative", sub('ixx="0.0015"', 'ixx="-0.0015"')),
        ("inertia_not_psd", sub(li, li.replace('ixy="0"', 'ixy="0.05"'))),
        ("inertia_triangle", sub(li, li.replace('izz="0.0350417"', 'izz="0.09"'))),
        ("inertia_missing_izz", sub(' izz="0.0350417"', "")),
        ("inertia_element_missing", resub(r"<inertia ixx=\"0.0025\"[^>]*/>", "")),
        ("mass_element_missing", sub('<mass value="5.0"/>', "")),
        ("com_nan", sub('<origin xyz="0.145 0 0"', '<origin xyz="nan 0 0"')),
        ("com_short", sub('<origin xyz="0.145 0 0"', '<origin xyz="0.145 0"')),
        (
            "com_rpy_inf",
            sub('<origin xyz="0.155 0 0" rpy="0 0 0"/>', '<origin xyz="0.155 0 0" rpy="inf 0 0"/>'),
        ),
        ("all_massless", resub(r'<mass value="[^"]*"/>', '<mass value="0"/>')),
        (
            "link2_without_inertial",
            resub(r"(<link name=\"link2\">)\s*<inertial>.*?</inertial>", r"\1"),
        ),
        (
            "both_links_massless",
            lambda t: re.sub(r'<mass value="(5.0|3.0)"/>', '<mass value="0"/>', t),
        ),
        ("joint_origin_nan", sub(j3, '<origin xyz="nan 0 0" rpy="0 0 0"/>')),
        ("joint_origin_text", sub(j3, '<origin xyz="a b c" rpy="0 0 0"/>')),
        ("joint_rpy_inf", sub(j3, '<origin xyz="0.29 0 0" rpy="0 -inf 0"/>')),
        ("joint_rpy_short", sub(j3, '<origin xyz="0.29 0 0" rpy="0 0"/>')),
        ("axis_nan", sub('<axis xyz="0 0 1"/>', '<axis xyz="0 0 nan"/>')),
        ("axis_zero", sub('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>')),
        ("axis_short", sub('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>')),
        ("axis_text", sub('<axis xyz="0 0 1"/>', '<axis xyz="z"/>')),
        ("limit_effort_nan", sub('effort="200"', 'effort="nan"')),
        ("limit_lower_text", sub('lower="-3.14159"', 'lower="low"')),
        ("limit_velocity_inf", sub('velocity="10"', 'velocity="inf"')),
        ("fixed_origin_nan", sub('<origin xyz="0.31 0 0"', '<origin xyz="0.31 nan 0"')),
        ("not_xml", lambda t: "this is not a URDF\n"),
        ("truncated", lambda t: t[: len(t) // 2]),
        (
            "root_not_robot",
            lambda t: t.replace("<robot ", "<model ").replace("</robot>", "</model>"),
        ),
        ("empty", lambda t: ""),
        ("toml_instead", lambda t: (SHIPPED / "planar_elbow.toml").read_text()),
        ("unused_movable_joint", sub("</robot>", extra_joint)),
        (
            "joint2_prismatic",
            sub('name="joint2" type="revolute"', 'name="joint2" type="prismatic"'),
        ),
        ("joint3_fixed", sub('name="joint3" type="revolute"', 'name="joint3" type="fixed"')),
        (
            "floating_joint",
            sub('name="tool_joint" type="fixed"', 'name="tool_joint" type="floating"'),
        ),
        ("planar_joint", sub('name="tool_joint" type="fixed"', 'name="tool_joint" type="planar"')),
        ("joint2_renamed", sub('name="joint2"', 'name="shoulder"')),
        ("tool_link_renamed", sub('<link name="tool">', '<link name="tip">')),
        ("tool_heavy", sub('<mass value="0.001"/>', '<mass value="2.0"/>')),
        ("child_link_missing", sub('<child link="link2"/>', '<child link="ghost"/>')),
        ("parent_link_missing", sub('<parent link="link1"/>', '<parent link="ghost"/>')),
        ("two_roots", sub('<link name="base_link"/>', '<link name="base_link"/><link name="x"/>')),
        ("joint_without_parent", sub('<parent link="link1"/>', "")),
        (
            "duplicate_link",
            sub('<link name="base_link"/>', '<link name="base_link"/><link name="base_link"/>'),
        ),
        ("bom_and_garbage", lambda t: "\ufeff<robot name='x'><link></robot>"),
        ("markup_name", sub('<link name="tool">', '<link name="[bold]tool[/bold]">')),
    ]
    return cases


SPEC_CASES = _spec_cases()
URDF_CASES = _urdf_cases()


def snapshot(root: Path) -> dict[str, tuple[int, int, bytes]]:
    """Every file and folder under ``root``: (size, mtime in ns, contents)."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.stat()
        out[str(p.relative_to(root))] = (
            st.st_size,
            st.st_mtime_ns,
            p.read_bytes() if p.is_file() else b"",
        )
    return out


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A folder with planar_elbow's URDF, an output folder holding an earlier file, and the
    prepared-URDF cache elsewhere; the working directory is the folder."""
    (tmp_path / "planar_elbow.urdf").write_text(URDF)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "earlier.txt").write_text("an earlier build")
    monkeypatch.setenv("PHFORCE_CACHE_DIR", str(tmp_path.parent / f"{tmp_path.name}-cache"))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def refused(argv: list[str], root: Path, capfd) -> str:
    """Run ``phforce argv`` in-process; assert exit 2, one stderr line, no traceback, nothing
    under ``root`` written or changed; return the line."""
    before = snapshot(root)
    capfd.readouterr()
    code = main(argv)
    out, err = capfd.readouterr()
    assert code == 2, (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err + out
    assert len(lines[0]) <= 1100
    assert snapshot(root) == before
    return lines[0]


@pytest.mark.parametrize("make", [c[1] for c in SPEC_CASES], ids=[c[0] for c in SPEC_CASES])
def test_malformed_spec_is_refused_by_derive(workdir, capfd, make):
    spec = workdir / "bad.toml"
    spec.write_bytes(make(workdir))
    line = refused(["derive", str(spec), "--out", str(workdir / "out")], workdir, capfd)
    assert "spec field '" in line


@pytest.mark.parametrize("edit", [c[1] for c in URDF_CASES], ids=[c[0] for c in URDF_CASES])
def test_malformed_urdf_is_refused_by_derive(workdir, capfd, edit):
    (workdir / "planar_elbow.urdf").write_text(edit(URDF))
    spec = workdir / "bad.toml"
    spec.write_text((SHIPPED / "planar_elbow.toml").read_text())
    line = refused(["derive", str(spec), "--out", str(workdir / "out")], workdir, capfd)
    assert "spec field '" in line


def test_the_corpus_is_large_enough():
    assert len(SPEC_CASES) >= 150 and len(URDF_CASES) >= 50
    assert len({c[0] for c in SPEC_CASES}) == len(SPEC_CASES)


SAMPLE = [
    "name_0",
    "urdf_3",
    "joints_1",
    "ee_frame_1",
    "gains_kf_5",
    "simulation_3_duration_s",
    "simulation_5_physics_dt_s",
    "simulation_12_push_duration_s",
    "simulation_16_seed",
    "latin1",
    "deep_nesting",
    "safety_7",
]
COMMANDS = {
    "simulate": lambda s, d: ["simulate", s, "--out", str(d / "out"), "--json", str(d / "r.json")],
    "verify": lambda s, d: ["verify", s, "--out", str(d / "out"), "--json", str(d / "v.json")],
    "workspace": lambda s, d: ["workspace", s, "--json", str(d / "w.json")],
    "export-plant": lambda s, d: ["export-plant", s, str(d / "plant.xml")],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("case", SAMPLE)
def test_other_commands_refuse_what_derive_refuses(workdir, capfd, command, case):
    make = dict(SPEC_CASES)[case]
    spec = workdir / "bad.toml"
    spec.write_bytes(make(workdir))
    refused(COMMANDS[command](str(spec), workdir), workdir, capfd)


GOOD = str(SHIPPED / "planar_elbow.toml")
BAD_ARGS = [
    ["simulate", GOOD, "--duration", "inf"],
    ["simulate", GOOD, "--duration", "1e15"],
    ["simulate", GOOD, "--duration", "0"],
    ["simulate", GOOD, "--duration", "nan"],
    ["simulate", GOOD, "--out", "afile"],
    ["simulate", GOOD, "--plot", "."],
    ["simulate", GOOD, "--json", "afile/x.json"],
    ["simulate", GOOD, "--json", "x\0y.json"],
    ["derive", GOOD, "--out", "afile"],
    ["derive", GOOD, "--out", "a\0b"],
    ["derive", "a\0b.toml"],
    ["derive", "x" * 300 + ".toml"],
    ["derive", "x" * 300],
    ["verify", GOOD, "--workers", "0"],
    ["verify", GOOD, "--seed", "-1"],
    ["verify", GOOD, "--samples", "0"],
    ["verify", GOOD, "--report", "."],
    ["workspace", GOOD, "--samples", "0"],
    ["workspace", GOOD, "--seed", "-1"],
    ["workspace", GOOD, "--json", "."],
    ["export-plant", GOOD, "."],
    ["export-plant", GOOD, "afile/plant.xml"],
    ["demo", "--json", "."],
    ["demo", "--samples", "0"],
    ["demo", "--out", "afile"],
    ["estimators", GOOD, "--plot", "."],
    ["estimators", GOOD, "--out", "afile"],
]


@pytest.mark.parametrize("argv", BAD_ARGS, ids=[" ".join(a[:1] + a[2:])[:40] for a in BAD_ARGS])
def test_bad_command_line_values_are_refused_before_the_run(workdir, capfd, argv):
    (workdir / "afile").write_text("not a folder")
    refused(argv, workdir, capfd)


def test_markup_in_messages_is_printed_verbatim(workdir, capfd):
    spec = workdir / "bad.toml"
    spec.write_bytes(mutate(("task.type", "phforce[dask]"))(workdir))
    line = refused(["derive", str(spec)], workdir, capfd)
    assert "'phforce[dask]'" in line


def test_long_values_are_cut(workdir, capfd):
    spec = workdir / "bad.toml"
    spec.write_bytes(mutate(("dynamics.damping", ["x" * 5000, 1.0]))(workdir))
    line = refused(["derive", str(spec)], workdir, capfd)
    assert "more characters" in line and len(line) < 600


def test_urdfdom_prints_nothing_before_the_error(workdir, capfd):
    # passes phforce's own checks, fails in urdfdom (Pinocchio), which prints to fd 2
    (workdir / "planar_elbow.urdf").write_text(
        URDF.replace('<link name="base_link"/>', '<link name="base_link"/><link name="base_link"/>')
    )
    spec = workdir / "bad.toml"
    spec.write_text((SHIPPED / "planar_elbow.toml").read_text())
    line = refused(["derive", str(spec), "--out", str(workdir / "out")], workdir, capfd)
    assert "cannot parse URDF" in line and "not unique" in line


def test_mujoco_writes_no_log_file(workdir):
    import mujoco

    import phforce.sim.plant as plant

    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    d.qpos[0] = math.nan
    mujoco.mj_step(m, d)
    assert not (workdir / "MUJOCO_LOG.TXT").exists()
    assert any("QPOS" in w for w in plant.MUJOCO_WARNINGS)
