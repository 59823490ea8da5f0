"""The LLM parser: text -> program by few-shot prompting any OpenAI-compatible chat endpoint.

A drop-in for :class:`nsman.models.parser.Parser` wherever :class:`~nsman.models.nsman.NSMAN` and the
evaluators call one (``parse``, ``parse_batch(texts, tags=None, n_best=1)``, ``known_words``):

    parser = LLMParser("http://127.0.0.1:8000/v1", "qwen2.5-7b-instruct",
                       examples="data/mini/questions/train.jsonl", k=8)
    r = parser.parse("How many red mugs are there?")
    r.program     # scene filter_color[red] filter_category[mug] count
    r.arg_spans   # {1: (2, 3), 2: (3, 4)}   (step -> word span of the query)
    r.error       # None, or why there is no program ("... answered HTTP 500: ...")
    model = NSMAN(parser, SymbolicBackend.default())

One request per query: a system prompt (the primitive library with its typed signatures, read from
:data:`nsman.dsl.primitives.PRIMITIVES`; the program format; the concept values of the vocabulary,
training words only, so the held-out words of ``gen_test`` stay unseen; the ``k`` examples) and the
query as the user message, POSTed to ``{base_url}/chat/completions`` with ``urllib`` (no client
library). The reply's program (a code fence or a leading ``Program:`` tolerated) is parsed with
:func:`~nsman.dsl.program.parse_program` and type-checked with :func:`~nsman.dsl.typecheck.check`;
when either rejects it, the reply and the checker's message are appended to the conversation and the
endpoint is asked again, ``max_retries`` times (default once). Nothing raises on user input or on an
endpoint failure: a :class:`ParseResult` whose ``error`` names what went wrong (HTTP status, timeout,
unreachable endpoint, a reply that is not JSON, an unreadable program quoted briefly, the type error).

**Examples.** ``examples`` is a list of ``(query, program)`` pairs or the path of a questions JSON-lines
file (``data/<name>/questions/train.jsonl``: records with ``question`` or ``words`` and ``program``).
From a file, a pool of ``pool_size`` records is drawn deterministically (``seed``) and uniformly over
templates (:func:`nsman.data.questions.sample_uniform`, the parser stage's own sampler); a list is the
pool as given. ``select="nearest"`` (default) picks, per query, the ``k`` pool examples with the most
word overlap with the query (Jaccard over content words, plurals singular; ties: pool order; at most one per template
while the pool has ``k`` templates), listed least similar first so the closest sits next to the query;
``select="spread"`` uses the first ``k`` of the pool for every query (one fixed prompt).

**Arguments.** The LLM's arguments are kept as written (whitespace normalised; a plural category
phrase put back in its singular lexicon form, as the Parser does), or with ``bind_words=True``
replaced by the query words of their span, as the trained binder writes them. Each argument is mapped
to a span of the query words where one names the same concept (the argument itself, its plural, or any
word of its vocabulary concept, longest first): ``arg_spans`` (for :meth:`ParseResult.arg_embeddings`
and the exact-program score) and IOB ``tags`` derived from them. An argument with no span keeps its
step; only its span is missing.

Not supported: ``n_best`` > 1 (one program per query; ``alternatives`` stays empty) and gold ``tags``
(accepted and ignored: the LLM reads the words).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

from nsman.checkpoint import ConfigError
from nsman.domain.vocabulary import KINDS, vocabulary
from nsman.domain.words import content_words, split_words
from nsman.dsl.primitives import PRIMITIVES, Type
from nsman.dsl.program import Program, ProgramParseError, parse_program, program_of
from nsman.dsl.typecheck import ProgramTypeError, check
from nsman.models.chat_endpoint import EndpointError, chat_completion, snip
from nsman.models.components.tags import TagError, abstract
from nsman.models.parser import ParseResult, singular
from nsman.questions.text import pluralise

PREFIX = "cannot parse the query"


@dataclass
class LLMParseResult(ParseResult):
    """A :class:`ParseResult` with what the endpoint said: every reply's text, and the number of requests."""

    replies: list[str] = field(default_factory=list)
    requests: int = 0


