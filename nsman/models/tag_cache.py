"""Predicted tags of one tagger checkpoint, kept on disk beside it: each question is tagged once.

REINFORCE tags every training and val question at its start (16,479 on mini: about a minute on one
core), the VQA evaluation tags its split, and each rerun of those stages tagged them again with the same
checkpoint. :class:`TagCache` maps a question's words to the tags the checkpoint predicted for them and
stores them in ``<checkpoint stem>.tags.jsonl`` next to the checkpoint; a
:class:`~nsman.models.lit_tagger.LitTagger` given one (``LitTagger.tag_cache``) predicts only the
questions it lacks. The file's first line names what the tags depend on, and a file written for anything
else is ignored (and rewritten on the next save):

- the checkpoint's bytes (sha256): a retrained tagger starts afresh;
- the source of the modules that turn the network's output into tags (decoding rules change with the
  code, not the checkpoint).

Only whole word lists are keys (the dataset records' ``words``): typed text goes through the spelling
corrector first and is never cached by the interactive paths, which do not attach a cache. bf16 autocast can
differ in the last bit between CPUs; a cache copied to another machine keeps the tags of the one that wrote it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

# the code that decides a tag from the network's logits (the network itself is the checkpoint)
_DECODING_SOURCES = ("models/lit_tagger.py", "models/components/tagger.py", "models/components/concept_types.py",
                     "models/components/tags.py", "models/components/text_models.py", "domain/colour_names.py",
                     "domain/words.py")
FORMAT = 1
log = logging.getLogger(__name__)


def _digest(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def decoding_digest() -> str:
    """sha256 over the source files of the tagging code (:data:`_DECODING_SOURCES`)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for rel in _DECODING_SOURCES:
        h.update(rel.encode())
        h.update((root / rel).read_bytes())
    return h.hexdigest()


def cache_path(checkpoint: str | Path) -> Path:
    """``<stem>.tags.jsonl`` beside the checkpoint file (a symlink's target: its cache is the file's)."""
    p = Path(checkpoint).resolve()
    return p.with_name(p.stem + ".tags.jsonl")


class TagCache:
    """Tags by question words for the tagger checkpoint ``checkpoint`` (see the module doc)."""

    def __init__(self, checkpoint: str | Path, path: str | Path | None = None):
        self.checkpoint = Path(checkpoint)
        self.path = Path(path) if path is not None else cache_path(self.checkpoint)
        self.header = {"format": FORMAT, "checkpoint_sha256": _digest(self.checkpoint), "decoding_sha256": decoding_digest()}
        self._tags: dict[tuple[str, ...], list[str]] = {}
        self._new: list[tuple[tuple[str, ...], list[str]]] = []
        self._valid_file = False
        self.skipped = 0  # unreadable lines of the file (a write cut short): their questions are tagged again
        self.unwritable: str | None = None  # why the file cannot be written (then the tags stay in memory only)
        self._load()

    def _load(self) -> None:
        if not self.path.is_file():
            return
        try:
            self._read()
        except (OSError, UnicodeDecodeError) as e:  # unreadable: tagged afresh, rewritten on save
            log.warning("tag cache %s unreadable (%s): tagging afresh", self.path, e)
            self._tags, self._valid_file = {}, False

    def _read(self) -> None:
        with open(self.path, encoding="utf-8") as f:
            first = f.readline()
            try:
                if json.loads(first) != self.header:
                    return  # another checkpoint or tagging code: ignored, rewritten on save
            except json.JSONDecodeError:
                return
            self._valid_file = True
            for line in f:
                try:
                    rec = json.loads(line)
                    words, tags = tuple(rec["w"]), list(rec["t"])
                except (json.JSONDecodeError, KeyError, TypeError):
                    self.skipped += 1
                    continue
                if len(words) == len(tags):
                    self._tags[words] = tags
                else:
                    self.skipped += 1

    def __len__(self) -> int:
        return len(self._tags)

    def get(self, words: Sequence[str]) -> list[str] | None:
        hit = self._tags.get(tuple(words))
        return None if hit is None else list(hit)

    def add(self, pairs: Iterable[tuple[Sequence[str], Sequence[str]]]) -> None:
        for words, tags in pairs:
            key = tuple(words)
            if key not in self._tags:
                self._tags[key] = list(tags)
                self._new.append((key, list(tags)))

    def save(self) -> None:
        """Append the tags added since the last save (a stale or missing file is rewritten whole). A file
        that cannot be written (a read-only checkpoint folder) is named once in a warning; the tags then
        stay in this process's memory."""
        if (not self._new and self._valid_file) or self.unwritable:
            return
        try:
            self._write()
        except OSError as e:
            self.unwritable = str(e)
            log.warning("tag cache %s cannot be written (%s): the tags are kept in memory only", self.path, e)

    def _write(self) -> None:
        lines = "".join(json.dumps({"w": list(w), "t": t}) + "\n" for w, t in
                        (self._new if self._valid_file else list(self._tags.items())))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self._valid_file:
            with open(self.path, "a", encoding="utf-8") as f:  # one write: concurrent appenders do not interleave lines
                f.write(lines)
        else:
            tmp = self.path.with_name(f"{self.path.name}.{os.getpid()}.tmp")
            try:
                tmp.write_text(json.dumps(self.header) + "\n" + lines, encoding="utf-8")
                os.replace(tmp, self.path)
            finally:
                tmp.unlink(missing_ok=True)
            self._valid_file = True
        self._new = []


def frozen_tagger(frozen: dict, ckpt, hint: str, cache: bool = True):
    """The tagger a training stage tags with, loaded once into ``frozen["tagger"]`` (the stage's dict of frozen
    modules) from ``ckpt`` (``model.tagger_ckpt``; a missing file is one error naming the key and ``hint``) and,
    with ``cache``, tagging through this module's cache beside the checkpoint (shared by REINFORCE, parser_manip
    and eval.py: same checkpoint, same tags)."""
    tagger = frozen.get("tagger")
    if tagger is None:
        from nsman.checkpoint import load_module, require_file

        path = require_file(ckpt, "model.tagger_ckpt", hint)
        tagger = frozen["tagger"] = load_module(path)
        if cache:
            tagger.use_tag_cache(path)
    return tagger


__all__ = ["TagCache", "cache_path", "decoding_digest", "frozen_tagger"]
