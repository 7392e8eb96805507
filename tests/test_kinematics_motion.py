"""Quintic trajectories, collision checks, cup grasp and the consistency report."""

import numpy as np
import pinocchio as pin
import pytest

from kinematics.collision import CollisionScene, WorldObstacle
from kinematics.consistency import consistency_report, render_markdown, urdf_counts
from kinematics.base_pose import find_base_pose, propose_base_poses, search_base_pose
from kinematics.grasp import plan_grasp
from kinematics.grasp_poses import PALM_CLEARANCE_M, READY_CONFIGURATION, BasePose, GraspObject
from kinematics.robot import TiagoModel, world_T_base
from kinematics.trajectory import quintic_trajectory

TABLE = WorldObstacle("table1", pin.SE3(np.eye(3), np.array([1.0, 0.0, 0.36])), (0.6, 0.8, 0.72))
CUP = GraspObject("cup", 0.8, -0.1, 0.72, 0.0, (0.08, 0.08, 0.12))


@pytest.fixture(scope="module")
def robot():
    return TiagoModel()


def test_quintic_boundary_conditions_and_limits(robot):
    rng = np.random.default_rng(3)
    for _ in range(5):
        a, b = robot.random_configuration(rng), robot.random_configuration(rng)
        tr = quintic_trajectory(robot, a, b, rate_hz=100.0)
        assert np.allclose(tr.positions[0], a) and np.allclose(tr.positions[-1], b)
        assert np.allclose(tr.velocities[[0, -1]], 0.0) and np.allclose(tr.accelerations[[0, -1]], 0.0)
        assert np.all(tr.positions >= robot.limits.lower) and np.all(tr.positions <= robot.limits.upper)
        assert np.all(np.abs(tr.velocities) <= robot.limits.velocity * (1 + 1e-9))
        assert np.isclose(np.max(np.abs(tr.velocities) / robot.limits.velocity), 1.0, atol=0.01)
        steps = np.diff(tr.times)
        assert np.allclose(steps[:-1], 0.01) and 0 < steps[-1] <= 0.01 + 1e-12


def test_quintic_limit_endpoints(robot):
    tr = quintic_trajectory(robot, robot.limits.lower, robot.limits.upper, rate_hz=20.0)
    assert np.all(tr.positions >= robot.limits.lower) and np.all(tr.positions <= robot.limits.upper)


def _arm_sweep(robot):
    start = robot.mid_configuration()
    goal = start.copy()
    start[0], goal[0] = 0.2, 2.5  # swing arm_1 across the front
    return start, goal


def test_box_in_arm_path_detected_and_free_path_passes(robot):
    start, goal = _arm_sweep(robot)
    tr = quintic_trajectory(robot, start, goal, rate_hz=5.0)  # coarse samples: the check must densify
    # a 1 cm thick wall where the hand passes mid-way
    mid = robot.fk(0.5 * (start + goal), "hand_palm_link").translation
    wall = WorldObstacle("wall", pin.SE3(np.eye(3), mid), (0.01, 0.3, 0.3))
    blocked = CollisionScene(robot, world_T_base(0, 0, 0), (wall,)).check_trajectory(tr)
    assert blocked.in_collision and 0 < blocked.sample < len(tr)
    assert any(c.other == "wall" and not c.self_collision for c in blocked.contacts)
    assert blocked.max_sweep_m <= 0.005
    far = WorldObstacle("far_box", pin.SE3(np.eye(3), np.array([3.0, 3.0, 0.5])), (0.3, 0.3, 0.3))
    free = CollisionScene(robot, world_T_base(0, 0, 0), (far,)).check_trajectory(tr)
    assert not free.in_collision and free.checked_configurations > len(tr)


def test_world_obstacle_pose_accepts_4x4_and_base_pose(robot):
    q = robot.mid_configuration()
    palm = robot.fk(q, "hand_palm_link").translation
    w_T_b = world_T_base(2.0, 1.0, 0.5)
    box = WorldObstacle("b", (w_T_b * pin.SE3(np.eye(3), palm)).homogeneous, (0.05, 0.05, 0.05))
    assert CollisionScene(robot, w_T_b, (box,)).check(q).in_collision
    assert not CollisionScene(robot, world_T_base(0, 0, 0), (box,)).check(q).in_collision


def test_self_collision_detected(robot):
    scene = CollisionScene(robot, world_T_base(0, 0, 0), ())
    assert not scene.check(np.zeros(robot.nq)).in_collision  # neutral pairs are filtered
    q = robot.mid_configuration()
    q[:4] = [0.2, -1.5, 0.0, 2.3]  # elbow folded back onto the torso
    tucked_into_body = scene.check(q)
    assert tucked_into_body.in_collision and all(c.self_collision for c in tucked_into_body.contacts)


