"""``python eval.py task=parser data=mini split=val|gen_test``: the language parser on ground-truth scenes.

Every question is parsed (tagger -> seq2seq -> binder) and the parsed program is executed on the
split's ground-truth scene graphs with the SymbolicBackend ("GT perception"); a question counts as
correct when the executed answer matches the gold one. Printed: accuracy by Table-2 column and
Overall, exact program accuracy; on ``gen_test`` also Table 4's columns (held-out kind) for the
rows "GT perception" and "GT perception + GT tags" (tags from the record instead of the tagger).

``task.backend`` (default null = SymbolicBackend) is the hook for the NeuralBackend: a config with
``_target_`` whose instance has the :class:`nsman.dsl.Backend` interface, or a callable
``backend_for(split) -> Backend``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from nsman.checkpoint import require_file
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.eval.question_types import TABLE2_COLUMNS, TABLE4_COLUMNS, tally
from nsman.models.nsman import NSMAN
from nsman.models.parser import Parser
from nsman.scene.dataset import load_questions, load_scenes

TRAIN_HINT = {"tagger_ckpt": "python train.py stage=tagger", "parser_ckpt": "python train.py stage=parser"}


def _need(path: str, key: str, data_name: str) -> str:
    return require_file(path, key, f"train it first: {TRAIN_HINT[key]} data={data_name}")


def _pct(ok: int, n: int) -> float:
    return 100.0 * ok / n if n else float("nan")


def run_parsed(model, records: list[dict], parsed: list, scenes: dict[str, Any] | None = None,
               guided: bool = True) -> tuple[list[bool], int]:
    """Execute parsed queries through ``model`` (an :class:`~nsman.models.nsman.NSMAN`) on their scenes
    (``scenes``: scene id -> scene graph; None: the model's own cached features, looked up by id), with
    ``guided`` the first program of each beam that executes, else the most probable one:
    (correct per record, number with no answer: a parse or execution failure)."""
    correct, failed = [], 0
    for rec, p in zip(records, parsed):
        r = model.run(p, rec["scene_id"] if scenes is None else scenes[rec["scene_id"]], trace=False, guided=guided)
        failed += not r.ok
        correct.append(model.correct(r, rec["answer"]))
    return correct, failed


def score(records: list[dict], results: list, scenes: dict[str, Any], model) -> dict[str, Any]:
    """Execute parsed programs (the most probable of each parse) through ``model`` (an
    :class:`~nsman.models.nsman.NSMAN`: its backend grounds ``scenes``); accuracy per Table-2 column
    and Table-4 kind (:func:`~nsman.eval.question_types.tally`), exact-program and failure counts."""
    correct, failed = run_parsed(model, records, results, scenes, guided=False)
    exact = sum(bool(res.ok and (res.program.tokens() == rec["program_tokens"] or _same_args(res, rec)))
                for rec, res in zip(records, results))
    n = len(records)
    return {**tally(records, correct), "exact_program": _pct(exact, n), "failed": failed, "n": n}


def _same_args(res, rec: dict) -> bool:
    """Program equal up to argument wording: same primitives and the gold argument spans."""
    if res.program.abstract_tokens() != rec["program_abstract"]:
        return False
    gold = {int(step): (s, e) for s, e, _k, _v, step in rec["args"]}
    return gold == dict(res.arg_spans)


def _row(name: str, values: dict[str, float], cols) -> str:
    return f"| {name} | " + " | ".join(f"{values[c]:.1f}" for c in cols) + " |"


def _table(title: str, rows: list[tuple[str, dict[str, float]]], cols) -> str:
    head = f"| {title} | " + " | ".join(cols) + " |\n|---|" + "---:|" * len(cols)
    return head + "\n" + "\n".join(_row(n, v, cols) for n, v in rows)


def make_backend(cfg: DictConfig):
    """The NeuralBackend hook: ``task.backend`` (a ``_target_`` config), else the SymbolicBackend."""
    spec = cfg.task.get("backend")
    if not spec:
        return SymbolicBackend.default()
    from hydra.utils import instantiate

    return instantiate(spec)


def make_parser(cfg: DictConfig, trained):
    """The language parser: the ``parser`` config group when chosen (``parser=llm``: a ``_target_`` config,
    :class:`nsman.models.llm_parser.LLMParser`), else ``trained()`` (the trained tagger + seq2seq from
    ``task.tagger_ckpt`` / ``task.parser_ckpt``, whose files are checked only then), decoding with
    ``task.prior_weight`` / ``task.prior_candidates`` / ``task.prior_gate`` when set (null: the checkpoint's)."""
    spec = cfg.get("parser")
    if not spec:
        parser = trained()
        task = cfg.get("task") or {}
        weight, candidates, gate = task.get("prior_weight"), task.get("prior_candidates"), task.get("prior_gate")
        if weight is not None or candidates is not None or gate is not None:  # this evaluation's (null: the checkpoint's)
            try:
                parser.set_prior(None if weight is None else float(weight), None if candidates is None else int(candidates),
                                 None if gate is None else float(gate))
            except ValueError as e:  # a setting out of range, named
                from nsman.checkpoint import ConfigError

                raise ConfigError(f"task.{e}") from None
        return parser
    from hydra.utils import instantiate

    return instantiate(spec)


def parser_name(cfg: DictConfig) -> str:
    """What parsed, for a table title: the LLM's model name, or the parser checkpoint's file name."""
    spec = cfg.get("parser")
    return f"LLM {spec.model}" if spec else Path(str(cfg.task.parser_ckpt)).name


def run(cfg: DictConfig) -> dict[str, Any]:
    import torch

    torch.set_num_threads(int(cfg.task.get("num_threads", 1)))
    split = cfg.split
    data = cfg.data.name
    parser = make_parser(cfg, lambda: Parser.from_checkpoints(_need(cfg.task.tagger_ckpt, "tagger_ckpt", data),
                                                              _need(cfg.task.parser_ckpt, "parser_ckpt", data)))
    records = load_questions(cfg.paths.dataset_dir, split)
    if cfg.task.get("n_questions"):
        records = records[: int(cfg.task.n_questions)]
    scenes = load_scenes(cfg.paths.dataset_dir, split, {r["scene_id"] for r in records})
    backend = make_backend(cfg)
    model = NSMAN(parser, backend)
    perception = "GT perception" if getattr(backend, "name", "symbolic") == "symbolic" else f"{backend.name} grounder"
    words = [r["words"] for r in records]

    t0 = time.perf_counter()
    parsed = model.parse_batch(words)
    t_parse = time.perf_counter() - t0
    main = score(records, parsed, scenes, model)
    rows2 = [(f"Parser, {perception}", main["table2"])]
    out: dict[str, Any] = {"split": split, "n": main["n"], "table2": main["table2"], "exact_program": main["exact_program"],
                           "failed": main["failed"], "parse_seconds": t_parse}
    gt = None
    if split == "gen_test" or cfg.task.get("gt_tags_ablation", False):
        gt = score(records, model.parse_batch(words, tags=[r["tags"] for r in records]), scenes, model)
        rows2.append(("Parser, GT perception + GT tags", gt["table2"]))
        out["gt_tags"] = {"table2": gt["table2"], "table4": gt["table4"], "exact_program": gt["exact_program"]}
    print(f"\n## Language parser on {data}/{split} ({main['n']} questions; parser {parser_name(cfg)}; "
          "programs executed on ground-truth scenes)\n")
    print(_table("Table 2 (accuracy %)", rows2, (*TABLE2_COLUMNS, "Overall")))
    print(f"\nexact program (primitives + argument spans): {main['exact_program']:.1f}%"
          + (f"; with GT tags {gt['exact_program']:.1f}%" if gt else "")
          + f"; no answer (parse or execution failure): {main['failed']}; parse time {t_parse:.1f} s")
    if split == "gen_test":
        rows4 = [("GT perception", main["table4"]), ("GT perception + GT tags", gt["table4"])]
        print()
        print(_table("Table 4 (accuracy %)", rows4, (*TABLE4_COLUMNS, "Overall")))
        out["table4"] = main["table4"]
    return out
