"""LLMParser against a local OpenAI-compatible chat endpoint (a ThreadingHTTPServer on 127.0.0.1, scripted
per test): the program of a reply, its execution through NSMAN, one retry with the type checker's
message, endpoint failures as messages, and what the request carries. No network beyond localhost."""

from __future__ import annotations

import json
import time

import pytest

from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.primitives import PRIMITIVES
from nsman.dsl.program import parse_program
from nsman.dsl.typecheck import ProgramTypeError, check
from nsman.models.llm_parser import LLMParser, extract_program
from nsman.models.nsman import NSMAN
from nsman.scene.graph import SceneGraph, SceneObject
from tests.chat_endpoint import Endpoint, chat, endpoint_fixture

QUERY = "How many red mugs are there?"
GOOD = "scene filter_color[red] filter_category[mug] count"
ILL_TYPED = "scene filter_color[red] filter_category[mug] unique count"  # count of an Obj
EXAMPLES = [
    ("What is the material of the mug?", "scene filter_category[mug] unique query_material"),
    ("Is there either a purple thing or a ceramic thing?", "scene filter_color[purple] scene filter_material[ceramic] or exist"),
    ("How many bowls are there?", "scene filter_category[bowl] count"),
]


endpoint = endpoint_fixture(after_sleep=GOOD)


def make_parser(ep: Endpoint, **kw) -> LLMParser:
    kw = {"k": 2, "examples": EXAMPLES, "timeout": 5.0, "api_key_env": "NSMAN_TEST_LLM_KEY", **kw}
    return LLMParser(ep.base_url, "test-model", **kw)


@pytest.fixture
def scene() -> SceneGraph:
    def obj(i, cat, col, mat, x):
        return SceneObject(id=i, instance=f"{cat}_{i}", category=cat, color=col, material=mat,
                           box=(x, 0.5, 0.1, 0.1, 0.1, 0.2))
    return SceneGraph(objects=(obj(1, "mug", "red", "ceramic", -0.4), obj(2, "mug", "red", "ceramic", -0.1),
                               obj(3, "mug", "blue", "ceramic", 0.2), obj(4, "bowl", "red", "plastic", 0.4)),
                      scene_id="llm_toy")


def test_correct_program_parses_binds_and_executes(endpoint, scene):
    endpoint.script = [chat(f"```\nProgram: {GOOD}\n```")]
    parser = make_parser(endpoint)
    r = parser.parse(QUERY)
    assert r.ok and r.error is None
    assert r.program == parse_program(GOOD)
    assert r.arg_spans == {1: (2, 3), 2: (3, 4)}  # red, mugs
    assert r.tags == ["O", "O", "B-COL", "B-CAT", "O", "O", "O"]
    assert r.tokens == ["scene", "filter_color[COL]", "filter_category[CAT]", "count"]
    assert len(endpoint.requests) == 1 and r.requests == 1
    # the drop-in: NSMAN runs it on the symbolic backend
    endpoint.script = [chat(GOOD)]
    res = NSMAN(make_parser(endpoint), SymbolicBackend()).answer(scene, QUERY)
    assert res.ok, res.message
    assert res.kind == "answer" and res.answer == 2


def test_ill_typed_then_correct_retries_once_with_the_checker_error(endpoint):
    endpoint.script = [chat(ILL_TYPED), chat(GOOD)]
    r = make_parser(endpoint).parse(QUERY)
    assert r.ok, r.error
    assert r.program == parse_program(GOOD)
    assert len(endpoint.requests) == 2 and r.requests == 2
    with pytest.raises(ProgramTypeError) as e:
        check(parse_program(ILL_TYPED))
    second = endpoint.requests[1]["body"]["messages"]
    assert second[-2] == {"role": "assistant", "content": ILL_TYPED}
    assert second[-1]["role"] == "user" and str(e.value) in second[-1]["content"]
    assert endpoint.requests[0]["body"]["messages"] == second[:-2]  # the same conversation, extended


def test_two_bad_replies_give_the_type_error(endpoint):
    endpoint.script = [chat(ILL_TYPED), chat(ILL_TYPED)]
    r = make_parser(endpoint).parse(QUERY)
    assert not r.ok and r.program is None
    assert len(endpoint.requests) == 2
    assert "ill-typed" in r.error and "step 4 `count`: type mismatch" in r.error and "after 1 retry" in r.error


