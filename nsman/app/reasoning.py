"""What the web app shows, computed without a browser: scenes, and a query's tags, program, steps and answer.

:class:`Reasoner` loads the demo checkpoints once (tagger + parser -> :class:`~nsman.models.parser.Parser`,
grounders -> :class:`~nsman.models.neural_backend.NeuralBackend`) into the one inference object,
:class:`~nsman.models.nsman.NSMAN`, and runs a query on a scene with either backend:

- neural (the default): the trained grounders over the scene's detections. A dataset scene's
  detections are its feature-cache row (``<data>/features/<encoder>-<segmentation>/<split>.pt``, as
  eval and ``make demo`` use them; ids = the matched ground-truth ids, so ``mask.png`` draws them); an
  uploaded RGB + depth pair is perceived anew (:class:`~nsman.perception.scene_encoder.SceneEncoder`,
  the dataset camera of ``meta.json``; ids 1..N in detection order, drawn with the detection masks);
- GT perception: the :class:`~nsman.dsl.SymbolicBackend` on the scene's ground-truth scene graph
  (``scene.json``), the same program executed on labels instead of grounders.

A third source is the robot's own simulated table (:meth:`Reasoner.robot_scene`: a seed and scattered /
crowded): one :class:`~nsman.robot.env.TabletopEnv` (created once, with the grounders' encoder config, as
:func:`nsman.robot.trials.load_model` builds it) is reset and perceives its RGB-D through its SceneEncoder;
queries run on that PerceivedScene (GT perception: on the simulator's ground-truth scene graph, an
action's targets mapped to the matched detections). An action there is runnable:
:meth:`Reasoner.run_on_robot` executes it with a :class:`~nsman.robot.video.VideoRecorder` on the
controller's step hook and writes the trial video (GIF) to a temporary folder.

A query gives a :class:`View`: the words and their concept tags, the program, one image per executed
step with the objects it outputs drawn over the RGB image (masks and boxes, colour-coded as the
paper's Fig. 12, :func:`nsman.eval.trace_figure.trace_panels`), and the answer or the explained failure
(:class:`nsman.interact.Dialogue`: the question it would ask back, Fig. 11). Nothing here raises on user
input or on a missing file: every problem is a one-line message the page shows.

    r = Reasoner("checkpoints/mini", "data/mini")
    scene = r.dataset_scene("val", "val_000003")
    view = r.ask(scene, "How many mugs are left of the bowl?", gt_perception=False)
    view.program, view.message, [caption for _, caption in view.steps]
"""

from __future__ import annotations

import hashlib
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nsman.checkpoint import InputError, MissingInput
from nsman.eval.trace_figure import FAIL_COLOUR, MASK_COLOUR, overlay, trace_panels
from nsman.scene.graph import SceneGraph, Workspace

PARSERS = ("reinforce", "parser", "parser_manip")  # parser checkpoints, in the order the app prefers them
STEP_WIDTH = 480  # step images are drawn at this width (the mini scenes are 320 x 240)
ROBOT_NOTE = ("The robot runs on robot-table scenes only: pick the **robot table** source (a seed, scattered / "
              "crowded), ask there, and press \"Run on the robot\" for the trial video.")
ROBOT_RUN_NOTE = "The robot can carry this out on its table: press \"Run on the robot\" for the trial video."
ROBOT_MODES = ("scattered", "crowded")
GT_BACKEND = "GT perception (symbolic backend on scene.json)"


def _say(e: BaseException) -> str:
    """A user-facing line for an exception: the InputError's own message, else its type and text."""
    return str(e) if isinstance(e, InputError) else f"{type(e).__name__}: {e}"


def _log(e: BaseException) -> None:
    """The traceback goes to the server's console (for whoever runs the app), never to the page."""
    print("nsman.app: " + "".join(traceback.format_exception(e)), file=sys.stderr)


@dataclass
class Scene:
    """One scene as the page works on it."""

    key: str  # "val/val_000003" or "upload/<digest>"
    rgb: np.ndarray  # (H, W, 3) uint8
    mask: np.ndarray | None  # (H, W) ids of the objects a trace names (mask.png, or the detections' masks)
    gt: SceneGraph | None  # the ground-truth scene graph (scene.json); None for an upload
    neural: Any = None  # what the neural backend grounds: a SceneFeatures row or a PerceivedScene (None: none)
    neural_error: str | None = None  # why there is none
    camera: Any = None  # projects 3D boxes of detections without a mask
    workspace: Workspace = field(default_factory=Workspace)
    robot: RobotTable | None = None  # a robot-table scene: what the robot perceived (and the simulator's ground truth)

    @property
    def names(self) -> dict[int, str]:
        return {o.id: o.instance for o in self.gt.objects} if self.gt is not None else {}

    @property
    def caption(self) -> str:
        n = len(self.gt) if self.gt is not None else len(self.neural) if self.neural is not None else 0
        return f"{self.key}: {n} objects"


