"""The NS-MAN model: language parser + program executor over grounded perception, one call.

:class:`NSMAN` is the one inference object: the only code that runs text -> tags -> program ->
execution -> answer. Evaluation (:mod:`nsman.eval.vqa`, :mod:`nsman.eval.parser`), REINFORCE's
reward (:mod:`nsman.models.lit_reinforce`), the demo, the robot and the dialogue all call it.

    model = NSMAN.from_checkpoints("checkpoints/mini/tagger.ckpt", "checkpoints/mini/parser.ckpt",
                                   "checkpoints/mini/grounders.ckpt", features=cache.scenes)
    r = model.answer(cache["val_000000"], "Pick up the cyan mug left of the bowl.")
    r.ok, r.kind           # True, "action"    (kind: answer | object | action | failure)
    r.answer               # {"action": "grasp", "targets": [4], "relation": None}  (answer_json)
    print(r.format())      # question, tags, program, every executed step

A scene is given as

- :class:`~nsman.data.features.SceneFeatures` (a feature-cache row: the detections the grounders see;
  object ids = matched ground-truth ids, see :func:`~nsman.data.features.detection_scene`),
- a :class:`~nsman.perception.scene_encoder.PerceivedScene` (``SceneEncoder.encode`` on RGB-D: its
  features travel with it; ids 1..N in detection order),
- a :class:`~nsman.scene.graph.SceneGraph` or a scene id: its features are looked up in ``features``
  (or, with a symbolic backend, the graph itself is grounded: "GT perception").

Nothing raises on user input: an empty query, a query of unknown words, a program the executor
rejects (ill-typed, unknown concept, ambiguous ``unique``, ...) and a scene without features give a
:class:`Result` whose ``kind`` is ``"failure"`` and whose ``message`` says why.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nsman.data.features import SceneFeatures, detection_scene, features_of
from nsman.dsl.answers import answers_match
from nsman.dsl.executor import ActionRequest, ExecutionResult, Failure, execute
from nsman.dsl.primitives import Type
from nsman.dsl.program import Program
from nsman.models.neural_backend import NeuralBackend
from nsman.models.parser import Parser, ParseResult
from nsman.scene.graph import SceneGraph

SceneLike = SceneFeatures | SceneGraph | str


@dataclass
class Result:
    """What :meth:`NSMAN.answer` returns: the parse, the execution, the answer or why there is none."""

    text: str
    words: list[str] = field(default_factory=list)
    tags: list[str] = field(default_factory=list)
    program: Program | None = None
    execution: ExecutionResult | None = None
    error: str | None = None  # parse / scene error (user-facing); execution failures are in execution.failure
    scene: SceneGraph | None = None
    source: Program | None = None  # the parsed program ``program`` reads (words the grounders do not know read as concepts)
    # what the parser read differently from what was typed: spelling corrections and references ("it" -> "the mug")
    rewrites: list[tuple[str, str]] = field(default_factory=list)

    @property
    def failure(self) -> Failure | None:
        return None if self.execution is None else self.execution.failure

    @property
    def ok(self) -> bool:
        return self.error is None and self.execution is not None and self.execution.ok

    @property
    def kind(self) -> str:
        """``answer`` (yes/no, number, concept), ``object`` (an object id / ids), ``action`` or ``failure``."""
        if not self.ok:
            return "failure"
        t = self.execution.answer_type
        if t is Type.ACTION:
            return "action"
        if t in (Type.OBJ, Type.OBJSET):
            return "object"
        return "answer"

    @property
    def answer(self) -> Any:
        """The canonical JSON answer (``ExecutionResult.answer_json``), or None on failure."""
        return self.execution.answer_json() if self.ok else None

    @property
    def action(self) -> ActionRequest | None:
        return self.execution.answer if self.kind == "action" else None

    @property
    def readings(self) -> list[tuple[str, str]]:
        """(word as parsed, concept it was read as) for every argument a reading replaced ([] for none)."""
        if self.source is None or self.program is None or len(self.source) != len(self.program):
            return []
        return [(a.arg, b.arg) for a, b in zip(self.source.steps, self.program.steps) if a.arg != b.arg]

    @property
    def trace(self) -> list:
        return [] if self.execution is None else self.execution.trace

    @property
    def message(self) -> str:
        """One line for the user: the answer, or why there is none."""
        if self.error is not None:
            return self.error
        if self.execution is not None and self.execution.failure is not None:
            f = self.execution.failure
            what = "the program is ill-typed" if f.kind == "type" else "I cannot carry this out"
            return f"{what}: {f}"
        if self.execution is None:
            return "no answer"
        return f"{self.kind}: {self.answer}"

    def format(self) -> str:
        """The full trace: question, tags, program, each executed step, answer or failure."""
        lines = [f"question: {self.text}"]
        if self.words:
            lines.append("tags:     " + " ".join(f"{w}/{t}" if t != "O" else w for w, t in zip(self.words, self.tags))
                         if self.tags else "words:    " + " ".join(self.words))
        if self.rewrites:
            lines.append("reading:  " + ", ".join(f"'{a}' as '{b}'" for a, b in self.rewrites))
        if self.program is not None:
            lines.append(f"program:  {self.program}")
        if self.readings:
            lines.append("read:     " + ", ".join(f"'{w}' as {c}" for w, c in self.readings)
                         + " (words the grounders do not know, read as concepts near them in meaning)")
        if self.execution is not None:
            lines.append(self.execution.format_trace(self.scene))
        elif self.error is not None:
            lines.append(f"FAILED {self.error}")
        return "\n".join(lines)


class NSMAN:
    """Tagger + seq2seq + binder (:class:`~nsman.models.parser.Parser`) and a grounding backend.

    ``backend`` is a :class:`~nsman.models.neural_backend.NeuralBackend` (the full neural pipeline) or
    any Backend (``SymbolicBackend`` for GT perception); ``features`` maps scene ids to the cached
    detections the neural backend grounds.
    """

    def __init__(self, parser, backend, features: Mapping[str, SceneFeatures] | None = None, n_best: int = 1,
                 readings=None):
        self.parser = parser
        self.backend = backend
        # program -> its readings of the words the backend does not know (NeuralBackend.readings, from the
        # concept memory); kept by with_backend, so GT perception reads an unknown word as the full pipeline does
        self.readings = readings if readings is not None else getattr(backend, "readings", None)
        # n_best > 1: beam search of that width, and the first program of the beam that executes without
        # a Failure answers (execution-guided decoding); 1: greedy decoding, the one program
        self.n_best = int(n_best)
        self.features: Mapping[str, SceneFeatures] = features if features is not None else getattr(backend, "features", {})
        self._scenes: dict[str, SceneGraph] = {}

    @classmethod
    def from_checkpoints(cls, tagger_ckpt: str | Path | None, parser_ckpt: str | Path, grounders_ckpt: str | Path,
                         features: Mapping[str, SceneFeatures] | None = None, **backend_kw) -> NSMAN:
        """``parser_ckpt`` may be the ``parser`` or the ``reinforce`` stage's checkpoint."""
        parser = Parser.from_checkpoints(tagger_ckpt, parser_ckpt)
        backend = NeuralBackend.from_checkpoint(grounders_ckpt, features, **backend_kw)
        return cls(parser, backend, features)

    @property
    def neural(self) -> bool:
        return getattr(self.backend, "name", "") == "neural"

    # ------------------------------------------------------------------ scenes
    def _resolve(self, scene: SceneLike) -> tuple[SceneGraph | None, SceneFeatures | None, str | None]:
        """(scene graph the executor runs on, features for the neural backend, or an error message)."""
        if isinstance(scene, SceneFeatures):
            return self._detections(scene), scene, None
        visual = getattr(scene, "visual", None)
        if isinstance(scene, SceneGraph) and visual is not None:  # a PerceivedScene: features travel with it
            return scene, features_of(scene), None
        sid = scene if isinstance(scene, str) else getattr(scene, "scene_id", None)
        if not self.neural:
            if isinstance(scene, SceneGraph):
                return scene, None, None
            return None, None, f"scene {sid!r}: a symbolic backend needs a SceneGraph, not a scene id"
        feats = self.features.get(sid) if sid is not None else None
        if feats is None:
            return None, None, (f"scene {sid!r} has no cached features; run scripts/extract_features.py for its split "
                                "or pass its SceneFeatures / a PerceivedScene")
        return self._detections(feats), feats, None

    def _detections(self, feats: SceneFeatures) -> SceneGraph:
        hit = self._scenes.get(feats.scene_id)
        if hit is None or len(hit) != len(feats):
            hit = self._scenes[feats.scene_id] = detection_scene(feats)
        return hit

    # ------------------------------------------------------------------ answering
    def execute(self, program: Program, scene: SceneLike, trace: bool = True) -> tuple[ExecutionResult | None, SceneGraph | None, str | None]:
        """Run an already-parsed program on a scene (never raises on a bad program or scene)."""
        graph, feats, err = self._resolve(scene)
        if err is not None:
            return None, graph, err
        try:
            if self.neural:
                grounding_backend = _Bound(self.backend, feats)
                out = execute(program, graph, grounding_backend, trace=trace)
            else:
                out = execute(program, graph, self.backend, trace=trace)
        except (KeyError, ValueError, RuntimeError) as e:  # scene / feature mismatch: say so, no traceback
            return None, graph, f"cannot execute on scene {graph.scene_id!r}: {e}"
        return out, graph, None

    def execute_first(self, parsed, scene: SceneLike, trace: bool = True
                      ) -> tuple[Program | None, ExecutionResult | None, SceneGraph | None, str | None, Program | None]:
        """Execution-guided choice among a parse's programs (``parsed.program``, then its
        ``alternatives``), each under its readings of the words the grounders do not know
        (:meth:`NeuralBackend.readings`: "tin" read as metal, then aluminium, ...): (program, result,
        scene, error, the parsed program it reads) of the first that executes without a Failure, else of
        the most probable one, so its failure is the one explained. The returned program carries the reading's concepts. The next
        reading is tried only when a reading matches nothing: an ``empty`` failure, or an answer whose
        ``unique`` took the nearest miss of an empty set (kept, and given if no later reading executes
        cleanly). A reading that matches several objects is an ambiguity to explain, not a cue to read
        the word more narrowly ("the can" is not "the pepsi" because there are two cans)."""
        first = None
        for parsed_program in [parsed.program, *parsed.alternatives]:
            readings = self.read(parsed_program)
            missed = None  # the first reading that answered through a near miss
            for program in readings:
                out, graph, err = self.execute(program, scene, trace=trace)
                if err is None and out is not None and out.ok:
                    if len(readings) == 1 or not out.near_misses:
                        return program, out, graph, None, parsed_program
                    missed = missed or (program, out, graph, None, parsed_program)
                    continue
                if first is None:
                    first = (program, out, graph, err, parsed_program)
                if err is not None:  # the scene itself is the problem: no other program helps
                    return missed or first
                if out is None or out.failure is None or out.failure.kind != "empty":
                    break  # ambiguous, ill-typed ...: the beam's next program, not another reading
            if missed is not None:
                return missed
        return first

    def read(self, program: Program) -> list[Program]:
        """The program under its readings of the words the backend does not know, the nearest first
        (:meth:`NeuralBackend.readings`); the program itself when there is nothing to read."""
        if self.readings is None:
            return [program]
        return self.readings(program, knows=getattr(self.backend, "knows", None)) or [program]

    def with_backend(self, backend, n_best: int | None = None) -> NSMAN:
        """The same parser over another backend (``SymbolicBackend()``: GT perception on GT scene graphs),
        decoding with this model's beam width unless ``n_best`` is given; an unknown word is read through
        this model's concept memory as before (:meth:`read`)."""
        return NSMAN(self.parser, backend, n_best=self.n_best if n_best is None else n_best, readings=self.readings)

    def parse_batch(self, texts: Sequence[str | list[str]], tags: Sequence[list[str]] | None = None) -> list[ParseResult]:
        """Parse every query in one tagger + decoder pass (the beam's ``n_best`` programs); a query the
        parser cannot read gets a ParseResult whose ``error`` says why (never a traceback)."""
        texts = [t if isinstance(t, str | list) else str(t) for t in texts]
        try:
            return self.parser.parse_batch(list(texts), None if tags is None else [list(t) for t in tags], n_best=self.n_best)
        except Exception as e:  # noqa: BLE001 - a user query never gives a traceback
            return [ParseResult(t if isinstance(t, str) else " ".join(t), [], error=f"cannot parse the query: {type(e).__name__}: {e}")
                    for t in texts]

    def run(self, parsed: ParseResult, scene: SceneLike, trace: bool = True, guided: bool = True) -> Result:
        """Execute one parse on its scene: with ``guided`` the first program of the beam that executes
        (:meth:`execute_first`), else the most probable program only (under its nearest reading)."""
        r = Result(parsed.text, parsed.words, list(parsed.tags), parsed.program, error=parsed.error,
                   rewrites=[*parsed.corrections.values(), *parsed.rewrites])
        if r.error is None and r.program is not None:
            if guided:
                r.program, r.execution, r.scene, r.error, r.source = self.execute_first(parsed, scene, trace=trace)
            else:  # the most probable program, an unknown word read as its nearest concept
                r.program, r.source = self.read(parsed.program)[0], parsed.program
                r.execution, r.scene, r.error = self.execute(r.program, scene, trace=trace)
        return r

    def answer(self, scene: SceneLike, text: str | list[str], tags: list[str] | None = None, trace: bool = True) -> Result:
        return self.answer_batch([scene], [text], None if tags is None else [tags], trace=trace)[0]

    def answer_batch(self, scenes: Sequence[SceneLike], texts: Sequence[str | list[str]],
                     tags: Sequence[list[str]] | None = None, trace: bool = True) -> list[Result]:
        """Parse every query in one tagger + decoder pass, then execute each program on its scene
        (the NeuralBackend runs one forward pass per grounder per program)."""
        if len(scenes) != len(texts):
            raise ValueError(f"answer_batch: {len(scenes)} scenes but {len(texts)} queries")
        return [self.run(p, scene, trace=trace) for scene, p in zip(scenes, self.parse_batch(texts, tags))]

    # ------------------------------------------------------------------ scoring (eval, REINFORCE's reward)
    @staticmethod
    def correct(result: Result, gold: Any) -> bool:
        """Whether a Result's answer is the gold answer (:func:`nsman.dsl.answers.answers_match`)."""
        return result.ok and answers_match(result.answer, gold)

    def score_program(self, program: Program | None, scene: SceneLike, gold: Any) -> bool:
        """Execute a program (e.g. one REINFORCE sampled and :meth:`Parser.program_of` bound) and
        compare its answer with the gold one; no program, or any failure, scores False."""
        if program is None:
            return False
        out, _, err = self.execute(program, scene, trace=False)
        return err is None and out.ok and answers_match(out.answer_json(), gold)


class _Bound:
    """A NeuralBackend with one scene's features pinned (so a SceneFeatures outside the cache works)."""

    name = "neural"

    def __init__(self, backend, feats: SceneFeatures):
        self.backend, self.feats = backend, feats

    def bind(self, scene, program=None):
        return self.backend.bind(scene, program, features=self.feats)


__all__ = ["NSMAN", "Result"]
