"""Issue 17: property-based fuzzing (hypothesis) of the readers a user feeds by hand: scene dicts / files
(``load_scene``), program text (``parse_program`` / ``execute`` / the DSL CLI, ``--json`` too), question files
(``read_jsonl``), feature caches (``load_feature_cache``: mutated fields of a valid one) and query text through ``NSMAN.answer`` (with a stub parser: the trained parser's own tests
cover it). The property: each input ends in a result or the reader's one documented error type naming it
(an InputError subclass), never another exception; the CLI ends in exit 0 / 2 / 3, a user error in one line.

Seeded: ``derandomize=True`` (the same cases on every run, no example database), ``deadline=None``. The default
run is bounded (``FAST`` examples per property, about 15 s in all on 2 cores); ``-m slow`` runs every
property again with ``SLOW`` (>= 10,000) examples.
"""

from __future__ import annotations

import copy
import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsman.checkpoint import InputError
from nsman.dsl.__main__ import main as dsl_main
from nsman.dsl.executor import execute
from nsman.dsl.primitives import PRIMITIVES
from nsman.dsl.program import ProgramParseError, parse_program
from nsman.scene.dataset import QuestionDataError, read_jsonl
from nsman.scene.io import SceneValidationError, load_scene, save_scene, scene_from_dict, scene_to_dict

FAST, SLOW = 1000, 10_000
CLI_FAST = 300  # the DSL CLI (reads the scene file, prints) and the feature cache (torch.save / load) per case

# toy_scene is read-only and tmp_path is rewritten by every example: sharing them across examples is safe
BASE = settings(derandomize=True, deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                       HealthCheck.data_too_large, HealthCheck.large_base_example])

JUNK = [None, True, False, 0, -1, 1, 2**31, 10**20, 10**400, 1.5, float("nan"), float("inf"), -1e308, "", "x", "Red",
        "unicorn", [], [1], [0, 0, 0, 1, 1, 1], {}, {"a": 1}, [[[]]], "\u00ff" * 3, "9" * 50]
WORDS = [*PRIMITIVES, "[", "]", "red", "mug", "left", "closer", "[red]", "[", "filter_color[", "]]", " ", "\n", "\x00", "é"]
ARGS = ["red", "white", "mug", "soda_can", "ceramic", "left", "front", "closer", "further", "zzz", "", "Red"]

json_leaf = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True, allow_infinity=True),
                      st.text(max_size=8))
json_value = st.recursive(json_leaf, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
                          max_leaves=10)
# the hand-picked values (huge numbers, wrong types, near-miss names) half the time, a copy each (the edits mutate it)
junk = st.one_of(st.sampled_from(JUNK).map(copy.deepcopy), json_value)


def _toy():
    """Three objects of the toy scene (tests/conftest.py): the base every scene mutation starts from."""
    from nsman.scene.graph import SceneGraph, SceneObject

    rows = [(1, "mug_red", "mug", "red", "ceramic", (-0.4, 0.2, 0.15, 0.1, 0.1, 0.3)),
            (2, "book_cv", "book", "white", "paper", (-0.2, 0.5, 0.05, 0.16, 0.3, 0.1)),
            (3, "can_coke", "soda_can", "red", "aluminium", (0.0, 0.2, 0.2, 0.07, 0.1, 0.4))]
    objs = tuple(SceneObject(id=i, instance=n, category=c, color=k, material=m, box=b) for i, n, c, k, m, b in rows)
    return SceneGraph(objects=objs, scene_id="fuzz")


BASE_DICT = scene_to_dict(_toy())


def _mutate(draw, d):
    """One random edit deep inside a JSON value: delete, replace or recurse into a field."""
    if isinstance(d, dict) and d and draw(st.integers(0, 4)):
        k = draw(st.sampled_from(sorted(d)))
        op = draw(st.sampled_from(["del", "junk", "deeper", "deeper"]))  # mostly deeper: a box number, an object's field
        if op == "del":
            del d[k]
        else:
            d[k] = draw(junk) if op == "junk" else _mutate(draw, d[k])
        return d
    if isinstance(d, list) and d and draw(st.integers(0, 4)):
        i = draw(st.integers(0, len(d) - 1))
        d[i] = _mutate(draw, d[i]) if draw(st.booleans()) else draw(junk)
        return d
    return draw(junk)


@st.composite
def scene_dicts(draw):
    d = copy.deepcopy(BASE_DICT)
    for _ in range(draw(st.integers(1, 4))):
        d = _mutate(draw, d)
    return d


