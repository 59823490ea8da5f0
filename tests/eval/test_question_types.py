import pytest

from nsman.eval.question_types import TABLE2_COLUMNS, answers_match, column_of


def test_every_task_has_a_table2_column():
    for task in ("count", "exist", "compare_number", "compare_attribute", "query", "ref", "grasp"):
        assert column_of(task) in TABLE2_COLUMNS
    assert column_of("grasp") == "REF"
    with pytest.raises(ValueError, match="unknown task 'sing'"):
        column_of("sing")


def test_answers_match():
    assert answers_match("yes", "yes") and not answers_match("no", "yes")
    assert answers_match(3, 3) and not answers_match(2, 3) and not answers_match(None, 3)
    g = {"action": "grasp", "targets": [4], "relation": None}
    assert answers_match({"action": "grasp", "targets": [4], "relation": None}, g)
    assert not answers_match({"action": "grasp", "targets": [5], "relation": None}, g)
