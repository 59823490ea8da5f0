"""Everyday rephrasings of the templates' question frames, for the *training* questions (issue 16).

The templates say "How many <Y1s> are there?" and "Is there a <Y1>?"; people say "Give me the number
of mugs", "Can you see a laptop?", "Tell me the colour of the leftmost object", "Point to the spoon,
please", "the cup closest to me". A parser trained only on the templates' frames reads an unfamiliar
frame as the nearest familiar one (an existence question becomes a ``unique``). This module rewrites a
tagged question record (``words``, IOB ``tags``, ``args``) into another surface form with the same
program: it never touches a concept phrase's words (they keep their tags and their program step),
only the function words around them.

A rewrite is a regular expression over the record's words in which every concept phrase is one opaque
token (``§<k>``), so a rule can only match and move frame words and whole phrases; the phrases come
back in their order, with their tags. Kinds of rewrite, drawn at random among those that apply:

- **frames** per task: counting ("give me the number of ...", "tell me how many ... there are",
  "count all the ..."), existence ("can you see a ...", "tell me whether there is a ...", "do we have
  any ...", "is anything <relation> the ..."), queries ("tell me the colour of ...", "what is the name of ..."), referring ("point to
  ...", "highlight ...", "which one is ..."), grasping ("could you pick up ...", "i need ...",
  "pass me ..."), comparisons ("do ... outnumber ..." for more, "are ... outnumbered by ..." for fewer:
  the phrases keep the program's order, so "outnumber" always reads as ``greater``; "is there the same
  amount of ...");
- **superlatives after the noun** ("the closest red cup" -> "the red cup closest to me");
- **generic heads** ("thing" / "object" -> "item"), British spelling ("colour"), and polite wrappers
  ("please ...", "... , please", "could you ...") on imperatives.

:func:`paraphrase_records` applies it to a share of a split's records (the question generator does so
for ``train`` only, so that val / gen_test stay the templates' and comparable across versions), with a
random stream of its own per scene, so the questions it leaves alone are byte-identical to before.
Every rewritten record is checked: same concept phrases in the same order, tags and spans consistent.
"""

from __future__ import annotations

import hashlib
import random
import re
from dataclasses import dataclass

from nsman.domain.words import PUNCT, split_words
from nsman.questions.text import sentence

PH = "§"  # a concept phrase's placeholder prefix (never in a question's words)


@dataclass(frozen=True)
class Rule:
    name: str
    tasks: frozenset[str]  # the record's task or its program's last operation
    pattern: re.Pattern
    outs: tuple[str, ...]


def _rule(name: str, tasks: str, pattern: str, *outs: str) -> Rule:
    return Rule(name, frozenset(tasks.split()), re.compile("^" + pattern + "$"), outs)


