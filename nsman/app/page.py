"""The Gradio page over a :class:`~nsman.app.reasoning.Reasoner`: scene, query, tags, program, steps, answer.

Left: a dataset scene (split + scene id) or an uploaded RGB + depth pair, and its RGB image. Right:
the query (typed, or one of the dataset's questions about the scene), the "GT perception" toggle,
then the answer or the explained failure (when the dialogue asks back, a reply box: its answer repairs
the program, Fig. 11), the concept tags and the program. Below: one image per
executed step with the objects it outputs masked and boxed (Fig. 12), and the full text trace. A third
scene source is the robot's simulated table (a seed, scattered / crowded): an action asked there gets a
"Run on the robot" button (``#robot-run``) that executes it and shows the trial video (``#robot-video``)
and the outcome (``#robot-outcome``).

Every handler returns what the page shows; a problem is a message in the page (``#answer``,
``#scene-message``), never a traceback (the console gets that). Element ids (``#query``, ``#run``,
``#program``, ``#steps``, ``#answer``, ...) are what the browser test drives.
"""

from __future__ import annotations

import os
from typing import Any

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")  # local only: no telemetry, no version check

import gradio as gr  # noqa: E402

from nsman.app.reasoning import GT_BACKEND, ROBOT_MODES, Reasoner, Scene, View, _log, _say  # noqa: E402
from nsman.eval.trace_figure import TAG_COLOURS  # noqa: E402

TITLE = "NS-MAN: language-guided reasoning, step by step"
TAG_NAMES = {"CAT": "category", "COL": "colour", "MAT": "material", "REL": "relation", "LOC": "location",
             "HREL": "hyper-relation"}
CSS = """
#answer { font-size: 1.15em; min-height: 2.2em; }
#status, #scene-message { font-size: 0.9em; opacity: 0.85; }
#steps .fixed-height { max-height: none; }
"""


def theme():
    """Gradio's default theme with system fonts: nothing is fetched from the internet."""
    return gr.themes.Default(font=["ui-sans-serif", "system-ui", "sans-serif"],
                             font_mono=["ui-monospace", "SFMono-Regular", "monospace"])


def _answer_markdown(view: View) -> str:
    if not view.ok:
        text = view.message if view.message.startswith("⚠") else f"**Cannot answer:** {view.message}"
    elif view.kind == "action":
        text = f"**Action:** {view.message}"
    else:
        text = f"**Answer:** {view.message}"
    extra = [s for s in (view.note, f"_backend: {view.backend}_" if view.backend else "") if s]
    return "\n\n".join([text, *extra])


