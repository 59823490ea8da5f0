"""The tag cache: a tagger checkpoint's predictions kept beside it, tagged once, dropped when the checkpoint or
the tagging code changes."""

from __future__ import annotations

import json

import pytest
import torch

from nsman.models import tag_cache
from nsman.models.lit_tagger import LitTagger
from nsman.models.tag_cache import TagCache, cache_path

QUESTIONS = [["how", "many", "red", "mugs", "are", "there", "?"], ["is", "there", "a", "bowl", "?"], [],
             ["what", "color", "is", "the", "mug", "?"]]


@pytest.fixture()
def tagger_and_ckpt(tmp_path):
    torch.manual_seed(0)
    m = LitTagger(arch="gru").eval()
    ckpt = tmp_path / "tagger.ckpt"
    torch.save({"state_dict": m.state_dict()}, ckpt)
    return m, ckpt


def _counting(m: LitTagger) -> list[int]:
    calls: list[int] = []
    inner = m._predict_tags
    m._predict_tags = lambda words, batch_size=256: calls.append(len(words)) or inner(words, batch_size)
    return calls


def test_each_question_is_tagged_once_across_processes(tagger_and_ckpt):
    m, ckpt = tagger_and_ckpt
    plain = m.predict_tags(QUESTIONS)
    m.use_tag_cache(ckpt)
    calls = _counting(m)
    assert m.predict_tags(QUESTIONS) == plain and calls == [4]
    assert m.predict_tags(QUESTIONS[1:2] + [["is", "there", "a", "cup", "?"]]) == [plain[1], m._predict_tags(
        [["is", "there", "a", "cup", "?"]])[0]]
    assert calls == [4, 1, 1]  # only the new question (and the reference call) reached the network
    lines = cache_path(ckpt).read_text().splitlines()
    assert len(lines) == 1 + 5 and json.loads(lines[0])["checkpoint_sha256"]
    again = TagCache(ckpt)  # another process with the same checkpoint and code
    assert len(again) == 5 and again.get(QUESTIONS[0]) == plain[0] and again.get(["a", "new", "one"]) is None


def test_a_changed_checkpoint_or_tagging_code_starts_afresh(tagger_and_ckpt, monkeypatch):
    m, ckpt = tagger_and_ckpt
    m.use_tag_cache(ckpt)
    m.predict_tags(QUESTIONS)
    assert len(TagCache(ckpt)) == 4
    monkeypatch.setattr(tag_cache, "decoding_digest", lambda: "other code")
    assert len(TagCache(ckpt)) == 0
    monkeypatch.undo()
    m2 = LitTagger(arch="gru").eval()
    torch.save({"state_dict": m2.state_dict()}, ckpt)  # retrained: other bytes
    fresh = TagCache(ckpt)
    assert len(fresh) == 0
    fresh.add([(QUESTIONS[1], ["O"] * 5)])
    fresh.save()  # the stale file is rewritten whole, under the new header
    lines = cache_path(ckpt).read_text().splitlines()
    assert len(lines) == 2 and len(TagCache(ckpt)) == 1


def test_a_line_cut_short_is_tagged_again(tagger_and_ckpt):
    m, ckpt = tagger_and_ckpt
    m.use_tag_cache(ckpt)
    plain = m.predict_tags(QUESTIONS)
    path = cache_path(ckpt)
    path.write_text(path.read_text()[:-8])  # the last line's write was interrupted
    m.use_tag_cache(ckpt)
    assert m.tag_cache.skipped == 1 and len(m.tag_cache) == 3
    calls = _counting(m)
    assert m.predict_tags(QUESTIONS) == plain and calls == [1]


def test_a_symlinked_checkpoint_shares_its_files_cache(tagger_and_ckpt, tmp_path):
    m, ckpt = tagger_and_ckpt
    m.use_tag_cache(ckpt)
    m.predict_tags(QUESTIONS)
    link_dir = tmp_path / "run"
    link_dir.mkdir()
    (link_dir / "tagger.ckpt").symlink_to(ckpt)
    assert cache_path(link_dir / "tagger.ckpt") == cache_path(ckpt)
    assert len(TagCache(link_dir / "tagger.ckpt")) == 4


def test_a_cache_file_that_cannot_be_written_or_read_leaves_tagging_working(tagger_and_ckpt, caplog):
    m, ckpt = tagger_and_ckpt
    plain = m.predict_tags(QUESTIONS)
    cache_path(ckpt).mkdir()  # a directory where the file should be: neither readable nor writable as a file
    m.use_tag_cache(ckpt)
    with caplog.at_level("WARNING"):
        assert m.predict_tags(QUESTIONS) == plain
    assert m.tag_cache.unwritable and "cannot be written" in caplog.text
    assert [p.name for p in ckpt.parent.iterdir() if p.name.endswith(".tmp")] == []  # no temporary file left
    calls = _counting(m)
    assert m.predict_tags(QUESTIONS) == plain and calls == []  # kept in memory