ONE = r"((?:(?! than ).)+)"  # words without ' than ' (a comparison's two sides must be unambiguous)
ONE_AND = r"((?:(?! and ).)+)"
# Frames. \1, \2 ...: the pattern's groups (any words and concept phrases in between).
RULES: tuple[Rule, ...] = (
    # ---- count
    _rule("count_how_many_are_there", "count", r"(?:how many|what number of) (.+) are there \?",
          r"give me the number of \1 .", r"tell me how many \1 there are .", r"count the \1 .",
          r"count all the \1 .", r"what is the number of \1 ?", r"how many \1 can you see ?",
          r"how many \1 do you see ?", r"could you count the \1 for me ?", r"number of \1 ?",
          r"what is the total number of \1 ?", r"how many \1 are present ?"),
    _rule("count_how_many_are", "count", r"(?:how many|what number of) (?!.* are there \?$)(.+?) are (.+) \?",
          r"give me the number of \1 that are \2 .", r"tell me how many \1 are \2 .",
          r"count the \1 that are \2 .", r"count all the \1 that are \2 .", r"what is the number of \1 that are \2 ?",
          r"how many \1 that are \2 can you see ?", r"how many \1 that are \2 are there ?",
          r"number of \1 that are \2 ?", r"could you count the \1 that are \2 for me ?"),
    _rule("count_imperative", "count", r"count the (.+) \.",
          r"how many \1 are there ?", r"please count the \1 .", r"count up the \1 ."),
    # ---- exist
    _rule("exist_is_there", "exist", r"is there (a|an) (.+) \?",
          r"can you see \1 \2 ?", r"do you see \1 \2 ?", r"can you spot \1 \2 ?", r"do we have \1 \2 ?",
          r"tell me whether there is \1 \2 .", r"tell me if there is \1 \2 .", r"is there any \2 ?",
          r"could you check whether there is \1 \2 ?", r"do i see \1 \2 ?", r"is \1 \2 present ?",
          r"does the table have \1 \2 ?", r"i wonder if there is \1 \2 ."),
    _rule("exist_are_there_any", "exist", r"(?:are there any|do you see any) (.+) \?",
          r"can you see any \1 ?", r"do you see any \1 ?", r"can you spot any \1 ?", r"do we have any \1 ?",
          r"tell me whether there are any \1 .", r"tell me if there are any \1 .", r"any \1 ?",
          r"are any \1 present ?", r"is there any \1 ?", r"are there \1 ?"),
    # "anything" / "something" for the generic head before a relation: "is anything left of the mug?"
    _rule("exist_anything", "exist",
          rf"(?:are there any|are there|is there a) (?:things|objects|thing|object)(?: that (?:are|is))? "
          rf"((?!{PH}\d+ or ){PH}\d+ .+) \?",  # not "things that are <C> or <M> ...": attributes, no relation
          r"is anything \1 ?", r"is there anything \1 ?", r"is something \1 ?", r"is there something \1 ?",
          r"is any object \1 ?", r"tell me if anything is \1 ."),
    # ---- query
    _rule("query_what_color_is", "query_color", r"what color is (the .+) \?",
          r"tell me the color of \1 .", r"what is the color of \1 ?", r"which color is \1 ?",
          r"can you tell me the color of \1 ?", r"what color does \1 have ?", r"the color of \1 ?",
          r"name the color of \1 ."),
    _rule("query_the_color_of", "query_color", r"what is the color of (the .+) \?",
          r"tell me the color of \1 .", r"could you tell me the color of \1 ?", r"what color is \1 ?",
          r"name the color of \1 .", r"color of \1 ?"),
    _rule("query_material_is", "query_material", r"what material is (the .+) \?",
          r"what is \1 made of ?", r"tell me the material of \1 .", r"what is \1 made out of ?",
          r"which material is \1 made of ?", r"tell me what \1 is made of .", r"material of \1 ?"),
    _rule("query_made_of", "query_material", r"what is (the .+) made of \?",
          r"tell me what \1 is made of .", r"what material is \1 ?", r"what is \1 made out of ?",
          r"what is the material of \1 ?"),
    _rule("query_the_material_of", "query_material", r"what is the material of (the .+) \?",
          r"tell me the material of \1 .", r"what is \1 made of ?", r"name the material of \1 ."),
    _rule("query_kind", "query_category", r"(?:what kind of object|what type of thing|what) is (the .+) \?",
          r"what is the name of \1 ?", r"what do you call \1 ?", r"name \1 .", r"identify \1 .",
          r"tell me what \1 is .", r"what is \1 called ?", r"what category is \1 ?"),
    # ---- ref
    _rule("ref_where_is", "ref", r"(?:where is|find|show me|which object is) (the .+) [.?]",
          r"point to \1 .", r"point at \1 .", r"show me \1 .", r"locate \1 .", r"highlight \1 .",
          r"which one is \1 ?", r"can you show me \1 ?", r"find \1 for me .", r"look at \1 .",
          r"where do i find \1 ?", r"indicate \1 .", r"i am looking for \1 ."),
    # ---- grasp
    _rule("grasp_verb", "grasp", r"(?:grab|pick up|hand me|grasp|give me|fetch|bring me) (the .+) \.",
          r"could you pick up \1 ?", r"can you grab \1 ?", r"please hand me \1 .", r"i need \1 .",
          r"i want \1 .", r"get \1 .", r"take \1 .", r"pass me \1 .", r"lift \1 .", r"can i have \1 ?",
          r"pick \1 up .", r"grab \1 for me .", r"would you grasp \1 ?"),
    # ---- compare_number
    _rule("compare_more", "compare_number", rf"are there more {ONE} than (?!there are){ONE} \?",
          r"do \1 outnumber \2 ?", r"is the number of \1 bigger than the number of \2 ?",
          r"do you see more \1 than \2 ?", r"are \1 more numerous than \2 ?"),
    _rule("compare_fewer", "compare_number", rf"are there (?:fewer|less) {ONE} than (?!there are){ONE} \?",
          r"are \1 outnumbered by \2 ?", r"is the number of \1 smaller than the number of \2 ?",
          r"do you see fewer \1 than \2 ?", r"are \1 less numerous than \2 ?"),
    _rule("compare_same_number", "compare_number", rf"are there the same number of {ONE_AND} and {ONE_AND} \?",
          r"is there the same amount of \1 and \2 ?", r"do you see as many \1 as \2 ?",
          r"are \1 and \2 equal in number ?", r"is the count of \1 the same as the count of \2 ?"),
    # ---- compare_attribute
    _rule("compare_is_same_color", "equal_color", r"is (the .+) the same color as (the .+) \?",
          r"do \1 and \2 share a color ?", r"are \1 and \2 colored the same ?",
          r"does \1 have the same color as \2 ?", r"are \1 and \2 of the same color ?"),
    _rule("compare_are_same_color", "equal_color", rf"are the {ONE_AND} and the {ONE_AND} the same color \?",
          r"do the \1 and the \2 share a color ?", r"is the \1 the same color as the \2 ?", r"same color , the \1 and the \2 ?"),
    _rule("compare_same_material", "equal_material", rf"are the {ONE_AND} and the {ONE_AND} made of the same material \?",
          r"are the \1 and the \2 made of the same stuff ?", r"is the \1 made of the same material as the \2 ?",
          r"do the \1 and the \2 share a material ?"),
    # ---- manipulation (nsman.questions.manipulation's records)
    _rule("place_verb", "pick_and_place", r"(?:put|place|move|set) (the .+) \.",
          r"could you put \1 ?", r"please move \1 .", r"i want \1 .", r"can you place \1 ?",
          r"put \1 , please .", r"move \1 for me ."),
    _rule("sort_verb", "sort", r"(?:put away|tidy up|clear away|pack up) (.+) \.",
          r"please put away \1 .", r"put \1 away .", r"clean up \1 .", r"could you tidy up \1 ?",
          r"get rid of \1 .", r"sort \1 .", r"put \1 in the container ."),
)

