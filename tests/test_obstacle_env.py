"""The obstacles' learning envs: PettingZoo `obstacle_env`, TorchRL `ObstacleEnv` and the wrapper."""

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test, parallel_seed_test
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs, step_mdp

import marl_nav
from marl_nav import core
from marl_nav.objectives import OBJECTIVES, Transition
from marl_nav.policies import RandomWalk
from marl_nav.policies.driver import RobotDriver
from marl_nav.policies.registry import make_planner
from marl_nav.rl import ObstacleEnv

pytestmark = pytest.mark.filterwarnings("error")


@pytest.mark.parametrize("objective", ["adversary", "yield"])
def test_pettingzoo_checkers(objective):
    parallel_api_test(marl_nav.obstacle_env("B", robot="dqn", objective=objective), num_cycles=120)
    parallel_seed_test(lambda: marl_nav.obstacle_env("A", robot="astar", objective=objective))


@pytest.mark.parametrize(("objective", "speed"), [("adversary", 1), ("yield", 2)])
def test_check_env_specs_obstacles_acting_robot_frozen(objective, speed):
    """The obstacle group is the only one acting: its actions, rewards and dones carry the specs."""
    wrapped = PettingZooWrapper(marl_nav.obstacle_env("B", robot="dqn", objective=objective, speed=speed))
    check_env_specs(wrapped, seed=0)
    assert wrapped.group_map == {"obstacle": [f"obstacle_{i}" for i in range(4)]}
    native = ObstacleEnv("B", batch_size=[3], seed=0, robot="dqn", objective_=objective, speed=speed)
    check_env_specs(native)
    extra = 2 if objective == "yield" else 0
    assert native.full_observation_spec["obstacle", "observation"].shape == (3, 4, 8 + speed + extra)
    assert list(native.full_action_spec.keys()) == ["obstacle"]  # the robot is not an agent here
    assert native.full_action_spec["obstacle", "action"].shape == (3, 4, speed)


@pytest.mark.parametrize("objective", ["adversary", "yield"])
def test_native_env_plays_the_wrapped_pettingzoo_episodes(objective):
    """ObstacleEnv with B = 1 and seed s equals PettingZooWrapper(obstacle_env) reset with s, step for step."""
    native = ObstacleEnv("B", seed=3, robot="dqn", objective_=objective)
    torch.manual_seed(0)
    rollout = native.rollout(150, break_when_any_done=False)[0]
    wrapped = PettingZooWrapper(marl_nav.obstacle_env("B", robot="dqn", objective=objective))
    td = wrapped.reset(seed=3)
    assert torch.equal(td["obstacle", "observation"], rollout["obstacle", "observation"][0])
    for t in range(150):
        td["obstacle", "action"] = rollout["obstacle", "action"][t]
        td = wrapped.step(td)
        for key in (("obstacle", "observation"), ("obstacle", "reward"), ("obstacle", "done"), "done"):
            assert torch.equal(td["next", key], rollout["next", key][t]), (t, key)
        td = wrapped.reset() if td["next", "done"].any() else step_mdp(td)
    assert rollout["next", "done"].sum() >= 3  # several episodes, through auto-reset


def test_rewards_are_the_objective_of_each_step():
    """The env's obstacle rewards equal the objective on the core's own transition."""
    env = marl_nav.obstacle_env("B", robot="dqn", objective="adversary")
    obs, _ = env.reset(seed=5)
    walk = RandomWalk()
    robot = make_planner("dqn")
    for _ in range(40):
        state = env.sim.state.copy()
        moves = walk(np.stack([obs[a][:9] for a in env.agents])[None])[0]
        action = robot.act(env.sim.robot_obs, state)
        obs, rewards, *_ = env.step({a: moves[i] for i, a in enumerate(env.agents)})
        before = Transition.snapshot(state)
        result = core.step(env.sim.params, state, np.array([action]), moves[None])
        expected = OBJECTIVES["adversary"](Transition.of(env.sim.params, before, state, result))
        if not env.agents:
            break
        np.testing.assert_allclose([rewards[a] for a in env.possible_agents], expected[0])


def test_the_frozen_robot_plays_as_run_episode_drives_it():
    """A reset/act planner inside the env (a copy per env) acts as `marl_nav.run_episode` has it act."""
    scenario = marl_nav.load_scenario("B", obstacle_policy="random_walk")
    native = ObstacleEnv(scenario, batch_size=[2], seed=11, robot="astar")
    walk = RandomWalk()
    td = native.reset()
    seeds = native.episode_seed.copy()
    paths = [[tuple(native.state.robot[i])] for i in range(2)]
    done = np.zeros(2, dtype=bool)
    while not done.all():
        obs = td["obstacle", "observation"].numpy()
        td["obstacle", "action"] = torch.from_numpy(walk(obs))
        td = native.step(td)
        for i in np.flatnonzero(~done):
            paths[i].append(tuple(native.state.robot[i]))
        done |= td["next", "done"].squeeze(-1).numpy()
        td = step_mdp(td)
        if done.any():
            break
    env = marl_nav.parallel_env(scenario)
    for i in np.flatnonzero(done):
        episode = marl_nav.run_episode(env, make_planner("astar"), seed=int(seeds[i]))
        assert [tuple(map(int, c)) for c in episode.robot_path] == [tuple(map(int, c)) for c in paths[i]]


def test_driver_batched_and_per_env():
    assert RobotDriver("dqn", 4).batched and RobotDriver("astar", 4).copies is not None
    with pytest.raises(ValueError, match="planner arguments go with a planner name"):
        RobotDriver(make_planner("astar"), 2, horizon=3)
    with pytest.raises(ValueError, match="unknown planner 'nope'"):
        ObstacleEnv("B", robot="nope")
    with pytest.raises(ValueError, match="unknown objective 'nope'"):
        marl_nav.obstacle_env("B", objective="nope")
    env = ObstacleEnv("B", robot="dqn")
    env.reset()
    with pytest.raises(KeyError, match=r"no \('obstacle', 'action'\)"):
        env.step(env.reset())
