"""Mutation test of the generated C: single-token edits to a copy of generated/planar_elbow.

Each edit must be refused by the manifest check (exit 2, the file named) and, with the
manifest's digest rewritten to match the edited file, still be caught by a semantic check of
``phforce verify`` (exit 1, the check named): sign flips in the jacobian kernel, the model
terms, the energy, eq 40's torque terms and both laws, a changed model constant, and every
limit, default and estimator setting of the descriptor."""

from __future__ import annotations

import json
import re
import shutil
from functools import partial
from pathlib import Path

import pytest

from phforce.apps.cli import main
from phforce.codegen import build
from phforce.codegen.manifest import sha256_hex
from phforce.core.paths import generated_dir
from phforce.toolchain import pipeline

ROBOT = "planar_elbow"
LAWS, MODEL = f"{ROBOT}_laws.c", f"{ROBOT}_model.c"
ONLY_GENERATED = ["--skip", "checks", "--skip", "casadi", "--skip", "symbolic", "--skip", "audit",
                  "--skip", "discrete", "--skip", "envelope"]  # fmt: skip


def _body(text: str, symbol: str) -> tuple[int, int]:
    """Start and end of the body of the CasADi function ``symbol`` in a laws.c text."""
    start = text.index(f"/* {symbol}:(")
    return start, text.index("\n}\n", start)


def flip_output(text: str, symbol: str, output: str) -> str:
    """Negate the value ``symbol`` writes to ``output`` (e.g. ``res[0][1]``)."""
    start, end = _body(text, symbol)
    body = text[start:end]
    write = f"{output}="
    assert body.count(write) == 1, (symbol, output)
    return text[:start] + body.replace(write, write + "-") + text[end:]


def flip_plus(text: str, symbol: str) -> str:
    """Turn the first ``aI=(aJ+aK);`` of ``symbol`` into ``aI=(aJ-aK);``."""
    start, end = _body(text, symbol)
    found = re.search(r"\n  (a\d+)=\((a\d+)\+(a\d+)\);", text[start:end])
    assert found is not None, symbol
    i = start + found.start()
    line = found.group(0)
    return text[:i] + line.replace("+", "-") + text[i + len(line) :]


def change_constant(text: str, symbol: str, old: str, new: str) -> str:
    """Replace the first constant ``old`` in ``symbol``'s body by ``new``."""
    start, end = _body(text, symbol)
    body = text[start:end]
    assert f"={old};" in body, (symbol, old)
    return text[:start] + body.replace(f"={old};", f"={new};", 1) + text[end:]


def replace_once(text: str, old: str, new: str) -> str:
    """``text`` with its only ``old`` replaced by ``new``."""
    assert text.count(old) == 1, old
    return text.replace(old, new)


J, E, TT = f"{ROBOT}_jacobian", f"{ROBOT}_energy", f"{ROBOT}_torque_terms"
LAW, STD, TERMS = f"{ROBOT}_law", f"{ROBOT}_law_standard", f"{ROBOT}_terms"

