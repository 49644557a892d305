"""The `descent` reference planner on hand-built states: it descends the goal field, and its shield waits."""

import numpy as np
import pytest

from marl_nav import core
from marl_nav.policies.descent import DescentPlanner
from marl_nav.policies.registry import make_planner
from marl_nav.scenario import parse_scenario

# 7 x 3, the goal at the right end of the middle row, one walker (its cell set by hand)
PICTURE = """
.......
S.....G
....o..
"""


def setup(robot, walkers, speed=1):
    planner = DescentPlanner()
    scenario = parse_scenario(
        f'name = "hand"\nmap = """\n{PICTURE.strip()}\n"""\n[obstacles]\npolicy = "random_walk"\nspeed = {speed}\n'
    ).with_overrides(**planner.scenario_overrides)
    state = scenario.initial_state([0])
    state.robot[0] = robot
    state.obstacles = np.asarray(walkers, dtype=np.int64).reshape(1, -1, 2)
    state.previous = state.obstacles.copy()
    planner.reset(scenario, state, 0)
    robot_obs, _ = core.observe(scenario.params(), state, obstacles=False)
    return planner, robot_obs


def test_descends_the_goal_field_and_waits_for_a_walker():
    planner, obs = setup((1, 1), [(6, 2)])  # the walker far away: move right, toward the goal
    assert planner.act_batch(obs).tolist() == [0]
    planner, obs = setup((1, 1), [(3, 1)])  # a walker one cell past the next one: (2, 1) is in its reach
    assert planner.act_batch(obs).tolist() == [4]  # wait (0 risk), not the risky step nor a detour
    # the walker on the next cell: right is occupied, waiting is in its reach, left, up and down are
    # not; all three lead one cell away from the goal (equal logits): the lowest action, left
    planner, obs = setup((1, 1), [(2, 1)])
    assert planner.act_batch(obs).tolist() == [1]


def test_without_the_shield_it_walks_into_the_walker():
    planner, obs = setup((1, 1), [(3, 1)])
    planner.shield = False
    assert planner.act_batch(obs).tolist() == [0]


def test_refuses_another_layout_and_bad_options():
    planner = DescentPlanner()
    scenario = parse_scenario(f'name = "hand"\nmap = """\n{PICTURE.strip()}\n"""\n')
    with pytest.raises(ValueError, match="descent planner: reads"):
        planner.reset(scenario, scenario.initial_state([0]), 0)
    with pytest.raises(ValueError, match="radius must be an int >= 1, got 0"):
        make_planner("descent", radius=0)
    with pytest.raises(ValueError, match="shield must be True or False"):
        make_planner("descent", shield=1)