@dataclass
class RobotTable:
    """A robot-table scene's robot side: the detections the robot acts on and the simulator's ground truth."""

    seed: int
    mode: str  # scattered | crowded
    perceived: Any  # the PerceivedScene (ids 1..N) that TabletopEnv.execute takes
    gt_to_det: dict[int, int]  # ground-truth id -> matched detection id (mask IoU >= 0.3)
    gt_view: Scene | None = None  # the same image with the ground-truth mask and scene graph (GT perception)


@dataclass
class RobotRun:
    """What a run on the robot gave: the outcome line and the trial video."""

    ok: bool
    message: str
    video: str | None = None  # path of the GIF
    frames: int = 0
    seconds: float = 0.0  # wall-clock


@dataclass
class View:
    """What the page shows for one query."""

    ok: bool
    message: str  # the answer, or why there is none (explained)
    kind: str = "failure"  # answer | object | action | failure
    words: list[str] = field(default_factory=list)
    tags: list[str] = field(default_factory=list)
    program: str = ""
    steps: list[tuple[np.ndarray, str]] = field(default_factory=list)  # (image, caption) per step (+ a failure)
    trace: str = ""  # Result.format(): question, tags, program, every step, answer
    backend: str = ""
    note: str = ""  # e.g. what an action needs for a robot video
    dialogue: Any = None  # the repair Dialogue when the message is a question back (answer it with Reasoner.reply)
    action: Any = None  # an ActionRequest in the robot's detection ids: runnable with Reasoner.run_on_robot
    query: str = ""  # the instruction (the video's caption)

    @property
    def highlighted(self) -> list[tuple[str, str | None]]:
        """(word, concept kind or None) for a highlighted-text widget: B-/I- dropped."""
        return [(w, None if t == "O" else t.split("-", 1)[-1]) for w, t in zip(self.words, self.tags)] \
            if self.tags else [(w, None) for w in self.words]


def message_view(message: str, backend: str = "") -> View:
    return View(ok=False, message=message, backend=backend)


