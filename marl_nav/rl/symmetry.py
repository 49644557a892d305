"""The square grid's 8 symmetries acting on the local observation and the robot's actions.

A symmetry g of the grid (a rotation by a multiple of 90 degrees or a reflection) maps a state to
another state whose walkers move by the same law (a random walk is uniform over right, left, up,
down), so an expert's label (observation, action) becomes the label (g . observation, g . action)
of the mapped state. `--augment` (DAgger, `marl_nav.rl.train_imitate`) feeds every label to each
fit pass under a symmetry drawn at random per label: eight times the layouts, at no extra cost per
pass. (The mapped label is exact for the rules; the expert's own tie order, the action index, is
the only part that is not symmetric.)

g is three bits: swap x and y first, then negate x, then negate y. On the local observation
(docs/env-spec.md section 10) it acts as follows, for a grid of W x W cells:

| part | how it maps |
|---|---|
| window channels (C, S, S), indexed [x offset, y offset] | swap: transpose; negate x: flip the x axis; negate y: flip the y axis |
| goal offset (`goal_dx`, `goal_dy`) | as a vector |
| position (`x`, `y` = cell / W) | about the grid's centre, (W - 1) / (2W) |
| `speed` | unchanged |
| forecasts (`forecast{h}_right` ... `_here`) | permuted as the cells right, left, up, down, here |
| action (any action set) | the action whose move is g of the move |

```python
from marl_nav.rl.symmetry import Symmetries

sym = Symmetries(layout, grid=15)          # layout as `marl_nav.policies.ppo.observation_layout`
obs2, labels2 = sym.apply(obs, labels, g)  # (B, D), (B,), g (B,) int in 0..7 -> the mapped pair
```
"""

from __future__ import annotations

import torch

from marl_nav.core import action_deltas
from marl_nav.core.constants import FORECAST_CELLS, FORECAST_OFFSETS

N_SYMMETRIES = 8


def move(g: int, dx, dy):
    """g of the vector (dx, dy): swap, then negate x, then negate y (the bits 1, 2, 4 of g)."""
    if g & 1:
        dx, dy = dy, dx
    if g & 2:
        dx = -dx
    if g & 4:
        dy = -dy
    return dx, dy


def _permutation(vectors: list[tuple[int, int]], g: int) -> list[int]:
    """index i -> the index of g(vectors[i]) among `vectors` (a one-line error if not closed under g)."""
    index = {tuple(v): i for i, v in enumerate(vectors)}
    out = []
    for dx, dy in vectors:
        image = tuple(int(c) for c in move(g, dx, dy))
        if image not in index:
            raise ValueError(f"symmetry {g}: the move {(dx, dy)} maps to {image}, which the set {vectors} lacks")
        out.append(index[image])
    return out


class Symmetries:
    """The 8 symmetries on flat observations of one local layout (module docstring)."""

    def __init__(self, layout: dict, grid: int):
        self.channels, self.side = len(layout["channels"]), 2 * int(layout["window_radius"]) + 1
        self.cells = self.channels * self.side**2
        names = list(layout["features"])
        self.grid = int(grid)
        deltas = [tuple(int(c) for c in d) for d in action_deltas(int(layout["actions"]))]
        self.actions = torch.tensor([_permutation(deltas, g) for g in range(N_SYMMETRIES)])  # (8, n)
        # the vectors among the features, each with the point g turns it about: the goal offset
        # about 0, the position (cell / W) about the grid's centre
        centre = (self.grid - 1) / (2 * self.grid)
        self.vectors = [
            (names.index(a), names.index(b), about)
            for a, b, about in (("goal_dx", "goal_dy", 0.0), ("x", "y", centre))
            if a in names and b in names
        ]
        order = []  # per g, where each feature column of the image comes from (the forecasts' cells move)
        for g in range(N_SYMMETRIES):
            perm = list(range(len(names)))
            for h in (1, 2):
                cols = [f"forecast{h}_{cell}" for cell in FORECAST_CELLS]
                if all(c in names for c in cols):
                    images = _permutation(list(FORECAST_OFFSETS), g)
                    for i, j in enumerate(images):  # the forecast of cell i becomes that of cell j
                        perm[names.index(cols[j])] = names.index(cols[i])
            order.append(perm)
        self.feature_order = torch.tensor(order)  # (8, F): mapped[:, f] = features[:, order[g, f]]

    def apply(self, obs: torch.Tensor, labels: torch.Tensor, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, D) observations, (B,) actions (or (B, A) per-action targets) and (B,) symmetries 0..7 ->
        the mapped observations and actions (targets: the value of action a moves to its image)."""
        out = obs.clone()
        for s in range(N_SYMMETRIES):
            rows = (g == s).nonzero().squeeze(-1)
            if s == 0 or len(rows) == 0:
                continue
            out[rows] = self._map(obs[rows], s)
        if labels.ndim == 2:
            return out, torch.empty_like(labels).scatter_(1, self.actions[g], labels)
        return out, self.actions[g, labels]

    def _map(self, obs: torch.Tensor, g: int) -> torch.Tensor:
        window = obs[:, : self.cells].reshape(-1, self.channels, self.side, self.side)
        if g & 1:
            window = window.transpose(-1, -2)
        if g & 2:
            window = window.flip(-2)
        if g & 4:
            window = window.flip(-1)
        features = obs[:, self.cells :][:, self.feature_order[g]]
        for i, j, about in self.vectors:
            dx, dy = move(g, features[:, i] - about, features[:, j] - about)
            features[:, i], features[:, j] = dx + about, dy + about
        return torch.cat([window.reshape(len(obs), -1), features], -1)


def draw(n: int, generator: torch.Generator) -> torch.Tensor:
    """(n,) symmetries drawn uniformly from the seeded generator."""
    return torch.randint(0, N_SYMMETRIES, (n,), generator=generator)
