"""The robot planner interface: every robot policy (learned or classical) is driven the same way.

A planner is reset with the episode, then asked for one action per step:

```python
planner.reset(scenario, state, seed)      # scenario: marl_nav.Scenario; state: core.State (B = 1)
action = planner.act(observation, state)  # observation: the robot's (8,) float32 vector
```

`state` is the true core state of the single environment. Each planner documents which parts
of it it may use (what it senses): the DQN only the observation; A* and DWA the static map and the
dynamic obstacles within their sensing radius; the oracle, with hindsight, the episode seed.
`marl_nav.run_episode(env, planner, seed)` plays an episode with one.
"""

from __future__ import annotations

import numpy as np


class Planner:
    """Base class of robot planners.

    A planner that needs scenario settings other than a scenario's own (a learned planner's
    observation layout and action set) names them in a `scenario_overrides` dict attribute;
    `scenario_for` applies them.
    """

    name = "base"

    def reset(self, scenario, state, seed: int) -> None:
        """Start an episode (default: nothing to do)."""

    def act(self, observation: np.ndarray, state) -> int:
        raise NotImplementedError


class RandomPlanner(Planner):
    """Uniform over the scenario's robot actions (4 by default), seeded by the episode seed (senses nothing)."""

    name = "random"

    def reset(self, scenario, state, seed: int) -> None:
        self.rng = np.random.default_rng([int(seed), 0x5EED])
        self.n_actions = scenario.actions

    def act(self, observation, state) -> int:
        return int(self.rng.integers(self.n_actions))


def scenario_for(scenario, planner):
    """`scenario` with the settings `planner` plays with: its `scenario_overrides` (a learned
    planner's observation layout and action set), if any; else `scenario` itself."""
    own = getattr(planner, "scenario_overrides", None)
    return scenario.with_overrides(**own) if own else scenario
