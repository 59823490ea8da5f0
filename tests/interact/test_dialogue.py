"""Scripted repair dialogues (Fig. 9 of the paper): ambiguous / empty unique, unknown word."""

from __future__ import annotations

from nsman.domain.words import split_words
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.program import parse_program
from nsman.interact import Dialogue, concepts_in, repair
from nsman.models.nsman import NSMAN
from nsman.models.parser import ParseResult


class StubParser:
    """Text -> program (the dialogue, not the parser, is under test); known words as a real parser's."""

    def __init__(self, programs):
        self.programs = programs

    def known_words(self):
        return frozenset({"pick", "up", "the", "grasp", "soda", "mug", "red", "blue", "can", "bowl", "white", "one"})

    def parse_batch(self, texts, tags=None, n_best=1):
        out = []
        for t in texts:
            r = ParseResult(t, split_words(t), ["O"] * len(split_words(t)))
            if t in self.programs:
                r.program = parse_program(self.programs[t])
            else:
                r.error = "cannot parse the query: stub"
            out.append(r)
        return out


def test_concepts_in_feedback():
    assert concepts_in("the red one") == [("color", "red", "red")]
    got = concepts_in("I mean the white ceramic bowl on the left")
    assert ("color", "white", "white") in got and ("material", "ceramic", "ceramic") in got
    assert ("category", "bowl", "bowl") in got


def test_ambiguous_unique_asks_and_repairs(toy_scene):
    acted = []
    model = NSMAN(StubParser({"Pick up the soda.": "scene filter_category[soda_can] unique grasp"}), SymbolicBackend())
    d = Dialogue(model, toy_scene, act=lambda req, scene: acted.append(req))
    t1 = d.say("Pick up the soda.")
    assert t1.kind == "question"
    assert "step 2 `unique`" in t1.text.lower() and "ids 3, 4" in t1.text
    assert "There are 2 sodas: the red one or the blue one?" in t1.text
    t2 = d.say("the blue one")
    assert t2.kind == "done", t2.text
    assert str(t2.program) == "scene filter_category[soda_can] filter_color[blue] unique grasp"
    assert t2.action.targets == (4,) and acted == [t2.action]
    assert d.pending is None


def test_feedback_without_concepts_asks_again(toy_scene):
    model = NSMAN(StubParser({"Pick up the soda.": "scene filter_category[soda_can] unique grasp"}), SymbolicBackend())
    d = Dialogue(model, toy_scene)
    d.say("Pick up the soda.")
    t = d.say("that one, please")
    assert t.kind == "question" and "did not catch" in t.text
    assert d.say("the red one").action.targets == (3,)


def test_empty_unique_replaces_the_filters(toy_scene):
    model = NSMAN(StubParser({"Grasp the blue mug.": "scene filter_color[blue] filter_category[mug] unique grasp"}), SymbolicBackend())
    d = Dialogue(model, toy_scene)
    t1 = d.say("Grasp the blue mug.")
    assert t1.kind == "question" and "cannot find any blue mug" in t1.text
    t2 = d.say("sorry, the red one")
    assert t2.kind == "done"
    assert str(t2.program) == "scene filter_category[mug] filter_color[red] unique grasp"
    assert t2.action.targets == (1,)


def test_unknown_word_is_asked_and_replaced(toy_scene):
    programs = {"Grasp the wug.": "scene unique grasp", "Grasp the white bowl .": "scene filter_color[white] filter_category[bowl] unique grasp"}
    model = NSMAN(StubParser(programs), SymbolicBackend())
    d = Dialogue(model, toy_scene)
    t1 = d.say("Grasp the wug.")
    assert t1.kind == "question" and "'wug'" in t1.text
    t2 = d.say("a white bowl")
    assert t2.kind == "done", t2.text
    assert t2.action.targets == (5,)


def test_repair_with_a_location():
    p = parse_program("scene filter_category[soda_can] unique grasp")
    assert str(repair(p, 2, [("location", "left", "leftmost")], "ambiguous")) == "scene filter_category[soda_can] locate[left] grasp"


def test_answer_word_of_two_kinds_reads_as_the_asked_attribute():
    # "orange" is a colour and a fruit: after "the black one or the orange one?" it is the colour
    assert concepts_in("the orange one", prefer=("color",)) == [("color", "orange", "orange")]
    assert concepts_in("the orange one", prefer=("category",)) == [("category", "orange", "orange")]


def test_unknown_word_bound_as_a_concept_is_asked_even_if_execution_guessed(toy_scene):
    # a neural backend may ground an unseen word by similarity and 'succeed'; the dialogue asks instead
    programs = {"Grasp the wug.": "scene filter_category[wug] unique grasp",
                "Grasp the red mug .": "scene filter_color[red] filter_category[mug] unique grasp"}

    class Guessing(SymbolicBackend):
        def bind(self, scene, program=None):
            g = super().bind(scene, program)
            orig = g.filter
            g.filter = lambda attr, mask, concept: orig(attr, mask, "bowl" if concept == "wug" else concept)
            return g

    d = Dialogue(NSMAN(StubParser(programs), Guessing()), toy_scene)
    t1 = d.say("Grasp the wug.")
    assert t1.kind == "question" and "'wug'" in t1.text
    t2 = d.say("the red mug")
    assert t2.kind == "done" and t2.action.targets == (1,)
