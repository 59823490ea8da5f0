"""Template files: the Table 13 counts, validation errors that name the file and the field, builder sync."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import pytest

from nsman.questions.template import (
    FAMILIES,
    TEMPLATE_DIR,
    TemplateError,
    default_templates,
    load_family,
    load_templates,
)

TABLE_13 = {
    "compare_integer": 33, "comparison": 60, "zero_hop": 8, "one_hop": 15, "two_hop": 15, "hyper_one_hop": 34,
    "hyper_two_hop": 10, "single_and": 24, "single_or": 24, "same_relate": 54, "return": 18,
}
TASKS_OF = {
    "compare_integer": {"compare_number"}, "comparison": {"compare_attribute"}, "return": {"ref", "grasp"},
}
VQA_REF_GRASP = {"count", "exist", "query", "ref", "grasp"}

_SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "build_templates.py"
_spec = importlib.util.spec_from_file_location("build_templates", _SCRIPT)
build_templates = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build_templates)


def test_table_13_counts_and_tasks():
    lib = default_templates()
    assert set(lib) == set(FAMILIES)
    assert {f: len(t) for f, t in lib.items()} == TABLE_13
    assert sum(len(t) for t in lib.values()) == 295
    for fam, temps in lib.items():
        assert {t.task for t in temps} == TASKS_OF.get(fam, VQA_REF_GRASP), fam
        assert all(len(t.text) >= 2 for t in temps), f"{fam}: every template has several phrasings"


def test_committed_files_match_builder():
    built = build_templates.build()
    for fam, doc in built.items():
        on_disk = (TEMPLATE_DIR / f"{fam}.json").read_text(encoding="utf-8")
        assert on_disk == build_templates.render(doc), f"{fam}.json is stale: rerun python scripts/build_templates.py"


def test_ref_and_grasp_phrasings_present():
    texts = [p for temps in default_templates().values() for t in temps for p in t.text]
    for start in ("Where is", "Grab the", "Pick up", "Hand me"):
        assert any(p.startswith(start) for p in texts), start


def _write(tmp_path, family, templates):
    p = tmp_path / f"{family}.json"
    p.write_text(json.dumps({"family": family, "templates": templates}), encoding="utf-8")
    return p


GOOD = {"id": 0, "task": "count", "text": ["How many <C1> <Y1s> are there?"],
        "program": "scene filter_color[<C1>] filter_category[<Y1>] count"}


@pytest.mark.parametrize(
    "patch, field",
    [
        ({"task": "counting"}, "templates[0].task"),
        ({"text": []}, "templates[0].text"),
        ({"text": ["How many <Y1s> are there?"]}, "templates[0].text[0]"),  # <C1> missing
        ({"text": ["How many <C1> <Y1s> <Q1> are there?"]}, "templates[0].text[0]"),  # unknown slot
        ({"program": "scene filter_color[<C1>] filter_category[<Y1>] exist"}, "templates[0].program"),  # task end
        ({"program": "scene filter_colour[<C1>] filter_category[<Y1>] count"}, "templates[0].program"),
        ({"program": "scene filter_color[<M1>] filter_category[<Y1>] count"}, "templates[0].program"),
        ({"id": "zero"}, "templates[0].id"),
        ({"constraints": [{"type": "MAYBE"}]}, "templates[0].constraints[0].type"),
        ({"constraints": [{"type": "NOT_NULL", "slots": ["<L9>"]}]}, "templates[0].constraints[0].slots"),
        ({"colour": "red"}, "templates[0]"),
    ],
)
def test_malformed_template_names_file_and_field(tmp_path, patch, field):
    p = _write(tmp_path, "zero_hop", [{**GOOD, **patch}])
    with pytest.raises(TemplateError) as e:
        load_family(p)
    msg = str(e.value)
    assert msg.startswith("zero_hop.json: "), msg
    assert field in msg, msg


def test_good_template_loads_and_family_must_match_file(tmp_path):
    assert load_family(_write(tmp_path, "zero_hop", [GOOD]))[0].slots == ("C1", "Y1")
    p = tmp_path / "one_hop.json"
    p.write_text(json.dumps({"family": "zero_hop", "templates": [GOOD]}))
    with pytest.raises(TemplateError, match=r"one_hop.json.family"):
        load_family(p)


def test_malformed_json_names_file(tmp_path):
    d = tmp_path / "t"
    shutil.copytree(TEMPLATE_DIR, d)
    (d / "two_hop.json").write_text('{"family": "two_hop", "templates": [}')
    with pytest.raises(TemplateError, match=r"two_hop.json: malformed JSON"):
        load_templates(d)