GOOD_BYTES = json.dumps(BASE_DICT, indent=1).encode()
INSERTS = st.one_of(st.sampled_from([b"[" * 50, b"9" * 400, b"\xff\xfe", b'"', b"{", b"\x00", b"-", b"e999"]),
                    st.binary(max_size=16))


@st.composite
def scene_bytes(draw):
    """The bytes of a scene.json with 1-6 byte edits (overwrite, delete, insert), or arbitrary bytes."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.binary(max_size=200))
    b = bytearray(GOOD_BYTES)
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, max(0, len(b) - 1)))
        op = draw(st.sampled_from(["set", "del", "ins"]))
        if op == "set" and b:
            b[i] = draw(st.integers(0, 255))
        elif op == "del":
            del b[i:i + draw(st.integers(1, 40))]
        else:
            b[i:i] = draw(INSERTS)
    return bytes(b)


@st.composite
def program_texts(draw):
    """Half token soup (DSL words and random text), half well-formed steps (primitive[arg]) in random order."""
    if draw(st.booleans()):
        return " ".join(draw(st.lists(st.sampled_from(WORDS) | st.text(max_size=6), max_size=12)))
    steps = ["scene", *draw(st.lists(st.sampled_from(list(PRIMITIVES)), max_size=10))]
    out = []
    for s in steps:
        if PRIMITIVES[s].arg_kinds and draw(st.integers(0, 9)):
            out.append(f"{s}[{draw(st.sampled_from(ARGS) | st.text(max_size=5))}]")
        else:
            out.append(s)
    return " ".join(out)


@st.composite
def question_bytes(draw):
    records = st.one_of(junk, st.just({"id": "q", "scene_id": "s"}),
                        st.fixed_dictionaries({"id": junk}, optional={"scene_id": junk}))
    lines = [json.dumps(r, allow_nan=True) for r in draw(st.lists(records, min_size=1, max_size=4))]
    text = "\n".join(lines).encode()
    if draw(st.booleans()):
        text = text[:draw(st.integers(0, len(text)))] + draw(INSERTS)
    return text


def _feature_cache_base():
    import torch

    scene = {"object_ids": torch.tensor([1, 2]), "visual": torch.zeros(2, 4), "boxes": torch.zeros(2, 6),
             "grasps": torch.zeros(2, 5)}
    return {"version": 1, "meta": {"encoder": "cnn", "dim": 4, "segmentation": "gt"}, "scenes": {"s0": scene}}


def _tensors():
    import torch

    shapes = st.lists(st.integers(0, 6), max_size=3)
    return shapes.map(lambda sh: torch.zeros(*sh) if sh else torch.tensor(1.0))


@st.composite
def feature_cache_dicts(draw):
    """A valid cache's dict with 1-3 edits: a field deleted or replaced by junk or a tensor of another shape."""
    d = _feature_cache_base()
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["top", "meta", "scenes", "scene"]))
        target = {"top": d, "meta": d.get("meta"), "scenes": d.get("scenes"),
                  "scene": (d.get("scenes") or {}).get("s0") if isinstance(d.get("scenes"), dict) else None}[where]
        if not isinstance(target, dict) or not target:
            continue
        k = draw(st.sampled_from(sorted(target)))
        if draw(st.integers(0, 4)) == 0:
            del target[k]
        else:
            target[k] = draw(st.one_of(junk, _tensors()))
    return d


POOL = ["pick", "up", "the", "red", "mug", "how", "many", "things", "?", ",", "'s", "-", "  ", "\t", "\u00e9",
        "\u4e2d", "\U0001f600", "\x00", "\ufeff", "[", "]", "scene", "count", "Red", "MUG", "...", "colour"]
query_texts = st.one_of(
    st.sampled_from(["how many things", "the red mug"]),
    st.lists(st.sampled_from(POOL), max_size=15).map(" ".join),
    st.text(alphabet=st.characters(exclude_categories=()), max_size=40),  # any code point, control and surrogates too
)


# ------------------------------------------------------------------ the properties (one function each)
def _scene_dict_ends_in_a_scene_or_validation_error(d):
    try:
        scene_from_dict(d, source="fuzz.json")
    except SceneValidationError as e:
        assert str(e)


def _scene_file_ends_in_a_scene_or_validation_error(path, data):
    path.write_bytes(data)
    try:
        load_scene(path)
    except SceneValidationError as e:
        assert str(e)


def _program_text_parses_and_executes_or_is_a_parse_error(text, scene):
    try:
        program = parse_program(text)
    except ProgramParseError as e:
        assert isinstance(e, InputError) or str(e)
        return
    execute(program, scene)  # a result: an answer or a Failure, never an exception