class Reasoner:
    """The demo checkpoints behind the page: loads what it can and says what it cannot.

    ``ckpt_dir`` holds ``tagger.ckpt``, a parser (``parser``: a file, or the first of reinforce /
    parser / parser_manip there) and ``grounders.ckpt``; ``data_dir`` is a dataset folder
    (``data/mini``). A missing or unreadable checkpoint is kept as a message (:attr:`parser_error`,
    :attr:`grounders_error`): GT perception needs only the parser, the neural backend both.
    """

    def __init__(self, ckpt_dir: str | Path = "checkpoints/mini", data_dir: str | Path = "data/mini",
                 parser: str | Path | None = None, n_best: int | None = None):
        self.ckpt_dir, self.data_dir = Path(ckpt_dir), Path(data_dir)
        self.parser_ckpt = Path(parser) if parser else next(
            (self.ckpt_dir / f"{k}.ckpt" for k in PARSERS if (self.ckpt_dir / f"{k}.ckpt").is_file()),
            self.ckpt_dir / "reinforce.ckpt")
        from nsman.eval.vqa import eval_beam  # torch and the models: loaded with the model, not at import

        self.n_best = int(n_best) if n_best else eval_beam(default=4)  # eval's; 4 in a package without configs
        self.model = None  # NSMAN over the NeuralBackend (or over the SymbolicBackend when the grounders are missing)
        self.symbolic = None  # the same parser over the SymbolicBackend (GT perception)
        self.parser_error = self.grounders_error = None
        self.feature_source: tuple[str, str] | None = None
        self._caches: dict[str, Any] = {}
        self._encoder = None
        self._env = None  # the robot's TabletopEnv, created on the first robot-table scene
        self._env_at: tuple[int, str] | None = None  # the (seed, mode) the env's table shows untouched, else None
        self._robot_thread = None  # the env's one thread: its EGL context is current on the thread that made it
        self._load()

    # ------------------------------------------------------------------ loading
    def _load(self) -> None:
        from nsman.dsl import SymbolicBackend
        from nsman.models.nsman import NSMAN
        from nsman.models.parser import Parser

        parser = grounders = None
        tagger = self.ckpt_dir / "tagger.ckpt"
        try:
            for p in (tagger, self.parser_ckpt):
                if not p.is_file():
                    raise MissingInput(f"{p}: missing; train the stages first (make demo writes checkpoints/mini/)")
            parser = Parser.from_checkpoints(tagger, self.parser_ckpt)
        except Exception as e:  # noqa: BLE001 - shown in the page
            self.parser_error = f"cannot load the parser: {_say(e)}"
        try:
            from nsman.checkpoint import load_module

            path = self.ckpt_dir / "grounders.ckpt"
            if not path.is_file():
                raise MissingInput(f"{path}: missing; train the stages first (make demo writes checkpoints/mini/)")
            grounders = load_module(path)
            self.feature_source = grounders.feature_source()
        except Exception as e:  # noqa: BLE001 - shown in the page
            self.grounders_error = f"cannot load the grounders: {_say(e)}"
        if parser is None:
            return
        self.symbolic = NSMAN(parser, SymbolicBackend(), n_best=self.n_best)
        if grounders is not None:
            from nsman.models.neural_backend import NeuralBackend

            # as eval and make demo run it: the backend's defaults, eval's beam; features come with each scene
            self.model = NSMAN(parser, NeuralBackend(grounders.model, {}), {}, n_best=self.n_best)

    @property
    def status(self) -> str:
        """One paragraph on what was loaded (or why not), for the top of the page."""
        if self.parser_error:
            return f"⚠ {self.parser_error}" + (f"; {self.grounders_error}" if self.grounders_error else "")
        out = f"checkpoints {self.ckpt_dir} (parser {self.parser_ckpt.name}, beam {self.n_best})"
        if self.grounders_error:
            return out + f"; ⚠ {self.grounders_error}: only GT perception works"
        enc, seg = self.feature_source
        return out + f"; grounders over {enc}-{seg} detections"

    # ------------------------------------------------------------------ scenes
    def splits(self) -> list[str]:
        root = self.data_dir / "scenes"
        if not root.is_dir():
            return []
        return sorted((d.name for d in root.iterdir() if d.is_dir() and self.scene_ids(d.name)),
                      key=lambda s: (s != "val", s))

    def scene_ids(self, split: str) -> list[str]:
        """The split's scenes that have an RGB image (a symbolic-only scene cannot be shown)."""
        from nsman.scene.dataset import split_dir

        root = split_dir(self.data_dir, split)
        if not split or not root.is_dir():
            return []
        return sorted(d.name for d in root.iterdir() if d.is_dir() and (d / "rgb.png").is_file())

    def questions(self, split: str, sid: str, limit: int = 40) -> list[str]:
        """The dataset's questions about one scene (examples to pick from), or none."""
        from nsman.scene.dataset import questions_path, read_jsonl

        key = f"questions/{split}"
        if key not in self._caches:
            try:
                recs = read_jsonl(questions_path(self.data_dir, split)) if questions_path(self.data_dir, split).is_file() else []
            except InputError:
                recs = []
            by: dict[str, list[str]] = {}
            for r in recs:
                if isinstance(r.get("question"), str):
                    by.setdefault(str(r.get("scene_id")), []).append(r["question"])
            self._caches[key] = by
        return self._caches[key].get(sid, [])[:limit]

    def _camera(self):
        from nsman.scene.dataset import camera_from_meta, load_meta, workspace_from_meta

        meta = load_meta(self.data_dir)
        return camera_from_meta(meta), workspace_from_meta(meta)

    def _cache(self, split: str):
        """The split's feature cache for the grounders' encoder / segmentation (loaded once), or raises."""
        from nsman.data.features import feature_cache_path, load_feature_cache

        if split not in self._caches:
            enc, seg = self.feature_source
            self._caches[split] = load_feature_cache(feature_cache_path(self.data_dir, enc, seg, split))
        return self._caches[split]

    def dataset_scene(self, split: str, sid: str) -> Scene:
        """A dataset scene: rgb.png, mask.png, scene.json and its feature-cache row. Raises InputError."""
        from nsman.scene.dataset import read_image, scene_dir
        from nsman.scene.io import load_scene

        if not split or not sid:
            raise ValueError("pick a split and a scene first")
        d = scene_dir(self.data_dir, split, sid)
        if not d.is_dir():
            raise MissingInput(f"{d}: no such scene folder")
        rgb, mask = read_image(d / "rgb.png", "rgb"), read_image(d / "mask.png", "mask")
        if mask.shape != rgb.shape[:2]:
            raise ValueError(f"{d / 'mask.png'}: size {mask.shape[::-1]} differs from rgb.png {rgb.shape[1::-1]}")
        scene = Scene(f"{split}/{sid}", rgb, mask, load_scene(d / "scene.json"))
        try:
            scene.camera, scene.workspace = self._camera()
        except (InputError, ValueError):  # no meta.json: detections without a mask are listed, not boxed
            pass
        if self.model is None:
            scene.neural_error = self.grounders_error or self.parser_error
            return scene
        try:
            cache = self._cache(split)
            if sid not in cache.scenes:
                raise KeyError(f"scene {sid!r} is not in the {split} feature cache")
            scene.neural = cache.scenes[sid]
        except KeyError as e:
            scene.neural_error = f"no detections for the neural backend: {e.args[0]}"
        except (InputError, ValueError, OSError) as e:
            scene.neural_error = f"no detections for the neural backend: {_say(e)}"
        return scene

    def uploaded_scene(self, rgb_path: str | Path | None, depth_path: str | Path | None) -> Scene:
        """An RGB PNG + a uint16 depth PNG (mm) of the dataset's camera, perceived anew. Raises InputError / ValueError."""
        from nsman.perception.scene_encoder import SceneEncoder

        if not rgb_path or not depth_path:
            raise ValueError("drop in both images: an RGB PNG and its depth PNG (uint16, millimetres)")
        rgb, depth = _read_upload(rgb_path, "rgb"), _read_upload(depth_path, "depth")
        camera, workspace = self._camera()
        if rgb.shape[:2] != depth.shape or depth.shape != (camera.height, camera.width):
            raise ValueError(f"the RGB image is {rgb.shape[1]}x{rgb.shape[0]} and the depth {depth.shape[1]}x{depth.shape[0]}; "
                             f"{self.data_dir}'s camera takes {camera.width}x{camera.height} images")
        digest = hashlib.sha1(rgb.tobytes() + depth.tobytes()).hexdigest()[:10]
        scene = Scene(f"upload/{digest}", rgb, None, None, camera=camera, workspace=workspace)
        if self.model is None:
            scene.neural_error = self.grounders_error or self.parser_error
            return scene
        enc, seg = self.feature_source
        if enc == "synthetic":
            scene.neural_error = (f"these grounders read synthetic features ({enc}-{seg}): a new image needs grounders "
                                  "trained on a real encoder (make demo)")
            return scene
        if self._encoder is None or self._encoder[0] != (enc, workspace):
            from nsman.robot.trials import ENCODER_CFG  # the robot perceives new RGB-D with this config

            # segmentation=gt needs a ground-truth mask, which an upload lacks: depth segmentation instead
            cfg = {**ENCODER_CFG, "encoder": {"name": enc, "bf16": True},
                   "segmentation": {"name": "depth" if seg == "gt" else seg}}
            self._encoder = ((enc, workspace), SceneEncoder(cfg, workspace=workspace))
        perceived = self._encoder[1].encode(rgb, depth, camera, scene_id=scene.key)
        labels = np.zeros(rgb.shape[:2], np.uint8)
        for o, m in zip(perceived.objects, perceived.masks):
            labels[m] = o.id
        scene.mask, scene.neural = labels, perceived
        if not len(perceived):
            scene.neural_error = "no object found on the table (depth segmentation found nothing)"
        return scene

    # ------------------------------------------------------------------ the robot's table
    def _on_robot_thread(self, fn, *args):
        """``fn(*args)`` on the robot's own thread (the page's handlers run on a pool of threads, and MuJoCo's
        EGL context works only on the thread that created it)."""
        import threading

        if self._robot_thread is None:
            from concurrent.futures import ThreadPoolExecutor

            self._robot_thread = ThreadPoolExecutor(1, thread_name_prefix="nsman-robot")
        if threading.current_thread().name.startswith("nsman-robot"):
            return fn(*args)
        return self._robot_thread.submit(fn, *args).result()

    def _robot_env(self):
        """The one TabletopEnv, created on first use with the grounders' encoder config (as the robot's)."""
        if self._env is None:
            from nsman.robot.env import TabletopEnv
            from nsman.robot.trials import ENCODER_CFG

            enc, seg = self.feature_source or ("none", "depth")
            if enc == "synthetic":  # synthetic features cannot be computed from pixels: geometry only
                enc = "none"
            cfg = {**ENCODER_CFG, "encoder": {"name": enc, "bf16": True},
                   "segmentation": {"name": "depth" if seg == "gt" else seg}}
            self._env = TabletopEnv(encoder_cfg=cfg)
        return self._env

    def _reset_table(self, seed: int, mode: str):
        """Reset the robot's table to (seed, mode) and perceive it: (perceived, rgb, env)."""
        env = self._robot_env()
        env.reset(seed=seed, options={"scene": mode, "work_pose": False})
        perceived, rgb, _ = env.perceive(scene_id=f"robot/{mode}_{seed}")
        self._env_at = (seed, mode)
        return perceived, rgb, env

    def robot_scene(self, seed: int | float | str | None, mode: str = "scattered") -> Scene:
        """The robot's table for ``seed`` / ``mode``, reset and perceived by the robot. Raises ValueError."""

        try:
            seed = int(seed)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ValueError(f"the robot table's seed must be a whole number, got {seed!r}") from None
        if seed < 0:
            raise ValueError(f"the robot table's seed must be >= 0, got {seed}")
        if mode not in ROBOT_MODES:
            raise ValueError(f"the robot table is {' or '.join(ROBOT_MODES)}, not {mode!r}")
        return self._on_robot_thread(self._robot_scene, seed, mode)

    def _robot_scene(self, seed: int, mode: str) -> Scene:
        from nsman.robot.trials import detection_to_gt

        perceived, rgb, env = self._reset_table(seed, mode)
        labels = np.zeros(rgb.shape[:2], np.uint8)
        for o, m in zip(perceived.objects, perceived.masks):
            labels[m] = o.id
        key = f"robot/{mode}_{seed}"
        cam, ws = env.world.camera, env.world.workspace
        gt = env.gt
        d2g = detection_to_gt(perceived, gt.mask, gt.scene.ids)
        robot = RobotTable(seed, mode, perceived, {g: d for d, g in d2g.items()},
                           Scene(key, rgb, gt.mask, gt.scene, camera=cam, workspace=ws))
        scene = Scene(key, rgb, labels, None, camera=cam, workspace=ws, robot=robot)
        if self.model is None:
            scene.neural_error = self.grounders_error or self.parser_error
        elif self.feature_source[0] == "synthetic":
            enc, seg = self.feature_source
            scene.neural_error = (f"these grounders read synthetic features ({enc}-{seg}): the robot's camera image needs "
                                  "grounders trained on a real encoder (make demo); GT perception works")
        elif not len(perceived):
            scene.neural_error = "the robot detected no object on its table"
        else:
            scene.neural = perceived
        return scene

    def run_on_robot(self, scene: Scene | None, action, text: str = "", program: str = "",
                     out_dir: str | Path | None = None) -> RobotRun:
        """Execute ``action`` (an ActionRequest in the robot's detection ids) on ``scene``'s robot table with a
        VideoRecorder on the controller's step hook; the GIF goes to ``out_dir`` (a new temporary folder by
        default). Never raises."""
        try:
            return self._on_robot_thread(self._run_on_robot, scene, action, text, program, out_dir)
        except Exception as e:  # noqa: BLE001 - the page shows a message, the console the traceback
            _log(e)
            self._env_at = None
            return RobotRun(False, f"⚠ internal error on the robot: {_say(e)}")

    def _run_on_robot(self, scene, action, text, program, out_dir) -> RobotRun:
        import tempfile
        import time
        from types import SimpleNamespace

        from nsman.robot.video import VideoRecorder

        if scene is None or scene.robot is None:
            return RobotRun(False, "⚠ " + ROBOT_NOTE)
        if action is None or getattr(action, "action", None) not in ("grasp", "pick_and_place", "sort"):
            return RobotRun(False, "⚠ no action to run: ask for one first (pick up / put ... / sort ...)")
        t0 = time.time()
        rt = scene.robot
        perceived, env = rt.perceived, self._robot_env()
        if self._env_at != (rt.seed, rt.mode):  # the table was acted on or another one loaded: the same table again
            again, _, env = self._reset_table(rt.seed, rt.mode)
            if len(again) != len(perceived):
                return RobotRun(False, f"⚠ the robot table {scene.key} perceived differently after a reset: load it again")
            perceived = again
            rt.perceived = again
        self._env_at = None  # the run moves objects
        rec = VideoRecorder()
        caption = SimpleNamespace(text=text or str(action.to_json()))
        rec.still(scene.rgb, caption.text, program, "the robot's view (perceived)", n=5)
        env.controller.on_step = lambda: rec(env.world, env.skills, caption, program)
        sim0 = env.controller.sim_time
        try:
            out = env.execute(action, perceived)
        finally:
            env.controller.on_step = None
        ok = bool(out.ok)
        end = f"done: {'success' if ok else 'failed at ' + out.stage}"
        rec.still(env.world.frame(rec.camera), caption.text, program, end, n=8)
        folder = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="nsman-app-robot-"))
        path = rec.save(folder / f"{rt.mode}_{rt.seed}_{action.action}_{int(time.time() * 1000) % 10**8}.gif")
        wall = time.time() - t0
        sim = env.controller.sim_time - sim0
        what = f"{action.action}({', '.join(str(t) for t in action.targets)}{', ' + action.relation if action.relation else ''})"
        if ok:
            msg = f"✓ success: {what} on {scene.key} ({sim:.1f} s simulated, {wall:.1f} s here)"
        else:
            msg = f"✗ the robot failed: {what} stopped at **{out.stage}**" + (f": {out.message}" if out.message else "")
        return RobotRun(ok, msg, str(path), len(rec.frames), wall)

    # ------------------------------------------------------------------ answering
    def ask(self, scene: Scene | None, text: str, gt_perception: bool = False) -> View:
        """Parse and execute ``text`` on ``scene``; never raises."""
        backend = GT_BACKEND if gt_perception else "neural grounders"
        try:
            return self._ask(scene, text, gt_perception, backend)
        except Exception as e:  # noqa: BLE001 - the page shows a message, the console the traceback
            _log(e)
            return message_view(f"⚠ internal error: {_say(e)}", backend)

    def _ask(self, scene: Scene | None, text: str, gt_perception: bool, backend: str) -> View:
        from nsman.interact import Dialogue

        if self.parser_error:
            return message_view(f"⚠ {self.parser_error}", backend)
        if scene is None:
            return message_view("⚠ pick a scene (or drop in RGB + depth PNGs) first", backend)
        if not (text or "").strip():
            return message_view("⚠ type a question or an instruction first", backend)
        robot = scene.robot
        if gt_perception and robot is not None:
            if robot.gt_view is None:
                return message_view("⚠ no ground-truth scene graph of this robot table", backend)
            scene = robot.gt_view  # the simulator's ground truth: its mask draws the steps, its graph names objects
        if gt_perception:
            if scene.gt is None:
                return message_view("⚠ GT perception needs a dataset scene (its scene.json); an uploaded image has "
                                    "only the neural backend's detections", backend)
            model, where = self.symbolic, scene.gt
        else:
            if scene.neural is None:
                return message_view(f"⚠ {scene.neural_error or 'no detections for the neural backend'}"
                                    + ("; GT perception still works" if scene.gt is not None else ""), backend)
            model, where = self.model, scene.neural
        r = model.answer(where, text.strip())
        if scene.gt is not None:
            r.scene = scene.gt  # name the (matched) objects by their ground-truth instance, as make demo does
        view = View(ok=r.ok, message="", kind=r.kind, words=list(r.words), tags=list(r.tags),
                    program="" if r.program is None else str(r.program), trace=r.format(), backend=backend)
        if r.execution is not None:
            view.steps = self.step_images(scene, r.execution)
        if r.ok:
            view.message = _answer_line(r, scene.names)
            if r.kind == "action":
                view.note, view.action = _robot_action(robot, r.action, gt_perception)
                view.query = text.strip()
            return view
        # the explained failure: what the repair dialogue says back (Fig. 11)
        dialogue = Dialogue(model, where)
        turn = dialogue.say(text.strip())
        view.message = turn.text if turn.kind in ("question", "failure") else r.message
        if turn.kind == "failure" and r.message not in view.message:
            view.message += f" ({r.message})"
        if turn.kind == "question":
            view.dialogue = dialogue
        return view

    def reply(self, scene: Scene | None, dialogue, text: str, backend: str = "") -> View:
        """The user's answer to the dialogue's question: the repaired program executed (or the next question)."""
        try:
            if dialogue is None or dialogue.pending is None:
                return message_view("⚠ nothing to answer: when a step fails the system asks back, and the answer goes here",
                                    backend)
            if not (text or "").strip():
                return message_view("⚠ type an answer to the question (a colour, material, category or location)", backend)
            turn = dialogue.say(text.strip())
            kind = {"done": "action", "answer": "answer"}.get(turn.kind, "failure")
            view = View(ok=turn.kind in ("done", "answer"), message=turn.text, kind=kind,
                        program="" if turn.program is None else str(turn.program), backend=backend)
            result = turn.result
            if result is None and turn.program is not None:  # asked again: show where the repaired program fails
                result, _, _ = dialogue.model.execute(turn.program, dialogue.scene)
            if result is not None and scene is not None:
                view.steps = self.step_images(scene, result)
                view.trace = f"(repaired) program:  {turn.program}\n" + result.format_trace(scene.gt)
            if turn.kind == "question":
                view.dialogue = dialogue
            if turn.kind == "done":
                robot = scene.robot if scene is not None else None
                view.note, view.action = _robot_action(robot, turn.action, backend == GT_BACKEND)
                view.query = text.strip() if view.action is None else _caption(dialogue, text)
            return view
        except Exception as e:  # noqa: BLE001 - the page shows a message, the console the traceback
            _log(e)
            return message_view(f"⚠ internal error: {_say(e)}", backend)

    # ------------------------------------------------------------------ drawing
    def step_images(self, scene: Scene, execution) -> list[tuple[np.ndarray, str]]:
        """One image per executed step (and one for a failure): the objects it is about, masked and boxed."""
        out = []
        for p in trace_panels(execution, scene.names):
            img = draw_objects(scene, p.ids, FAIL_COLOUR if p.failed else MASK_COLOUR)
            out.append((titled(img, p.title, p.value, p.colour), f"{p.title} → {p.value}"))
        return out


