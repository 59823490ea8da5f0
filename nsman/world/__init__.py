"""Simulated tabletop world: procedural assets, MuJoCo renderer, grasp annotation, dataset generation.

Importing this package sets nothing: MuJoCo picks its OpenGL backend when it is first imported, and
:mod:`nsman.world.render` (the one module here that imports MuJoCo at the top) defaults
``MUJOCO_GL`` to the headless ``egl`` just before; set ``MUJOCO_GL=osmesa`` to use OSMesa instead.
"""