def build(reasoner: Reasoner) -> gr.Blocks:
    """The page; ``build(r).launch(...)`` (or :func:`launch`) serves it."""
    splits = reasoner.splits()
    split0 = splits[0] if splits else None
    ids0 = reasoner.scene_ids(split0) if split0 else []
    no_data = "" if splits else f"⚠ no scenes with an RGB image under {reasoner.data_dir}/scenes (pick --data)"

    def load_dataset_scene(split: str | None, sid: str | None):
        try:
            scene = reasoner.dataset_scene(split, sid)
        except Exception as e:  # noqa: BLE001 - shown in the page
            if not isinstance(e, (OSError, ValueError)):
                _log(e)
            return (None, None, f"⚠ {_say(e)}", gr.update(choices=[], value=None), None, gr.update(visible=False),
                    *no_robot)
        qs = reasoner.questions(split, sid)
        return (scene, scene.rgb, _scene_line(scene), gr.update(choices=qs, value=None), None, gr.update(visible=False),
                *no_robot)

    def load_upload(rgb_path: str | None, depth_path: str | None):
        try:
            scene = reasoner.uploaded_scene(rgb_path, depth_path)
        except Exception as e:  # noqa: BLE001 - shown in the page
            if not isinstance(e, (OSError, ValueError)):
                _log(e)
            return (gr.skip(), gr.skip(), f"⚠ the uploaded images: {_say(e)}", *[gr.skip()] * 7)
        return (scene, scene.rgb, _scene_line(scene), gr.update(choices=[], value=None), None, gr.update(visible=False),
                *no_robot)

    def load_robot(seed, mode: str | None):
        try:
            scene = reasoner.robot_scene(seed, mode or "scattered")
        except Exception as e:  # noqa: BLE001 - shown in the page
            if not isinstance(e, (OSError, ValueError)):
                _log(e)
            return (gr.skip(), gr.skip(), f"⚠ the robot table: {_say(e)}", *[gr.skip()] * 7)
        line = _scene_line(scene) + " (the robot's camera; ids = its detections)"
        return scene, scene.rgb, line, gr.update(choices=[], value=None), None, gr.update(visible=False), *no_robot

    def run_robot(scene: Scene | None, pending):
        action, text, prog = pending if pending else (None, "", "")
        out = reasoner.run_on_robot(scene, action, text, prog)
        return out.video, out.message + (f" ({out.frames} frames)" if out.video else "")

    def change_split(split: str | None):
        ids = reasoner.scene_ids(split) if split else []
        return gr.update(choices=ids, value=ids[0] if ids else None)

    def show(view: View, words=None):
        steps = [img for img, _ in view.steps]  # each image carries its step and value (a caption would cover them)
        if words is None:
            words = [(w + " ", TAG_NAMES.get(k, k) if k else None) for w, k in view.highlighted]
        pending = (view.action, view.query, view.program) if view.action is not None else None
        return (_answer_markdown(view), words, view.program, steps, view.trace, view.dialogue,
                gr.update(visible=view.dialogue is not None), "", pending, gr.update(visible=pending is not None))

    def run(scene: Scene | None, text: str, gt: bool):
        return show(reasoner.ask(scene, text, gt))

    def answer_back(scene: Scene | None, dialogue, text: str, gt: bool):
        backend = GT_BACKEND if gt else "neural grounders"
        return show(reasoner.reply(scene, dialogue, text, backend), words=gr.skip())

    with gr.Blocks(title="NS-MAN demo") as demo:
        gr.Markdown(f"## {TITLE}")
        gr.Markdown(reasoner.status + (f"\n\n{no_data}" if no_data else ""), elem_id="status")
        scene_state = gr.State(None)
        dialogue_state = gr.State(None)  # the repair dialogue while it waits for the user's answer
        action_state = gr.State(None)  # (ActionRequest, instruction, program) the robot can run
        with gr.Row():
            with gr.Column(scale=2):
                with gr.Row():
                    split = gr.Dropdown(choices=splits, value=split0, label="split", elem_id="split")
                    sid = gr.Dropdown(choices=ids0, value=ids0[0] if ids0 else None, label="scene", elem_id="scene")
                image = gr.Image(label="scene (RGB)", type="numpy", interactive=False, elem_id="scene-image",
                                 buttons=[])
                scene_msg = gr.Markdown(elem_id="scene-message")
                with gr.Accordion("... or drop in an RGB + depth PNG pair (the dataset camera's format)", open=False):
                    with gr.Row():
                        rgb_file = gr.File(label="RGB (8-bit PNG)", file_types=[".png"], type="filepath", elem_id="rgb-file")
                        depth_file = gr.File(label="depth (16-bit PNG, mm)", file_types=[".png"], type="filepath",
                                             elem_id="depth-file")
                    use_upload = gr.Button("perceive these images", elem_id="use-upload")
                with gr.Accordion("... or the robot's own simulated table (actions run there, with a video)", open=False):
                    with gr.Row():
                        robot_seed = gr.Number(value=0, precision=0, minimum=0, label="seed", elem_id="robot-seed")
                        robot_mode = gr.Radio(list(ROBOT_MODES), value=ROBOT_MODES[0], label="table",
                                              elem_id="robot-mode")
                    use_robot = gr.Button("reset and perceive the robot table", elem_id="use-robot")
                    gr.Markdown("GT perception there uses the simulator's ground-truth scene graph (ids are its "
                                "objects'; an action's targets are mapped to the robot's detections).")
            with gr.Column(scale=3):
                query = gr.Textbox(label="question or instruction", elem_id="query", lines=1, max_lines=3,
                                   placeholder="e.g. How many cups are to the left of the pepsi?  /  Pick up the red mug.")
                examples = gr.Dropdown(choices=[], value=None, label="or pick one of the dataset's questions about this scene",
                                       elem_id="examples", allow_custom_value=False)
                with gr.Row():
                    gt = gr.Checkbox(label="GT perception (symbolic backend on the ground-truth scene graph)",
                                     value=False, elem_id="gt-perception")
                    go = gr.Button("Run", variant="primary", elem_id="run")
                answer = gr.Markdown(elem_id="answer")
                with gr.Row(visible=False) as reply_row:
                    reply = gr.Textbox(label="answer the question (repair dialogue)", elem_id="reply", scale=4,
                                       placeholder="e.g. the red one / the leftmost / the coca-cola")
                    reply_go = gr.Button("Reply", elem_id="reply-run", scale=1)
                tags = gr.HighlightedText(label="concept tags (IOB tagger)", elem_id="tags", show_legend=True,
                                          color_map={TAG_NAMES[k]: v for k, v in TAG_COLOURS.items() if k})
                program = gr.Textbox(label="program", elem_id="program", interactive=False, lines=2)
                with gr.Column(visible=False) as robot_col:
                    robot_go = gr.Button("Run on the robot", variant="secondary", elem_id="robot-run")
                robot_outcome = gr.Markdown(elem_id="robot-outcome")
                robot_video = gr.Image(label="the robot's trial (simulated)", type="filepath", interactive=False,
                                       elem_id="robot-video", buttons=[])
        steps = gr.Gallery(label="executed steps: the objects each step outputs", elem_id="steps", columns=4,
                           object_fit="contain", height="auto", format="png", allow_preview=True)
        with gr.Accordion("full trace", open=False):
            trace = gr.Code(label="trace", elem_id="trace", language=None, interactive=False)

        no_robot = (None, gr.update(visible=False), None, "")  # a new scene: no action pending, no video
        # a new scene ends a dialogue and a pending action
        scene_out = [scene_state, image, scene_msg, examples, dialogue_state, reply_row,
                     action_state, robot_col, robot_video, robot_outcome]
        split.change(change_split, split, sid)
        sid.change(load_dataset_scene, [split, sid], scene_out)
        demo.load(load_dataset_scene, [split, sid], scene_out)
        use_upload.click(load_upload, [rgb_file, depth_file], scene_out)
        use_robot.click(load_robot, [robot_seed, robot_mode], scene_out)
        robot_go.click(run_robot, [scene_state, action_state], [robot_video, robot_outcome])
        examples.input(lambda q: q or gr.skip(), examples, query)
        outputs = [answer, tags, program, steps, trace, dialogue_state, reply_row, reply, action_state, robot_col]
        for event in (go.click, query.submit):
            event(run, [scene_state, query, gt], outputs)
        for event in (reply_go.click, reply.submit):
            event(answer_back, [scene_state, dialogue_state, reply, gt], outputs)
    return demo


def _scene_line(scene: Scene) -> str:
    line = scene.caption
    if scene.neural_error:
        line += f" (neural backend: ⚠ {scene.neural_error})"
    return line


def launch(demo: gr.Blocks, host: str = "127.0.0.1", port: int | None = 7860, block: bool = True, quiet: bool = False) -> Any:
    """Serve the page on ``host:port`` (local only, never shared); returns the local URL (after serving, when ``block``)."""
    demo.launch(server_name=host, server_port=port, share=False, prevent_thread_lock=True, ssr_mode=False,
                quiet=True, theme=theme(), css=CSS, footer_links=[], show_error=False)
    url = demo.local_url
    if not quiet:
        print(f"NS-MAN app: {url}  (local only; Ctrl+C stops it)", flush=True)
    if block:
        demo.block_thread()
    return url


__all__ = ["build", "launch", "theme"]
