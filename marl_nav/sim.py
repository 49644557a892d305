"""A single environment (batch of one) over the core, shared by the PettingZoo and Gymnasium views."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from marl_nav import core, render
from marl_nav.policies import ObstaclePolicy, obstacle_policy
from marl_nav.scenario import Scenario, load_scenario

RENDER_MODES = ("ansi", "rgb_array")
_OUTCOMES = {int(o): o for o in core.Outcome}  # by code: cheaper than calling the enum on every step


class Sim:
    """Holds one episode's core state and steps it; no API conventions of its own."""

    def __init__(
        self,
        scenario: str | Path | Scenario,
        obstacle_policy_: str | ObstaclePolicy | None = None,
        render_mode: str | None = None,
        **overrides,
    ):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode {render_mode!r} is not supported; allowed: None, {', '.join(RENDER_MODES)}")
        self.render_mode = render_mode
        if isinstance(obstacle_policy_, (str, Path)):  # a spec is a scenario field: loaded and checked with it
            overrides["obstacle_policy"], obstacle_policy_ = str(obstacle_policy_), None
        self.scenario = load_scenario(scenario, **overrides)
        self.params = self.scenario.params()
        self.obstacle_policy = obstacle_policy(obstacle_policy_ or self.scenario.obstacle_policy)
        self.state: core.State | None = None
        self.seed: int | None = None
        self.robot_obs = self.obstacle_obs = None
        self.outcome = core.Outcome.RUNNING
        self.last_trajectory: np.ndarray | None = None  # (k+1, K, 2) obstacle cells during the last step

    def reset(self, seed: int) -> None:
        self.seed = int(seed)
        self.state = self.scenario.initial_state([self.seed])
        self.start = tuple(self.state.robot[0].tolist())  # a generator may draw it per episode
        self.outcome = core.Outcome.RUNNING
        self.last_trajectory = None
        self._observe()

    def scripted_submoves(self) -> np.ndarray:
        """(K, k) sub-moves the scenario's obstacle policy picks for the coming step."""
        return self.obstacle_policy(self.obstacle_obs[None], self.state)[0]

    def step(self, action: int, submoves: np.ndarray) -> core.StepResult:
        result = core.step(self.params, self.state, np.array([action]), submoves[None])
        self.outcome = _OUTCOMES[result.outcome[0]]
        self.last_trajectory = result.trajectory[0]
        self._observe()
        return result

    def _observe(self) -> None:
        robot, obstacles = core.observe(self.params, self.state)
        self.robot_obs, self.obstacle_obs = robot[0], obstacles[0]

    def render(self):
        """The current state as `render_mode` asks (None before the first reset or without a mode)."""
        if self.render_mode is None or self.state is None:
            return None
        if self.render_mode == "ansi":
            return render.ansi(self.state)
        return render.rgb_array(self.state, start=self.start)
