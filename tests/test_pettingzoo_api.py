"""The PettingZoo view under PettingZoo's own checkers, plus the contract they do not cover."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import marl_nav
from marl_nav.core import Outcome
from marl_nav.policies import RandomWalk

pytestmark = pytest.mark.filterwarnings("error")  # a checker's warning is a failure

SCENARIOS = ["A", "B", "C", "D", "train"]


def seeded_env(scenario, seed=0, **kwargs):
    """An env whose action spaces sample reproducibly (the checkers sample from them)."""
    env = marl_nav.parallel_env(scenario, **kwargs)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    return env


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_parallel_api(scenario):
    parallel_api_test(seeded_env(scenario), num_cycles=250)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_parallel_seed(scenario):
    parallel_seed_test(lambda: seeded_env(scenario), num_cycles=250)


@pytest.mark.parametrize("speed", [1, 3])
def test_parallel_api_at_speed(speed):
    # obstacle actions are k sub-moves, MultiDiscrete([5] * k)
    parallel_api_test(seeded_env("A", speed=speed), num_cycles=250)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_spaces_are_cached_per_agent(scenario):
    env = marl_nav.parallel_env(scenario)
    k = env.scenario.speed
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
    assert env.action_space("robot").n == 4
    assert env.observation_space("robot").shape == (8,)
    for name in env.possible_agents[1:]:
        assert env.action_space(name).nvec.tolist() == [5] * k
        assert env.observation_space(name).shape == (8 + k,)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_observations_lie_in_their_spaces(scenario):
    env = seeded_env(scenario, seed=3)
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        while True:
            for agent, value in obs.items():
                assert env.observation_space(agent).contains(value), (agent, value)
            if not env.agents:
                break
            obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})


def test_agents_are_named_and_sized_by_the_scenario():
    env = marl_nav.parallel_env("D")
    assert env.possible_agents == ["robot"] + [f"obstacle_{i}" for i in range(env.scenario.n_obstacles)]
    assert env.agents == []
    env.reset(seed=0)
    assert env.agents == env.possible_agents and env.agents is not env.possible_agents


def finish(env, policy, seed):
    """Play one episode; return the last step's outputs."""
    obs, _ = env.reset(seed=seed)
    while True:
        obs, rewards, terms, truncs, infos = env.step({"robot": policy(obs["robot"])})
        if not env.agents:
            return rewards, terms, truncs, infos


def test_all_agents_end_together_on_termination():
    env = marl_nav.parallel_env("A")
    rewards, terms, truncs, infos = finish(env, lambda obs: 3, seed=0)  # down from (0, 0): off the grid
    assert env.agents == []
    assert set(terms) == set(truncs) == set(rewards) == set(env.possible_agents)
    assert all(terms.values()) and not any(truncs.values())
    assert infos["robot"]["outcome"] == Outcome.COLLISION_OFF_GRID
    assert rewards["robot"] == env.scenario.rewards.collision
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"robot": 0})


def test_all_agents_end_together_on_truncation():
    env = marl_nav.parallel_env("A", obstacle_policy="stationary", max_steps=7)
    actions = iter([0, 1] * 10)  # right, left, right...: never leaves the bottom-left free cells
    rewards, terms, truncs, infos = finish(env, lambda obs: next(actions), seed=0)
    assert env.agents == []
    assert all(truncs.values()) and not any(terms.values())
    assert set(truncs) == set(env.possible_agents)
    assert infos["robot"] == {"outcome": Outcome.TIMEOUT, "t": 7}


def test_success_reports_the_goal_reward():
    env = marl_nav.parallel_env("A", obstacle_policy="stationary")
    path = [0] * 14 + [2] * 14  # along the bottom row, then up the right column
    steps = iter(path)
    rewards, terms, _, infos = finish(env, lambda obs: next(steps), seed=0)
    # stationary obstacles on A do not stand on that path, so the robot arrives
    assert infos["robot"] == {"outcome": Outcome.SUCCESS, "t": len(path)}
    assert rewards["robot"] == env.scenario.rewards.goal and all(terms.values())


