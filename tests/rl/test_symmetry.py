"""The grid's symmetries (marl_nav.rl.symmetry): the observation of a mapped state is the mapped observation."""

import numpy as np
import pytest
import torch

from marl_nav import core
from marl_nav.policies import obstacle_policy
from marl_nav.policies.ppo import observation_layout
from marl_nav.rl.symmetry import N_SYMMETRIES, Symmetries, move
from marl_nav.scenario import load_scenario

# the imitate preset's sensing: 11x11 window with the goal field, speed, forecasts; 5 actions
SENSING = dict(observation="local", sensing_radius=5, observe_goal_field=True, observe_speed=True,
               observe_forecast=True, actions=5, speed=[1, 6], n_obstacles=[2, 8], random_start_goal=True)  # fmt: skip


def cell(g: int, p: np.ndarray, w: int) -> np.ndarray:
    """g of cells (..., 2) of a w x w grid, about its centre."""
    x, y = move(g, 2 * p[..., 0] - (w - 1), 2 * p[..., 1] - (w - 1))
    return np.stack([(x + w - 1) // 2, (y + w - 1) // 2], -1)


def grid(g: int, a: np.ndarray) -> np.ndarray:
    """g of per-cell arrays (B, W, H) indexed [x, y]."""
    if g & 1:
        a = a.transpose(0, 2, 1)
    if g & 2:
        a = a[:, ::-1]
    if g & 4:
        a = a[:, :, ::-1]
    return np.ascontiguousarray(a)


def mapped(g: int, state: core.State, w: int) -> core.State:
    absent = state.obstacles[..., 0] < 0
    obstacles, previous = cell(g, state.obstacles, w), cell(g, state.previous, w)
    obstacles[absent], previous[state.previous[..., 0] < 0] = core.ABSENT, core.ABSENT
    return core.State(
        walls=grid(g, state.walls), goal=cell(g, state.goal, w), robot=cell(g, state.robot, w),
        obstacles=obstacles, key=state.key.copy(), t=state.t.copy(), previous=previous,
        goal_distance=grid(g, state.goal_distance), speed=state.speed.copy(),
    )  # fmt: skip


def states():
    """Training-task states a few steps in (walkers moved: the before layer differs from now)."""
    scenario = load_scenario("train", **SENSING)
    params, drive = scenario.params(), obstacle_policy(scenario.obstacle_policy)
    state = scenario.initial_state(np.arange(24))
    for _ in range(3):
        _, obstacle_obs = core.observe(params, state)
        core.step(params, state, np.full(24, 4), drive(obstacle_obs, state))  # wait: nobody leaves early
    return scenario, params, state


@pytest.mark.parametrize("g", range(N_SYMMETRIES))
def test_the_observation_of_the_mapped_state_is_the_mapped_observation(g):
    scenario, params, state = states()
    assert (state.previous != state.obstacles).any()
    sym = Symmetries(observation_layout(params), params.width)
    obs = torch.from_numpy(core.observe(params, state)[0])
    want = torch.from_numpy(core.observe(params, mapped(g, state, params.width))[0])
    labels = torch.arange(len(obs)) % 5
    got, actions = sym.apply(obs, labels, torch.full((len(obs),), g))
    torch.testing.assert_close(got, want, rtol=0, atol=1e-6)
    deltas = core.action_deltas(5)
    for a, b in zip(labels.tolist(), actions.tolist(), strict=True):  # g of the move is the mapped action's move
        assert tuple(move(g, *deltas[a])) == tuple(deltas[b])
    assert (g == 0) == torch.equal(got, obs)


def test_per_label_symmetries_and_every_action_set():
    scenario, params, state = states()
    sym = Symmetries(observation_layout(params), params.width)
    obs = torch.from_numpy(core.observe(params, state)[0])
    g = torch.arange(len(obs)) % N_SYMMETRIES
    got, _ = sym.apply(obs, torch.zeros(len(obs), dtype=torch.int64), g)
    for i in range(len(obs)):
        one, _ = sym.apply(obs[i : i + 1], torch.zeros(1, dtype=torch.int64), g[i : i + 1])
        assert torch.equal(got[i], one[0])
    for n in (4, 8, 9):  # each action set is closed under the 8 symmetries
        layout = dict(observation_layout(params), actions=n)
        perms = Symmetries(layout, params.width).actions
        assert all(sorted(row.tolist()) == list(range(n)) for row in perms)


def test_per_action_targets_move_with_their_actions():
    scenario, params, state = states()
    sym = Symmetries(observation_layout(params), params.width)
    obs = torch.from_numpy(core.observe(params, state)[0])
    g = torch.arange(len(obs)) % N_SYMMETRIES
    actions = torch.arange(len(obs)) % params.actions
    targets = torch.rand((len(obs), params.actions), generator=torch.Generator().manual_seed(0))
    mapped_obs, mapped_actions = sym.apply(obs, actions, g)
    same_obs, mapped_targets = sym.apply(obs, targets, g)
    assert torch.equal(same_obs, mapped_obs)
    rows = torch.arange(len(obs))
    assert torch.equal(mapped_targets[rows, mapped_actions], targets[rows, actions])  # a's value is now its image's
    assert torch.equal(mapped_targets.sort(-1).values, targets.sort(-1).values)  # nothing else changed