def test_unreadable_replies_are_quoted(endpoint):
    endpoint.script = [chat("I would count the mugs."), chat("filter_colour[red] count")]
    r = make_parser(endpoint).parse(QUERY)
    assert not r.ok and len(endpoint.requests) == 2
    assert "filter_colour" in r.error and "unknown primitive" in r.error
    assert "unknown primitive" in endpoint.requests[1]["body"]["messages"][-1]["content"]


def test_no_retries_when_max_retries_is_zero(endpoint):
    endpoint.script = [chat(ILL_TYPED), chat(GOOD)]
    r = make_parser(endpoint, max_retries=0).parse(QUERY)
    assert not r.ok and len(endpoint.requests) == 1


@pytest.mark.parametrize("step, needle", [
    ((500, json.dumps({"error": {"message": "model overloaded"}})), "HTTP 500: 'model overloaded'"),
    ((404, "no such route"), "HTTP 404"),
    ((401, json.dumps({"error": {"message": "bad key"}})), "HTTP 401: 'bad key' (no API key: $NSMAN_TEST_LLM_KEY is not set)"),
    ((200, "<html>not json"), "not JSON"),
    ((200, json.dumps({"object": "error"})), "no choices[0].message.content"),
    (("sleep", 2.0), "did not answer within 0.3 s"),
])
def test_endpoint_failures_are_messages(endpoint, monkeypatch, step, needle):
    monkeypatch.delenv("NSMAN_TEST_LLM_KEY", raising=False)
    endpoint.script = [step]
    t0 = time.perf_counter()
    r = make_parser(endpoint, timeout=0.3).parse(QUERY)
    assert time.perf_counter() - t0 < 1.9
    assert not r.ok and r.program is None
    assert needle in r.error and r.error.startswith("cannot parse the query")
    assert len(endpoint.requests) == 1  # transport failures are not retried


def test_unreachable_endpoint_and_empty_query():
    parser = LLMParser("http://127.0.0.1:9/v1", "m", examples=EXAMPLES, timeout=1.0)
    r = parser.parse(QUERY)
    assert not r.ok and "cannot reach" in r.error
    e = parser.parse(" ?! ")
    assert e.error.startswith("empty query")


def test_request_carries_model_examples_query_and_key(endpoint, monkeypatch):
    monkeypatch.setenv("NSMAN_TEST_LLM_KEY", "sk-local-test")
    endpoint.script = [chat(GOOD)]
    make_parser(endpoint, k=2).parse(QUERY)
    req = endpoint.requests[0]
    assert req["path"] == "/v1/chat/completions"
    assert req["headers"].get("Authorization") == "Bearer sk-local-test"
    body = req["body"]
    assert body["model"] == "test-model" and body["temperature"] == 0
    system, user = body["messages"][0], body["messages"][-1]
    assert system["role"] == "system" and user["role"] == "user" and QUERY in user["content"]
    assert all(name in system["content"] for name in PRIMITIVES)  # the library, from the DSL's data
    assert "filter_color[colour]: (ObjSet) -> ObjSet" in system["content"]
    # k=2 nearest by word overlap: "How many bowls are there?" and the mug question, the closest last
    shown = [(q, p) for q, p in EXAMPLES if f"Query: {q}\nProgram: {p}" in system["content"]]
    assert len(shown) == 2 and EXAMPLES[1] not in shown
    assert system["content"].index(EXAMPLES[0][0]) < system["content"].index(EXAMPLES[2][0])
    # without the variable: no Authorization header
    monkeypatch.delenv("NSMAN_TEST_LLM_KEY")
    endpoint.script = [chat(GOOD)]
    make_parser(endpoint).parse("How many blue mugs are there?")
    assert "Authorization" not in endpoint.requests[1]["headers"]


