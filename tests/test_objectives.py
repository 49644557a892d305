"""The obstacles' objectives (marl_nav/objectives.py), exact on hand-built steps."""

import numpy as np
import pytest

from marl_nav import core
from marl_nav.objectives import OBJECTIVES, Transition, objective, register
from tests.core.helpers import submoves, world

R, L, U, D, S = core.SubMove.RIGHT, core.SubMove.LEFT, core.SubMove.UP, core.SubMove.DOWN, core.SubMove.STAY


def step(picture, action, *moves, speed=1, key=0, t=0):
    """(Transition, StepResult) of one core step of the drawn world."""
    params, state = world(picture, speed=speed, key=key)
    state.t[:] = t
    before = Transition.snapshot(state)
    result = core.step(params, state, np.array([action]), submoves(params, *moves))
    return Transition.of(params, before, state, result), result


def test_adversary_pays_the_team_for_a_dynamic_collision():
    # robot (0,0) moves right onto (1,0), where obstacle 0 walks down into it: a collision
    tr, result = step(
        """
.0..G
R...1
""",
        core.Action.RIGHT,
        D,
        S,
    )
    assert result.outcome[0] == core.Outcome.COLLISION_DYNAMIC
    # mean distance before: (|1-0|+|1-0| = 2, 4 + 0 = 4) -> 3; after: robot (1,0): (0, 3) -> 1.5
    reward = OBJECTIVES["adversary"](tr)
    assert reward.dtype == np.float32 and reward.shape == (1, 2)
    np.testing.assert_allclose(reward, [[1.0 + 0.1 * 1.5] * 2], rtol=1e-6)


def test_adversary_shaping_alone_and_its_sign():
    # no collision: robot up onto (0,1), obstacle 0 right (away from it), obstacle 1 stays
    tr, result = step(
        """
...G
...1
R0..
""",
        core.Action.UP,
        R,
        S,
    )
    assert result.outcome[0] == core.Outcome.RUNNING
    # before, robot (0,0): obstacle 0 (1,0) -> 1, obstacle 1 (3,1) -> 4: mean 2.5
    # after, robot (0,1): obstacle 0 (2,0) -> 3, obstacle 1 (3,1) -> 3: mean 3 (farther: negative)
    np.testing.assert_allclose(objective("adversary")(tr), [[-0.05, -0.05]], rtol=1e-6)


def test_adversary_no_reward_for_a_wall_hit():
    tr, result = step(
        """
..G
R#.
.0.
""",
        core.Action.RIGHT,
        L,
    )
    assert result.outcome[0] == core.Outcome.COLLISION_STATIC
    # robot stays at (0,1); obstacle 0 from (1,0) to (0,0): distance 2 -> 1, no hit bonus
    np.testing.assert_allclose(objective("adversary")(tr), [[0.1]], rtol=1e-6)


def test_yield_rewards_progress_to_the_waypoint_and_penalizes_coming_near():
    picture = """
......G
.......
.......
0.....1
R......
"""
    params, state = world(picture, key=4)
    wp = core.waypoints(state)[0]
    # pick moves by hand: obstacle 0 (0,1) right, obstacle 1 (6,1) left
    tr, _ = step(picture, core.Action.UP, R, L, key=4)
    d0 = abs(wp[0, 0] - 0) + abs(wp[0, 1] - 1) - (abs(wp[0, 0] - 1) + abs(wp[0, 1] - 1))
    d1 = abs(wp[1, 0] - 6) + abs(wp[1, 1] - 1) - (abs(wp[1, 0] - 5) + abs(wp[1, 1] - 1))
    # the robot moved onto (0,1), which obstacle 0 just left: distance 0 at sub-step 0 -> near;
    # obstacle 1 ends at (5,1), 5 cells away
    expected = [[0.1 * d0 - 1.0, 0.1 * d1]]
    np.testing.assert_allclose(OBJECTIVES["yield"](tr), expected, rtol=1e-6)


def test_yield_counts_every_sub_step_and_uses_the_waypoint_of_the_step():
    # speed 2: obstacle 0 comes next to the robot's new cell at the intermediate sub-step only
    picture = """
.....G
......
......
......
R..0..
"""
    tr, _ = step(picture, core.Action.RIGHT, [L, R], speed=2, key=11, t=39)
    # robot (1,0); obstacle 0: (3,0) -> (2,0) -> (3,0): distances 2, 1, 2: near at sub-step 1;
    # it ends where it began, so no progress whatever its waypoint
    np.testing.assert_allclose(OBJECTIVES["yield"](tr), [[-1.0]], rtol=1e-6)
    # the waypoint is the one of the step's t (39: the second of the sequence), before and after
    np.testing.assert_array_equal(tr.waypoints(), core.waypoints(tr_state(picture, key=11), t=39))
    assert objective("yield").observes_waypoint and objective("yield").extra_obs_dim == 2
    assert objective("adversary").extra_obs_dim == 0


def tr_state(picture, key):
    return world(picture, key=key)[1]


def test_a_user_objective_is_a_function_and_a_decorator():
    @register("test_blocker")
    def blocker(tr: Transition) -> np.ndarray:
        return tr.team(tr.outcome == core.Outcome.TIMEOUT)

    try:
        tr, _ = step("R.G\n0..", core.Action.RIGHT, S)
        np.testing.assert_array_equal(objective("test_blocker")(tr), [[0.0]])
    finally:
        del OBJECTIVES["test_blocker"]


def test_bad_names_and_shapes_are_one_line_errors():
    with pytest.raises(ValueError, match="unknown objective 'nope'; allowed: adversary, yield"):
        objective("nope")

    @register("test_bad_shape")
    def bad(tr):
        return np.zeros(3)

    try:
        tr, _ = step("R.G\n0..", core.Action.RIGHT, S)
        with pytest.raises(
            ValueError, match=r"objective 'test_bad_shape' returned rewards of shape \(3,\); expected \(1, 1\)"
        ):
            objective("test_bad_shape")(tr)
    finally:
        del OBJECTIVES["test_bad_shape"]
