"""The manipulation half: a simulated Panda on the dataset's MuJoCo world executing NS-MAN's
``grasp`` / ``pick_and_place[rel]`` / ``sort`` action requests from its own RGB-D perception.

- :mod:`~nsman.robot.panda`: the gymnasium-robotics Panda assets as plain MJCF (+ gravcomp, TCP site);
- :mod:`~nsman.robot.world`: the Panda beside the :mod:`nsman.world` table, camera and objects, plus a container;
- :mod:`~nsman.robot.control`: mink differential IK (DLS fallback), Cartesian moves, gripper;
- :mod:`~nsman.robot.skills`: pick / place / sort on a perceived scene (collision-aware heights);
- :mod:`~nsman.robot.checks`: physical outcome checks (lift and hold, relations, container);
- :mod:`~nsman.robot.env`: ``gymnasium.Env`` ``NSMAN/Tabletop-v0``;
- :mod:`~nsman.robot.trials`: the paper's trials (Tables 5 and 6) with failure attribution;
- :mod:`~nsman.robot.freeform`: our free-form instruction set.

The instructions come from the question engine (:mod:`nsman.questions.manipulation`); the parser's
fine-tune on them is a training stage (``python train.py stage=parser_manip``, after
``python scripts/manip_pairs.py``).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
