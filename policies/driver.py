"""A robot driven from inside the world: one planner acting for a batch of environments.

The obstacles' learning environments (`marl_nav.obstacle_env`, `marl_nav.rl.ObstacleEnv`) hold
the robot under test frozen inside the world: it acts by itself every step, and the obstacles are
the only agents. `RobotDriver` gives that robot its actions for B environments:

- a planner with `act_batch(observations (B, d)) -> (B,)` (the learned ones, `dqn`) acts on the
  whole batch in one call;
- any other planner (`reset` / `act`: `astar`, `dwa`, `random`, ...) gets one copy per
  environment, reset when that environment starts an episode and asked environment by
  environment, exactly as `marl_nav.run_episode` drives it (slower: a Python call per env and step).
"""

from __future__ import annotations

import copy

import numpy as np

from marl_nav.policies.planner import Planner


class RobotDriver:
    """The actions of one planner in B environments (see the module docstring)."""

    def __init__(self, planner: str | Planner, n_envs: int, **planner_kwargs):
        if isinstance(planner, str):
            from marl_nav.policies.registry import make_planner

            planner = make_planner(planner, **planner_kwargs)
        elif planner_kwargs:
            raise ValueError("RobotDriver: planner arguments go with a planner name, not an instance")
        self.planner = planner
        self.name = getattr(planner, "name", type(planner).__name__)
        self.batched = hasattr(planner, "act_batch")
        # one copy per env for reset/act planners: each keeps its own episode's plan
        self.copies = None if self.batched else [copy.deepcopy(planner) for _ in range(n_envs)]
        self._checked = False

    @property
    def scenario_overrides(self) -> dict:
        """The scenario settings the planner plays with (a learned planner's observation and action
        set, `scenario_overrides` of the planner), {} for a planner that adapts to any."""
        return dict(getattr(self.planner, "scenario_overrides", None) or {})

    def reset(self, scenario, state, seeds: np.ndarray, idx: np.ndarray) -> None:
        """Envs `idx` of the batch `state` start the episodes of `seeds` (one per index)."""
        if self.batched:
            if not self._checked and len(idx) and hasattr(self.planner, "reset"):
                self.planner.reset(scenario, state.index(int(idx[0])), int(seeds[0]))  # checks the scenario once
                self._checked = True
            return
        for i, seed in zip(idx.tolist(), np.asarray(seeds).tolist(), strict=True):
            self.copies[i].reset(scenario, state.index(i), int(seed))

    def act(self, observations: np.ndarray, state) -> np.ndarray:
        """(B,) int64 actions of the robots, from their observations (B, d) and the batch `state`."""
        if self.batched:
            return np.asarray(self.planner.act_batch(observations), dtype=np.int64).reshape(-1)
        return np.array(
            [planner.act(observations[i], state.index(i)) for i, planner in enumerate(self.copies)], dtype=np.int64
        )
