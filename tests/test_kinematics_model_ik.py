"""Robot model, forward kinematics, paper PSO equations, IK solvers and typed errors."""

import numpy as np
import pinocchio as pin
import pytest

from kinematics.errors import InvalidArgumentError, InvalidConfigurationError, InvalidTargetError, UnknownFrameError, UnknownJointError
from kinematics.ik import solve_ik, solve_ik_batch
from kinematics.pso import (cognitive_coefficient, inertia_weight, lexicographic_cost, paper_fitness,
                            quaternion_angle, social_coefficient)
from kinematics.robot import TiagoModel, world_T_base


@pytest.fixture(scope="module")
def robot():
    return TiagoModel()


@pytest.fixture(scope="module")
def targets(robot):
    rng = np.random.default_rng(123)
    return [robot.fk(robot.random_configuration(rng)) for _ in range(40)]


def test_fk_matches_pinocchio_full_model(robot):
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = robot.random_configuration(rng)
        q_full = robot.full_configuration(q)
        data = robot.full_model.createData()
        pin.framesForwardKinematics(robot.full_model, data, q_full)
        for frame in ("arm_tool_link", "arm_4_link", "hand_grasping_frame"):
            expected = data.oMf[robot.full_model.getFrameId(frame)]
            assert np.allclose(robot.fk(q, frame).homogeneous, expected.homogeneous, atol=1e-12)


def test_chain_batch_fk_matches_pinocchio(robot):
    rng = np.random.default_rng(1)
    Q = np.array([robot.random_configuration(rng) for _ in range(10)])
    R, p = robot.chain.forward(Q)
    for i, q in enumerate(Q):
        M = robot.fk(q)
        assert np.allclose(R[i], M.rotation, atol=1e-12) and np.allclose(p[i], M.translation, atol=1e-12)


def test_torso_as_eighth_dof_raises_the_tool():
    robot8 = TiagoModel(with_torso=True)
    assert robot8.nq == 8 and robot8.joint_names[0] == "torso_lift_joint"
    q = robot8.mid_configuration()
    q_up = q.copy()
    q_up[0] += 0.1
    assert robot8.fk(q_up).translation[2] - robot8.fk(q).translation[2] == pytest.approx(0.1, abs=1e-9)


def test_world_T_base_composition(robot):
    q = robot.mid_configuration()
    w_T_b = world_T_base(1.0, 2.0, np.pi / 2)
    local = robot.fk(q).translation
    world = robot.world_T_frame(w_T_b, q).translation
    assert np.allclose(world, [1.0 - local[1], 2.0 + local[0], local[2]])


def test_joint_limits_are_the_urdf_ones(robot):
    assert robot.limits.lower[0] == pytest.approx(0.0) and robot.limits.upper[0] == pytest.approx(2.74889, abs=1e-5)
    assert robot.limits.lower[2] == pytest.approx(-3.53429, abs=1e-5)


def test_paper_schedules():
    T = 100
    assert inertia_weight(0, T) == pytest.approx(0.9) and inertia_weight(T, T) == pytest.approx(0.4)
    assert cognitive_coefficient(0, T) == pytest.approx(1.5) and cognitive_coefficient(T, T) == pytest.approx(2.5)
    assert social_coefficient(0, T) == pytest.approx(2.5) and social_coefficient(T, T) == pytest.approx(1.5)
    # W(t) = (Ws−We)(t/T)² + (We−Ws)(2t/T) + Ws at t = T/2: 0.5·0.25 − 0.5 + 0.9
    assert inertia_weight(50, T) == pytest.approx(0.525)
    assert cognitive_coefficient(50, T) == pytest.approx(-0.25 + 1.0 + 1.5)


def test_paper_fitness_terms():
    quat = np.array([0.0, 0.0, 0.0, 1.0])
    half_turn_z = np.array([0.0, 0.0, 1.0, 0.0])
    assert quaternion_angle(quat, -quat) == pytest.approx(0.0)  # q and −q are one rotation
    assert quaternion_angle(quat, half_turn_z) == pytest.approx(np.pi)
    w = np.array([1, 0.5, 0.5, 0.1, 0.1, 0.1, 0.1])
    q_prev = np.zeros(7)
    Q = np.array([[1.0, 2.0, 0, 0, 0, 0, 1.0]])
    f = paper_fitness(np.array([[0.3, 0.4, 0.0]]), quat[None], Q, np.zeros(3), half_turn_z, q_prev, w, 0.25)
    assert f[0] == pytest.approx(0.25 * 0.5 + 0.75 * np.pi + 1.0 + 1.0 + 0.01)


