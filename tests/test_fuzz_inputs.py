"""Issue 17: seeded fuzzing of the readers a user feeds by hand: scene dicts / files (``load_scene``),
program text (``parse_program`` / ``execute`` / the DSL CLI), question files (``read_jsonl``) and query text through
``NSMAN.answer`` (with a stub parser: the trained parser's own tests cover it). Each
input ends in a result or the reader's one error type naming it, never another exception.

Standard-library ``random`` with fixed seeds (no new dependency); the default run is bounded to a few
seconds, ``-m slow`` runs >= 10,000 cases of each.
"""

from __future__ import annotations

import json
import random

import pytest

from nsman.dsl.__main__ import main as dsl_main
from nsman.dsl.executor import execute
from nsman.dsl.primitives import PRIMITIVES
from nsman.dsl.program import ProgramParseError, parse_program
from nsman.scene.dataset import QuestionDataError, read_jsonl
from nsman.scene.io import SceneValidationError, load_scene, save_scene, scene_from_dict, scene_to_dict

FAST, SLOW = 1000, 10_000
JUNK = [None, True, False, 0, -1, 1, 2**31, 10**20, 10**400, 1.5, float("nan"), float("inf"), -1e308, "", "x", "Red",
        "unicorn", [], [1], [0, 0, 0, 1, 1, 1], {}, {"a": 1}, [[[]]], "\u00ff" * 3, "9" * 50]
WORDS = [*PRIMITIVES, "[", "]", "red", "mug", "left", "closer", "[red]", "[", "filter_color[", "]]", " ", "\n", "\x00", "é"]


def _mutate(rng: random.Random, d):
    """One random edit deep inside a JSON value: replace, delete or nest a field."""
    if isinstance(d, dict) and d and rng.random() < 0.8:
        k = rng.choice(list(d))
        r = rng.random()
        if r < 0.2:
            del d[k]
        elif r < 0.6:
            d[k] = rng.choice(JUNK)
        else:
            d[k] = _mutate(rng, d[k])
        return d
    if isinstance(d, list) and d and rng.random() < 0.8:
        i = rng.randrange(len(d))
        d[i] = _mutate(rng, d[i]) if rng.random() < 0.5 else rng.choice(JUNK)
        return d
    return rng.choice(JUNK)


def _scene_cases(n, seed, toy_scene):
    rng = random.Random(seed)
    base = scene_to_dict(toy_scene)
    for _ in range(n):
        d = json.loads(json.dumps(base))
        for _ in range(rng.randint(1, 4)):
            d = _mutate(rng, d)
        yield d


ARGS = ["red", "white", "mug", "soda_can", "ceramic", "left", "front", "closer", "further", "zzz", "", "Red"]


def _program_texts(n, seed):
    """Half token soup, half well-formed steps (primitive[arg]) in random order, so many parse and execute."""
    rng = random.Random(seed)
    for _ in range(n):
        k = rng.randint(0, 12)
        if rng.random() < 0.5:
            yield " ".join(rng.choice(WORDS) for _ in range(k))
        else:
            steps = ["scene"] + [rng.choice(list(PRIMITIVES)) for _ in range(k)]
            yield " ".join(f"{s}[{rng.choice(ARGS)}]" if PRIMITIVES[s].arg_kinds and rng.random() < 0.9 else s
                           for s in steps)


def _fuzz_scene_dicts(n, toy_scene):
    for d in _scene_cases(n, 17, toy_scene):
        try:
            scene_from_dict(d, source="fuzz.json")
        except SceneValidationError:
            pass


def _fuzz_scene_files(n, tmp_path, toy_scene):
    rng = random.Random(18)
    p = tmp_path / "scene.json"
    save_scene(toy_scene, p)
    good = p.read_bytes()
    for _ in range(n):
        b = bytearray(good)
        for _ in range(rng.randint(1, 6)):
            op, i = rng.random(), rng.randrange(len(b))
            if op < 0.4:
                b[i] = rng.randrange(256)
            elif op < 0.7:
                del b[i:i + rng.randint(1, 40)]
            else:
                b[i:i] = rng.choice([b"[" * 50, b"9" * 400, b"\xff\xfe", b'"', b"{", b"\x00"])
        p.write_bytes(bytes(b))
        try:
            load_scene(p)
        except SceneValidationError:
            pass


