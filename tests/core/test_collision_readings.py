"""Exact rules of the three collision readings (env-spec section 7) on hand-built states.

"swept" (default, the paper's reading as implemented): a walker on the robot's new cell at any
sub-step 0..k; "end": at sub-step 0 or k only; "enter": at sub-step 0 only, and the robot's new
cell blocks the walkers' sub-moves.
"""

import numpy as np
import pytest

from marl_nav import core
from marl_nav.core import Action, Outcome, SubMove

from .helpers import cells, robot, step1, submoves, world

R, L, U, D, S = SubMove.RIGHT, SubMove.LEFT, SubMove.UP, SubMove.DOWN, SubMove.STAY
READINGS = ("swept", "end", "enter")
HIT, FREE = Outcome.COLLISION_DYNAMIC, Outcome.RUNNING


def play(picture, reading, action, *moves, speed=1, actions=4):
    params, state = world(picture, speed=speed, collision=reading, actions=actions)
    result = step1(params, state, action, submoves(params, *moves))
    return result, state


@pytest.mark.parametrize("reading", READINGS)
def test_walking_into_a_walker_collides_under_every_reading(reading):
    # the walker stands on the robot's target before it moves (sub-step 0), then steps away
    result, state = play("...G\n....\nR0..", reading, Action.RIGHT, U)
    assert result.outcome[0] == HIT and robot(state) == (1, 0)
    assert cells(state) == [(1, 1)]


@pytest.mark.parametrize("reading", READINGS)
def test_a_swap_collides_under_every_reading(reading):
    # the walker is on the robot's target at sub-step 0; the robot's old cell blocks nothing
    result, state = play("...G\n....\nR0..", reading, Action.RIGHT, L)
    assert result.outcome[0] == HIT and robot(state) == (1, 0) and cells(state) == [(0, 0)]


@pytest.mark.parametrize(
    ("reading", "outcome", "walker"), [("swept", HIT, (1, 0)), ("end", HIT, (1, 0)), ("enter", FREE, (1, 1))]
)
def test_being_run_over_at_speed_1(reading, outcome, walker):
    # the walker steps onto the robot's new cell (1, 0); under "enter" that cell blocks it
    result, state = play("...G\n.0..\nR...", reading, Action.RIGHT, D)
    assert result.outcome[0] == outcome and robot(state) == (1, 0) and cells(state) == [walker]


@pytest.mark.parametrize(
    ("reading", "outcome", "track"),
    [
        ("swept", HIT, [(1, 3), (1, 2), (1, 1), (1, 0)]),
        ("end", FREE, [(1, 3), (1, 2), (1, 1), (1, 0)]),  # on (1, 1) only at sub-step 2
        ("enter", FREE, [(1, 3), (1, 2), (1, 2), (1, 2)]),  # blocked by the robot at sub-moves 2 and 3
    ],
)
def test_pass_through_at_speed_3(reading, outcome, track):
    result, state = play("...G\n.0..\n....\nR...\n....", reading, Action.RIGHT, [D, D, D], speed=3)
    assert robot(state) == (1, 1)
    assert [tuple(c[0]) for c in result.trajectory[0]] == track
    assert result.outcome[0] == outcome


@pytest.mark.parametrize(
    ("reading", "outcome", "track"),
    [
        ("swept", HIT, [(1, 3), (1, 2), (1, 1), (1, 1)]),
        ("end", HIT, [(1, 3), (1, 2), (1, 1), (1, 1)]),  # still on the robot's cell at sub-step k
        ("enter", FREE, [(1, 3), (1, 2), (1, 2), (1, 2)]),
    ],
)
def test_run_over_at_speed_3_and_staying(reading, outcome, track):
    result, state = play("...G\n.0..\n....\nR...\n....", reading, Action.RIGHT, [D, D, S], speed=3)
    assert [tuple(c[0]) for c in result.trajectory[0]] == track and result.outcome[0] == outcome


@pytest.mark.parametrize(("reading", "outcome"), [("swept", HIT), ("end", FREE), ("enter", FREE)])
def test_a_walker_crossing_and_leaving_at_speed_2(reading, outcome):
    # the walker crosses the robot's new cell (1, 0) from the right and goes on to the left
    result, state = play("...G\n....\nR.0.", reading, Action.RIGHT, [L, L], speed=2)
    expected = (2, 0) if reading == "enter" else (0, 0)
    assert robot(state) == (1, 0) and cells(state) == [expected] and result.outcome[0] == outcome


def test_enter_blocks_the_walkers_at_the_robots_cell_after_a_wall_hit():
    # the robot bumps into the wall and stays on (0, 0); the walker's step onto (0, 0) is blocked
    result, state = play("..G\n#..\nR0.", "enter", Action.UP, L)
    assert result.outcome[0] == Outcome.COLLISION_STATIC and robot(state) == (0, 0) and cells(state) == [(1, 0)]
    result, state = play("..G\n#..\nR0.", "swept", Action.UP, L)
    assert cells(state) == [(0, 0)]  # other readings: the walker ignores the robot


@pytest.mark.parametrize(("reading", "outcome"), [("swept", HIT), ("end", HIT), ("enter", FREE)])
def test_waiting_next_to_a_walker(reading, outcome):
    result, state = play("...G\n....\nR0..", reading, 4, L, actions=5)
    assert robot(state) == (0, 0) and result.outcome[0] == outcome
    assert cells(state) == ([(1, 0)] if reading == "enter" else [(0, 0)])


def test_the_blocked_walker_keeps_its_order_and_the_others_move():
    # under "enter" walker 0 is blocked by the robot; walker 1 behind it then is blocked by walker 0
    result, state = play("....G\n.....\nR.01.", "enter", Action.RIGHT, L, L)
    assert cells(state) == [(2, 0), (3, 0)] and result.outcome[0] == FREE
    result, state = play("....G\n.....\nR.01.", "swept", Action.RIGHT, L, L)
    assert cells(state) == [(1, 0), (2, 0)] and result.outcome[0] == HIT


def test_move_obstacles_under_enter_reads_the_robot_cell():
    params, state = world("...G\n.0..\n.R..", collision="enter")
    core.move_obstacles(params, state, submoves(params, D))
    assert cells(state) == [(1, 1)]
    params, state = world("...G\n.0..\n.R..", collision="end")
    core.move_obstacles(params, state, submoves(params, D))
    assert cells(state) == [(1, 0)]


def test_the_goal_is_still_checked_first():
    for reading in READINGS:
        result, state = play("...\n..G\n.R0", reading, 4, L, actions=8)  # up-right onto the goal
        assert result.outcome[0] == Outcome.SUCCESS and robot(state) == (2, 1) and cells(state) == [(2, 0)]


def test_a_batch_mixes_nothing_between_environments():
    # same reading, three environments, only the middle one gets run over
    params, state = world("...G\n.0..\nR...", collision="end")
    batch = core.concat_states([state.copy(), state.copy(), state.copy()])
    moves = np.array([[[int(S)]], [[int(D)]], [[int(R)]]])
    result = core.step(params, batch, np.array([0, 0, 0]), moves)
    assert result.outcome.tolist() == [FREE, HIT, FREE]
