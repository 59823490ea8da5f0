"""The free-form dev set (nsman/questions/freeform/dev.jsonl): it loads, covers every task, its reference
programs parse and type-check, its texts are not the question engine's templates, and the loader
names the file, line and field of a bad line."""

from __future__ import annotations

import json
import re
from collections import Counter
from functools import cache
from pathlib import Path

import pytest

from nsman.dsl.program import parse_program
from nsman.dsl.typecheck import check
from nsman.questions.freeform import DEV_SET, TASKS, DevSetError, load_dev_set

TEMPLATES = Path(__file__).resolve().parents[2] / "nsman" / "questions" / "templates"


@pytest.fixture(scope="module")
def items():
    return load_dev_set()


def test_dev_set_size_and_coverage(items):
    assert len(items) >= 160
    per_task = Counter(it.task for it in items)
    assert set(per_task) == set(TASKS)
    assert all(per_task[t] >= 15 for t in TASKS), per_task
    assert sum(it.typo for it in items) >= 3


def test_ids_and_texts_unique_and_programs_type_check(items):
    assert len({it.id for it in items}) == len(items)
    assert len({" ".join(it.text.lower().split()) for it in items}) == len(items)
    for it in items:
        check(parse_program(it.program))  # raises on a bad one


@cache
def _slot_words() -> str:
    """What a template slot can be filled with: any word of a concept phrase (training or held-out, the
    catalogue's names), its plural, and the generic nouns the templates use."""
    from nsman.domain.vocabulary import vocabulary

    words = {w for cw in vocabulary().words() for w in re.findall(r"[a-z0-9'&-]+", cw.word.lower())}
    words |= {w + s for w in words for s in ("s", "es")} | {"thing", "things", "object", "objects"}
    return "(?:" + "|".join(sorted(map(re.escape, words), key=len, reverse=True)) + ")"


def _template_regex(text: str) -> re.Pattern:
    """A template text as a regex over lower-case words: a run of slots matches any number of concept
    words, ``[...]`` is optional, ``{a|b}`` either: (a superset of) the texts the engine can write."""
    run = f"(?:{_slot_words()} )*"
    text = re.sub(r"\{([^}]*)\}", lambda m: "(" + m.group(1) + ")", text.lower())
    out = []
    for tok in re.findall(r"<[^>]+>|\[[^\]]*\]|\([^)]*\)|[a-z0-9'&-]+", text):
        if tok.startswith("<"):
            if not (out and out[-1] == run):  # a run of slots is one noun phrase
                out.append(run)
        elif tok.startswith("["):
            out.append("(?:" + "".join(re.escape(w) + " " for w in tok[1:-1].split()) + ")?")
        elif tok.startswith("("):
            out.append("(?:" + "|".join(re.escape(a.strip()) + " " for a in tok[1:-1].split("|")) + ")")
        else:
            out.append(re.escape(tok) + " ")
    return re.compile("".join(out))


def _words(text: str) -> str:
    return "".join(w + " " for w in re.findall(r"[a-z0-9'&-]+", text.lower()))


def test_texts_are_not_template_phrasings(items):
    pats = []
    for f in sorted(TEMPLATES.glob("*.json")):
        for t in json.loads(f.read_text())["templates"]:
            pats += [(f.name, s, _template_regex(s)) for s in t["text"]]
    hits = [(it.id, it.text, name, s) for it in items for name, s, p in pats if p.fullmatch(_words(it.text))]
    assert not hits, hits[:5]


def test_template_matcher_catches_a_template_text():
    p = _template_regex("Are there any <C1> <M1> <Y1s>?")
    assert p.fullmatch(_words("Are there any red mugs?")) and p.fullmatch(_words("Are there any cyan coffee cups?"))
    assert not p.fullmatch(_words("Any red mugs at all?")) and not p.fullmatch(_words("Are there any mugs you like?"))


# ---------------------------------------------------------------------- the loader's errors
GOOD = {"id": "x1", "text": "How many mugs?", "task": "count", "program": "scene filter_category[mug] count"}


def _write(tmp_path: Path, *lines) -> Path:
    p = tmp_path / "dev.jsonl"
    p.write_text("".join((line if isinstance(line, str) else json.dumps(line)) + "\n" for line in lines))
    return p


@pytest.mark.parametrize("bad, field, words", [
    ("{not json", None, "bad JSON"),
    ({k: v for k, v in GOOD.items() if k != "program"}, "program", "missing"),
    ({k: v for k, v in GOOD.items() if k != "text"}, "text", "missing"),
    ({**GOOD, "task": "dance"}, "task", "unknown task"),
    ({**GOOD, "program": "scene filter_category[mug count"}, "program", "does not parse"),
    ({**GOOD, "program": "scene count unique"}, "program", "ill-typed"),
    ({**GOOD, "program": "scene filter_category[unicorn] count"}, "program", "vocabulary"),
    ({**GOOD, "program": "scene filter_category[mug] exist"}, "program", "task 'count'"),
    ({**GOOD, "typo": "yes"}, "typo", "expected bool"),
    ({**GOOD, "colour": "red"}, "colour", "unknown"),
    ({**GOOD, "id": ""}, "id", "non-empty"),
])
def test_bad_line_names_file_line_and_field(tmp_path, bad, field, words):
    path = _write(tmp_path, GOOD | {"id": "x0", "text": "first"}, "", bad)
    with pytest.raises(DevSetError) as e:
        load_dev_set(path)
    msg = str(e.value)
    assert f"{path}:3" in msg and words in msg
    if field is not None:
        assert f"field {field!r}" in msg


def test_duplicate_id_and_text_name_both_lines(tmp_path):
    with pytest.raises(DevSetError, match=r"dev.jsonl:2: field 'id': duplicate id 'x1' \(first on line 1\)"):
        load_dev_set(_write(tmp_path, GOOD, {**GOOD, "text": "other"}))
    with pytest.raises(DevSetError, match=r"dev.jsonl:2: field 'text': duplicate"):
        load_dev_set(_write(tmp_path, GOOD, {**GOOD, "id": "x2", "text": "how many  MUGS?"}))


def test_missing_or_empty_file(tmp_path):
    with pytest.raises(DevSetError, match="not found"):
        load_dev_set(tmp_path / "nope.jsonl")
    with pytest.raises(DevSetError, match="empty"):
        load_dev_set(_write(tmp_path, ""))


def test_default_path_is_the_packaged_file():
    assert DEV_SET.name == "dev.jsonl" and DEV_SET.is_file()
