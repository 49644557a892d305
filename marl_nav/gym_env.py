"""A single-agent Gymnasium view: the robot acts, the scenario's obstacle policy drives the obstacles."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from marl_nav import core
from marl_nav.policies import ObstaclePolicy
from marl_nav.scenario import Scenario
from marl_nav.sim import RENDER_MODES, Sim


class RobotEnv(gym.Env):
    """The robot's view of a scenario, for single-agent libraries (SB3, CleanRL).

    Observation `Box(0, 1, (8,))` (12 with observation "diagonals", `Box(-1, 1, (D,))` with
    "local", docs/env-spec.md section 10) and action `Discrete(n)`,
    n = the scenario's `actions` (4 by default; 5, 8, 9 add wait and diagonal moves), as the robot
    agent of `marl_nav.parallel_env`; same rules, rewards and seeding. `info["outcome"]` is the
    `marl_nav.core.Outcome` of the episode so far (`.name` says how it ended), as in the PettingZoo
    view. Registered as `marl_nav/Robot-v0` (`gymnasium.make("marl_nav/Robot-v0", scenario="B")`).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    def __init__(
        self,
        scenario: str | Path | Scenario = "A",
        render_mode: str | None = None,
        obstacle_policy: str | ObstaclePolicy | None = None,
        **overrides,
    ):
        self.sim = Sim(scenario, obstacle_policy, render_mode, **overrides)
        self.scenario = self.sim.scenario
        self.render_mode = render_mode
        params = self.sim.params
        self.observation_space = spaces.Box(core.robot_obs_low(params), 1.0, (core.robot_obs_dim(params),), np.float32)
        self.action_space = spaces.Discrete(self.sim.params.actions)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**62))
        self.sim.reset(episode_seed)
        return self.sim.robot_obs.copy(), {"outcome": self.sim.outcome, "t": 0, "seed": episode_seed}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is invalid; allowed: {core.describe_actions(self.action_space.n)}")
        result = self.sim.step(int(action), self.sim.scripted_submoves())
        info = {"outcome": self.sim.outcome, "t": int(self.sim.state.t[0])}
        return (
            self.sim.robot_obs.copy(),
            float(result.reward[0]),
            bool(result.terminated[0]),
            bool(result.truncated[0]),
            info,
        )

    def render(self):
        return self.sim.render()


def robot_env(scenario: str | Path | Scenario = "A", render_mode: str | None = None, **overrides) -> RobotEnv:
    """The single-agent Gymnasium env of a scenario."""
    return RobotEnv(scenario, render_mode=render_mode, **overrides)
