import pytest

from nsman.eval.question_types import TABLE2_COLUMNS, column_of


def test_every_task_has_a_table2_column():
    for task in ("count", "exist", "compare_number", "compare_attribute", "query", "ref", "grasp"):
        assert column_of(task) in TABLE2_COLUMNS
    assert column_of("grasp") == "REF"
    with pytest.raises(ValueError, match="unknown task 'sing'"):
        column_of("sing")
