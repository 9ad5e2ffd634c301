"""The published JSON Schemas describe what tangle writes and what it accepts."""
import json
import os
import re

import jsonschema
import pytest

import tangle
from conftest import SCHEMAS, SOURCE_DIR, run_tangle


def schema(name):
    with open(os.path.join(SCHEMAS, name)) as f:
        s = json.load(f)
    jsonschema.Draft202012Validator.check_schema(s)
    return jsonschema.Draft202012Validator(s)


def doc_examples():
    """The JSON examples of docs/external_pipelines.md (```json blocks)."""
    with open(os.path.join(SOURCE_DIR, "docs", "external_pipelines.md")) as f:
        text = f.read()
    return [json.loads(block) for block in re.findall(r"```json\n(.*?)```", text, re.S)]


def test_tangle_output_follows_the_schemas(scene, tmp_path):
    tubes = tangle.perceive(scene, pipeline="organized")
    schema("tubes.schema.json").validate(json.loads(tubes._json()))
    schema("metrics.schema.json").validate(tangle.evaluate(scene, tubes))
    empty = {"format_version": 1, "tubes": []}
    schema("metrics.schema.json").validate(tangle.evaluate(scene, empty))


def test_documented_examples_are_valid_and_accepted(cli_scene_dir, tmp_path):
    examples = doc_examples()
    assert len(examples) >= 2
    validator = schema("tubes.schema.json")
    for i, doc in enumerate(examples):
        validator.validate(doc)
        path = tmp_path / ("example%d.json" % i)
        path.write_text(json.dumps(doc))
        tangle.tubes(path)  # tangle's reader accepts it too


@pytest.mark.parametrize("doc", [
    {"format_version": 3, "tubes": []},
    {"format_version": 1, "tubes": [{"cylinders": [], "nodes": [], "pieces": []}]},
    {"format_version": 2, "tubes": [{"cylinders": [], "nodes": [[0, 0, 1]]}]},
    {"format_version": 1},
    {"format_version": 1, "tubes": [{"cylinders": [{"end0": [0, 0, 1], "end1": [0, 1, 1]}]}]},
    {"format_version": 1, "tubes": [{"cylinders": [{"radius_m": 0.01, "centre": [0, 0, 1]}]}]},
    {"format_version": 1, "units": "cm", "tubes": []},
])
def test_invalid_documents_fail_both_schema_and_tangle(doc, tmp_path):
    assert not schema("tubes.schema.json").is_valid(doc)
    with pytest.raises(ValueError):
        tangle.tubes(doc)
