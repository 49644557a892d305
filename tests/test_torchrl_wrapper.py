"""The PettingZoo env under TorchRL's `PettingZooWrapper`, with the scripted obstacle module."""

import importlib.metadata

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import marl_nav
from marl_nav.core import Outcome
from marl_nav.policies import RandomWalk

# TorchRL warns when PettingZoo is not the version it is written against: a warning fails here
pytestmark = pytest.mark.filterwarnings("error")


def wrapped(scenario="A", **kwargs):
    return PettingZooWrapper(marl_nav.parallel_env(scenario, **kwargs))


def random_robot(seed: int, one_hot: bool = False) -> TensorDictModule:
    """The robot group's actor: uniform actions from its own seeded generator."""
    generator = torch.Generator().manual_seed(seed)

    def act(obs):
        action = torch.randint(0, 4, obs.shape[:-1], generator=generator)
        return torch.nn.functional.one_hot(action, 4) if one_hot else action

    return TensorDictModule(act, in_keys=[("robot", "observation")], out_keys=[("robot", "action")])


def test_pinned_pettingzoo_version():
    assert importlib.metadata.version("pettingzoo") == "1.24.3"


@pytest.mark.parametrize(("scenario", "speed"), [("A", 1), ("C", 3), ("train", 2)])
def test_check_env_specs(scenario, speed):
    check_env_specs(wrapped(scenario, speed=speed), seed=0)


def test_group_and_key_layout():
    env = wrapped("B", speed=2)
    k, n = 2, env._env.scenario.n_obstacles
    assert env.group_map == {"robot": ["robot"], "obstacle": [f"obstacle_{i}" for i in range(n)]}
    assert env.full_action_spec["robot", "action"].shape == (1,)
    assert env.full_action_spec["obstacle", "action"].shape == (n, k)
    assert env.full_action_spec["obstacle", "action"].dtype == torch.int64
    assert env.full_observation_spec["robot", "observation"].shape == (1, 8)
    assert env.full_observation_spec["obstacle", "observation"].shape == (n, 8 + k)
    td = env.reset(seed=0)
    assert td["robot", "info", "outcome"].item() == Outcome.RUNNING and td["robot", "info", "t"].item() == 0


@pytest.mark.parametrize("speed", [1, 3])
def test_rollout_with_the_scripted_obstacle_module(speed):
    """A rollout under the wrapper is the native episode with the scenario's obstacle policy."""
    env = wrapped("D", speed=speed)
    policy = TensorDictSequential(random_robot(0), RandomWalk().as_module("obstacle"))
    rollout = env.rollout(300, policy=policy, auto_reset=False, tensordict=env.reset(seed=3))
    assert rollout["next", "done"][-1].item() and not rollout["next", "done"][:-1].any()

    # the module's actions are RandomWalk's on the obstacle observations
    obstacle_obs = rollout["obstacle", "observation"]
    expected = torch.from_numpy(RandomWalk()(obstacle_obs.numpy()))
    assert torch.equal(rollout["obstacle", "action"], expected)
    assert env.full_action_spec["obstacle", "action"].is_in(rollout["obstacle", "action"][0])

    # replaying the robot's actions natively, obstacles left to the scenario's policy
    native = marl_nav.parallel_env("D", speed=speed)
    obs, _ = native.reset(seed=3)
    for t, action in enumerate(rollout["robot", "action"][:, 0].tolist()):
        np.testing.assert_array_equal(rollout["robot", "observation"][t, 0].numpy(), obs["robot"])
        np.testing.assert_array_equal(rollout["obstacle", "observation"][t, 0].numpy(), obs["obstacle_0"])
        obs, rewards, *_, infos = native.step({"robot": action})
        assert rollout["next", "robot", "reward"][t, 0, 0].item() == pytest.approx(rewards["robot"])
    assert native.agents == []
    outcome = rollout["next", "robot", "info", "outcome"][-1].item()
    assert outcome == infos["robot"]["outcome"] != Outcome.RUNNING


def test_one_hot_actions():
    env = PettingZooWrapper(marl_nav.parallel_env("A", speed=2), categorical_actions=False)
    assert env.full_action_spec["obstacle", "action"].shape == (3, 2, 5)
    policy = TensorDictSequential(random_robot(1, one_hot=True), RandomWalk().as_module("obstacle", one_hot=True))
    rollout = env.rollout(50, policy=policy, auto_reset=False, tensordict=env.reset(seed=0))
    moves = rollout["obstacle", "action"].argmax(-1)
    assert torch.equal(moves, torch.from_numpy(RandomWalk()(rollout["obstacle", "observation"].numpy())))
    assert env.full_action_spec["obstacle", "action"].is_in(rollout["obstacle", "action"][0])


def test_auto_reset_across_episodes():
    env = wrapped("C")
    env.set_seed(0)
    policy = TensorDictSequential(random_robot(2), RandomWalk().as_module("obstacle"))
    rollout = env.rollout(120, policy=policy, break_when_any_done=False)
    done = rollout["next", "done"][:, 0]
    assert rollout.shape == (120,) and done.sum() >= 2  # random robots end episodes quickly
    # the step after an episode's end starts a fresh episode at t = 0 from the start cell
    after = torch.nonzero(done[:-1])[:, 0] + 1
    scenario = env._env.scenario
    start = torch.tensor(scenario.start, dtype=torch.float32) / torch.tensor([scenario.width, scenario.height])
    assert torch.allclose(rollout["robot", "observation"][after, 0, :2], start.expand(len(after), 2))
    assert (rollout["robot", "info", "t"][after] == 0).all()
