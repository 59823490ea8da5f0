"""World tests render headless: MuJoCo must see MUJOCO_GL before its first import."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
