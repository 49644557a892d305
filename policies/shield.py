"""A one-step safety shield for learned policies over the local observation.

A learned policy that fails mostly by running into walkers (docs/results.md, the ppo preset) can
be given a filter that vetoes, from what the robot senses now, the moves a walker can spoil before
the robot's next decision: the "shielded RL" layout, where the policy proposes and a hand-written
rule disposes. It reads only the local window (docs/env-spec.md section 10) and the speed feature
(k; without `observe_speed` it assumes k = 1), never the state. `PolicyNet(..., shield=True)`
(`marl-nav train --algorithm ppo --shield`) trains the actor under it; `PPOPlanner(shield=True)`
(`--planner-arg ppo:shield=True`) applies it to any PPO actor at play time.

Each action's target cell (the robot's own cell for wait) gets a risk:

| risk | when |
|---|---|
| 1000 (`BLOCKED`) | the target is a static cell or off the grid: a certain static collision |
| 100 (`OCCUPIED`) | a walker stands on the target now: walking into it is a certain collision |
| n >= 1 | a walker can reach the target in this step (within k moves through the window's free cells, other walkers ignored); n = how many walkers stand within k moves (Manhattan) of it |
| 0 | no walker in the window can reach it |

With `depth=2` (the two-step look-ahead, a play-time option: `--planner-arg ppo:shield_depth=2`,
`descent:shield_depth=2`) ties in that risk are broken by each action's escape: the lowest risk,
over every next action from its target, of the cell it leads to, where a walker seen now may
have taken 2k moves by then (1000 a static cell, 1 a cell some walker can reach within 2k moves,
0 none). The combined risk is `risk * ESCAPE + escape`, so an action of higher one-step risk is
never preferred; among equally safe moves the shield keeps those that leave a safe way on (the
moves into a dead end beside a walker go). It needs a window of radius R >= 2.

Only the actions of the lowest risk present stay allowed; the policy's best allowed action is
played (`shielded_argmax`), or, for a stochastic actor, its disallowed logits are pushed to
`-1e9` (`mask_logits`). The shield changes a decision only when a safer action exists. A walker
outside the window is not seen (at k > R one out of sight can still reach the robot).

Worked example (R = 1, 5 actions 0 right, 1 left, 2 up, 3 down, 4 wait; k = 1): a wall left of the
robot and a walker up-right of it, at window [2, 2]. Right (window [2, 1]) and up ([1, 2]) are next
to the walker: risk 1; left is the wall: 1000; down and wait: 0. A policy preferring right plays
its best of down and wait (tests/test_shield.py).

```python
from marl_nav.policies.shield import risk_levels, shielded_argmax

risk = risk_levels(window, k, deltas)    # window (B, C, S, S), k (B,), deltas (n, 2) -> (B, n)
actions = shielded_argmax(logits, risk)  # (B,) the best action of the lowest risk
```
"""

from __future__ import annotations

import functools

import numpy as np
import torch

from marl_nav.core.constants import MAX_SPEED

STATIC, WALKERS = 0, 1  # channel order of the local window (marl_nav.core.LOCAL_CHANNELS)
BLOCKED, OCCUPIED = 1000, 100  # the risk of a static target, of a target a walker stands on
ESCAPE = BLOCKED + 1  # depth 2: one step of risk outweighs any escape (0, 1 or BLOCKED)
DEPTHS = (1, 2)
MASKED = -1e9  # the logit of a disallowed action (finite: entropies stay defined)


def check_options(owner: str, shield, depth, depth_needs_shield: bool = False) -> None:
    """One-line ValueErrors, named after `owner` (e.g. "ppo planner"), for a `shield` that is not a
    bool and a `depth` not in `DEPTHS`; with `depth_needs_shield`, depth 2 also needs shield=True."""
    if not isinstance(shield, bool):
        raise ValueError(f"{owner}: shield must be True or False, got {shield!r}")
    if depth not in DEPTHS or isinstance(depth, bool) or (depth_needs_shield and depth == 2 and not shield):
        rule = " (2 with shield=True)" if depth_needs_shield else ""
        raise ValueError(f"{owner}: shield_depth must be one of {DEPTHS}{rule}, got {depth!r}")


def reach_steps(window, k_max: int) -> torch.Tensor:
    """(B, S, S) int64: in how many moves (0..k_max) some walker seen in the window can stand on each
    cell, moving through the window's free cells (4-neighbour moves, other walkers ignored);
    k_max + 1 where none can."""
    return torch.from_numpy(_reach_steps(np.asarray(window), k_max))


def _reach_steps(window: np.ndarray, k_max: int) -> np.ndarray:
    """`reach_steps` on a NumPy window (B, C, S, S)."""
    free = window[:, STATIC] < 0.5
    reached = window[:, WALKERS] > 0.5
    steps = np.where(reached, 0, k_max + 1)
    for step in range(1, k_max + 1):
        grown = reached.copy()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown[:, :, 1:] |= reached[:, :, :-1]
        grown[:, :, :-1] |= reached[:, :, 1:]
        grown &= free
        new = grown & ~reached
        if not new.any():  # nothing new can be reached: the later steps change nothing
            break
        steps[new] = step
        reached = grown
    return steps


