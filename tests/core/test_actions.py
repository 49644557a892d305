"""Exact rules of the robot's action sets (env-spec section 3): wait, diagonal moves, the corner rule."""

import numpy as np
import pytest

from marl_nav import core
from marl_nav.core import Outcome, SubMove

from .helpers import ODD_REWARDS, cells, robot, step1, submoves, world

D = SubMove.DOWN
OPEN = """
....G
.....
..R..
.....
.....
"""


def test_the_action_sets_are_fixed():
    four = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    diagonal = [(1, 1), (-1, 1), (1, -1), (-1, -1)]
    tables = {n: [tuple(d) for d in core.action_deltas(n)] for n in (4, 5, 8, 9)}
    assert tables == {4: four, 5: [*four, (0, 0)], 8: [*four, *diagonal], 9: [*four, *diagonal, (0, 0)]}
    assert core.action_names(5)[4] == "wait" and core.action_names(9)[8] == "wait"
    assert core.action_names(8)[4:] == ("up_right", "up_left", "down_right", "down_left")
    assert core.describe_actions(5) == "0 right, 1 left, 2 up, 3 down, 4 wait"
    assert np.array_equal(core.action_deltas(4), core.ROBOT_DELTAS)
    with pytest.raises(ValueError, match="robot action set 6 is unknown; allowed: 4, 5, 8, 9"):
        core.action_deltas(6)
    with pytest.raises(ValueError, match="Params.actions 7 is invalid"):
        core.Params(width=3, height=3, n_obstacles=0, actions=7)
    with pytest.raises(ValueError, match="Params.collision 'touch' is invalid; allowed: swept, end, enter"):
        core.Params(width=3, height=3, n_obstacles=0, collision="touch")


@pytest.mark.parametrize("n", [8, 9])
@pytest.mark.parametrize(("action", "expected"), [(4, (3, 3)), (5, (1, 3)), (6, (3, 1)), (7, (1, 1))])
def test_diagonal_moves(n, action, expected):
    params, state = world(OPEN, actions=n)
    result = step1(params, state, action)
    assert robot(state) == expected and result.outcome[0] == Outcome.RUNNING


@pytest.mark.parametrize(("n", "wait"), [(5, 4), (9, 8)])
def test_wait_keeps_the_robot_and_earns_unchanged(n, wait):
    params, state = world(OPEN, actions=n, rewards=ODD_REWARDS)
    result = step1(params, state, wait)
    assert robot(state) == (2, 2) and state.t[0] == 1
    assert result.outcome[0] == Outcome.RUNNING
    assert result.reward[0] == np.float32(ODD_REWARDS.unchanged)


def test_the_walkers_move_while_the_robot_waits_and_can_run_it_over():
    params, state = world(
        """
        ...G
        .0..
        .R..
        ....
        """,
        actions=5,
    )
    result = step1(params, state, 4, submoves(params, D))
    assert robot(state) == (1, 1) and cells(state) == [(1, 1)]
    assert result.outcome[0] == Outcome.COLLISION_DYNAMIC


def test_a_diagonal_that_keeps_the_distance_earns_unchanged():
    # robot (2, 1), goal (4, 2): squared distance 5; up-left to (1, 2) gives 9, up-right to (3, 2) gives 1,
    # down-right to (3, 0) gives 5: unchanged
    params, state = world(
        """
        .....
        ....G
        ..R..
        .....
        """,
        actions=8,
        rewards=ODD_REWARDS,
    )
    result = step1(params, state, 6)
    assert robot(state) == (3, 0) and result.reward[0] == np.float32(ODD_REWARDS.unchanged)


# The corner rule: a diagonal move whose either orthogonal side cell is a static obstacle is a
# static collision (the robot stays), like walking into a wall: no squeezing past a corner.
# (picture, action of the 8-set, outcome, robot cell after the step)
CORNERS = {
    "wall on the horizontal side": ("...G\n....\n.R#.\n....", 4, Outcome.COLLISION_STATIC, (1, 1)),
    "wall on the vertical side": ("...G\n.#..\n.R..\n....", 4, Outcome.COLLISION_STATIC, (1, 1)),
    "two walls touching at a corner": ("...G\n.#..\n.R#.\n....", 4, Outcome.COLLISION_STATIC, (1, 1)),
    "wall on the target": ("...G\n..#.\n.R..\n....", 4, Outcome.COLLISION_STATIC, (1, 1)),
    "walls only elsewhere": ("...G\n#...\n.R.#\n....", 4, Outcome.RUNNING, (2, 2)),
    "down-left past a wall below": ("...G\n....\n.R..\n.#..", 7, Outcome.COLLISION_STATIC, (1, 1)),
    "down-right, free": ("...G\n....\n.R..\n#...", 6, Outcome.RUNNING, (2, 0)),
    "onto the goal": ("...G\n..R.\n....\n....", 4, Outcome.SUCCESS, (3, 3)),
    "onto the goal past a wall": ("..#G\n..R.\n....\n....", 4, Outcome.COLLISION_STATIC, (2, 2)),
    "a walker on a side cell does not block": ("...G\n.0..\n.R..\n....", 4, Outcome.RUNNING, (2, 2)),
    "off the grid at the top": ("..R.\n....\n....\nG...", 4, Outcome.COLLISION_OFF_GRID, (2, 3)),
    "off the grid at a corner": ("...R\n....\n....\nG...", 4, Outcome.COLLISION_OFF_GRID, (3, 3)),
    "off the grid at the side": ("...G\n....\nR...\n....", 5, Outcome.COLLISION_OFF_GRID, (0, 1)),
}


@pytest.mark.parametrize("case", sorted(CORNERS))
def test_the_corner_rule(case):
    picture, action, outcome, expected = CORNERS[case]
    params, state = world(picture, actions=8)
    start = robot(state)
    # the planners' view of the rule (robot_move, move_table) says what the step then does
    assert core.robot_move(params, state.walls[0], state.goal[0], start, action) == (expected, outcome)
    table_cells, table_outcomes = core.move_table(params, state.walls[0], state.goal[0])
    assert tuple(table_cells[start][action]) == expected and table_outcomes[start][action] == outcome
    result = step1(params, state, action)
    assert result.outcome[0] == outcome and robot(state) == expected
    if outcome in (Outcome.COLLISION_STATIC, Outcome.COLLISION_OFF_GRID):
        assert result.reward[0] == params.rewards.collision and result.terminated[0]


def test_move_table_equals_robot_move_everywhere():
    params, state = world("..#G\n.#..\n...#\nR#..", actions=9)
    walls, goal = state.walls[0], state.goal[0]
    table_cells, table_outcomes = core.move_table(params, walls[None], goal[None])  # a batch of one
    for x in range(4):
        for y in range(4):
            for a in range(9):
                cell, outcome = core.robot_move(params, walls, goal, (x, y), a)
                assert tuple(table_cells[0, x, y, a]) == cell and table_outcomes[0, x, y, a] == outcome


@pytest.mark.parametrize(("n", "bad"), [(4, 4), (5, 5), (8, 8), (9, 9), (9, -1)])
def test_actions_outside_the_set_are_refused(n, bad):
    params, state = world(OPEN, actions=n)
    with pytest.raises(ValueError, match=f"robot action {bad} is invalid; allowed: 0 right, 1 left"):
        step1(params, state, bad)
    with pytest.raises(ValueError, match=f"robot action {bad} is invalid"):
        core.robot_move(params, state.walls[0], state.goal[0], (2, 2), bad)
    assert robot(state) == (2, 2) and state.t[0] == 0
