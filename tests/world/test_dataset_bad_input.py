"""Issue 17: ``python -m nsman.world.dataset validate`` names a bad meta.json in one line."""

import json

from nsman.world.dataset import main


def test_validate_on_meta_with_empty_camera_names_the_field(tmp_path, capsys):
    meta = {"camera": {}, "workspace": {}, "catalogue": "synhots", "seed": 0, "generator_version": "x", "splits": {}}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert main(["validate", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "invalid: meta.json: camera.width: missing"


def test_validate_on_a_non_utf8_meta_json_names_the_file(tmp_path, capsys):
    (tmp_path / "meta.json").write_bytes(b"\xff\xfe{}")
    assert main(["validate", str(tmp_path)]) == 1
    assert "meta.json: not UTF-8 text" in capsys.readouterr().err