def test_lexicographic_cost_orders_inside_before_outside():
    inside = lexicographic_cost(np.array([0.0009]), np.array([0.009]), np.array([1e6]), 1e-3, 0.01)
    outside = lexicographic_cost(np.array([0.0011]), np.array([0.0]), np.array([0.0]), 1e-3, 0.01)
    assert inside[0] < 1.0 <= outside[0]


def test_improved_meets_tolerance_on_fixed_sample(robot, targets):
    seed = robot.mid_configuration()
    results = [solve_ik(robot, t, seed=seed) for t in targets]
    assert sum(r.success for r in results) >= len(targets) - 1
    for r, t in zip(results, targets):
        assert robot.limits.contains(r.q)
        M = robot.fk(r.q)
        pos = np.linalg.norm(M.translation - t.translation)
        assert r.pos_error_m == pytest.approx(pos, abs=1e-12)
        if r.success:
            assert pos <= 1e-3 and np.linalg.norm(pin.log3(t.rotation @ M.rotation.T)) <= 0.01


def test_batch_agrees_with_tolerance(robot, targets):
    results = solve_ik_batch(robot, targets[:20])
    assert len(results) == 20 and sum(r.success for r in results) >= 19
    for r in results:
        assert robot.limits.contains(r.q)
        assert (r.pos_error_m <= 1e-3 and r.rot_error_rad <= 0.01) == r.success


def test_unreachable_is_a_status_with_best_error(robot):
    far = pin.SE3(np.eye(3), np.array([3.0, 0.0, 1.0]))
    r = solve_ik(robot, far, time_budget_s=0.01)
    assert r.status == "unreachable" and r.pos_error_m > 1.5 and robot.limits.contains(r.q)


def test_paper_solver_runs_and_reports_honestly(robot, targets):
    from kinematics.pso import PaperSettings

    r = solve_ik(robot, targets[0], method="paper", paper_settings=PaperSettings(iterations=20))
    assert r.method == "paper" and r.iterations == 20 and robot.limits.contains(r.q)
    assert r.success == (r.pos_error_m <= 1e-3 and r.rot_error_rad <= 0.01)


