"""The batched core equals B independent single-environment runs with the same seeds."""

import numpy as np
import pytest

from marl_nav import core, parallel_env
from marl_nav.core import Outcome
from marl_nav.policies import RandomWalk
from marl_nav.scenario import load_scenario

from .helpers import world


def robot_actions(seed: int, n: int) -> np.ndarray:
    """(n, 4) the robot's action preferences at each step of the episode of `seed`, best first.

    Random, biased toward right and up (the goal of A-D), the same in both runs."""
    scores = np.random.default_rng([seed, 7]).random((n, 4)) * [2.0, 1.0, 2.0, 1.0]
    return np.argsort(-scores, axis=1)


def pick(preferences, walls, robot) -> int:
    """The most preferred action that stays on the grid and off the walls (so episodes last)."""
    for action in preferences:
        x, y = robot + core.ROBOT_DELTAS[action]
        if 0 <= x < walls.shape[0] and 0 <= y < walls.shape[1] and not walls[x, y]:
            return int(action)
    return int(preferences[0])


def batched_episodes(scenario, batch: int, total_steps: int):
    """Run `batch` envs on the batched core with auto-reset; env i plays seeds i, i + B, i + 2B, ..."""
    params = scenario.params()
    policy = RandomWalk()
    episode = np.zeros(batch, dtype=np.int64)
    seeds = np.arange(batch)
    state = scenario.initial_state(seeds)
    actions = [robot_actions(int(s), params.max_steps) for s in seeds]
    finished = [[] for _ in range(batch)]
    robot_path = [[tuple(state.robot[i])] for i in range(batch)]
    obstacle_path = [[state.obstacles[i].copy()] for i in range(batch)]
    rewards = [[] for _ in range(batch)]
    observations = [[] for _ in range(batch)]
    for _ in range(total_steps):
        _, obstacle_obs = core.observe(params, state)
        action = np.array([pick(actions[i][state.t[i]], state.walls[i], state.robot[i]) for i in range(batch)])
        result = core.step(params, state, action, policy(obstacle_obs))
        done = result.terminated | result.truncated
        robot_obs, obstacle_obs = core.observe(params, state)  # what each env's agents see now
        for i in range(batch):
            observations[i].append(np.concatenate([robot_obs[i], obstacle_obs[i].ravel()]))
            robot_path[i].append(tuple(state.robot[i]))
            obstacle_path[i].append(state.obstacles[i].copy())
            rewards[i].append(float(result.reward[i]))
            if done[i]:
                finished[i].append(
                    (
                        int(seeds[i]),
                        Outcome(int(result.outcome[i])).name.lower(),
                        robot_path[i],
                        obstacle_path[i],
                        rewards[i],
                        observations[i],
                    )
                )
        if done.any():
            episode[done] += 1
            seeds[done] = np.flatnonzero(done) + batch * episode[done]
            core.assign(state, done, scenario.initial_state(seeds[done]))
            for i in np.flatnonzero(done):
                actions[i] = robot_actions(int(seeds[i]), params.max_steps)
                robot_path[i] = [tuple(state.robot[i])]
                obstacle_path[i] = [state.obstacles[i].copy()]
                rewards[i] = []
                observations[i] = []
    return finished


def single_episode(env, seed: int):
    """The same episode through the PettingZoo env (a batch of one), the scenario's policy moving obstacles."""
    env.reset(seed=seed)
    actions = robot_actions(seed, env.sim.params.max_steps)
    robot_path = [tuple(env.sim.state.robot[0])]
    obstacle_path = [env.sim.state.obstacles[0].copy()]
    rewards, observations = [], []
    t = 0
    while env.agents:
        action = pick(actions[t], env.sim.state.walls[0], env.sim.state.robot[0])
        obs, reward, _, _, infos = env.step({"robot": action})
        observations.append(np.concatenate([obs[agent].ravel() for agent in env.possible_agents]))
        t += 1
        robot_path.append(tuple(env.sim.state.robot[0]))
        obstacle_path.append(env.sim.state.obstacles[0].copy())
        rewards.append(reward["robot"])
    return seed, Outcome(infos["robot"]["outcome"]).name.lower(), robot_path, obstacle_path, rewards, observations


