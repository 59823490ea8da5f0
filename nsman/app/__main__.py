"""``python -m nsman.app [--ckpt-dir checkpoints/mini] [--data data/mini] [--port 7860] [--host 127.0.0.1]``:
the browser demo on the checkpoints ``make demo`` writes; prints the local URL.

A missing or unreadable checkpoint does not stop the page: it says so at the top (and GT perception
works with the parser alone)."""

from __future__ import annotations

import argparse
import os
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nsman.app", description=(
        "Serve the NS-MAN browser demo on this machine: a scene, a query, the tags, the program, each executed "
        "step's objects over the image, and the answer or the explained failure. Prints the local URL."))
    ap.add_argument("--ckpt-dir", default="checkpoints/mini", help="tagger / parser / grounders checkpoints (default checkpoints/mini)")
    ap.add_argument("--parser", default=None,
                    help="parser checkpoint (default: the first of reinforce / parser / parser_manip.ckpt in --ckpt-dir)")
    ap.add_argument("--data", default="data/mini", help="dataset folder: scenes, questions, feature caches (default data/mini)")
    ap.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this machine only)")
    ap.add_argument("--port", type=int, default=7860, help="port (default 7860)")
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    args = ap.parse_args(argv)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")  # the text encoder's weights ship in a package; nothing is downloaded
    os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
    os.environ.setdefault("MUJOCO_GL", "egl")  # the robot table renders off-screen
    import torch

    torch.set_num_threads(max(1, args.threads))
    from nsman.app.page import build, launch
    from nsman.app.reasoning import Reasoner

    print(f"loading {args.ckpt_dir} ...", flush=True)
    reasoner = Reasoner(args.ckpt_dir, args.data, parser=args.parser)
    print(reasoner.status, flush=True)
    try:
        launch(build(reasoner), args.host, args.port)
    except OSError as e:  # the port is taken, or the host cannot be bound
        print(f"error: cannot serve on {args.host}:{args.port}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