def test_self_collision_checked_along_the_path_not_only_at_the_ends(robot):
    scene = CollisionScene(robot, world_T_base(0, 0, 0), ())
    a = np.array([2.156, -1.535, 1.567, 2.233, 0.748, -0.857, 0.657])
    b = np.array([0.523, -0.577, -3.356, -0.2, -1.434, -0.9, 1.418])
    assert not scene.check(a).in_collision and not scene.check(b).in_collision
    report = scene.check_path(np.array([a, b]))  # one segment: the arm swings through the torso mid-way
    assert report.in_collision and report.sample == 1 and all(c.self_collision for c in report.contacts)
    assert 0 < report.max_sweep_m <= 0.005


def test_pruned_checks_match_every_pair(robot):
    """The bounding-volume pruning is exact: same contacts as testing every robot/world and self pair."""
    from kinematics.robot_geometry import robot_geometry

    geo = robot_geometry(robot)
    shelf = WorldObstacle("shelf", pin.SE3(np.eye(3), np.array([0.6, 0.0, 0.8])), (0.4, 0.6, 0.02))
    scene = CollisionScene(robot, world_T_base(0, 0, 0), (TABLE, shelf))
    all_pairs = pin.GeometryModel()
    for g in robot.collision_model.geometryObjects:
        all_pairs.addGeometryObject(g.copy())
    obstacle_ids = [all_pairs.addGeometryObject(pin.GeometryObject(f"obstacle:{o.name}", 0, 0, o.world_T_object,
                                                                   o.shape())) for o in (TABLE, shelf)]
    checked = [i for i, n in enumerate(geo.names) if n != "hand_safety_box_0"]
    for i in checked:
        for k in obstacle_ids:
            all_pairs.addCollisionPair(pin.CollisionPair(i, k))
    for a, b in geo.self_pairs:
        if a in checked and b in checked:
            all_pairs.addCollisionPair(pin.CollisionPair(int(a), int(b)))
    names = [robot.model.frames[g.parentFrame].name for g in robot.collision_model.geometryObjects] + ["table1", "shelf"]
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(150):
        q = robot.random_configuration(rng)
        data = pin.GeometryData(all_pairs)  # fresh: no GJK guess cached from another configuration
        pin.computeCollisions(robot.model, robot.model.createData(), all_pairs, data, q, False)
        brute = {(names[p.first], names[p.second]) for p, res in zip(all_pairs.collisionPairs, data.collisionResults)
                 if res.isCollision()}
        got = {(c.link, c.other) for c in scene.check(q).contacts}
        assert got == brute
        hits += bool(brute)
    assert 10 < hits < 150  # both colliding and free configurations were compared


def test_cup_grasp_from_sensible_base_pose(robot):
    """The whole grasp from the ready pose: reach, approach, fingers closed to contact, lift, carry, all checked."""
    plan = plan_grasp(robot, CUP, BasePose(0.2, -0.3, 0.0), obstacles=[TABLE])
    assert plan.ok, plan.reason
    names = [s.name for s in plan.segments]
    assert names[0].startswith("reach") and names[-3:] == ["approach", "lift", "carry"]
    assert np.allclose(plan.segments[0].trajectory.start, READY_CONFIGURATION)
    for a, b in zip(plan.segments, plan.segments[1:]):
        assert np.allclose(a.trajectory.goal, b.trajectory.start)
    assert not any(s.collision.in_collision for s in plan.segments) and not plan.collision.in_collision
    assert [s.held for s in plan.segments[-2:]] == ["cup", "cup"] and plan.segments[-3].held is None
    assert np.allclose(plan.trajectory.start, plan.approach_ik.q) and np.allclose(plan.trajectory.goal, plan.grasp_ik.q)
    w_T_grasp = plan.base_pose.world_T_base() * robot.fk(plan.grasp_ik.q, "hand_grasping_frame")
    assert np.linalg.norm(w_T_grasp.translation - plan.world_T_grasp.translation) < 1e-3
    # the cup stands beside the palm (along the grasp frame's y), not on the fingers' axis
    cup_in_grasp = w_T_grasp.actInv(CUP.world_T_center().translation)
    y = w_T_grasp.rotation[:, 1]
    half = 0.5 * (abs(y[0]) * CUP.size_xyz[0] + abs(y[1]) * CUP.size_xyz[1])  # the cup's footprint along y
    assert abs(cup_in_grasp[0]) < 2e-3 and abs(cup_in_grasp[1] - (half + PALM_CLEARANCE_M)) < 2e-3
    # the fingers closed to contact: at least two motors touch, measured by coal distance
    assert len(plan.closing.contacts) >= 2 and all(link.startswith("hand_") for link in plan.closing.contacts)
    assert all(d <= 2e-3 for d, t in zip(plan.closing.distance_m, plan.closing.touching) if t is not None)
    assert plan.hold is not None and np.allclose(plan.q_end, plan.segments[-1].trajectory.goal)