def titled(img: np.ndarray, title: str, value: str, colour: str = "#1f5fbf", lines: int = 3) -> np.ndarray:
    """``img`` with the step above it (in its Fig. 12 colour) and its value below, wrapped: uint8 RGB."""
    import textwrap

    from PIL import Image, ImageDraw, ImageFont

    w, h = img.shape[1], img.shape[0]
    big, small = ImageFont.load_default(size=24), ImageFont.load_default(size=19)
    text = textwrap.wrap(value, max(20, w // 10), max_lines=lines, placeholder=" ...")
    head, line = 34, 23
    canvas = Image.new("RGB", (w, head + h + 8 + line * len(text)), "white")
    canvas.paste(Image.fromarray(img), (0, head))
    d = ImageDraw.Draw(canvas)
    d.text((6, 5), title, fill=colour, font=big)
    for k, t in enumerate(text):
        d.text((6, head + h + 4 + k * line), t, fill="#222222", font=small)
    return np.asarray(canvas)


def draw_objects(scene: Scene, ids, colour=MASK_COLOUR, width: int = STEP_WIDTH) -> np.ndarray:
    """The RGB image darkened, ``ids`` tinted with their mask, outlined and boxed with their id: uint8 RGB."""
    import cv2

    mask = scene.mask if scene.mask is not None else np.zeros(scene.rgb.shape[:2], np.uint8)
    ids = [int(i) for i in ids]
    drawn = [i for i in ids if 0 < i <= np.iinfo(mask.dtype).max]  # an unmatched detection (id 1000 + row) has no mask
    img = (overlay(scene.rgb, mask, drawn, colour) * 255).round().astype(np.uint8)
    s = width / img.shape[1]
    img = cv2.resize(img, (width, round(img.shape[0] * s)), interpolation=cv2.INTER_NEAREST)
    big = cv2.resize(mask, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_NEAREST)
    c = tuple(int(255 * v) for v in colour)
    for i in ids:
        sel = big == i if i in drawn else None
        if sel is not None and sel.any():
            contours, _ = cv2.findContours(sel.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(img, contours, -1, c, 1)
            ys, xs = np.nonzero(sel)
            box = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
        else:
            box = _box2d(scene, i)
            if box is None:
                continue
            box = tuple(v * s for v in box)
        x0, y0, x1, y1 = (int(round(v)) for v in box)
        cv2.rectangle(img, (x0, y0), (x1, y1), c, 1)
        label = str(i)
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        ty = max(y0, th + 4)
        cv2.rectangle(img, (x0, ty - th - 4), (x0 + tw + 4, ty), c, -1)
        cv2.putText(img, label, (x0 + 2, ty - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def _read_upload(path: str | Path, kind: str) -> np.ndarray:
    """read_image, its error naming the file as the user dropped it in (not the server's temporary copy)."""
    from nsman.scene.dataset import ImageError, read_image

    try:
        return read_image(path, kind)
    except ImageError as e:
        raise ImageError(str(e).replace(str(path), Path(path).name)) from None


def _box2d(scene: Scene, oid: int) -> tuple[float, float, float, float] | None:
    """An object's image box where its mask has no pixels: its 2D box, else its 3D box projected."""
    graph = scene.gt if scene.gt is not None and oid in scene.gt.index_of else None
    obj = graph.objects[graph.index_of[oid]] if graph is not None else None
    if obj is not None and obj.bbox2d is not None:
        return tuple(float(v) for v in obj.bbox2d)
    box = _neural_box(scene, oid)
    if box is None or scene.camera is None:
        return None
    (x, y, z), (lx, ly, lz) = scene.workspace.metric_box(box)
    corners = np.array([[x + sx * lx / 2, y + sy * ly / 2, z + sz * lz / 2]
                        for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    uv, depth = scene.camera.project(corners)
    if (depth <= 0).any():
        return None
    h, w = scene.rgb.shape[:2]
    u0, v0 = np.clip(uv.min(0), 0, [w, h])
    u1, v1 = np.clip(uv.max(0), 0, [w, h])
    return (float(u0), float(v0), float(u1), float(v1)) if u1 > u0 and v1 > v0 else None


def _neural_box(scene: Scene, oid: int):
    """The normalised 3D box of detection ``oid`` in the neural input (a SceneFeatures row or a PerceivedScene)."""
    n = scene.neural
    if n is None:
        return None
    if isinstance(n, SceneGraph):
        return n.objects[n.index_of[oid]].box if oid in n.index_of else None
    from nsman.data.features import detection_scene

    g = detection_scene(n)
    return g.objects[g.index_of[oid]].box if oid in g.index_of else None


def _answer_line(r, names: dict[int, str]) -> str:
    """The answer as the page says it: a value, the objects (id and instance), or the action and its targets."""
    def obj(i: int) -> str:
        return f"{i} ({names[i]})" if i in names else str(i)

    if r.kind == "action":
        a = r.action
        rel = f", {a.relation}" if a.relation else ""
        return f"{a.action}({', '.join(obj(int(i)) for i in a.targets)}{rel})"
    if r.kind == "object":
        ids = r.answer if isinstance(r.answer, list) else [r.answer]
        return f"object{'s' if len(ids) != 1 else ''} " + (", ".join(obj(int(i)) for i in ids) or "(none)")
    return str(r.answer)


def _robot_action(robot: RobotTable | None, action, gt: bool):
    """(note, ActionRequest in detection ids or None): what the page says under an action, and what the robot runs."""
    from nsman.dsl.executor import ActionRequest

    if robot is None or action is None:
        return ROBOT_NOTE, None
    if gt:  # ground-truth ids: the robot acts on its detections of those objects
        missing = [int(t) for t in action.targets if int(t) not in robot.gt_to_det]
        if missing:
            return (f"The robot did not detect ground-truth object{'s' if len(missing) > 1 else ''} "
                    f"{', '.join(map(str, missing))}: it cannot act on {'them' if len(missing) > 1 else 'it'}."), None
        mapped = tuple(robot.gt_to_det[int(t)] for t in action.targets)
        return (ROBOT_RUN_NOTE + f" (ground-truth ids {', '.join(str(int(t)) for t in action.targets)} are the robot's "
                f"detections {', '.join(map(str, mapped))})"), ActionRequest(action.action, mapped, action.relation)
    return ROBOT_RUN_NOTE, ActionRequest(action.action, tuple(int(t) for t in action.targets), action.relation)


def _caption(dialogue, reply: str) -> str:
    """The instruction and the user's answer, for a repaired action's video caption."""
    said = [t for who, t in getattr(dialogue, "history", []) if who == "user"]
    return f"{said[0]} / {reply.strip()}" if said else reply.strip()


__all__ = ["ROBOT_MODES", "Reasoner", "RobotRun", "RobotTable", "Scene", "View", "draw_objects", "message_view"]