def _cells(side: int, deltas) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The window's flat index of each action's target (n,) and of each next target (n, n), and the
    Manhattan distance from each target to every window cell (n, S * S); built once per window side
    and action set (read-only arrays)."""
    d = np.asarray(deltas.detach() if isinstance(deltas, torch.Tensor) else deltas, dtype=np.int64)
    return _cells_of(int(side), tuple(map(tuple, d.reshape(-1, 2).tolist())))


@functools.lru_cache(maxsize=64)
def _cells_of(side: int, deltas: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = side // 2
    d = np.asarray(deltas, dtype=np.int64).reshape(-1, 2)
    tx, ty = r + d[:, 0], r + d[:, 1]
    grid = np.arange(side)
    dist = np.abs(grid[None, :, None] - tx[:, None, None]) + np.abs(grid[None, None, :] - ty[:, None, None])
    cx, cy = tx[:, None] + d[None, :, 0], ty[:, None] + d[None, :, 1]
    tables = tx * side + ty, np.clip(cx * side + cy, 0, side * side - 1), dist.reshape(len(d), -1)
    for table in tables:
        table.flags.writeable = False
    return tables


def risk_levels(window, k, deltas, depth: int = 1) -> torch.Tensor:
    """(B, n) int64 risks (table above) of the n actions `deltas` (n, 2) for windows (B, C, S, S) at
    speeds k (B,) or one int; `depth=2` adds the escape (module docstring). Computed in NumPy, every
    action at once (the targets' cells gathered from the flat window), and returned as a tensor."""
    window = np.asarray(window.detach() if isinstance(window, torch.Tensor) else window)
    b, side = window.shape[0], window.shape[-1]
    r = side // 2
    if depth not in DEPTHS:
        raise ValueError(f"shield: depth must be one of {DEPTHS}, got {depth!r}")
    if depth == 2 and r < 2:
        raise ValueError(f"shield: depth 2 looks two cells ahead and needs a window radius >= 2, got {r}")
    k = np.broadcast_to(np.asarray(k, dtype=np.int64), (b,))
    steps = _reach_steps(window, depth * int(k.max()) if b else 0).reshape(b, -1)
    walkers = (window[:, WALKERS] > 0.5).reshape(b, 1, -1)
    static = (window[:, STATIC] > 0.5).reshape(b, -1)
    target, after, dist = _cells(side, deltas)
    near = (walkers & (dist[None] <= k[:, None, None])).sum(-1)  # (B, n) walkers within k moves of each target
    reach = steps[:, target]
    level = np.where(reach <= k[:, None], np.maximum(near, 1), 0)
    level = np.where(reach == 0, OCCUPIED, level)
    risk = np.where(static[:, target], BLOCKED, level).astype(np.int64)
    if depth == 2:
        n = len(target)
        level = (steps[:, after.reshape(-1)] <= 2 * k[:, None]).astype(np.int64)
        level = np.where(static[:, after.reshape(-1)], BLOCKED, level).reshape(b, n, n)
        risk = risk * ESCAPE + level.min(-1)
    return torch.from_numpy(risk)


def features_risk(
    window: torch.Tensor, features: torch.Tensor, feature_names, n_actions: int, depth: int = 1
) -> torch.Tensor:
    """`risk_levels` of the n-action set with free leading dims: window (..., C, S, S), features
    (..., F) named `feature_names` (k from "speed" = k / 16; 1 without it) -> (..., n)."""
    from marl_nav.core import action_deltas

    lead = features.shape[:-1]
    k = feature_speed(features, feature_names)
    if isinstance(k, torch.Tensor):
        k = k.reshape(-1)
    risk = risk_levels(window.reshape(-1, *window.shape[-3:]), k, action_deltas(n_actions), depth)
    return risk.reshape(*lead, -1)


def feature_speed(features: torch.Tensor, feature_names) -> torch.Tensor | int:
    """The walkers' speed k the features carry ("speed" = k / MAX_SPEED), (...,) int64; without
    the speed feature, 1 (the shield then assumes 1x)."""
    names = list(feature_names)
    if "speed" not in names:
        return 1
    return torch.round(features[..., names.index("speed")] * MAX_SPEED).to(torch.int64)


def up_to_speed(shielded: torch.Tensor, plain: torch.Tensor, features: torch.Tensor, feature_names, max_speed: int):
    """Logits (..., n): `shielded` where the features' walker speed k <= max_speed, `plain` above."""
    slow = torch.as_tensor(feature_speed(features, feature_names) <= max_speed)
    return torch.where(slow[..., None], shielded, plain)


def allowed(risk: torch.Tensor) -> torch.Tensor:
    """(B, n) bool: the actions of the lowest risk present."""
    return risk == risk.min(dim=-1, keepdim=True).values


def mask_logits(logits: torch.Tensor, risk: torch.Tensor) -> torch.Tensor:
    """The logits with every disallowed action's set to `MASKED`."""
    return torch.where(allowed(risk), logits, torch.full_like(logits, MASKED))


def shielded_argmax(logits: torch.Tensor, risk: torch.Tensor) -> torch.Tensor:
    """(B,) int64: the highest-logit action among the allowed ones (ties: lowest action)."""
    return mask_logits(logits, risk).argmax(dim=-1)