def test_left_out_obstacles_follow_the_scenario_policy():
    """Omitting every obstacle's action equals passing RandomWalk's actions explicitly."""
    scripted, explicit = marl_nav.parallel_env("B", speed=2), marl_nav.parallel_env("B", speed=2)
    obs_a, _ = scripted.reset(seed=11)
    obs_b, _ = explicit.reset(seed=11)
    walk = RandomWalk()
    for robot_action in [0, 2, 1, 2, 0, 0, 2, 3]:
        moves = walk(np.stack([obs_b[n] for n in explicit.obstacle_names])[None])[0]
        obs_a, rew_a, *_ = scripted.step({"robot": robot_action})
        obs_b, rew_b, *_ = explicit.step(
            {"robot": robot_action} | dict(zip(explicit.obstacle_names, moves, strict=True))
        )
        for agent in obs_a:
            np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
        assert rew_a == rew_b
        if not scripted.agents:
            break


def test_obstacle_actions_are_applied():
    env = marl_nav.parallel_env("A", speed=2)
    env.reset(seed=0)
    before = env.sim.state.obstacles[0].copy()
    stay = {name: [4, 4] for name in env.obstacle_names}
    env.step({"robot": 2} | stay)
    np.testing.assert_array_equal(env.sim.state.obstacles[0], before)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        ({}, "must contain 'robot'"),
        ({"robot": 4}, "robot action 4 is invalid; allowed: 0 right"),
        ({"robot": 0, "obstacle_0": [5]}, "obstacle_0 action .* is invalid; allowed: 1 sub-moves in 0..4"),
        ({"robot": 0, "obstacle_1": [0, 0]}, "obstacle_1 action .* is invalid"),
        ({"robot": 0, "obstacle_0": [1], "obstacle_2": [-1]}, "obstacle_2 action .* is invalid"),
        ({"robot": 0, "obstacle_0": "x"}, "obstacle_0 action 'x' is invalid"),
    ],
)
def test_bad_actions_raise_one_line_errors(actions, message):
    env = marl_nav.parallel_env("A")
    env.reset(seed=0)
    before = env.sim.state.copy()
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    # a refused step changes nothing: the episode goes on from where it was
    for name in ("robot", "obstacles", "t"):
        np.testing.assert_array_equal(getattr(env.sim.state, name), getattr(before, name))
    env.step({"robot": 2})
    assert env.sim.state.t[0] == 1


def test_render_modes():
    env = marl_nav.parallel_env("A", render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    rows = text.splitlines()
    assert rows[-1] == "t=0" and len(rows) == 16 and all(len(r) == 15 for r in rows[:-1])
    assert rows[14][0] == "R" and rows[0][14] == "G"  # start (0, 0) bottom-left, goal top-right
    assert sum(r.count("o") for r in rows) == env.scenario.n_obstacles
    env.step({"robot": 0})
    assert env.render().splitlines()[14][:2] == ".R"  # no obstacle can reach (1, 0) in one step

    env = marl_nav.parallel_env("B", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    assert image.shape[0] % env.scenario.height == 0 and image.shape[1] % env.scenario.width == 0
    cell = image.shape[0] // env.scenario.height
    robot_pixel = image[-cell // 2, cell // 2]  # the centre of cell (0, 0), bottom-left
    goal_pixel = image[cell // 2, -cell // 2]  # cell (14, 14), top-right
    assert tuple(robot_pixel) == marl_nav.render.COLORS["robot"]
    assert tuple(goal_pixel) == marl_nav.render.COLORS["goal"]

    assert marl_nav.parallel_env("A").render() is None
    with pytest.raises(ValueError, match="render_mode 'human' is not supported; allowed: None, ansi, rgb_array"):
        marl_nav.parallel_env("A", render_mode="human")


def test_reset_without_seed_follows_the_env_rng():
    a, b = marl_nav.parallel_env("train"), marl_nav.parallel_env("train")
    a.reset(seed=5)
    b.reset(seed=5)
    for _ in range(3):
        obs_a, _ = a.reset()
        obs_b, _ = b.reset()
        assert a.sim.seed == b.sim.seed
        np.testing.assert_array_equal(a.sim.state.walls, b.sim.state.walls)
    assert len({a.reset()[0]["obstacle_0"].tobytes() for _ in range(4)}) > 1


def test_diagonal_sensing_under_the_checkers():
    # beyond the paper: the robot's observation grows from 8 to 12 values
    env = seeded_env("C", diagonals=True)
    assert env.observation_space("robot").shape == (12,)
    parallel_api_test(env, num_cycles=100)
    assert marl_nav.robot_env("C", diagonals=True).observation_space.shape == (12,)