@pytest.mark.parametrize(
    ("name", "overrides"), [("A", {}), ("B", {"max_steps": 20}), ("D", {"speed": 3}), ("train", {})]
)
def test_batched_core_equals_independent_single_env_runs(name, overrides):
    scenario = load_scenario(name, **overrides)
    batch = 6
    finished = batched_episodes(scenario, batch, total_steps=120)
    env = parallel_env(scenario)
    compared = 0
    for i in range(batch):
        assert finished[i], "every env should finish an episode within 120 random steps"
        for seed, outcome, robot_path, obstacle_path, rewards, observations in finished[i]:
            s_seed, s_outcome, s_robot, s_obstacles, s_rewards, s_observations = single_episode(env, seed)
            assert (seed, outcome) == (s_seed, s_outcome)
            assert robot_path == s_robot
            assert len(obstacle_path) == len(s_obstacles)
            assert all((a == b).all() for a, b in zip(obstacle_path, s_obstacles, strict=True))
            assert rewards == s_rewards
            assert all((a == b).all() for a, b in zip(observations, s_observations, strict=True))
            compared += 1
    assert compared > batch  # auto-reset episodes were compared too


def test_generator_layouts_batched_equal_one_by_one():
    scenario = load_scenario("train")
    seeds = [3, 17, 3, 2**40]
    batch = scenario.initial_state(seeds)
    for i, seed in enumerate(seeds):
        one = scenario.initial_state([seed])
        for field in ("walls", "goal", "robot", "obstacles", "key", "t"):
            assert (getattr(batch, field)[i] == getattr(one, field)[0]).all()
    assert (batch.walls[0] == batch.walls[2]).all() and (batch.obstacles[0] == batch.obstacles[2]).all()
    assert not (batch.obstacles[0] == batch.obstacles[1]).all()


def test_one_step_of_a_mixed_batch_equals_each_env_alone():
    # four hand-built worlds of one shape that end differently in the same step
    pictures = [
        "R0..G\n.....\n.....",  # walks into obstacle 0
        "...RG\n....0\n.....",  # reaches the goal
        ".....\n.....\nR0..G",  # leaves the grid downwards
        ".....\nR....\n..0.G",  # keeps running
    ]
    params, _ = world(pictures[0], speed=2)
    states = [world(p, speed=2)[1] for p in pictures]
    action = np.array([0, 0, 3, 2])
    moves = np.array([[[2, 2]], [[1, 2]], [[2, 1]], [[1, 1]]])
    batch = core.concat_states([s.copy() for s in states])
    result = core.step(params, batch, action, moves)
    assert [Outcome(int(o)) for o in result.outcome] == [
        Outcome.COLLISION_DYNAMIC,
        Outcome.SUCCESS,
        Outcome.COLLISION_OFF_GRID,
        Outcome.RUNNING,
    ]
    for i, state in enumerate(states):
        alone = core.step(params, state, action[i : i + 1], moves[i : i + 1])
        assert alone.outcome[0] == result.outcome[i] and alone.reward[0] == result.reward[i]
        assert (alone.trajectory[0] == result.trajectory[i]).all()
        assert (state.robot[0] == batch.robot[i]).all() and (state.obstacles[0] == batch.obstacles[i]).all()
    robot_obs, obstacle_obs = core.observe(params, batch)
    for i, state in enumerate(states):
        r, o = core.observe(params, state)
        assert (r[0] == robot_obs[i]).all() and (o[0] == obstacle_obs[i]).all()


def test_assign_and_index_touch_only_the_selected_envs():
    scenario = load_scenario("A")
    state = scenario.initial_state([0, 1, 2])
    before = state.copy()
    fresh = scenario.initial_state([9])
    fresh.t[:] = 0
    state.t[:] = 5
    core.assign(state, np.array([False, True, False]), fresh)
    assert state.key[1] == fresh.key[0] and state.t.tolist() == [5, 0, 5]
    assert state.key[0] == before.key[0] and state.key[2] == before.key[2]
    sub = state.index(np.array([True, False, True]))
    assert sub.batch_size == 2 and sub.key.tolist() == [before.key[0], before.key[2]]
    sub.robot[0] = (7, 7)
    assert tuple(state.robot[0]) == tuple(before.robot[0])  # index copies


def test_index_with_an_integer_keeps_the_batch_axis():
    state = load_scenario("train").initial_state([4, 5, 6])
    one = state.index(1)
    assert one.batch_size == 1 and one.walls.shape == (1, *state.walls.shape[1:])
    for name in ("walls", "goal", "robot", "obstacles", "key", "t"):
        assert (getattr(one, name)[0] == getattr(state, name)[1]).all()
    assert (state.index(np.int64(-1)).key == state.key[-1:]).all()