def _fuzz_programs(n, toy_scene):
    for text in _program_texts(n, 19):
        try:
            program = parse_program(text)
        except ProgramParseError:
            continue
        execute(program, toy_scene)  # a result: an answer or a Failure


def _fuzz_question_files(n, tmp_path):
    rng = random.Random(20)
    p = tmp_path / "q.jsonl"
    for _ in range(n):
        lines = [json.dumps(rng.choice(JUNK + [{"id": "q", "scene_id": "s"}]), allow_nan=True) for _ in range(3)]
        text = "\n".join(lines).encode()
        if rng.random() < 0.5:
            cut = rng.randrange(len(text) + 1)
            text = text[:cut] + rng.choice([b"", b"\xff", b"{", b"[" * 20])
        p.write_bytes(text)
        try:
            read_jsonl(p, ("id",))
        except QuestionDataError:
            pass


def test_fuzz_scene_dicts(toy_scene):
    _fuzz_scene_dicts(FAST, toy_scene)


def test_fuzz_scene_files(tmp_path, toy_scene):
    _fuzz_scene_files(FAST, tmp_path, toy_scene)


def test_fuzz_program_text(toy_scene):
    _fuzz_programs(FAST, toy_scene)


def test_fuzz_question_files(tmp_path):
    _fuzz_question_files(FAST, tmp_path)


def test_fuzz_dsl_cli_ends_every_bad_input_with_exit_2_or_3(tmp_path, toy_scene, capsys):
    scene = tmp_path / "scene.json"
    save_scene(toy_scene, scene)
    for text in _program_texts(100, 21):
        for extra in ([], ["--json"]):
            rc = dsl_main(["--scene", str(scene), "--program", text, *extra])
            assert rc in (0, 2, 3)
            err = capsys.readouterr().err.strip()
            assert (rc != 2) or (err.startswith("error: ") and "\n" not in err)


def _random_text(rng: random.Random) -> str:
    pool = ["pick", "up", "the", "red", "mug", "how", "many", "things", "?", ",", "'s", "-", "  ", "\t", "\u00e9",
            "\u4e2d", "\U0001f600", "\x00", "\ufeff", "[", "]", "scene", "count", "Red", "MUG", "...", "colour"]
    return "".join(rng.choice(pool) + rng.choice(["", " "]) for _ in range(rng.randint(0, 15)))


def _fuzz_nsman_answer(n, toy_scene):
    """Random text (and a few non-scenes) through NSMAN.answer with the stub parser of tests/models/test_nsman.py:
    the query path (split_words, query_error, execution) returns a Result with a message, never raises."""
    from nsman.dsl.backends.symbolic import SymbolicBackend
    from nsman.models.nsman import NSMAN
    from tests.models.test_nsman import StubParser

    rng = random.Random(22)
    model = NSMAN(StubParser({"how many things": "scene count", "the red mug": "scene filter_color[red] unique"}),
                  SymbolicBackend())
    for i in range(n):
        text = _random_text(rng) if i % 7 else rng.choice(["how many things", "the red mug"])
        scene = toy_scene if i % 11 else rng.choice([None, "no_such_scene", 123])
        r = model.answer(scene, text)
        assert r.ok or r.message, (text, scene)


def test_fuzz_nsman_answer_with_random_text(toy_scene):
    _fuzz_nsman_answer(FAST, toy_scene)


@pytest.mark.slow
def test_fuzz_long_profile(tmp_path, toy_scene):
    _fuzz_scene_dicts(SLOW, toy_scene)
    _fuzz_scene_files(SLOW, tmp_path, toy_scene)
    _fuzz_programs(SLOW, toy_scene)
    _fuzz_question_files(SLOW, tmp_path)
    _fuzz_nsman_answer(SLOW, toy_scene)