def test_examples_from_a_questions_file(tmp_path, endpoint):
    recs = [{"id": f"q{i}", "template": f"t/{i % 3}", "question": q, "program": p} for i, (q, p) in enumerate(EXAMPLES)]
    recs.append({"id": "bad", "template": "t/9", "question": "x", "program": "scene count count"})
    path = tmp_path / "train.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in recs[:3]) + "\n")
    parser = LLMParser(endpoint.base_url, "m", examples=path, k=8, select="spread")
    assert sorted(q for q, _, _ in parser.pool) == sorted(q for q, _ in EXAMPLES)
    assert parser.examples_for(["anything"]) == parser.examples_for(["how", "many"])  # one fixed prompt
    path.write_text("\n".join(json.dumps(r) for r in recs) + "\n")
    with pytest.raises(ValueError, match="bad"):  # a ConfigError: one line from eval.py
        LLMParser(endpoint.base_url, "m", examples=path)
    mapped = LLMParser(endpoint.base_url, "m", examples=[{"query": q, "program": p} for q, p in EXAMPLES])
    assert [(q, p) for q, p, _ in mapped.pool] == EXAMPLES


def test_batch_cache_and_unspanned_arguments(endpoint):
    endpoint.script = [chat(GOOD), chat("scene filter_category[bowl] count")]
    parser = make_parser(endpoint, concurrency=1)
    a, b, again = parser.parse_batch([QUERY, "how many round things are there ?".split(), QUERY], n_best=4)
    assert a.ok and again.ok and again.program == a.program and len(endpoint.requests) == 2  # cached
    assert b.ok and b.program == parse_program("scene filter_category[bowl] count")
    assert b.arg_spans == {} and b.tags == ["O"] * len(b.words)  # kept without a span
    assert b.alternatives == []


@pytest.mark.parametrize("reply, program", [
    (f"Program: {GOOD}", GOOD),
    (f"```text\n{GOOD}\n```", GOOD),
    (f"Sure! Here it is:\n`{GOOD}`.", GOOD),
    (f"<think>count them</think>\n**Program:** {GOOD}", GOOD),
    (f"```{GOOD}```", GOOD),
])
def test_extract_program(reply, program):
    assert extract_program(reply) == program


def test_plural_category_and_bind_words(endpoint):
    endpoint.script = [chat("scene filter_color[red] filter_category[mugs] count")]
    r = make_parser(endpoint).parse(QUERY)
    assert r.program == parse_program(GOOD) and r.arg_spans[2] == (3, 4)
    endpoint.script = [chat("scene filter_category[juice_mango] unique relate[left] count")]
    r = make_parser(endpoint, bind_words=True).parse("how many things are to the left of the mango juice?")
    assert str(r.program) == "scene filter_category[mango juice] unique relate[to the left of] count"
    assert r.arg_spans == {1: (9, 11), 3: (4, 8)}


def test_eval_parser_llm_config_runs_the_table_through_the_endpoint(endpoint, tiny_dataset, tmp_path, capsys):
    """``python eval.py task=parser parser=llm ...``: the config group builds an LLMParser (no parser
    checkpoint needed) and the table is scored through it; an endpoint answering the gold programs gives 100%."""
    from nsman.eval.parser import make_parser
    from nsman.pipelines.evaluate import run as run_eval
    from nsman.scene.dataset import load_questions
    from tests.compose import compose_config

    gold = {}
    for r in load_questions(tiny_dataset, "val"):
        gold["".join(r["words"]).lower()] = r["program"]

    def answer(body):
        text = body["messages"][-1]["content"].split("Query:", 1)[1].rsplit("Program:", 1)[0]
        return chat(gold.get("".join(text.split()).lower(), "scene count count"))

    endpoint.responder = answer
    cfg = compose_config("eval", tmp_path, "task=parser", "split=val", "parser=llm", "parser.model=test-model",
                         f"parser.base_url={endpoint.base_url}", f"parser.examples={tiny_dataset}/questions/train.jsonl",
                         "parser.k=3", "parser.concurrency=1", "task.parser_ckpt=/nonexistent/parser.ckpt",
                         "task.tagger_ckpt=/nonexistent/tagger.ckpt", dataset=tiny_dataset)
    assert isinstance(make_parser(cfg, trained=lambda: pytest.fail("the trained parser was built")), LLMParser)
    out = run_eval(cfg)
    assert "parser LLM test-model" in capsys.readouterr().out
    n = len(gold)
    assert out["n"] == n and out["failed"] == 0 and out["table2"]["Overall"] == 100.0
    assert len(endpoint.requests) == n and all(r["body"]["model"] == "test-model" for r in endpoint.requests)
    # a wrong answer from the endpoint costs accuracy: the score really comes from the replies
    endpoint.responder, endpoint.requests = (lambda body: chat("scene filter_category[apple] count")), []
    assert run_eval(cfg)["table2"]["Overall"] < 100.0