#: (id, file, edit, the failure verify must name)
MUTATIONS = [
    ("jacobian_J00_sign", LAWS, partial(flip_output, symbol=J, output="res[0][0]"), "jacobian"),
    ("jacobian_x1_sign", LAWS, partial(flip_output, symbol=J, output="res[1][1]"), "jacobian"),
    ("jacobian_op_sign", LAWS, partial(flip_plus, symbol=J), "jacobian"),
    ("jacobian_link_length", LAWS,
     partial(change_constant, symbol=J, old="3.1000000000000000e-01", new="3.2000000000000000e-01"),
     "jacobian"),
    ("terms_M00_sign", LAWS, partial(flip_output, symbol=TERMS, output="res[2][0]"), "terms"),
    ("terms_Cskew_sign", LAWS, partial(flip_output, symbol=TERMS, output="res[5][1]"), "terms"),
    ("energy_Jcl_sign", LAWS, partial(flip_output, symbol=E, output="res[0][0]"), "energy"),
    ("energy_potential_sign", LAWS, partial(flip_output, symbol=E, output="res[1][1]"), "energy"),
    ("energy_y_sign", LAWS, partial(flip_output, symbol=E, output="res[2][0]"), "energy"),
    ("energy_op_sign", LAWS, partial(flip_plus, symbol=E), "energy"),
    ("torque_terms_tau3_sign", LAWS, partial(flip_output, symbol=TT, output="res[0][4]"),
     "torque_terms"),
    ("torque_terms_tau4_sign", LAWS, partial(flip_output, symbol=TT, output="res[0][7]"),
     "torque_terms"),
    ("torque_terms_op_sign", LAWS, partial(flip_plus, symbol=TT), "torque_terms"),
    ("law_tau1_sign", LAWS, partial(flip_output, symbol=LAW, output="res[0][1]"), "law"),
    ("law_sigma_dot_sign", LAWS, partial(flip_output, symbol=LAW, output="res[1][0]"), "law"),
    ("law_op_sign", LAWS, partial(flip_plus, symbol=LAW), "law"),
    ("law_link_length", LAWS,
     partial(change_constant, symbol=LAW, old="2.8999999999999998e-01",
             new="2.8000000000000000e-01"), "law"),
    ("law_standard_tau0_sign", LAWS, partial(flip_output, symbol=STD, output="res[0][0]"),
     "law_standard"),
    ("tau_max", MODEL, partial(replace_once, old=".tau_max = {200.0, 200.0}",
                               new=".tau_max = {200.0, 250.0}"), "descriptor:safety.tau_max"),
    ("tau_rate_max", MODEL, partial(replace_once, old="{INFINITY, INFINITY}",
                                    new="{INFINITY, 1000.0}"), "descriptor:safety.tau_rate_max"),
    ("cond_J_max", MODEL, partial(replace_once, old=".cond_J_max = 100.0",
                                  new=".cond_J_max = 1000.0"), "descriptor:safety.cond_J_max"),
    ("safe_damping_sign", MODEL, partial(replace_once, old=".damping = {2.0, 2.0}",
                                         new=".damping = {2.0, -2.0}"),
     "descriptor:safety.safe_damping"),
    ("sigma_max", MODEL, partial(replace_once, old=".sigma_max = {80.0}",
                                 new=".sigma_max = {8.0}"), "descriptor:safety.sigma_max"),
    ("force_range", MODEL, partial(replace_once, old=".force_range = {80.0}",
                                   new=".force_range = {800.0}"),
     "descriptor:safety.force_range_N"),
    ("estimator_cutoff", MODEL, partial(replace_once, old=".cutoff_hz = 80.0",
                                        new=".cutoff_hz = 8.0"),
     "descriptor:servo.fdot_estimator.cutoff_hz"),
    ("model_fdot_cutoff", MODEL, partial(replace_once, old=".fdot_cutoff_hz = 80.0",
                                         new=".fdot_cutoff_hz = 40.0"),
     "descriptor:servo.fdot_cutoff_hz"),
    ("estimator_kind", MODEL, partial(replace_once, old="PHF_EST_SECANT", new="PHF_EST_BROYDEN"),
     "descriptor:servo.fdot_estimator"),
    ("estimator_gamma", MODEL, partial(replace_once, old=".gamma = 0.2", new=".gamma = 0.5"),
     "descriptor:servo.fdot_gamma"),
    ("period", MODEL, partial(replace_once, old=".period_s = 0.004", new=".period_s = 0.002"),
     "descriptor:servo.period_s"),
    ("default_kf", MODEL, partial(replace_once, old="{25.0, 500.0,", new="{2.5, 500.0,"),
     "descriptor:gains.kf"),
    ("monitor_k_hat", MODEL, partial(replace_once, old=".k_hat = {300.0}",
                                     new=".k_hat = {3000.0}"), "descriptor:monitor.stiffness"),
    ("monitor_tol_abs", MODEL, partial(replace_once, old=".tol_abs = 0.001",
                                       new=".tol_abs = 0.01"), "descriptor:monitor.tol_abs"),
]  # fmt: skip


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """One copy of the checked-in generated/planar_elbow; each test copies it again."""
    root = tmp_path_factory.mktemp("mutation")
    return Path(shutil.copytree(generated_dir() / ROBOT, root / ROBOT))