# ---------------------------------------------------------------------------------------------- prompt
_KIND_NOUN = {"category": "category", "open": "instance name", "color": "colour", "material": "material",
              "relation": "relation", "location": "location", "hyper": "hyper-relation"}


def _signature(name: str) -> str:
    p = PRIMITIVES[name]
    head = f"{name}[{'|'.join(_KIND_NOUN[k] for k in p.arg_kinds)}]" if p.takes_arg else name
    ins = ", ".join(str(t) for t in p.inputs)
    return f"  {head}: ({ins}) -> {p.output}"


def _concept_lines() -> list[str]:
    vocab = vocabulary()
    lines = []
    for kind in KINDS:
        items = []
        for value, c in vocab.concepts(kind).items():
            others = [w for w in c.words if w != value.replace("_", " ")]  # training words only
            items.append(f"{value} ({', '.join(others)})" if others else value)
        lines.append(f"  {_KIND_NOUN[kind]} ({kind}): " + "; ".join(items))
    return lines


def system_prompt(examples: list[tuple[str, str]]) -> str:
    """The instructions: program format, the primitive library (from PRIMITIVES), the concepts, examples."""
    types = ", ".join(str(t) for t in Type)
    parts = [
        "You translate a user's query about objects on a table (questions, references, robot commands) "
        "into a program of the NS-MAN DSL.",
        "",
        "Program format:",
        "- A program is a sequence of steps in chain order, separated by spaces; a step is `name` or "
        "`name[argument]` (spaces are allowed inside the brackets).",
        "- The steps run on a stack of values: each primitive takes its inputs from the most recent values "
        "(the last input listed is the most recent one) and pushes its output.",
        "- `scene` (all objects) starts a branch; a second `scene` starts a second branch; a binary "
        "primitive consumes the two most recent branches. The program must leave exactly one value.",
        "- An argument is a concept value below (or another word the query uses for it).",
        "- Reply with the program only, on one line, with no explanation.",
        "",
        f"Types: {types}.",
        "Primitives (name[argument kind]: (inputs) -> output):",
        *(_signature(n) for n in PRIMITIVES),
        "",
        "Concept values (other words for them in brackets):",
        *_concept_lines(),
    ]
    if examples:
        parts += ["", "Examples:"]
        for q, p in examples:
            parts += [f"Query: {q}", f"Program: {p}", ""]
    return "\n".join(parts).rstrip() + "\n"


def retry_message(error: str) -> str:
    return (f"That program is not valid: {error}. "
            "Reply with the corrected program only, on one line.")


# ---------------------------------------------------------------------------------------------- replies
_THINK = re.compile(r"<think>.*?</think>", re.S | re.I)
_FENCE = re.compile(r"```(.*?)(?:```|$)", re.S)
_LABEL = re.compile(r"^\s*(?:\*\*)?\s*(?:program|answer)\s*(?:\*\*)?\s*:\s*(?:\*\*)?", re.I)


def extract_program(content: str) -> str:
    """The program text of a reply: inside the first code fence if any, without a ``Program:`` label,
    quotes or backticks; the first line that starts with ``scene``, else the first non-empty line."""
    text = _THINK.sub("", str(content))
    m = _FENCE.search(text)
    if m is not None:
        text = m.group(1)
        first, _, rest = text.partition("\n")
        if rest and re.fullmatch(r"\s*[A-Za-z0-9_+-]*\s*", first) and first.strip() not in PRIMITIVES:
            text = rest  # a language tag (```text)
    lines = []
    for line in text.splitlines():
        line = _LABEL.sub("", line).strip(" \t`'\".")
        if line:
            lines.append(line)
    for line in lines:
        if re.match(r"scene\b", line):
            return line
    return lines[0] if lines else ""


# ---------------------------------------------------------------------------------------------- spans
def _occurrences(words: list[str], phrase: tuple[str, ...]) -> list[tuple[int, int]]:
    n = len(phrase)
    return [(i, i + n) for i in range(len(words) - n + 1) if n and tuple(words[i:i + n]) == phrase]


