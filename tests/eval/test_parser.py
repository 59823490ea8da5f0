"""``nsman.eval.parser.make_parser``: the evaluations' parser, with ``task.prior_weight`` overriding the
checkpoint's program-prior weight, ``task.prior_candidates`` its retrieved candidates and ``task.prior_gate``
its gate (docs/parser.md "Program prior")."""

import pytest
from omegaconf import OmegaConf

from nsman.checkpoint import ConfigError
from nsman.eval.parser import make_parser
from nsman.models.components.seq2seq import SPECIALS
from nsman.models.components.tags import CONCEPT_TAGS
from nsman.models.lit_parser import LitParser
from nsman.models.parser import Parser

RECORD = {"words": ["how", "many", "mugs", "are", "there", "?"], "tags": ["O", "O", "B-CAT", "O", "O", "O"],
          "program_abstract": ["scene", "filter_category[CAT]", "count"], "args": [[2, 3, "category", "mug", 1]]}


def _parser() -> Parser:
    lit = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + ["how", "many", "are", "there", "?"],
                    hidden=16, embed=8).eval()
    lit.add_exemplars([RECORD])
    return Parser(None, lit)


def test_task_prior_weight_overrides_the_checkpoint_and_null_keeps_it():
    kept = make_parser(OmegaConf.create({"task": {"prior_weight": None}}), _parser)
    assert kept.parser.hparams.prior_weight == 2.0 and kept.parser.prior is not None  # LitParser's default
    off = make_parser(OmegaConf.create({"task": {"prior_weight": 0}}), _parser)
    assert off.parser.prior is None
    assert make_parser(OmegaConf.create({"task": {"prior_weight": 5}}), _parser).parser.hparams.prior_weight == 5.0
    with pytest.raises(ConfigError, match="task.prior_weight must be >= 0"):
        make_parser(OmegaConf.create({"task": {"prior_weight": -1}}), _parser)


def test_task_prior_candidates_overrides_the_checkpoint_and_null_keeps_it():
    kept = make_parser(OmegaConf.create({"task": {"prior_weight": None, "prior_candidates": None}}), _parser)
    assert kept.parser.hparams.prior_candidates == LitParser().hparams.prior_candidates
    got = make_parser(OmegaConf.create({"task": {"prior_candidates": 0}}), _parser)
    assert got.parser.hparams.prior_candidates == 0 and got.parser.hparams.prior_weight == 2.0
    with pytest.raises(ConfigError, match="task.prior_candidates must be >= 0"):
        make_parser(OmegaConf.create({"task": {"prior_candidates": -2}}), _parser)


def test_task_prior_gate_overrides_the_checkpoint_and_must_be_a_probability():
    assert make_parser(OmegaConf.create({"task": {"prior_gate": None}}), _parser).parser.hparams.prior_gate == 0.99
    assert make_parser(OmegaConf.create({"task": {"prior_gate": 1}}), _parser).parser.hparams.prior_gate == 1.0
    for bad in (0, 1.5):
        with pytest.raises(ConfigError, match="task.prior_gate must be in"):
            make_parser(OmegaConf.create({"task": {"prior_gate": bad}}), _parser)


def test_a_wrapped_parser_is_reached_and_a_parser_without_a_prior_is_an_error():
    class Stage:  # a REINFORCE / parser_manip module: the LitParser is its .parser
        def __init__(self, lit):
            self.parser = lit

    inner = _parser().parser
    Parser(None, Stage(inner)).set_prior(0.5)
    assert inner.hparams.prior_weight == 0.5
    Parser(None, Stage(inner)).set_prior(candidates=3)
    assert inner.hparams.prior_weight == 0.5 and inner.hparams.prior_candidates == 3
    with pytest.raises(ValueError, match="no program prior"):
        Parser(None, object()).set_prior(1.0)
