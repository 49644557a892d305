"""The `descent` robot planner: a reactive reference with no learning, over the learned planners' sensing.

It reads what the `ppo` preset's actor reads (the local window of radius R with the goal field,
docs/env-spec.md section 10, and the speed feature) and plays the move whose target cell is
closest to the goal by the goal field (the static shortest-path distance, what A* knows of the
map), under the one-step shield (`marl_nav.policies.shield`, `shield=True`, the default): among
the moves of the lowest risk, the one that descends the goal field most; ties go to the lowest
action, and wait (the own cell reads 0) beats a move away from the goal. With `shield=False` it
is plain goal-field descent, blind to walkers.

It answers a question the learned planners raise: how much of what a shielded learned policy
achieves is the shield and the goal field alone (docs/results.md, "The shield").

```python
from marl_nav.policies.descent import DescentPlanner
from marl_nav.scenario import load_scenario

planner = DescentPlanner()                 # R = 3, shielded
planner = DescentPlanner(shield_depth=2)   # the shield's two-step look-ahead
scenario = load_scenario("C", **planner.scenario_overrides)
```
"""

from __future__ import annotations

import numpy as np

from marl_nav.core.constants import LOCAL_CHANNELS as CHANNELS  # it reads all four, and all features
from marl_nav.core.constants import LOCAL_FEATURES as FEATURES
from marl_nav.policies.planner import Planner


class DescentPlanner(Planner):
    """Goal-field descent under the one-step shield (senses the local window and the speed only)."""

    name = "descent"

    def __init__(self, radius: int = 3, shield: bool = True, shield_depth: int = 1):
        from marl_nav.policies.shield import check_options

        if not isinstance(radius, int) or isinstance(radius, bool) or radius < 1:
            raise ValueError(f"descent planner: radius must be an int >= 1, got {radius!r}")
        check_options("descent planner", shield, shield_depth, depth_needs_shield=True)
        self.radius, self.shield, self.shield_depth = radius, shield, shield_depth

    @property
    def scenario_overrides(self) -> dict:
        """The scenario fields it plays with: the local window of radius R with the goal field and speed, wait."""
        return {
            "observation": "local",
            "actions": 5,
            "sensing_radius": self.radius,
            "observe_speed": True,
            "observe_goal_field": True,
        }

    def reset(self, scenario, state, seed: int) -> None:
        given = {key: getattr(scenario, key) for key in self.scenario_overrides}
        if given != self.scenario_overrides:
            raise ValueError(
                f"descent planner: reads {self.scenario_overrides}, the scenario gives {given}; load the scenario"
                " with the planner's scenario_overrides"
            )

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """(B, D) flat local observations -> (B,) actions, int64."""
        import torch

        from marl_nav.core import action_deltas
        from marl_nav.policies.shield import features_risk, shielded_argmax

        side = 2 * self.radius + 1
        cells = len(CHANNELS) * side * side
        obs = torch.from_numpy(np.asarray(observations, dtype=np.float32).reshape(-1, cells + len(FEATURES)))
        window, features = obs[:, :cells].reshape(-1, len(CHANNELS), side, side), obs[:, cells:]
        field = window[:, CHANNELS.index("goal_field")]
        deltas = action_deltas(5).tolist()
        logits = torch.stack([-field[:, self.radius + dx, self.radius + dy] for dx, dy in deltas], -1)
        if self.shield:
            return shielded_argmax(logits, features_risk(window, features, FEATURES, 5, self.shield_depth)).numpy()
        return logits.argmax(-1).numpy().astype(np.int64)

    def act(self, observation: np.ndarray, state=None) -> int:
        return int(self.act_batch(observation)[0])
