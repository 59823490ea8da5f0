"""Trial videos: MuJoCo frames of the robot camera with the instruction, the program and the
running motion primitive drawn on them; written as a GIF (imageio) or MP4 (if an ffmpeg plugin is there)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np


def side_camera():
    """A free camera looking at the table from the front-left, so the arm does not hide the scene."""
    import mujoco

    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.1, 0.3, 0.05]
    cam.distance, cam.azimuth, cam.elevation = 1.45, -60.0, -38.0
    return cam


class VideoRecorder:
    """Frames every ``every`` control periods (20 ms each) from the side camera (``camera=None``: the
    robot's own camera), captioned with the instruction, the program and the running step."""

    def __init__(self, every: int = 10, scale: int = 1, max_frames: int = 300, camera="side"):
        self.every, self.scale, self.max_frames = every, scale, max_frames
        self.camera = side_camera() if camera == "side" else camera
        self.frames: list[np.ndarray] = []
        self._n = 0

    def __call__(self, world, skills, instr, program) -> None:
        self._n += 1
        if self._n % self.every or len(self.frames) >= self.max_frames:
            return
        self.frames.append(annotate(world.frame(self.camera), instr.text, program, skills.phase, self.scale))

    def still(self, img: np.ndarray, text: str, program: str | None, phase: str, n: int = 6) -> None:
        f = annotate(img, text, program, phase, self.scale)
        self.frames.extend([f] * n)

    def save(self, path: str | Path, fps: int = 10) -> Path:
        import imageio.v2 as iio

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".gif":
            iio.mimsave(path, self.frames, duration=1.0 / fps, loop=0)
        else:
            iio.mimsave(path, self.frames, fps=fps)
        return path


def annotate(img: np.ndarray, text: str, program: str | None, phase: str, scale: int = 2) -> np.ndarray:
    """The frame enlarged ``scale`` times with a caption band: instruction, program, current step."""
    import cv2

    h, w = img.shape[:2]
    big = cv2.resize(img, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    chars = int(w * scale / 5.2)
    lines = textwrap.wrap(text, chars) + textwrap.wrap(f"program: {program or '(none)'}", chars)
    band = np.full((11 * (len(lines) + 1) + 8, w * scale, 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(band, line, (4, 12 + 11 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (20, 20, 20), 1, cv2.LINE_AA)
    cv2.putText(band, f"step: {phase}", (4, 12 + 11 * len(lines)), cv2.FONT_HERSHEY_SIMPLEX, 0.33, (180, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([big, band], 0)
