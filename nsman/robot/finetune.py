"""Fine-tune the language parser on manipulation instructions (paper, "Extending to More Manipulation
Tasks": "10 instruction-program pairs for 50 novel synthetic scenes ... we fine-tune our language
parser in the new instructions while keeping the rest of the system fixed").

``python -m nsman.robot.finetune [ckpt_dir=checkpoints/mini] [scenes=50] [per_scene=10] [epochs=12]
[replay=600] [data=data/mini] [out=<ckpt_dir>/parser_manip.ckpt]``

- pairs: per novel robot scene (its own seed range, disjoint from the trials'), ``per_scene``
  pick_and_place and sort instructions, simple and complex (:mod:`nsman.robot.instructions`, tagged
  by construction); the parser's input vocabulary grows by their new words (embedding rows added,
  the trained rows kept);
- replay: ``replay`` questions of the dataset's training split, so VQA and grasp parsing is kept;
- the parser of ``reinforce.ckpt`` (else ``parser.ckpt``) is trained with its own supervised
  objective (``LitParser.supervised_loss``); tagger and grounders are untouched;
- written as a self-describing parser checkpoint (the parser stage's config, the grown vocabulary);
  parsing accuracy on held-out scenes' instructions is printed before and after, with the tagger.
"""

from __future__ import annotations

import json
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch

from nsman.robot import instructions as ins

TASKS = ("pick_and_place", "sort")


