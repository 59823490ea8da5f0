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


HERE = __import__("pathlib").Path(__file__).resolve().parent


def _toy(tmp_path, *overrides):
    return compose_config("train", tmp_path, f"hydra.searchpath=[file://{HERE / 'configs'}]", "stage=toy", *overrides)


@pytest.mark.parametrize("override, message", [
    ("trainer.max_epochs=abc", "trainer.max_epochs=abc: trainer.max_epochs expects an integer (default 30), got 'abc'"),
    ("trainer.max_epochs=1.5", "trainer.max_epochs expects an integer (default 30), got 1.5"),
    ("model.lr=abc", "model.lr=abc: model.lr expects a number (default 0.05), got 'abc'"),
    ("model.hidden=abc", "model.hidden expects an integer (default 8), got 'abc'"),
    ("seed=abc", "seed=abc: seed expects an integer (default 0), got 'abc'"),
])
def test_bad_override_type_prints_one_line_exit_2(tmp_path, capsys, override, message):
    with pytest.raises(SystemExit) as e:
        run(_toy(tmp_path, override))
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("error: ") and message in err


def test_ckpt_path_garbage_prints_one_line_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        run(_toy(tmp_path, f"ckpt_path={tmp_path / 'garbage'}"))
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {tmp_path / 'garbage'}: no such checkpoint"


def test_text_valued_lightning_settings_pass_the_type_check(tmp_path):
    from nsman.pipelines.train import check_override_types

    check_override_types(_toy(tmp_path, "trainer.devices=auto", "trainer.precision=bf16-mixed", "model.lr=0.01",
                              "trainer.max_epochs=2", "model.hidden=3"))


def test_eval_bad_override_type_prints_one_line_exit_2(tmp_path, capsys):
    from nsman.pipelines.evaluate import run as evaluate

    with pytest.raises(SystemExit) as e:
        evaluate(compose_config("eval", tmp_path, "task=vqa", "task.n_best=abc"))
    assert e.value.code == 2
    assert capsys.readouterr().err.strip() == "error: task.n_best=abc: task.n_best expects an integer (default 4), got 'abc'"