@pytest.fixture(autouse=True)
def fast_compile(monkeypatch):
    """The libraries verify compiles here are built at -O0 (the semantics are the same)."""
    monkeypatch.setattr(pipeline, "compile_shared", partial(build.compile_shared, opt="-O0"))


def _verify(gen: Path, out: Path) -> tuple[int, dict | None]:
    js = out / "v.json"
    code = main(["verify", ROBOT, "--generated", str(gen), "--out", str(out), "--samples", "64",
                 "--json", str(js), *ONLY_GENERATED])  # fmt: skip
    return code, json.loads(js.read_text()) if js.is_file() else None


def _rewrite_digest(gen: Path, name: str) -> None:
    manifest = gen / "manifest.json"
    doc = json.loads(manifest.read_text())
    doc["sha256"][name] = sha256_hex((gen / name).read_bytes())
    manifest.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")


def test_the_unedited_copy_passes(base, tmp_path):
    gen = Path(shutil.copytree(base, tmp_path / ROBOT))
    code, doc = _verify(gen, tmp_path / "out")
    assert code == 0 and doc is not None and doc["failed"] == []
    assert set(doc["generated"]["functions"]) == {
        "jacobian", "terms", "law", "law_standard", "energy", "torque_terms"}  # fmt: skip


def test_there_are_at_least_20_mutations():
    assert len(MUTATIONS) >= 20 and len({m[0] for m in MUTATIONS}) == len(MUTATIONS)


@pytest.mark.parametrize(("name", "fname", "edit", "caught_by"), MUTATIONS,
                         ids=[m[0] for m in MUTATIONS])  # fmt: skip
def test_a_single_token_edit_is_caught(base, tmp_path, capsys, name, fname, edit, caught_by):
    gen = Path(shutil.copytree(base, tmp_path / ROBOT))
    path = gen / fname
    original = path.read_text()
    path.write_text(edit(original))
    assert path.read_text() != original
    # the manifest check names the file
    capsys.readouterr()
    code, _ = _verify(gen, tmp_path / "out")
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert f"{path}: content differs from manifest.json" in err
    # with the digest rewritten, the semantic checks still catch the edit
    _rewrite_digest(gen, fname)
    code, doc = _verify(gen, tmp_path / "out")
    assert code == 1, name
    assert doc is not None and f"generated:{caught_by}" in doc["failed"], doc and doc["failed"]


def test_a_null_pointer_in_the_descriptor_fails_its_items(spec, lib):
    """A descriptor whose limits or estimator pointer is NULL (hand-written C) fails those items
    instead of crashing the read."""
    from phforce.binding.controller import _Model, load_model
    from phforce.check.generated import descriptor_items

    _, ptr = load_model(lib, ROBOT)
    assert all(it["passed"] for it in descriptor_items(spec, ptr.contents))
    model = _Model.from_buffer_copy(ptr.contents)
    model.limits, model.estimator = None, None
    items = descriptor_items(spec, model)
    failed = {it["name"] for it in items if not it["passed"]}
    assert {"safety.tau_max", "safety.cond_J_max", "servo.fdot_estimator",
            "servo.fdot_estimator.cutoff_hz"} <= failed  # fmt: skip
    assert not any(n.startswith(("gains.", "monitor.")) for n in failed)
    json.dumps(items)
