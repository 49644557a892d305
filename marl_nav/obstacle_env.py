"""The obstacles' view: a PettingZoo env whose agents are the K obstacles, the robot frozen inside."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from marl_nav import core
from marl_nav.env import NavParallelEnv
from marl_nav.objectives import Objective, Transition, objective
from marl_nav.policies import Planner
from marl_nav.policies.driver import RobotDriver
from marl_nav.scenario import Scenario


class ObstacleParallelEnv(NavParallelEnv):
    """
    ## Description
    The obstacles' view of a scenario, for learning obstacle behaviours: the agents are
    `obstacle_0` .. `obstacle_{K-1}` only. The robot under test is a frozen planner, part of the
    world: every step it acts by itself on its own observation (`marl_nav.policies.driver.RobotDriver`:
    in one call for a batched planner such as `dqn`, else its `reset` / `act`). The rules are
    those of `marl_nav.parallel_env` and of the core (docs/env-spec.md): k sub-moves, blocking,
    the goal off-limits. Learning changes what the obstacles choose, never what they may do.

    ## Action Space
    `obstacle_i`: `MultiDiscrete([5] * k)`, k sub-moves (0 right, 1 left, 2 up, 3 down, 4 stay).
    An obstacle left out of the actions dict is driven by the scenario's obstacle policy.

    ## Observation Space
    `obstacle_i`: `Box(-1, 1, (8 + k + e,), float32)`: the core's 8 + k values (x/W, y/H, 4 LiDAR
    beams, (xr-x)/W, (yr-y)/H, k noise values), then the objective's e extra values (`yield`: its
    waypoint offset, e = 2; `adversary`: none).

    ## Rewards
    The objective's (`marl_nav.objectives`), one per obstacle and step: `adversary` rewards the
    team when the robot collides with a walker, shaped by the walkers' distance to it; `yield`
    rewards progress to each walker's waypoint and penalizes coming within 1 cell of the robot.

    ## Termination and truncation
    The robot's episode: every agent ends together on success, a collision or `max_steps`, and
    `agents` empties. `infos[agent]` holds the robot's `outcome` (a `marl_nav.core.Outcome`) and `t`.

    ## Seeding
    As `marl_nav.parallel_env`: `reset(seed=s)` plays the episode of seed s, `reset()` draws the
    next seed from the env's generator. The robot planner is deterministic given the episode
    (the shipped ones are), so a seed and the obstacles' actions fix the episode.
    """

    metadata = dict(NavParallelEnv.metadata, name="marl_nav_obstacles_v0")

    def __init__(
        self,
        scenario: str | Path | Scenario = "B",
        robot: str | Planner = "dqn",
        objective_: str | Objective = "adversary",
        robot_args: dict | None = None,
        render_mode: str | None = None,
        **overrides,
    ):
        self.driver = RobotDriver(robot, 1, **(robot_args or {}))
        # the robot's own settings (a learned planner's observation and actions), unless overridden
        super().__init__(scenario, render_mode=render_mode, **(self.driver.scenario_overrides | overrides))
        self.objective = objective(objective_)
        self.possible_agents = list(self.obstacle_names)
        dim = core.obstacle_obs_dim(self.sim.params) + self.objective.extra_obs_dim
        box = spaces.Box(-1.0, 1.0, (dim,), np.float32)
        self._observation_spaces = {a: box for a in self.obstacle_names}
        self._action_spaces = {a: self._action_spaces[a] for a in self.obstacle_names}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**62))
        self.sim.reset(episode_seed)
        self.driver.reset(self.scenario, self.sim.state, np.array([episode_seed]), np.array([0]))
        self.agents = list(self.possible_agents)
        return self._observations(), self._infos()

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        unknown = sorted(set(actions) - set(self.obstacle_names))
        if unknown:
            raise ValueError(f"actions for unknown agents {unknown}; allowed: {', '.join(self.obstacle_names)}")
        submoves = self._submoves(actions)
        robot_action = int(self.driver.act(self.sim.robot_obs[None], self.sim.state)[0])
        before = Transition.snapshot(self.sim.state)
        try:
            result = self.sim.step(robot_action, submoves)
        except ValueError:
            for name in actions:  # name the agent whose sub-move core.step refused
                self._obstacle_action(name, actions)
            raise
        rewards = self.objective(Transition.of(self.sim.params, before, self.sim.state, result))[0]
        terminated, truncated = bool(result.terminated[0]), bool(result.truncated[0])
        observations = self._observations()
        out = (
            observations,
            {a: float(r) for a, r in zip(self.agents, rewards, strict=True)},
            dict.fromkeys(self.agents, terminated),
            dict.fromkeys(self.agents, truncated),
            self._infos(),
        )
        if terminated or truncated:
            self.agents = []
        return out

    def _infos(self) -> dict:
        return {a: self._robot_info() for a in self.agents}

    def _observations(self) -> dict:
        extra = self.objective.extra_observation(self.sim.state)[0]
        obs = np.concatenate([self.sim.obstacle_obs, extra], -1).astype(np.float32)
        return dict(zip(self.obstacle_names, obs, strict=True))


def obstacle_env(
    scenario: str | Path | Scenario = "B",
    robot: str | Planner = "dqn",
    objective: str | Objective = "adversary",
    render_mode: str | None = None,
    robot_args: dict | None = None,
    **overrides,
) -> ObstacleParallelEnv:
    """The obstacles' PettingZoo env of a scenario: K obstacle agents, `robot` (a registered
    planner name with `robot_args`, or a planner) frozen inside, rewards from `objective`."""
    return ObstacleParallelEnv(scenario, robot, objective, robot_args, render_mode, **overrides)
