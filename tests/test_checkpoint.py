"""nsman.checkpoint.default_parser_checkpoint: the system's parser is the first of parser_manip / reinforce /
parser present (the free-form eval and the robot's trials read it)."""

from __future__ import annotations

from nsman.checkpoint import default_parser_checkpoint


def test_default_parser_is_the_first_stage_present(tmp_path):
    assert default_parser_checkpoint(tmp_path) == tmp_path / "parser.ckpt"  # none: the missing file names the first stage
    for stage, expect in (("parser", "parser"), ("reinforce", "reinforce"), ("parser_manip", "parser_manip")):
        (tmp_path / f"{stage}.ckpt").write_bytes(b"")
        assert default_parser_checkpoint(tmp_path) == tmp_path / f"{expect}.ckpt"
