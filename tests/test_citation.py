"""CITATION.cff is valid Citation File Format 1.2.0, and it and LICENSE agree with pyproject.

The schema is CFF 1.2.0's own (tests/data/cff-1.2.0.schema.json, from the citation-file-format
project, as shipped in cffconvert 2.0.0), checked with ``jsonschema`` (cffconvert itself pins an
old jsonschema that conflicts with Ray)."""

import json
from pathlib import Path

import pytest
import tomllib

jsonschema = pytest.importorskip("jsonschema")
yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]


def _citation() -> dict:
    # CFF is YAML; dates would load as datetime.date, which JSON Schema does not know.
    return yaml.load((ROOT / "CITATION.cff").read_text(), Loader=yaml.BaseLoader)


def test_citation_validates_against_the_cff_1_2_0_schema():
    schema = json.loads((ROOT / "tests" / "data" / "cff-1.2.0.schema.json").read_text())
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    jsonschema.validate(citation, schema)


def test_the_schema_check_refuses_a_broken_citation():
    schema = json.loads((ROOT / "tests" / "data" / "cff-1.2.0.schema.json").read_text())
    broken = {k: v for k, v in yaml.safe_load((ROOT / "CITATION.cff").read_text()).items()}
    del broken["authors"]
    with pytest.raises(jsonschema.ValidationError, match="authors"):
        jsonschema.validate(broken, schema)


def test_citation_and_licence_agree_with_pyproject():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    citation = _citation()
    assert citation["version"] == project["version"]
    assert citation["license"] == project["license"] == "Apache-2.0"
    licence = (ROOT / "LICENSE").read_text()
    assert "Apache License" in licence and "Version 2.0, January 2004" in licence
    assert "END OF TERMS AND CONDITIONS" in licence
