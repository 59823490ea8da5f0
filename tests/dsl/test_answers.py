from nsman.dsl.answers import answers_match


def test_answers_match():
    assert answers_match("yes", "yes") and not answers_match("no", "yes")
    assert answers_match(3, 3) and not answers_match(2, 3) and not answers_match(None, 3)
    g = {"action": "grasp", "targets": [4], "relation": None}
    assert answers_match({"action": "grasp", "targets": [4], "relation": None}, g)
    assert not answers_match({"action": "grasp", "targets": [5], "relation": None}, g)
