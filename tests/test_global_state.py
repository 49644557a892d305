"""The global state (PettingZoo `state()`, TorchRL "state") and the input hygiene of scenario files."""

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import marl_nav
from marl_nav import core
from marl_nav.rl import NavEnv
from marl_nav.scenario import ScenarioError, load_scenario, parse_scenario
from tests.core.helpers import world

pytestmark = pytest.mark.filterwarnings("error")


def test_the_layout_on_a_hand_built_state():
    params, state = world(
        """
        ..#G
        .0..
        R..1
        """,
        max_steps=10,
        speed=2,
    )
    state.t[:] = 4
    state.obstacles[0, 1] = core.ABSENT  # walker 1 absent: nowhere in the state
    s = core.global_state(params, state)
    assert s.shape == (1, core.state_dim(params)) == (1, 4 * 4 * 3 + 2) and s.dtype == np.float32
    grid = s[0, :48].reshape(4, 4, 3)  # [channel, x, y]
    assert [tuple(np.argwhere(grid[c]).ravel()) for c in range(4)] == [(2, 2), (3, 2), (0, 0), (1, 1)]
    assert grid.sum() == 4
    assert s[0, 0 * 12 + 2 * 3 + 2] == 1  # entry c W H + x H + y: the wall at (2, 2)
    assert s[0, -2] == 4 / 10 and s[0, -1] == 2 / 16
    state.speed[:] = 1  # the environment's own k
    assert core.global_state(params, state)[0, -1] == 1 / 16


def test_pettingzoo_state_and_the_wrapper_and_navenv_agree():
    env = marl_nav.parallel_env("train", speed=[1, 4], n_obstacles=[2, 6])
    assert env.state_space.shape == (4 * 15 * 15 + 2,)
    with pytest.raises(RuntimeError, match="before reset"):
        env.state()
    env.reset(seed=3)
    assert env.state_space.contains(env.state())
    np.testing.assert_array_equal(env.state(), core.global_state(env.sim.params, env.sim.state)[0])
    parallel_api_test(marl_nav.parallel_env("A"), num_cycles=20)  # checks state() against state_space
    wrapper = PettingZooWrapper(marl_nav.parallel_env("B", obstacle_policy="stationary"), return_state=True)
    check_env_specs(wrapper, seed=0)
    native = NavEnv("B", batch_size=[1], seed=5, return_state=True, obstacle_policy="stationary")
    check_env_specs(native, seed=0)
    assert native.observation_spec["state"].shape == (1, 4 * 15 * 15 + 2)
    native = NavEnv("B", batch_size=[1], seed=5, return_state=True, obstacle_policy="stationary")
    wrapped = wrapper.reset(seed=5)
    mine = native.reset()
    assert torch.equal(mine["state"], wrapped["state"].view(1, -1))
    for action in (0, 2, 2):  # the walkers stay (given to the wrapper, the env's policy in NavEnv)
        mine["robot", "action"] = torch.full((1, 1), action)
        wrapped["robot", "action"] = torch.full((1,), action)
        wrapped["obstacle", "action"] = torch.full(wrapped["obstacle", "observation"].shape[:-1] + (1,), 4)
        mine, wrapped = native.step(mine)["next"], wrapper.step(wrapped)["next"]
        assert torch.equal(mine["state"], wrapped["state"].view(1, -1))
        assert mine["state"][0, -2] > 0  # t moved on
    assert "state" not in NavEnv("B", batch_size=[2], seed=0).reset()  # opt-in, as the wrapper's
    # with randomized tasks too: a fixed size whatever the episode's walker count and speed
    drawn = NavEnv("train", batch_size=[3], seed=0, return_state=True, speed=[1, 6], n_obstacles=[2, 8])
    check_env_specs(drawn, seed=0)
    td = drawn.reset()
    np.testing.assert_array_equal(td["state"].numpy(), core.global_state(drawn.params, drawn.state))


def test_the_example_of_the_env_spec():
    params, state = world(
        """
        ...G
        .#..
        .0..
        R...
        """
    )
    s = core.global_state(params, state)[0]
    assert len(s) == 66 and np.flatnonzero(s).tolist() == [6, 31, 32, 53, 65] and s[65] == 1 / 16


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_rewards_must_be_finite(value):
    text = f'name = "r"\nlidar_range = 1\nmap = """\nS.\n.G\n"""\n[rewards]\ngoal = {value}\n'
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "r.toml")
    message = str(info.value)
    assert message.startswith("r.toml: field 'rewards.goal': must be a finite number") and "\n" not in message
    with pytest.raises(ScenarioError, match="field 'rewards.collision': must be a finite number"):
        load_scenario("A", rewards={"collision": float(value)})
    with pytest.raises(ScenarioError, match="field 'rewards.closer': must be a finite number"):
        load_scenario("A", rewards=core.Rewards(closer=float(value)))


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    text = 'name = "bom"\nlidar_range = 1\nmap = """\nS.\n.G\n"""\n'
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_scenario(path).name == "bom"
    assert parse_scenario("\ufeff" + text).name == "bom"
