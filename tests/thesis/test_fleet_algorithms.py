"""Seed 004's navigation and formations as plain code, each against the seed's own case:
the obstacle course (fig. 6), the sinusoid (fig. 5), the platoon and triangle (figs. 9, 10)
and the virtual structure with robot 3 pushed at t = 5 s (figs. 11, 12)."""

from __future__ import annotations

import itertools

import numpy as np

from zccm.algorithms import formation as fm
from zccm.algorithms import potential_field as pf
from zccm.algorithms import virtual_structure as vs

DT = 0.01


def _step(q: np.ndarray, v: float, omega: float) -> np.ndarray:
    return q + DT * np.array([v * np.cos(q[2]), v * np.sin(q[2]), omega])


def test_the_obstacle_course_is_crossed_clear_of_both_boxes() -> None:
    gains, boxes = pf.FieldGains(), [(4.0, -1.0), (6.0, 2.0)]  # fig. 6, boxes of 0.6 m
    q, clearance = np.zeros(3), np.inf
    for _ in range(4000):
        sensed = np.array([pf.nearest_on_box(q, c, 0.6) for c in boxes])
        distance = np.hypot(*(sensed - q[:2]).T)
        clearance = min(clearance, distance.min())
        q = _step(q, *pf.field_command(q, np.array([10.0, 0.0]),
                                       sensed[distance <= gains.rho0], gains))
    assert np.hypot(q[0] - 10, q[1]) < gains.arrive  # at the goal
    assert clearance > 0.5  # the robot's radius: never touched


def test_the_sinusoid_is_followed_waypoint_by_waypoint() -> None:
    gains, path = pf.FieldGains(), pf.PathGoal(pf.sinusoid(10.0), reach=1.0)  # fig. 5
    q, deviations = np.zeros(3), []
    for _ in range(3000):
        q = _step(q, *pf.field_command(q, path.goal(q), np.zeros((0, 2)), gains))
        if 0.5 < q[0] < 9.5:
            deviations.append(abs(q[1] - 2 * np.sin(q[0])))
    assert path.last and np.hypot(q[0] - 10, q[1] - 2 * np.sin(10)) < 0.05
    assert np.mean(deviations) < 0.35 and max(deviations) < 0.7


def test_repulsion_pushes_away_and_stops_at_the_detection_range() -> None:
    q = np.array([0.0, 0.0, 0.0])
    assert pf.repulsion(q, np.array([[1.0, 0.0]]), 8.0, 3.0)[0] < 0  # away, along -x
    assert np.allclose(pf.repulsion(q, np.array([[3.5, 0.0]]), 8.0, 3.0), 0)


def _formation(offsets: list[tuple[float, float]], references: list[int],
               steps: int = 3000) -> list[np.ndarray]:
    """A leader driven to x = 3 m, followers by potential fields to their slots (metres;
    the seed's decimetres scaled, eta by the fourth power); where the robots end."""
    gains = pf.FieldGains(eta=8e-4, rho0=0.3, v_max=0.5)
    robots = [np.array([-0.3 * i, 0.05 * i, 0.0]) for i in range(len(offsets) + 1)]
    for _ in range(steps):
        others = [[pf.nearest_on_disc(r, o[:2], 0.05) for o in robots if o is not r]
                  for r in robots]
        moves = [pf.field_command(robots[0], np.array([3.0, 0.0]), np.array(others[0]),
                                  gains)]
        for i, (offset, reference) in enumerate(zip(offsets, references, strict=True), 1):
            moves.append(fm.follower_command(robots[i], robots[reference], offset,
                                             np.array(others[i]), gains, pull=3.0))
        robots = [_step(r, *m) for r, m in zip(robots, moves, strict=True)]
    return robots


def test_a_platoon_and_a_triangle_form_behind_their_leader() -> None:
    """Figs. 9 and 10, with what the seed saw: a moving goal is followed with a lag and the
    robots' repulsion holds them apart, so a formation on the move is kept loose."""
    for steps in (600, 3000):  # on the way (the leader at 2.8 m), and at rest at 3 m
        platoon = _formation([fm.platoon_offset(0.2)] * 2, [0, 1], steps)
        for front, back in itertools.pairwise(platoon):
            gap = front[:2] - back[:2]
            assert 0.15 <= gap[0] < 0.4 and abs(gap[1]) < 0.05, (steps, gap)  # in line
        leader, left, right = _formation([fm.triangle_offset(0.2, 1),
                                          fm.triangle_offset(0.2, -1)], [0, 0], steps)
        for follower, side in ((left, 1), (right, -1)):
            behind, across = leader[:2] - follower[:2]
            assert 0.1 < behind < 0.5 and 0.1 < -side * across < 0.4, (steps, side)
    assert abs(platoon[0][0] - 3.0) < 0.03  # the leader arrived


def _structure(graph: str) -> tuple[list[float], list[float]]:
    gains, offsets = vs.StructureGains(), vs.triangle()
    robots = [np.array(s) for s in ([-1.3, -0.6, 0.3], [-1.2, -0.7, 0.0],
                                    [-1.1, -0.8, -0.5])]  # (59)
    neighbours, shape, track = vs.adjacency(graph, 3), [], []
    for k in range(3000):
        if k == 500:
            robots[2] = robots[2] + np.array([0.0, -0.2, 0.0])  # robot 3 pushed at t = 5 s
        wanted = [vs.desired(vs.seed_trajectory, p, k * DT) for p in offsets]
        errs = [vs.errors(r, w[0]) for r, w in zip(robots, wanted, strict=True)]
        shape.append(vs.shape_error(robots, [w[0] for w in wanted]))
        track.append(vs.formation_error(robots, [w[0] for w in wanted]))
        robots = [_step(r, *vs.structure_command(errs[i], wanted[i][1], wanted[i][2],
                                                 [errs[j] for j in neighbours[i]], gains))
                  for i, r in enumerate(robots)]
    return shape, track


def test_the_virtual_structure_takes_the_pushed_robot_back_with_either_graph() -> None:
    """Figs. 11 and 12; and the seed's argument: talking to neighbours keeps the shape."""
    after: dict[str, float] = {}
    for graph in ("connected", "disconnected"):
        shape, track = _structure(graph)
        assert shape[501] > shape[499] + 0.05  # the push is seen
        assert shape[-1] < 0.01 and track[-1] < 0.01, graph  # in formation at t = 30 s
        after[graph] = float(np.mean(shape[500:]))
    assert after["connected"] < 0.6 * after["disconnected"], after


def test_the_seeds_graph_links_robot_1_with_both_others() -> None:
    assert vs.adjacency("connected", 3) == [[1, 2], [0], [0]]
    assert vs.adjacency("disconnected", 3) == [[], [], []]
    assert vs.adjacency("connected", 5) == [[1], [0, 2], [1, 3], [2, 4], [3]]
