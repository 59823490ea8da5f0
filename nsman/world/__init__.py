"""Simulated tabletop world: procedural assets, MuJoCo renderer, grasp annotation, dataset generation.

MuJoCo picks its OpenGL backend when it is first imported, so the headless default (EGL) is set
here, before anything in this package imports it; set ``MUJOCO_GL=osmesa`` to use OSMesa instead.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