def test_start_in_collision_is_reported_with_links(robot):
    base = BasePose(0.2, -0.3, 0.0)
    inside = WorldObstacle("crate", base.world_T_base() * robot.fk(np.array(READY_CONFIGURATION), "arm_4_link"),
                           (0.05, 0.05, 0.05))
    plan = plan_grasp(robot, CUP, base, obstacles=[TABLE, inside])
    assert not plan.ok and plan.reason.startswith("start configuration in collision:")
    assert "arm_4_link with crate" in plan.reason and plan.collision.in_collision


def test_cup_grasp_fails_with_reason_from_bad_base_pose(robot):
    plan = plan_grasp(robot, CUP, BasePose(-1.0, 0.0, 0.0), obstacles=[TABLE])
    assert not plan.ok and plan.reason.startswith("unreachable") and "cup" in plan.reason
    assert "m from the shoulder" in plan.reason and plan.shoulder_distance_m > plan.arm_reach_m


def test_grasp_fails_with_collision_reason(robot):
    # a board through the cup and the hand's way to it makes every candidate collide (without it the grasp works)
    board = WorldObstacle("board", pin.SE3(np.eye(3), np.array([0.7, -0.1, 0.78])), (0.3, 0.5, 0.01))
    plan = plan_grasp(robot, CUP, BasePose(0.2, -0.3, 0.0), obstacles=[TABLE, board])
    assert not plan.ok and plan.reason.startswith("collision at sample")
    assert plan.collision.in_collision and {c.other for c in plan.collision.contacts} <= {"board", "table1", "cup"}


def test_base_pose_search(robot):
    poses = propose_base_poses(CUP, [TABLE])
    assert poses and all(not (0.7 - 0.27 < p.x < 1.3 + 0.27 and abs(p.y) < 0.4 + 0.27) for p in poses)
    plan = find_base_pose(robot, CUP, [TABLE])
    assert plan is not None and plan.ok
    # a target that depends on the base pose, per-pose obstacles, and the search's statistics
    seen = []
    found = search_base_pose(robot, lambda b: CUP, [TABLE], around=CUP,
                             obstacles=lambda b: seen.append(b) or [TABLE])
    assert found.ok and found.tried == len(seen) >= 1 and found.within_reach <= found.candidates == len(poses)


def test_consistency_report(robot):
    rows = {r.quantity: r for r in consistency_report(robot)}
    assert urdf_counts(robot)["links"] == 78
    assert rows["overall height"].model.startswith("111.2")
    assert rows["chassis height"].model.startswith("29.6")
    assert "|" in render_markdown(list(rows.values()))


def test_dense_sampling_agrees_with_the_segment_checks(robot):
    """Every segment re-checked configuration by configuration, ≤ 5 mm of tool or held-object travel apart."""
    from dense import dense_verdict

    plan = plan_grasp(robot, CUP, BasePose(0.2, -0.3, 0.0), obstacles=[TABLE])
    board = WorldObstacle("board", pin.SE3(np.eye(3), np.array([0.7, -0.1, 0.78])), (0.3, 0.5, 0.01))
    blocked = plan_grasp(robot, CUP, BasePose(0.2, -0.3, 0.0), obstacles=[TABLE, board])
    assert plan.ok and not blocked.ok
    segments = list(plan.segments) + [s for s in blocked.segments if s.collision.in_collision]
    assert any(s.held == "cup" for s in segments) and any(s.collision.in_collision for s in segments)
    for s in segments:
        hit, checked = dense_verdict(s)
        assert hit == s.collision.in_collision, s.name
        assert checked >= len(s.trajectory)


def test_solid_links_report_a_body_wholly_inside(robot):
    """A small box inside a link's mesh touches no triangle; the convex-hull link still reports it."""
    import coal

    assert robot.solid_meshes > 20 and not any(isinstance(g.geometry, coal.BVHModelBase)
                                               for g in robot.collision_model.geometryObjects)
    q = robot.mid_configuration()
    inside = WorldObstacle("pebble", robot.fk(q, "arm_4_link") * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.02])),
                           (0.005, 0.005, 0.005))
    report = CollisionScene(robot, pin.SE3.Identity(), (inside,), self_collision=False).check(q)
    assert report.in_collision and any(c.other == "pebble" for c in report.contacts)


def test_hey5_coupling_closes_fingers_monotonically(robot):
    from kinematics.hand import MOTORS, HandPosture, couplings, finger_joints

    cs = couplings(robot)
    assert {c.motor for c in cs} == set(MOTORS) and len(cs) >= 30
    half, full = finger_joints(robot, HandPosture((0.5, 0.5, 0.5))), finger_joints(robot, HandPosture((1, 1, 1)))
    assert all(abs(full[j]) >= abs(half[j]) for j in half)
    assert any(abs(full[j]) > abs(half[j]) + 0.05 for j in half)
    opened = finger_joints(robot, HandPosture())
    assert all(opened[c.joint] == pytest.approx(c.value(0.0)) for c in cs)