def _phrases(name: str, arg: str) -> set[tuple[str, ...]]:
    """Word sequences of the query that name the concept of ``name[arg]``."""
    prim = PRIMITIVES[name]
    vocab = vocabulary()
    hit = vocab.resolve(prim.arg_kinds, arg)
    if hit is None and prim.tag == "CAT":
        hit = vocab.resolve(prim.arg_kinds, singular(arg, "CAT"))
    # a concept: its words only (a value such as locate's ``left`` is no word of "leftmost"); else as written
    forms = set(vocab.concept(*hit).all_words) if hit is not None else {arg, arg.replace("_", " ")}
    if prim.tag == "CAT":
        forms |= {pluralise(f) for f in forms}
    return {tuple(split_words(f)) for f in forms if f.strip()}


def arg_spans(program: Program, words: list[str]) -> dict[int, tuple[int, int]]:
    """Step -> (start, end) word span of the query naming that step's argument, where one does.

    A step's candidates are the maximal occurrences of its concept's phrases; steps with fewer
    candidates choose first (then program order), each among the candidates that overlap no span
    already taken (else all: a concept said once, used twice) the one nearest the span of a
    neighbouring step of the chain, then the earliest. On the generated questions this gives the gold
    spans of about 99% of the programs (data/mini, 3000 questions per split); the rest repeat a
    concept (two ``relate[left]``, two ``filter_color[black]``)."""
    cands: dict[int, list[tuple[int, int]]] = {}
    for i, step in enumerate(program.steps):
        if step.arg is None:
            continue
        occ = {o for ph in _phrases(step.name, step.arg) for o in _occurrences(words, ph)}
        occ = sorted(o for o in occ if not any(p != o and p[0] <= o[0] and o[1] <= p[1] for p in occ))
        if occ:
            cands[i] = occ
    out: dict[int, tuple[int, int]] = {}
    for i in sorted(cands, key=lambda i: (len(cands[i]), i)):
        free = [o for o in cands[i] if not any(o[0] < e and s < o[1] for s, e in out.values())] or cands[i]
        near = [out[j] for j in (i - 1, i + 1) if j in out]  # chain neighbours: usually words nearby
        out[i] = min(free, key=lambda o: (min((_gap(o, n) for n in near), default=0), o))
    return dict(sorted(out.items()))


def _gap(a: tuple[int, int], b: tuple[int, int]) -> int:
    return max(a[0] - b[1], b[0] - a[1], 0)


def tags_of(program: Program, words: list[str], spans: dict[int, tuple[int, int]]) -> list[str]:
    """IOB concept tags of the query from the argument spans (the first of overlapping spans wins)."""
    tags = ["O"] * len(words)
    for i in sorted(spans):
        s, e = spans[i]
        tag = PRIMITIVES[program.steps[i].name].tag
        if tag is None or any(t != "O" for t in tags[s:e]):
            continue
        tags[s:e] = [f"B-{tag}"] + [f"I-{tag}"] * (e - s - 1)
    return tags


# ---------------------------------------------------------------------------------------------- examples
def load_examples(path: str | Path, pool_size: int | None = 512, seed: int = 0) -> list[tuple[str, str, str | None]]:
    """(query, program, template) of a questions JSON-lines file: ``pool_size`` records drawn uniformly
    over templates (None: all), each program checked. A missing / malformed file is a QuestionDataError,
    a bad example a ConfigError (both InputErrors: one line from an entry point), naming the record."""
    from nsman.data.questions import sample_uniform
    from nsman.scene.dataset import read_jsonl

    records = read_jsonl(path, ("program",))
    for r in records:
        r.setdefault("template", r.get("family", "?"))
    pool = sample_uniform(records, pool_size, seed=seed, by="template") if pool_size else list(records)
    out = []
    for r in pool:
        q = r.get("question") or " ".join(r.get("words") or [])
        out.append((*_checked(q, r["program"], f"{path}: record {r.get('id', '?')!r}"), r.get("template")))
    return out


def _checked(query: str, program: str, where: str) -> tuple[str, str]:
    if not isinstance(query, str) or not query.strip():
        raise ConfigError(f"{where}: an example needs a query")
    try:
        p = parse_program(program)
        check(p)
    except (ProgramParseError, ProgramTypeError) as e:
        raise ConfigError(f"{where}: example program {program!r} is invalid: {e}") from None
    return query.strip(), str(p)


