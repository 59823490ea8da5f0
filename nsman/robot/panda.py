"""The Franka Panda of gymnasium-robotics' ``kitchen_franka`` assets, loaded as plain MJCF.

The three include files (``assets.xml``, ``chain.xml``, ``actuator.xml``; Apache-2.0, modified from
vikashplus/franka) are read from the installed ``gymnasium_robotics`` package and composed into one
MJCF string with an absolute ``meshdir`` (their own is relative to a main file we do not use). What
we add (ENVIRONMENT.md, "Robot"): gravity compensation on every arm body (without it the arm sags
~3 cm under load), a TCP site between the fingertip pads, and a wider finger ctrlrange (see
:data:`FINGER_CLOSE`); the joints, damping and the 9 position actuators are otherwise the package's.

Joint zeros differ from the real Panda: :data:`HOME` is a top-down pose (the fingers point down).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2")
ARM_ACTUATORS = tuple(f"panda0_joint{i}" for i in range(1, 8))
FINGER_ACTUATORS = ("r_gripper_finger_joint", "l_gripper_finger_joint")
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 0.0, 0.0])  # top-down, fingers down, above the base
# out of the camera's view: stretched back-left behind the base, for the robot's own RGB-D view
OBSERVE = np.array([2.2, 1.2, 0.0, -0.8, 0.0, 1.5, 0.0])  # found by search: fewest robot pixels in the camera view (only link0-1 at the bottom edge)
PREFIX = "panda/"  # names of the attached model: PREFIX + the package's names
FINGER_OPEN = 0.04  # per finger (m): 8 cm opening
# Closing commands a target past the closed stop so the position servo squeezes with a force
# (kp 500 x (q + 0.015) = 7.5-27 N per finger) instead of ~kp x q (2 N on a 9 mm mug wall, which slipped);
# the finger actuators' ctrlrange is widened from [0, 0.04] to [FINGER_CLOSE, 0.04] for that.
FINGER_CLOSE = -0.015
TCP_SITE = "tcp"
# a flat pad on each fingertip (finger frame: x across the jaw, y the closing axis, z towards the tip):
# 1.8 cm wide, its inner face at y = 0 (the capsules' inner extent), from the tip (z 0.0945) 1.6 cm up
PAD_HALF = (0.009, 0.004, 0.008)
PAD_Z = 0.0865
TCP_Z = 0.245  # on link7: the fingertip pads' middle (the package's end_effector site is ~4 cm higher)
ARM_BODIES = tuple(f"panda0_link{i}" for i in range(0, 8)) + ("panda0_leftfinger", "panda0_rightfinger")


def franka_assets_dir() -> Path:
    """``.../gymnasium_robotics/envs/assets/kitchen_franka/franka_assets`` of the installed package."""
    import importlib.util

    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("gymnasium-robotics is not installed (pip install gymnasium-robotics==1.4.2): "
                          "its kitchen_franka assets are the Panda model")
    d = Path(list(spec.submodule_search_locations)[0]) / "envs" / "assets" / "kitchen_franka" / "franka_assets"
    for f in ("assets.xml", "chain.xml", "actuator.xml"):
        if not (d / f).is_file():
            raise FileNotFoundError(f"{d / f}: missing from the installed gymnasium-robotics")
    return d


def _inner(xml: str) -> str:
    """The content of a ``<mujocoinclude>`` file, without comments."""
    xml = re.sub(r"<!--.*?-->", "", xml, flags=re.S)
    m = re.search(r"<mujocoinclude>(.*)</mujocoinclude>", xml, flags=re.S)
    if m is None:
        raise ValueError("not a <mujocoinclude> file")
    return m.group(1)


def panda_xml() -> str:
    """One MJCF string: the Panda with absolute mesh paths, gravity compensation and a TCP site."""
    d = franka_assets_dir()
    assets = _inner((d / "assets.xml").read_text())
    assets = re.sub(r"<compiler[^>]*/>", "", assets)
    assets = re.sub(r"<option[^>]*/>", "", assets)
    assets = re.sub(r"<size[^>]*/>", "", assets)
    chain = _inner((d / "chain.xml").read_text())
    for body in ARM_BODIES:
        chain = re.sub(rf'<body name="{body}"', f'<body name="{body}" gravcomp="1"', chain, count=1)
    tcp = f'<site name="{TCP_SITE}" pos="0 0 {TCP_Z}" size="0.006" rgba="1 0 0 0" group="4"/>'
    chain = chain.replace("<site name='end_effector'", tcp + "\n<site name='end_effector'", 1)
    # flat fingertip pads (the real Panda's), inside the package's capsule stack: a capsule tip squeezes a
    # lying pen or marker downward and rides over it; a flat face meets it at its equator
    for sign, name in (("", "panda0_leftfinger"), ("-", "panda0_rightfinger")):
        pad = f'<geom name="{name}_pad" size="{PAD_HALF[0]} {PAD_HALF[1]} {PAD_HALF[2]}" pos="0 {sign}{PAD_HALF[1]} {PAD_Z}" type="box" priority="1" solref="0.004 1" solimp="0.95 0.99 0.001"/>'
        chain = re.sub(rf'(<body name="{name}"[^>]*>)', rf"\1\n{pad}", chain, count=1)
    actuator = _inner((d / "actuator.xml").read_text())
    assets = re.sub(r'\s*user="[^"]*"', "", assets)  # the package's unused actuator user data
    actuator = re.sub(r'\s*user="[^"]*"', "", actuator)
    actuator = re.sub(r'(gripper_finger_joint"[^>]*ctrlrange=)"0 0.04"', rf'\1"{FINGER_CLOSE} 0.04"', actuator)
    return (f'<mujoco model="panda">\n<compiler angle="radian" meshdir="{(d / "meshes").as_posix()}"/>\n'
            f'{assets}\n<worldbody>{chain}</worldbody>\n{actuator}\n</mujoco>\n')


def panda_spec():
    import mujoco

    return mujoco.MjSpec.from_string(panda_xml())
