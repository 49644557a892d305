"""The one-step shield (marl_nav.policies.shield) on hand-built windows, and its place in the ppo planner."""

import numpy as np
import pytest
import torch

import marl_nav
from marl_nav import core
from marl_nav.policies.ppo import PolicyNet, PPOPlanner, load_actor, ppo_payload
from marl_nav.policies.shield import BLOCKED, MASKED, OCCUPIED, reach_steps, risk_levels, shielded_argmax

FIVE = core.action_deltas(5)  # 0 right, 1 left, 2 up, 3 down, 4 wait


def window(side: int, walls=(), walkers=()) -> torch.Tensor:
    """One (1, 3, side, side) window: static, walkers, walkers_before; cells as [x offset, y offset]."""
    w = torch.zeros(1, 3, side, side)
    for i, j in walls:
        w[0, 0, i, j] = 1.0
    for i, j in walkers:
        w[0, 1, i, j] = w[0, 2, i, j] = 1.0
    return w


def test_the_worked_example():
    # R = 1: the wall left of the robot (window [0, 1]), a walker up-right of it ([2, 2])
    w = window(3, walls=[(0, 1)], walkers=[(2, 2)])
    assert risk_levels(w, 1, FIVE).tolist() == [[1, BLOCKED, 1, 0, 0]]
    prefers_right = torch.tensor([[5.0, 4.0, 3.0, 1.0, 2.0]])
    assert shielded_argmax(prefers_right, risk_levels(w, 1, FIVE)).tolist() == [4]  # wait beats down
    prefers_down = torch.tensor([[5.0, 4.0, 3.0, 2.0, 1.0]])
    assert shielded_argmax(prefers_down, risk_levels(w, 1, FIVE)).tolist() == [3]


def test_occupied_target_and_walker_counts():
    # a walker right of the robot, two walkers next to the cell above it; R = 2, k = 1
    w = window(5, walkers=[(3, 2), (1, 3), (2, 4)])
    risk = risk_levels(w, 1, FIVE)[0].tolist()
    assert risk == [OCCUPIED, 1, 2, 0, 1]  # right occupied; up (2, 3) has two walkers next to it; wait one
    assert shielded_argmax(torch.zeros(1, 5), torch.tensor([risk])).tolist() == [3]  # the only risk-0 move


def test_walls_stop_the_reach_and_speed_extends_it():
    # R = 3: a walker two cells above the robot ([3, 5]) behind a wall row at y offset +1 from x offset -2 to +2
    w = window(7, walls=[(i, 4) for i in range(1, 6)], walkers=[(3, 5)])
    steps = reach_steps(w, 10)[0]
    assert steps[3, 5] == 0 and steps[3, 4] == 11  # a wall is never reached
    assert steps[3, 3] == 8  # around the wall's end: 3 sideways, 2 down, 3 back
    assert reach_steps(w, 6)[0, 3, 3] == 7  # not within 6 moves
    assert risk_levels(w, 6, FIVE)[0, 2].item() == BLOCKED  # up is the wall
    assert [risk_levels(w, k, FIVE)[0, 4].item() for k in (1, 7, 8)] == [0, 0, 1]  # wait: reachable at k >= 8


def test_the_lowest_risk_wins():
    # walkers on the four diagonal cells: each move's target has two of them next to it, the robot's own cell none
    w = window(3, walkers=[(0, 0), (2, 0), (0, 2), (2, 2)])
    risk = risk_levels(w, 1, FIVE)
    assert risk.tolist() == [[2, 2, 2, 2, 0]]
    assert shielded_argmax(torch.tensor([[9.0, 0.0, 0.0, 0.0, -9.0]]), risk).tolist() == [4]
    risk = risk_levels(w, 2, FIVE)  # at k = 2 all four reach the robot's cell; each move's target, two (two are 3 away)
    assert risk.tolist() == [[2, 2, 2, 2, 4]]
    assert shielded_argmax(torch.tensor([[0.0, 0.0, 3.0, 0.0, 9.0]]), risk).tolist() == [2]  # the policy's best move


def test_speed_is_read_per_env_and_batches_match_single_windows():
    rng = np.random.default_rng(0)
    w = torch.from_numpy((rng.random((32, 3, 7, 7)) < 0.15).astype(np.float32))
    k = torch.from_numpy(rng.integers(1, 7, 32))
    batch = risk_levels(w, k, FIVE)
    for b in range(32):
        assert torch.equal(batch[b : b + 1], risk_levels(w[b : b + 1], int(k[b]), FIVE))


LAYOUT = {"observation": "local", "window_radius": 1, "channels": ["static", "walkers", "walkers_before"],
          "features": ["goal_dx", "goal_dy", "x", "y", "speed"], "actions": 5}  # fmt: skip


def test_shielded_network_masks_and_the_planner_shield_matches_it(tmp_path):
    torch.manual_seed(0)
    plain = PolicyNet(LAYOUT, 5, (8,))
    shielded = PolicyNet(LAYOUT, 5, (8,), shield=True)
    shielded.load_state_dict(plain.state_dict())
    rng = np.random.default_rng(1)
    cells = (rng.random((200, 3, 3, 3)) < 0.2).astype(np.float32)
    features = np.concatenate([rng.uniform(-1, 1, (200, 4)), rng.integers(1, 4, (200, 1)) / 16], 1).astype(np.float32)
    obs = np.concatenate([cells.reshape(200, -1), features], 1)
    logits = shielded.forward_flat(torch.from_numpy(obs)).detach()
    risk = risk_levels(torch.from_numpy(cells), torch.from_numpy(np.rint(features[:, 4] * 16).astype(np.int64)), FIVE)
    lowest = risk == risk.min(-1, keepdim=True).values
    assert torch.all((logits == MASKED) == ~lowest)
    unshielded_play = PPOPlanner.from_network(plain).act_batch(obs)
    play_time_shield = PPOPlanner.from_network(plain, shield=True).act_batch(obs)
    assert np.array_equal(play_time_shield, PPOPlanner.from_network(shielded).act_batch(obs))
    assert lowest.numpy()[np.arange(200), play_time_shield].all()
    assert not lowest.numpy()[np.arange(200), unshielded_play].all()  # the shield changed some decisions
    torch.save(ppo_payload(shielded), tmp_path / "model.pt")
    assert load_actor(tmp_path / "model.pt").shield


def test_shield_in_episodes_cuts_collisions():
    # the shipped actor with and without the play-time shield, 60 episodes of C: never more collisions
    from marl_nav.evaluation import eval_seeds, run_episodes

    seeds = eval_seeds(60)
    plain, shielded = PPOPlanner(), PPOPlanner(shield=True)
    scenario = marl_nav.load_scenario("C").with_overrides(**plain.scenario_overrides)
    got = {n: run_episodes(scenario, p, seeds).outcome for n, p in (("plain", plain), ("shield", shielded))}
    collisions = {n: int(np.isin(o, [core.Outcome.COLLISION_DYNAMIC]).sum()) for n, o in got.items()}
    assert collisions["shield"] < collisions["plain"], collisions


def test_planner_refuses_a_non_bool_shield():
    with pytest.raises(ValueError, match="shield must be True or False, got 'yes'"):
        PPOPlanner(shield="yes")