def _word_set(words: list[str]) -> set[str]:
    """The content words of a query, a plural category word in its singular form (``mugs`` ~ ``mug``)."""
    return {singular(w, "CAT") for w in content_words(words)}


def _pair(ex, n: int) -> tuple[str, str]:
    """(query, program) of an example given as a pair or a mapping with ``query`` / ``question`` and ``program``."""
    try:
        if isinstance(ex, Mapping):
            return ex.get("query") or ex.get("question"), ex["program"]
        q, p = ex
        return q, p
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"example {n}: expected a (query, program) pair, got {ex!r}") from None


def _overlap(a: set[str], b: set[str]) -> float:
    return len(a & b) / len(a | b) if a or b else 0.0


# ---------------------------------------------------------------------------------------------- parser
class LLMParser:
    """Few-shot LLM parser over an OpenAI-compatible ``/chat/completions`` endpoint (see the module doc)."""

    def __init__(self, base_url: str, model: str, api_key_env: str | None = "OPENAI_API_KEY", k: int = 8,
                 examples: list | tuple | str | Path | None = None, timeout: float = 60.0, temperature: float = 0.0,
                 max_retries: int = 1, select: str = "nearest", pool_size: int | None = 512, seed: int = 0,
                 max_tokens: int | None = None, concurrency: int = 1, bind_words: bool = False, cache: bool = True):
        if select not in ("nearest", "spread"):
            raise ConfigError(f"parser.select must be 'nearest' or 'spread', got {select!r}")
        if not base_url or not model:
            raise ConfigError("the LLM parser needs parser.base_url (e.g. http://127.0.0.1:8000/v1) and parser.model")
        url = str(base_url).rstrip("/")
        self.url = url if url.endswith("/chat/completions") else url + "/chat/completions"
        self.model, self.api_key_env = str(model), api_key_env
        self.k, self.timeout, self.temperature = int(k), float(timeout), float(temperature)
        self.max_retries, self.select, self.max_tokens = int(max_retries), select, max_tokens
        self.concurrency, self.bind_words = max(1, int(concurrency)), bool(bind_words)
        if examples is None:
            pool: list[tuple[str, str, str | None]] = []
        elif isinstance(examples, str | Path):
            pool = load_examples(examples, pool_size, seed)
        else:
            pool = [(*_checked(*_pair(ex, n), f"example {n}"), None) for n, ex in enumerate(examples)]
        self.pool = pool
        self._pool_words = [_word_set(split_words(q)) for q, _, _ in pool]
        self._cache: dict[str, LLMParseResult] | None = {} if cache else None
        self._known: frozenset[str] | None = None

    # ---------------------------------------------------------------- the Parser interface
    def known_words(self) -> frozenset[str]:
        """The concept lexicon's training words and the examples' words (the dialogue's unknown-word check)."""
        if self._known is None:
            lexicon = {w for cw in vocabulary().words(heldout=False) for w in cw.word.split()}
            self._known = frozenset(lexicon.union(*self._pool_words))
        return self._known

    def parse(self, text: str | list[str], tags: list[str] | None = None) -> LLMParseResult:
        return self.parse_batch([text])[0]

    def parse_batch(self, texts: list[str] | list[list[str]], tags: list[list[str]] | None = None,
                    n_best: int = 1) -> list[LLMParseResult]:
        """One request (plus retries) per query, ``concurrency`` at a time; ``tags`` and ``n_best`` are ignored."""
        texts = list(texts)
        if self.concurrency == 1 or len(texts) <= 1:
            return [self._parse_one(t) for t in texts]
        with ThreadPoolExecutor(self.concurrency) as pool:
            return list(pool.map(self._parse_one, texts))

    # ---------------------------------------------------------------- examples and messages
    def examples_for(self, words: list[str]) -> list[tuple[str, str]]:
        """The ``k`` (query, program) examples of the prompt for a query's words (see the module doc)."""
        if self.k <= 0 or not self.pool:
            return []
        if self.select == "spread":
            return [(q, p) for q, p, _ in self.pool[: self.k]]
        query = _word_set(words)
        ranked = sorted(range(len(self.pool)), key=lambda i: (-_overlap(query, self._pool_words[i]), i))
        templates = {t for _, _, t in self.pool if t is not None}
        one_each = len(templates) >= self.k
        chosen, seen = [], set()
        for i in ranked:
            t = self.pool[i][2]
            if one_each and t is not None and t in seen:
                continue
            seen.add(t)
            chosen.append(i)
            if len(chosen) == self.k:
                break
        return [self.pool[i][:2] for i in reversed(chosen)]

    def messages(self, text: str, words: list[str]) -> list[dict[str, str]]:
        return [{"role": "system", "content": system_prompt(self.examples_for(words))},
                {"role": "user", "content": f"Query: {text}\nProgram:"}]

    # ---------------------------------------------------------------- one query
    def _parse_one(self, t: str | list[str]) -> LLMParseResult:
        text = t if isinstance(t, str) else " ".join(map(str, t))
        words = split_words(t) if isinstance(t, str) else [str(w) for w in t]
        if self._cache is not None and text in self._cache:
            return replace(self._cache[text])
        r = LLMParseResult(text, words, ["O"] * len(words))
        if not content_words(words):
            r.error = "empty query: say what to find or do, e.g. 'pick up the red mug'"
            return r
        try:
            self._ask(r)
        except Exception as e:  # noqa: BLE001 - a query never gives a traceback
            r.program, r.error = None, f"{PREFIX}: LLM parser failed: {type(e).__name__}: {e}"
        if r.ok and self._cache is not None:
            self._cache[text] = replace(r)
        return r

    def _ask(self, r: LLMParseResult) -> None:
        messages = self.messages(r.text, r.words)
        for attempt in range(self.max_retries + 1):
            try:
                content = self.complete(messages)
            except EndpointError as e:
                r.error = f"{PREFIX}: {e}"
                return
            finally:
                r.requests += 1
            r.replies.append(content)
            program, why, feedback = self._read(content)
            if program is not None:
                self._finish(r, program)
                return
            tries = f" after {attempt} {'retry' if attempt == 1 else 'retries'}" if attempt else ""
            r.error = f"{PREFIX}: the LLM's {why}{tries}"
            messages = [*messages, {"role": "assistant", "content": content},
                        {"role": "user", "content": retry_message(feedback)}]

    def _read(self, content: str) -> tuple[Program | None, str, str]:
        """(program, "", "") of a valid reply, else (None, what is wrong for the user, the checker's message)."""
        text = extract_program(content)
        if not text:
            return None, f"reply holds no program: {snip(content)}", "the reply holds no program"
        try:
            program = parse_program(text)
        except ProgramParseError as e:
            return None, f"reply is no program ({e}): {snip(text)}", str(e)
        try:
            check(program)
        except ProgramTypeError as e:
            return None, f"program is ill-typed: {e} (program: {program})", str(e)
        return program, "", ""

    def _finish(self, r: LLMParseResult, program: Program) -> None:
        spans = arg_spans(program, r.words)
        args = {}
        for i, step in enumerate(program.steps):
            if step.arg is None:
                continue
            arg = " ".join(r.words[slice(*spans[i])]) if self.bind_words and i in spans else step.arg
            args[i] = singular(arg, PRIMITIVES[step.name].tag)
        r.program = program_of([(s.name, args.get(i)) for i, s in enumerate(program.steps)])
        r.arg_spans, r.error = spans, None
        r.tags = tags_of(r.program, r.words, spans)
        r.tokens = r.program.abstract_tokens()
        try:
            r.query = abstract(r.words, r.tags)
        except TagError:
            r.query = None

    # ---------------------------------------------------------------- HTTP
    def complete(self, messages: list[dict[str, str]]) -> str:
        """The assistant message of one chat-completions request; EndpointError naming any failure."""
        body: dict = {"model": self.model, "messages": messages, "temperature": self.temperature}
        if self.max_tokens:
            body["max_tokens"] = int(self.max_tokens)
        return chat_completion(self.url, body, timeout=self.timeout, api_key_env=self.api_key_env, what="LLM endpoint")


__all__ = ["EndpointError", "LLMParseResult", "LLMParser", "arg_spans", "extract_program", "load_examples",
           "system_prompt"]
