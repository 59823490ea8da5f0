"""Issue 17: a user error in training ends in one line naming the culprit and exit 2."""

import pytest

from nsman.checkpoint import MissingInput
from nsman.pipelines.train import run
from tests.compose import compose_config


def test_reinforce_without_a_parser_checkpoint_prints_one_line_exit_2(tmp_path, capsys):
    cfg = compose_config("train", tmp_path, "stage=reinforce", "trainer=cpu")
    with pytest.raises(SystemExit) as e:
        run(cfg)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("error: model.parser_ckpt: ")
    assert "parser.ckpt does not exist" in err and "python train.py stage=parser" in err


def test_input_error_in_finds_the_cause_hydra_wrapped():
    from hydra.errors import InstantiationException

    from nsman.checkpoint import input_error_in

    try:
        try:
            raise MissingInput("x.ckpt does not exist")
        except MissingInput as inner:
            raise InstantiationException("Error in call to target ...") from inner
    except InstantiationException as outer:
        assert str(input_error_in(outer)) == "x.ckpt does not exist"
    assert input_error_in(ValueError("no")) is None
