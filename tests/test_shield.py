"""The one-step shield (marl_nav.policies.shield) on hand-built windows, and its place in the ppo planner."""

import numpy as np
import pytest
import torch

import marl_nav
from marl_nav import core
from marl_nav.policies.ppo import PolicyNet, PPOPlanner, load_actor, ppo_payload
from marl_nav.policies.shield import (
    BLOCKED,
    ESCAPE,
    MASKED,
    OCCUPIED,
    allowed,
    reach_steps,
    risk_levels,
    shielded_argmax,
)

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


def test_two_step_look_ahead_vetoes_a_dead_end_beside_a_walker():
    # R = 2: a walker left of the robot ([1, 2]); right of the robot a dead end ([3, 2], walls at
    # [4, 2], [3, 3], [3, 1]). One step ahead right, up and down are all safe (risk 0); two steps
    # ahead the dead end's every way on (back, or waiting in it) is within the walker's 2 moves,
    # while up and down each lead on to a cell 3 moves from it.
    w = window(5, walls=[(4, 2), (3, 3), (3, 1)], walkers=[(1, 2)])
    one = risk_levels(w, 1, FIVE)
    assert one.tolist() == [[0, OCCUPIED, 0, 0, 1]]
    two = risk_levels(w, 1, FIVE, depth=2)
    # risk * ESCAPE + escape: right escapes only to reachable cells (1); up, down to a safe one (0);
    # left (occupied) and wait (one walker next to the robot) lead only to reachable cells
    assert two.tolist() == [[1, OCCUPIED * ESCAPE + 1, 0, 0, 1 * ESCAPE + 1]]
    assert allowed(one).tolist() == [[True, False, True, True, False]]
    assert allowed(two).tolist() == [[False, False, True, True, False]]
    prefers_right = torch.tensor([[9.0, 0.0, 1.0, 2.0, 0.0]])
    assert shielded_argmax(prefers_right, one).tolist() == [0]
    assert shielded_argmax(prefers_right, two).tolist() == [3]  # its best move that leaves a way on
    # the escape never outweighs one step of risk: at k = 2 the walker reaches everything one step ahead
    assert torch.equal(
        allowed(risk_levels(w, 2, FIVE, depth=2)) & ~allowed(risk_levels(w, 2, FIVE)),
        torch.zeros(1, 5, dtype=torch.bool),
    )
    with pytest.raises(ValueError, match="depth 2 looks two cells ahead and needs a window radius >= 2, got 1"):
        risk_levels(window(3), 1, FIVE, depth=2)
    with pytest.raises(ValueError, match=r"depth must be one of \(1, 2\), got 3"):
        risk_levels(w, 1, FIVE, depth=3)


def test_two_step_allowed_actions_are_among_the_one_step_shields():
    rng = np.random.default_rng(2)
    w = torch.from_numpy((rng.random((300, 3, 7, 7)) < 0.15).astype(np.float32))
    k = torch.from_numpy(rng.integers(1, 4, 300))
    one, two = allowed(risk_levels(w, k, FIVE)), allowed(risk_levels(w, k, FIVE, depth=2))
    assert not (two & ~one).any()  # a refinement: never an action the one-step shield vetoes
    assert two.any(-1).all() and (two != one).any()  # always a move left; and the look-ahead changed some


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
    with pytest.raises(ValueError, match="shield_depth=2 needs a window radius >= 2, the actor reads 1"):
        PPOPlanner(tmp_path / "model.pt", shield_depth=2)


def test_shield_max_speed_in_the_network_masks_only_the_slow_walkers(tmp_path):
    torch.manual_seed(0)
    plain = PolicyNet(LAYOUT, 5, (8,))
    shielded = PolicyNet(LAYOUT, 5, (8,), shield=True)
    upto2 = PolicyNet(LAYOUT, 5, (8,), shield=True, shield_max_speed=2)
    for net in (shielded, upto2):
        net.load_state_dict(plain.state_dict())
    rng = np.random.default_rng(2)
    cells = (rng.random((300, 3, 3, 3)) < 0.2).astype(np.float32)
    k = rng.integers(1, 5, 300)  # walker speeds 1x-4x
    features = np.concatenate([rng.uniform(-1, 1, (300, 4)), k[:, None] / 16], 1).astype(np.float32)
    obs = torch.from_numpy(np.concatenate([cells.reshape(300, -1), features], 1))
    slow = torch.from_numpy(k <= 2)
    mine, masked, raw = (net.forward_flat(obs).detach() for net in (upto2, shielded, plain))
    assert torch.equal(mine[slow], masked[slow]) and torch.equal(mine[~slow], raw[~slow])
    assert (masked[~slow] == MASKED).any()  # above 2x the full shield would have vetoed some moves
    torch.save(ppo_payload(upto2), tmp_path / "model.pt")
    assert load_actor(tmp_path / "model.pt").shield_max_speed == 2
    # a play-time shield (without a maximum) masks every speed, whatever the actor's own maximum
    assert np.array_equal(
        PPOPlanner.from_network(upto2, shield=True).act_batch(obs.numpy()),
        PPOPlanner.from_network(shielded).act_batch(obs.numpy()),
    )
    with pytest.raises(ValueError, match="shield_max_speed needs shield=True and the speed feature"):
        PolicyNet(LAYOUT, 5, (8,), shield_max_speed=2)


