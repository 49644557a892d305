"""The hindsight planner's compiled sweep equals its batched one (the core's calls, the policy's `__call__`)."""

import numpy as np
import pytest

import marl_nav
from marl_nav.env import run_episode
from marl_nav.policies.hindsight import HindsightPlanner

CASES = [
    ("D", {}),
    ("B", {"speed": 3}),
    ("C", {"actions": 5}),
    ("A", {"actions": 9, "collision": "end"}),
    ("A", {"obstacle_policy": "stationary", "actions": 8}),
    ("train", {"speed": [1, 4], "n_obstacles": [2, 8], "random_start_goal": True}),
]


class Both(HindsightPlanner):
    """Plays the compiled sweep and checks every step's tallies against the batched one."""

    def _sweep_compiled(self, state, keys, horizon):
        compiled = super()._sweep_compiled(state, keys, horizon)
        batched = self._sweep(state, keys.copy(), horizon)
        for got, want in zip(compiled, batched, strict=True):
            np.testing.assert_array_equal(got, want)
        self.checked += 1
        return compiled


@pytest.mark.parametrize(("name", "overrides"), CASES)
def test_compiled_sweep_equals_the_batched_one(name, overrides):
    env = marl_nav.parallel_env(name, **overrides)
    planner = Both(samples=8, slack=None if name == "C" else 24)
    planner.checked = 0
    for seed in (0, 1):
        run_episode(env, planner, seed)
    assert planner.checked > 0
