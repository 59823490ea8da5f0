"""Physical skills on fixed scenes, perceived from the robot's own RGB-D (slow: seconds each)."""

from __future__ import annotations

import pytest

from nsman.robot import checks
from nsman.robot.control import ArmController
from nsman.robot.freeform import fixed_layout
from nsman.robot.skills import Skills
from nsman.robot.trials import attribute, detection_to_gt

pytestmark = pytest.mark.slow

SCENE = [("can_coke", 0.10, 0.40, 0.3), ("juice_apple", -0.18, 0.45, 1.2), ("apple", 0.25, 0.30, 0.0)]


def _setup(world, encoder, objects=SCENE):
    layout = fixed_layout(objects)
    gt = world.render(layout)
    rgb, depth = world.observe()
    perceived = encoder.encode(rgb, depth, world.camera)
    d2g = detection_to_gt(perceived, gt.mask, gt.scene.ids)
    g2d = {g: d for d, g in d2g.items()}
    assert len(g2d) == len(objects), "every object of the fixed scene is detected"
    c = ArmController(world)
    sk = Skills(c)
    sk.look(depth, world.camera)  # grasp candidates are checked against the robot's own view
    return gt, perceived, g2d, c, sk


def test_grasp_lifts_and_holds(world, encoder):
    gt, perceived, g2d, c, sk = _setup(world, encoder)
    mon = checks.LiftMonitor(world, "can_coke")
    c.on_step = mon.sample
    sk.to_work_pose()
    out = sk.grasp(perceived, g2d[1], hold=1.2)
    assert out.ok, out.message
    assert max(mon.samples) >= checks.LIFT
    assert mon.held_for(c.period) >= checks.HOLD
    # the other objects stayed where they were
    assert abs(world.object_pos(world.index["apple"])[2] - gt.scene.objects[2].pose[2]) < 0.01


def test_grasp_made_to_fail_is_attributed_to_grasping(world, encoder):
    gt, perceived, g2d, c, sk = _setup(world, encoder)
    b = world.body_ids[world.index["can_coke"]]
    saved = world.model.body_mass[b].copy(), world.model.body_inertia[b].copy()
    scale = 20.0 / saved[0]  # a 20 kg can: more than the fingers' friction can carry
    world.model.body_mass[b] *= scale
    world.model.body_inertia[b] *= scale
    try:
        mon = checks.LiftMonitor(world, "can_coke")
        c.on_step = mon.sample
        sk.to_work_pose()
        sk.grasp(perceived, g2d[1], hold=1.2)
        held = mon.held_for(c.period) >= checks.HOLD
    finally:
        world.model.body_mass[b], world.model.body_inertia[b] = saved
    assert not held
    gold = {"action": "grasp", "targets": [1], "relation": None}
    det = {"action": "grasp", "targets": [g2d[1]], "relation": None}
    assert attribute(gold, gold, det, {d: g for g, d in g2d.items()}, held)[0] == "grasping"


def test_pick_and_place_relation_holds(world, encoder):
    gt, perceived, g2d, c, sk = _setup(world, encoder)
    assert not checks.relation_holds(gt.scene, 1, 2, "left")  # the can starts right of the juice box
    sk.to_work_pose()
    out = sk.pick_and_place(perceived, g2d[1], g2d[2], "left")
    assert out.ok, out.message
    checks.settle(world, 0.5)
    after = checks.measure(world, gt.scene)
    assert checks.relation_holds(after, 1, 2, "left")
    assert checks.max_object_speed(world, gt.scene) < 0.05


def test_sort_fills_the_container(world, encoder):
    gt, perceived, g2d, c, sk = _setup(world, encoder)
    assert not any(checks.in_container(world, ["can_coke", "apple"]))
    sk.to_work_pose()
    out = sk.sort(perceived, [g2d[1], g2d[3]])
    assert out.ok, out.message
    checks.settle(world, 0.5)
    assert all(checks.in_container(world, ["can_coke", "apple"]))
    assert not checks.in_container(world, ["juice_apple"])[0]


def test_a_lying_pen_is_lifted_and_held(world, encoder):
    """A 12 mm pen: the flat fingertip pads hold it (the capsule tips alone squeezed it out)."""
    objects = [("pen_blue", 0.0, 0.33, 0.3), ("can_coke", -0.15, 0.45, 0.0), ("apple", 0.22, 0.40, 0.0)]
    gt, perceived, g2d, c, sk = _setup(world, encoder, objects)
    mon = checks.LiftMonitor(world, "pen_blue")
    c.on_step = mon.sample
    sk.to_work_pose()
    out = sk.grasp(perceived, g2d[1], hold=1.2)
    assert out.ok, out.message
    assert max(mon.samples) >= checks.LIFT and mon.held_for(c.period) >= checks.HOLD