def test_planner_two_step_shield_plays_its_allowed_actions_over_any_actor():
    layout = LAYOUT | {"window_radius": 2}
    torch.manual_seed(0)
    plain = PolicyNet(layout, 5, (8,))
    shielded = PolicyNet(layout, 5, (8,), shield=True)  # trained under the one-step shield
    shielded.load_state_dict(plain.state_dict())
    rng = np.random.default_rng(3)
    cells = (rng.random((300, 3, 5, 5)) < 0.2).astype(np.float32)
    speed = rng.integers(1, 4, (300, 1))
    features = np.concatenate([rng.uniform(-1, 1, (300, 4)), speed / 16], 1).astype(np.float32)
    obs = np.concatenate([cells.reshape(300, -1), features], 1)
    played = PPOPlanner.from_network(plain, shield_depth=2).act_batch(obs)
    assert np.array_equal(played, PPOPlanner.from_network(shielded, shield_depth=2).act_batch(obs))
    two = allowed(risk_levels(torch.from_numpy(cells), torch.from_numpy(speed[:, 0]), FIVE, depth=2)).numpy()
    assert two[np.arange(300), played].all()
    assert not np.array_equal(played, PPOPlanner.from_network(plain, shield=True).act_batch(obs))


def test_descent_two_step_shield_needs_the_shield():
    from marl_nav.policies.descent import DescentPlanner

    assert DescentPlanner(shield_depth=2).shield_depth == 2
    with pytest.raises(ValueError, match=r"shield_depth must be one of \(1, 2\) \(2 with shield=True\), got 2"):
        DescentPlanner(shield=False, shield_depth=2)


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
    with pytest.raises(ValueError, match=r"ppo planner: shield_depth must be one of \(1, 2\), got 3"):
        PPOPlanner(shield_depth=3)


def reference_risk(w: np.ndarray, k: int, deltas, depth: int) -> list[int]:
    """The module docstring's risk table for one window (C, S, S), cell by cell in plain Python:
    a breadth-first search from the walkers through the free cells, then each action's target."""
    side = w.shape[-1]
    r = side // 2
    free = w[0] < 0.5
    walkers = [(i, j) for i in range(side) for j in range(side) if w[1, i, j] > 0.5]
    moves = {cell: 0 for cell in walkers}
    frontier = list(walkers)
    while frontier:
        grown = []
        for i, j in frontier:
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                c = (i + di, j + dj)
                if 0 <= c[0] < side and 0 <= c[1] < side and free[c] and c not in moves:
                    moves[c] = moves[(i, j)] + 1
                    grown.append(c)
        frontier = grown
    risks = []
    for dx, dy in deltas:
        t = (r + dx, r + dy)
        if not free[t]:
            risk = BLOCKED
        elif moves.get(t) == 0:
            risk = OCCUPIED
        elif moves.get(t, k + 1) <= k:
            risk = max(1, sum(abs(i - t[0]) + abs(j - t[1]) <= k for i, j in walkers))
        else:
            risk = 0
        if depth == 2:
            escape = BLOCKED
            for ex, ey in deltas:
                c = (t[0] + ex, t[1] + ey)
                escape = min(escape, BLOCKED if not free[c] else int(moves.get(c, 2 * k + 1) <= 2 * k))
            risk = risk * ESCAPE + escape
        risks.append(risk)
    return risks


@pytest.mark.parametrize("n_actions", [4, 5, 8, 9])
def test_risk_levels_equal_the_table_cell_by_cell_on_random_windows(n_actions):
    rng = np.random.default_rng(n_actions)
    deltas = core.action_deltas(n_actions)
    for side in (5, 7, 11):
        w = np.zeros((40, 3, side, side), dtype=np.float32)
        w[:, 0] = rng.random((40, side, side)) < 0.25
        w[:, 1] = (rng.random((40, side, side)) < 0.08) & (w[:, 0] < 0.5)
        k = rng.integers(1, 7, size=40)
        for depth in (1, 2):
            got = risk_levels(torch.from_numpy(w), torch.from_numpy(k), deltas, depth).tolist()
            assert got == [reference_risk(w[i], int(k[i]), deltas, depth) for i in range(40)]