# superlatives that read naturally after the noun, with the viewer as the reference
POST_SUPERLATIVE = {"closest": ("to me", "to you", "to the camera"), "nearest": ("to me", "to you"),
                    "furthest": ("from me", "from you", "from the camera"), "farthest": ("from me", "from you")}
HEADS = {"thing": ("item", "object", "thing"), "object": ("item", "thing", "object"),
         "things": ("items", "objects", "things"), "objects": ("items", "things", "objects")}
IMPERATIVE_STARTS = ("give", "tell", "count", "point", "show", "locate", "highlight", "find", "look", "indicate",
                     "get", "take", "pass", "lift", "pick", "grab", "hand", "grasp", "fetch", "bring", "name",
                     "identify", "put", "place", "move", "set", "tidy", "clear", "pack")


def _encode(words: list[str], tags: list[str]) -> tuple[str, list[tuple[int, int]]]:
    """The words with every concept phrase replaced by ``§<k>``; the phrases' (start, end)."""
    out, phrases, i = [], [], 0
    while i < len(words):
        if tags[i] != "O":
            e = i + 1
            while e < len(tags) and tags[e].startswith("I-"):
                e += 1
            out.append(f"{PH}{len(phrases)}")
            phrases.append((i, e))
            i = e
        else:
            out.append(words[i])
            i += 1
    return " ".join(out), phrases


def _decode(text: str, words: list[str], tags: list[str], phrases: list[tuple[int, int]]):
    """Words, tags and old -> new index of the phrases' words, from a rewritten encoded text."""
    new_w: list[str] = []
    new_t: list[str] = []
    moved: dict[int, int] = {}
    order = []
    for tok in text.split():
        if tok.startswith(PH) and tok[1:].isdigit():
            k = int(tok[1:])
            s, e = phrases[k]
            order.append(k)
            for j in range(s, e):
                moved[j] = len(new_w)
                new_w.append(words[j])
                new_t.append(tags[j])
        else:
            new_w.append(tok)
            new_t.append("O")
    if sorted(order) != list(range(len(phrases))):
        raise ValueError(f"paraphrase: concept phrases lost or repeated ({order})")
    return new_w, new_t, moved


def _articles(words: list[str]) -> list[str]:
    out = list(words)
    for i in range(len(out) - 1):
        if out[i] in ("a", "an"):
            out[i] = "an" if out[i + 1][:1] in "aeiou" else "a"
    return out


def _post_superlative(text: str, words: list[str], tags: list[str], phrases, rng: random.Random) -> str | None:
    """'the §L [§C] [§M] §Y' with L one of POST_SUPERLATIVE -> 'the [§C] [§M] §Y §L to me'."""
    toks = text.split()
    cands = []
    for i, tok in enumerate(toks):
        if not (tok.startswith(PH) and tok[1:].isdigit()):
            continue
        s, e = phrases[int(tok[1:])]
        if tags[s] != "B-LOC" or e - s != 1 or words[s] not in POST_SUPERLATIVE:
            continue
        j = i + 1
        while j < len(toks) and toks[j].startswith(PH):
            ps, _ = phrases[int(toks[j][1:])]
            if tags[ps] == "B-CAT":
                break
            j += 1
        if j < len(toks) and (toks[j].startswith(PH) or toks[j] in HEADS) and j > i:
            cands.append((i, j, words[s]))
    if not cands:
        return None
    i, j, w = cands[rng.randrange(len(cands))]
    tail = POST_SUPERLATIVE[w][rng.randrange(len(POST_SUPERLATIVE[w]))]
    return " ".join(toks[:i] + toks[i + 1: j + 1] + [toks[i]] + tail.split() + toks[j + 1:])