@pytest.mark.parametrize("bad", [
    np.full((4, 4), np.nan),
    np.array([[1, 0, 0, np.inf], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
    np.array([[2.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),  # not orthonormal
    np.diag([1.0, 1.0, -1.0, 1.0]),  # reflection
    np.eye(3),
])
def test_bad_targets_raise_typed_errors(robot, bad):
    with pytest.raises(InvalidTargetError):
        solve_ik(robot, bad)


def test_unknown_names_and_bad_arguments(robot):
    with pytest.raises(UnknownFrameError, match="no_such_link"):
        robot.fk(robot.mid_configuration(), "no_such_link")
    with pytest.raises(UnknownFrameError):
        solve_ik(robot, np.eye(4), frame="no_such_link")
    with pytest.raises(UnknownJointError):
        robot.joint_index("head_1_joint")
    with pytest.raises(InvalidConfigurationError):
        robot.fk(np.zeros(3))
    with pytest.raises(InvalidArgumentError):
        solve_ik(robot, np.eye(4), method="magic")


def test_package_exports_what_the_readme_calls(robot):
    import kinematics

    target = robot.fk(robot.mid_configuration())
    result = kinematics.solve_ik(robot, target)
    assert result.success and isinstance(result, kinematics.IKResult)
    assert {"TiagoModel", "plan_grasp", "plan_place", "CollisionScene", "GraspObject"} <= set(kinematics.__all__)


def test_compiled_refinement_matches_pinocchio_fk(robot, targets):
    """The numba kernel's own FK/Jacobian drive it to poses an independent Pinocchio FK confirms."""
    from kinematics.lm import ChainArrays, refine, score

    arrays = ChainArrays.of(robot.chain)
    lo, hi, seed = robot.limits.lower, robot.limits.upper, robot.mid_configuration()
    w2 = robot.motion_weights ** 2
    hits = 0
    for t in targets[:15]:
        R, p = np.ascontiguousarray(t.rotation), np.ascontiguousarray(t.translation)
        out = refine(arrays, R, p, seed, seed, w2, lo, hi, 1e-3, 0.01)
        M = robot.fk(out.q)
        pos = np.linalg.norm(M.translation - t.translation)
        assert (pos <= 1e-3) == out.inside or pos > 5e-4  # inside is claimed only for truly inside poses
        if out.inside:
            hits += 1
            assert pos <= 0.5e-3 + 1e-9 and np.isclose(out.pos_error, pos, atol=1e-9)
    assert hits >= 5
    # the compiled lexicographic score agrees with the numpy definition
    Q = np.array([robot.random_configuration(np.random.default_rng(k)) for k in range(8)])
    t = targets[0]
    R, P = robot.chain.forward(Q)
    from kinematics.chain import rotation_angles
    expected = lexicographic_cost(np.linalg.norm(P - t.translation, axis=1), rotation_angles(t.rotation, R),
                                  ((Q - seed) ** 2) @ w2, 1e-3, 0.01)
    got = score(arrays, np.ascontiguousarray(t.rotation), np.ascontiguousarray(t.translation), Q, seed, w2, 1e-3, 0.01)
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-9)


def test_path_following_prefers_the_nearest_solution(robot):
    """Along a 30 cm line, each target seeded with the previous answer: every step above 0.1 rad is one
    where TRAC-IK Distance, from the same seed, finds no solution within 0.1 rad either."""
    import importlib.util
    import sys
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_ik", Path(__file__).parents[1] / "bench" / "ik.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench_ik"] = bench  # its dataclasses look their module up
    spec.loader.exec_module(bench)
    distance = bench.tracik_solver(robot, "Distance", 0.05)
    rng = np.random.default_rng(7)
    lo, span = robot.limits.lower, robot.limits.span
    q0 = lo + span * rng.uniform(0.2, 0.8, size=robot.nq)
    start = robot.fk(q0)
    towards = robot.fk(q0, "arm_1_link").translation - start.translation  # inwards: the line stays reachable
    direction = towards / np.linalg.norm(towards)
    prev, large = q0, 0
    for k in range(1, 31):
        t = pin.SE3(start.rotation, start.translation + direction * 0.01 * k)
        r = solve_ik(robot, t, seed=prev, continuity=0.1, time_budget_s=0.2)
        assert r.success
        step = float(np.max(np.abs(r.q - prev)))
        if step > 0.1:
            large += 1
            other = distance(t, prev)
            assert other is None or float(np.max(np.abs(other - prev))) > 0.1
        prev = r.q
    assert large >= 1  # the line does pass a place where a 1 cm move needs more than 0.1 rad
    with pytest.raises(InvalidArgumentError):
        solve_ik(robot, start, continuity=-1.0)
    with pytest.raises(InvalidArgumentError):
        solve_ik(robot, start, continuity=0.1, method="lm")


def test_paper_dh_table_frame_distances(robot):
    from kinematics.consistency import PAPER_DH, compare_dh

    cmp = compare_dh(robot, PAPER_DH, samples=50)
    frames = [cmp[f"frame_{k}_median_m"] for k in range(1, 8)]
    assert all(d > 0.1 for d in frames)  # no frame of the paper's table lands on the URDF's
    assert cmp["reach_dh_m"] < cmp["reach_urdf_m"] - 0.2  # the table leaves out the long links
    assert frames[-1] == pytest.approx(cmp["median_error_m"])  # frame 7 is the tool point


def test_paper_pso_reaches_its_end_schedule_values():
    assert inertia_weight(300, 300) == pytest.approx(0.4) and cognitive_coefficient(300, 300) == pytest.approx(2.5)
    assert social_coefficient(300, 300) == pytest.approx(1.5) and inertia_weight(0, 300) == pytest.approx(0.9)


def test_fk_is_safe_from_threads(robot):
    """TiagoModel.fk shares one scratch data: concurrent calls give each caller its own answer."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(9)
    Q = [robot.random_configuration(rng) for _ in range(64)]
    expected = [robot.fk(q).homogeneous for q in Q]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda q: robot.fk(q).homogeneous, Q * 4))
    assert all(np.allclose(g, e) for g, e in zip(got, expected * 4))