def make_pairs(n_scenes: int, per_scene: int, seed: int, world=None) -> list[dict]:
    """Tagged instruction records on ``n_scenes`` fresh robot layouts (settled and measured)."""
    from nsman.robot.env import robot_layout
    from nsman.robot.world import RobotConfig, RobotWorld
    from nsman.world.dataset import on_table

    w = world or RobotWorld(RobotConfig(shadows=False))
    out: list[dict] = []
    for k in range(n_scenes):
        rng = np.random.default_rng(np.random.SeedSequence([seed, 77, k]))
        mode = ("scattered", "crowded")[k % 2]
        gt = w.render(robot_layout(rng, mode, w, f"ft_{seed}_{k:04d}"))
        if not on_table(gt.scene, w.workspace):
            continue
        r = random.Random(int(rng.integers(1 << 31)))
        seen = set()
        for j in range(per_scene * 3):
            if len(seen) >= per_scene:
                break
            task, query = TASKS[j % 2], ("simple", "complex")[(j // 2) % 2]
            make = ins.pick_and_place_instruction if task == "pick_and_place" else ins.sort_instruction
            i = make(gt.scene, r, query)
            if i is None or i.text in seen:
                continue
            seen.add(i.text)
            out.append({**i.record, "scene_id": gt.scene.scene_id, "query": query})
    return out


def grow_vocabulary(lit, words: list[str]) -> list[str]:
    """Append ``words`` to the parser's input vocabulary; embedding tables grow, old rows kept."""
    from nsman.models.components.seq2seq import Vocab

    old = list(lit.in_vocab.tokens)
    new = [w for w in words if w not in set(old)]
    tokens = old + new
    for name, mod in list(lit.named_modules()):
        if isinstance(mod, torch.nn.Embedding) and name.endswith(("embed_in", "answer_head.embed")):
            grown = torch.nn.Embedding(len(tokens), mod.embedding_dim, padding_idx=mod.padding_idx)
            with torch.no_grad():
                grown.weight[: len(old)] = mod.weight
                grown.weight[len(old):] = mod.weight[: len(old)].mean(0) + 0.01 * torch.randn(len(new), mod.embedding_dim)
            parent = lit.get_submodule(name.rsplit(".", 1)[0]) if "." in name else lit
            setattr(parent, name.rsplit(".", 1)[-1], grown)
    lit.in_vocab = Vocab(tokens)
    lit.hparams.in_vocab = tokens
    return new


def parse_accuracy(parser, records: list[dict]) -> float:
    from nsman.robot.trials import canonical_program

    res = parser.parse_batch([r["question"] for r in records])
    ok = sum(p.program is not None and canonical_program(str(p.program)) == canonical_program(r["program"])
             for p, r in zip(res, records))
    return 100.0 * ok / max(1, len(records))


def run(args: dict) -> dict:
    from nsman.checkpoint import CONFIG_KEY, read_checkpoint
    from nsman.models.lit_parser import example_of
    from nsman.models.parser import Parser

    torch.manual_seed(0)
    d = Path(args["ckpt_dir"])
    src = d / "reinforce.ckpt" if (d / "reinforce.ckpt").is_file() else d / "parser.ckpt"
    parser = Parser.from_checkpoints(d / "tagger.ckpt", src)
    lit = parser.parser
    t0 = time.time()
    train = make_pairs(int(args["scenes"]), int(args["per_scene"]), seed=1000)
    held = make_pairs(20, int(args["per_scene"]), seed=2000)
    print(f"pairs: {len(train)} training ({len(set(r['scene_id'] for r in train))} scenes), {len(held)} held-out "
          f"({time.time() - t0:.0f} s)")
    replay, val = [], []
    qdir = Path(args["data"]) / "questions"
    if (qdir / "train.jsonl").is_file() and int(args["replay"]) > 0:
        rows = [json.loads(line) for line in (qdir / "train.jsonl").read_text().splitlines() if line.strip()]
        random.Random(0).shuffle(rows)
        replay = rows[: int(args["replay"])]
    if (qdir / "val.jsonl").is_file():  # the dataset's own questions: is their parsing kept?
        rows = [json.loads(line) for line in (qdir / "val.jsonl").read_text().splitlines() if line.strip()]
        random.Random(1).shuffle(rows)
        val = rows[:500]
    before = parse_accuracy(parser, held)
    before_val = parse_accuracy(parser, val) if val else float("nan")
    examples = [example_of(r) for r in train + replay]
    new = grow_vocabulary(lit, sorted({t for e in examples for t in e.query.tokens}))
    print(f"vocabulary: +{len(new)} words ({', '.join(new[:12])}{' ...' if len(new) > 12 else ''})")
    opt = torch.optim.Adam(lit.parameters(), lr=float(args["lr"]))
    lit.train()
    bs = 32
    for ep in range(int(args["epochs"])):
        random.Random(ep).shuffle(examples)
        tot = 0.0
        for i in range(0, len(examples), bs):
            loss, _ = lit.supervised_loss(examples[i:i + bs], word_dropout=float(lit.hparams.word_dropout))
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(examples[i:i + bs])
        print(f"epoch {ep + 1}: loss {tot / len(examples):.3f}", flush=True)
    lit.eval()
    parser._known = None
    after = parse_accuracy(parser, held)
    after_val = parse_accuracy(parser, val) if val else float("nan")
    # a self-describing LitParser checkpoint: the parser stage's config with the grown vocabulary
    ck = read_checkpoint(d / "parser.ckpt")
    ck["state_dict"] = {k: v.detach().clone() for k, v in lit.state_dict().items()}
    ck[CONFIG_KEY]["module"]["in_vocab"] = list(lit.in_vocab.tokens)
    ck[CONFIG_KEY]["finetune"] = {"source": str(src), "pairs": len(train), "replay": len(replay), "epochs": int(args["epochs"]),
                                  "held_out_parse_acc": [before, after], "dataset_val_parse_acc": [before_val, after_val]}
    out = Path(args["out"] or d / "parser_manip.ckpt")
    torch.save(ck, out)
    res = {"source": str(src), "pairs": len(train), "held_out": len(held), "held_out_acc_before": before,
           "held_out_acc_after": after, "dataset_val_acc_before": before_val, "dataset_val_acc_after": after_val,
           "dataset_val_questions": len(val),
           "out": str(out), "seconds": time.time() - t0}
    print(json.dumps(res, indent=1))
    return res


def main(argv: list[str] | None = None) -> int:
    args = {"ckpt_dir": "checkpoints/mini", "scenes": "50", "per_scene": "10", "epochs": "12", "replay": "600",
            "data": "data/mini", "out": None, "lr": "1e-3"}
    for a in (sys.argv[1:] if argv is None else argv):
        k, _, v = a.partition("=")
        if k not in args:
            raise SystemExit(f"finetune: unknown argument {k!r} (known: {', '.join(args)})")
        args[k] = v
    torch.set_num_threads(1)
    run(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