def _finish(text: str, rng: random.Random, imperative_ok: bool) -> str:
    toks = text.split()
    toks = [HEADS[t][rng.randrange(3)] if t in HEADS and rng.random() < 0.3 else t for t in toks]
    if rng.random() < 0.4:
        toks = ["colour" if t == "color" else "coloured" if t == "colored" else t for t in toks]
    if imperative_ok and toks and toks[0] in IMPERATIVE_STARTS and "please" not in toks:
        r = rng.random()
        if r < 0.15:
            toks = ["please"] + toks
        elif r < 0.3 and toks[-1] in PUNCT:
            toks = toks[:-1] + [",", "please", toks[-1]]
        elif r < 0.4 and toks[-1] in PUNCT:
            toks = ["could", "you"] + toks[:-1] + ["?"]
    return " ".join(toks)


def paraphrase(record: dict, rng: random.Random) -> dict | None:
    """A rephrased copy of a tagged question record (same program, answer and concept phrases), or
    None when no rewrite applies. ``record['paraphrase']`` names the rewrites applied."""
    words, tags = [w.lower() for w in record["words"]], list(record["tags"])
    text, phrases = _encode(words, tags)
    applied = []
    program = str(record.get("program") or "").split()
    keys = {record.get("task"), program[-1].split("[")[0] if program else None}
    rules = [r for r in RULES if keys & r.tasks and r.pattern.match(text)]
    if rules:
        rule = rules[rng.randrange(len(rules))]
        out = rule.outs[rng.randrange(len(rule.outs))]
        text = rule.pattern.sub(out, text)
        applied.append(rule.name)
    if rng.random() < 0.5:
        moved = _post_superlative(text, words, tags, phrases, rng)
        if moved is not None:
            text = moved
            applied.append("post_superlative")
    if not applied:
        return None
    text = _finish(text, rng, imperative_ok=record.get("task") in ("ref", "grasp", "count", "pick_and_place", "sort"))
    new_w, new_t, moved_idx = _decode(text, words, tags, phrases)
    new_w = _articles(new_w)
    args = []
    for a in record["args"]:
        s, e = int(a[0]), int(a[1])
        ns = moved_idx[s]
        args.append([ns, ns + (e - s), *a[2:]])
    rec = dict(record)
    rec.update(words=new_w, tags=new_t, args=args, question=sentence(new_w), paraphrase="+".join(applied))
    if "abstract" in record:
        rec["abstract"] = abstract_of(new_w, new_t)
    check(rec, record)
    return rec


def abstract_of(words: list[str], tags: list[str]) -> list[str]:
    """The tag-abstracted sequence from IOB tags (as :func:`nsman.questions.text.abstract`)."""
    return [t[2:] if t.startswith("B-") else w for w, t in zip(words, tags) if not t.startswith("I-")]


def check(rec: dict, original: dict) -> None:
    """A rewrite keeps the concept phrases (words, tags, order), and its spans point at them."""
    assert len(rec["words"]) == len(rec["tags"])
    assert split_words(rec["question"]) == rec["words"], (rec["question"], rec["words"])
    for a, b in zip(rec["args"], original["args"]):
        assert rec["words"][a[0]:a[1]] == [w.lower() for w in original["words"][b[0]:b[1]]]
        assert rec["tags"][a[0]].startswith("B-")
    for key in ("program", "answer"):
        assert rec.get(key) == original.get(key)


def stream(seed: int, key: str) -> random.Random:
    """The paraphraser's own random stream for one scene (the engine's draws are untouched)."""
    return random.Random(int.from_bytes(hashlib.sha256(f"paraphrase:{seed}:{key}".encode()).digest()[:8], "little"))


def paraphrase_records(records: list[dict], share: float, rng: random.Random) -> list[dict]:
    """``records`` with about ``share`` of them rephrased (in place of the originals, same ids)."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"paraphrase: share {share} is not in [0, 1]")
    out = []
    for r in records:
        if share > 0 and rng.random() < share:
            p = paraphrase(r, rng)
            out.append(p if p is not None else r)
        else:
            out.append(r)
    return out
