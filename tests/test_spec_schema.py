"""The spec schema's one source (phforce/core/spec_schema.py): the loader checks keys against it,
and docs/spec.md's key table and docs/spec.schema.json are rendered from it and committed."""

from __future__ import annotations

import tomllib

import pytest

from phforce.core import spec as spec_module
from phforce.core import spec_schema
from phforce.core.errors import SpecError
from phforce.core.paths import REPO_ROOT
from phforce.core.spec import ROBOTS_DIR, load_spec

jsonschema = pytest.importorskip("jsonschema")
UPDATE = "python -m phforce.core.spec_schema"


def test_the_loader_checks_keys_against_the_schema():
    assert spec_module._SCHEMA is spec_schema.TYPES
    assert spec_module._REQUIRED == spec_schema.REQUIRED


def test_docs_table_is_the_rendered_schema():
    text = (REPO_ROOT / spec_schema.DOC_PATH).read_text()
    assert spec_schema.render_doc(text) == text, f"docs/spec.md is stale: run `{UPDATE}`"


def test_json_schema_file_is_the_rendered_schema():
    text = (REPO_ROOT / spec_schema.SCHEMA_PATH).read_text()
    assert text == spec_schema.render_schema(), f"docs/spec.schema.json is stale: run `{UPDATE}`"


def test_every_key_is_documented_once():
    seen = set()
    for row in spec_schema.ROWS:
        assert row.doc.strip() and not row.doc.endswith(" ")
        for key, _ in row.keys:
            assert (row.table, key) not in seen
            seen.add((row.table, key))


@pytest.mark.parametrize("robot", sorted(p.name for p in ROBOTS_DIR.iterdir() if p.is_dir()))
def test_shipped_specs_validate_against_the_json_schema(robot):
    raw = tomllib.loads((ROBOTS_DIR / robot / f"{robot}.toml").read_text())
    jsonschema.validate(raw, spec_schema.json_schema())


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda t: t.replace("[gains]", "[gains]\nkd = 1.0"), "gains.kd"),
        (lambda t: t.replace("[servo]", "[servo]\nperiod = 0.004"), "servo.period"),
        (lambda t: t.replace("kf = 25.0", 'kf = "fast"'), "gains.kf"),
        (lambda t: t.replace("q_min = [", "q_min = 3.0\nq_old = ["), "workspace.q_min"),
        (
            lambda t: t.replace("[servo]", '[servo]\nfdot_estimator = "kalman"'),
            "servo.fdot_estimator",
        ),
    ],
)
def test_the_loader_and_the_json_schema_refuse_the_same_specs(edit, field, tmp_path):
    src = ROBOTS_DIR / "planar_elbow"
    text = edit((src / "planar_elbow.toml").read_text())
    (tmp_path / "planar_elbow.urdf").write_bytes((src / "planar_elbow.urdf").read_bytes())
    (tmp_path / "planar_elbow.toml").write_text(text)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(tomllib.loads(text), spec_schema.json_schema())
    with pytest.raises(SpecError, match=field.replace(".", r"\.")):
        load_spec(tmp_path / "planar_elbow.toml")


def test_main_rewrites_a_stale_table(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    text = (REPO_ROOT / spec_schema.DOC_PATH).read_text()
    stale = text.replace("| `joints` | the joints used", "| `joints` | joints", 1)
    assert stale != text
    (docs / "spec.md").write_text(stale)
    assert spec_schema.main([str(tmp_path)]) == 0
    assert (docs / "spec.md").read_text() == text
    assert (docs / "spec.schema.json").read_text() == spec_schema.render_schema()