def _question_file_reads_or_is_a_question_data_error(path, data):
    path.write_bytes(data)
    try:
        read_jsonl(path, ("id",))
    except QuestionDataError as e:
        assert str(e)


def _feature_cache_loads_or_is_a_feature_cache_error(path, d):
    import torch

    from nsman.data.features import FeatureCacheError, load_feature_cache

    torch.save(d, path)
    try:
        load_feature_cache(path)
    except FeatureCacheError as e:
        assert str(e)


def _dsl_cli_exits_0_2_or_3_with_one_error_line(scene_path, text, as_json, capsys):
    """Exit 0 (an answer), 3 (a failed step) or 2 with one ``error:`` line; a program text that looks like an
    option (``-x``) is argparse's usage error (its usage lines, then one error line, exit 2)."""
    try:
        rc = dsl_main(["--scene", str(scene_path), "--program", text, *(["--json"] if as_json else [])])
    except SystemExit as e:  # argparse
        rc, usage = e.code, True
    else:
        usage = False
    assert rc in (0, 2, 3)
    err = capsys.readouterr().err.strip()
    if rc == 2 and usage:
        lines = [ln for ln in err.splitlines() if not ln.startswith(("usage:", " "))]
        assert len(lines) == 1 and "error: " in lines[0], err
    elif rc == 2:
        assert err.startswith("error: ") and "\n" not in err, err


_MODEL = None


def _model():
    global _MODEL
    if _MODEL is None:
        from nsman.dsl.backends.symbolic import SymbolicBackend
        from nsman.models.nsman import NSMAN
        from tests.models.test_nsman import StubParser

        _MODEL = NSMAN(StubParser({"how many things": "scene count", "the red mug": "scene filter_color[red] unique"}),
                       SymbolicBackend())
    return _MODEL


def _nsman_answer_is_a_result_with_a_message(text, scene):
    """The query path (split_words, query_error, execution) returns a Result with a message, never raises."""
    r = _model().answer(scene, text)
    assert r.ok or r.message, (text, scene)


SCENES = st.one_of(st.just("toy"), st.sampled_from([None, "no_such_scene", 123]))


def _make_tests(n: int, cli_n: int):
    """The six property tests with ``n`` examples each (the CLI: ``cli_n``)."""
    s = settings(BASE, max_examples=n)

    @s
    @given(d=scene_dicts())
    def scene_dicts_test(d):
        _scene_dict_ends_in_a_scene_or_validation_error(d)

    @s
    @given(data=scene_bytes())
    def scene_files_test(tmp_path, data):
        _scene_file_ends_in_a_scene_or_validation_error(tmp_path / "scene.json", data)

    @s
    @given(text=program_texts())
    def program_text_test(toy_scene, text):
        _program_text_parses_and_executes_or_is_a_parse_error(text, toy_scene)

    @s
    @given(data=question_bytes())
    def question_files_test(tmp_path, data):
        _question_file_reads_or_is_a_question_data_error(tmp_path / "q.jsonl", data)

    @settings(BASE, max_examples=cli_n)
    @given(d=feature_cache_dicts())
    def feature_cache_test(tmp_path, d):
        _feature_cache_loads_or_is_a_feature_cache_error(tmp_path / "cache.pt", d)

    @settings(BASE, max_examples=cli_n)
    @given(text=program_texts(), as_json=st.booleans())
    def dsl_cli_test(tmp_path, toy_scene, capsys, text, as_json):
        scene = tmp_path / "scene.json"
        if not scene.is_file():
            save_scene(toy_scene, scene)
        _dsl_cli_exits_0_2_or_3_with_one_error_line(scene, text, as_json, capsys)

    @s
    @given(text=query_texts, which=SCENES)
    def nsman_answer_test(toy_scene, text, which):
        _nsman_answer_is_a_result_with_a_message(text, toy_scene if which == "toy" else which)

    return (scene_dicts_test, scene_files_test, program_text_test, question_files_test, feature_cache_test, dsl_cli_test,
            nsman_answer_test)


(test_fuzz_scene_dicts, test_fuzz_scene_files, test_fuzz_program_text, test_fuzz_question_files,
 test_fuzz_feature_cache_fields, test_fuzz_dsl_cli_ends_every_bad_input_with_exit_2_or_3,
 test_fuzz_nsman_answer_with_random_text) = _make_tests(FAST, CLI_FAST)

(test_fuzz_long_scene_dicts, test_fuzz_long_scene_files, test_fuzz_long_program_text, test_fuzz_long_question_files,
 test_fuzz_long_feature_cache_fields, test_fuzz_long_dsl_cli,
 test_fuzz_long_nsman_answer) = (pytest.mark.slow(t) for t in _make_tests(SLOW, SLOW))
