"""Seeding: a seed fixes the episode, and the obstacles' trajectories do not depend on the robot."""

import numpy as np
import pytest

from marl_nav import core, parallel_env, run_episode
from marl_nav.core import Outcome
from marl_nav.policies import RandomPlanner, RandomWalk
from marl_nav.scenario import load_scenario, parse_scenario


def play(scenario, seed: int, robot_actions):
    """Core episode of `seed` with the random walk; (obstacle cells per step, outcome per step).

    `robot_actions` is a sequence of actions or a function (state, t) -> action."""
    params = scenario.params()
    state = scenario.initial_state([seed])
    policy = RandomWalk()
    cells, outcomes = [state.obstacles[0].copy()], []
    for t in range(params.max_steps):
        action = robot_actions(state, t) if callable(robot_actions) else robot_actions[t]
        _, obstacle_obs = core.observe(params, state)
        result = core.step(params, state, np.array([action]), policy(obstacle_obs))
        cells.append(state.obstacles[0].copy())
        outcomes.append(Outcome(int(result.outcome[0])))
        if outcomes[-1] != Outcome.RUNNING:
            break
    return cells, outcomes


def wanderer(seed: int):
    """A robot that walks at random but never off the grid or into a wall (its own random stream)."""
    rng = np.random.default_rng([seed, 1])

    def act(state, t):
        legal = [
            a
            for a, (dx, dy) in enumerate(core.ROBOT_DELTAS)
            if 0 <= state.robot[0, 0] + dx < state.walls.shape[1]
            and 0 <= state.robot[0, 1] + dy < state.walls.shape[2]
            and not state.walls[0, state.robot[0, 0] + dx, state.robot[0, 1] + dy]
        ]
        return int(rng.choice(legal))

    return act


@pytest.mark.parametrize("name", ["A", "D", "train"])
def test_same_seed_same_trajectory(name):
    env = parallel_env(name)
    first = run_episode(env, RandomPlanner(), seed=11)
    again = run_episode(env, RandomPlanner(), seed=11)
    fresh = run_episode(parallel_env(name), RandomPlanner(), seed=11)
    for other in (again, fresh):
        assert (other.outcome, other.steps, other.episode_return) == (first.outcome, first.steps, first.episode_return)
        assert other.robot_path == first.robot_path
        assert all((a == b).all() for a, b in zip(other.obstacle_paths, first.obstacle_paths, strict=True))


def test_different_seeds_differ():
    scenario = load_scenario("A", max_steps=30)
    dodge = [2, 3] * 15  # up and down next to the start
    a, _ = play(scenario, 0, dodge)
    b, _ = play(scenario, 1, dodge)
    n = min(len(a), len(b))
    assert n > 3 and any((x != y).any() for x, y in zip(a[1:n], b[1:n], strict=True))


@pytest.mark.parametrize(("name", "overrides"), [("A", {}), ("C", {"speed": 3}), ("train", {})])
def test_obstacle_trajectories_do_not_depend_on_the_robot(name, overrides):
    # Two robots that wander differently (and may reach the goal, hit a wall or an obstacle): while
    # both episodes run, the obstacles are in the same cells after every step. A step in which one
    # robot reaches the goal freezes its obstacles (step order 2), so the comparison stops there.
    scenario = load_scenario(name, max_steps=200, **overrides)
    compared = 0
    for seed in range(8):
        cells_a, out_a = play(scenario, seed, [0, 1] * 100)  # right, left, right, ...
        cells_b, out_b = play(scenario, seed, wanderer(seed))
        n = min(len(out_a), len(out_b))
        for t in range(n):
            if Outcome.SUCCESS in (out_a[t], out_b[t]):
                break
            assert (cells_a[t + 1] == cells_b[t + 1]).all(), f"seed {seed}, step {t}"
            compared += 1
        assert (cells_a[0] == cells_b[0]).all()
    assert compared >= 100


def test_obstacle_trajectories_do_not_depend_on_the_robot_over_a_long_horizon():
    # The robot starts in a pocket of three cells, (0,1), (0,0), (1,0), closed by walls and by the
    # goal (which obstacles cannot enter), so no obstacle can reach it. One robot goes down and up,
    # the other down, then right and left: both survive all 100 steps, the 6 walkers roam the rest.
    text = """
name = "pocket"
max_steps = 100
map = '''
o...o....
.........
...o.....
.........
....o...o
.........
G....o...
S#.......
..#......
'''
[obstacles]
speed = 2
"""
    scenario = parse_scenario(text)
    cells_a, out_a = play(scenario, 5, [3, 2] * 50)
    cells_b, out_b = play(scenario, 5, [3] + [0, 1] * 49 + [0])
    assert out_a == out_b == [Outcome.RUNNING] * 99 + [Outcome.TIMEOUT]
    assert all((a == b).all() for a, b in zip(cells_a, cells_b, strict=True))
    moved = sum((a != b).any() for a, b in zip(cells_a[:-1], cells_a[1:], strict=True))
    assert moved == 100  # the walkers did move every step
