"""Run a program on a scene and print its trace.

    python -m nsman.dsl --scene scene.json --program "scene filter_color[red] unique query_category"

Exit codes: 0 an answer, 3 a Failure (the step that failed and why), 2 bad input (missing file,
malformed JSON or scene, unparsable program), always with a one-line message and no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys

from nsman.dsl.executor import execute
from nsman.dsl.program import ProgramParseError, parse_program
from nsman.scene.io import SceneValidationError, load_scene

EXIT_ANSWER, EXIT_BAD_INPUT, EXIT_FAILURE = 0, 2, 3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nsman.dsl", description="Execute an NS-MAN program on a scene.")
    ap.add_argument("--scene", required=True, help="path to a scene.json")
    ap.add_argument("--program", required=True, help='program text, e.g. "scene filter_color[red] unique query_category"')
    ap.add_argument("--json", action="store_true", help="print the result as one JSON object instead of a trace")
    args = ap.parse_args(argv)
    try:
        scene = load_scene(args.scene)
    except SceneValidationError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        program = parse_program(args.program)
    except ProgramParseError as e:
        print(f"error: --program: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    result = execute(program, scene)
    if args.json:
        out = {"program": str(program), "ok": result.ok}
        if result.ok:
            out["answer"] = result.answer_json()
        else:
            f = result.failure
            out["failure"] = {"step": f.step, "primitive": f.primitive, "reason": f.reason, "objects": list(f.objects), "kind": f.kind}
        print(json.dumps(out))
    else:
        print(result.format_trace(scene))
    return EXIT_ANSWER if result.ok else EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
