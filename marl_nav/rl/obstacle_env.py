"""`ObstacleEnv`: `NavEnv` with the robot frozen inside the world and the obstacles as the learners.

The batched TorchRL counterpart of `marl_nav.obstacle_env` (the obstacles' PettingZoo view), in
the layout `PettingZooWrapper(marl_nav.obstacle_env(...))` gives, batch dims in front. The only
group is "obstacle" (K agents); the robot under test acts by itself every step through a
`RobotDriver` (a batched planner in one call, others env by env):

| key | shape | dtype |
|---|---|---|
| ("obstacle", "observation") | [*B, K, 8 + k + e] | float32 in [-1, 1]: the core's 8 + k values, then the objective's e (yield: waypoint offset, 2) |
| ("obstacle", "action") | [*B, K, k] | int64, 0..4 |
| ("obstacle", "reward") | [*B, K, 1] | float32, the objective's (`marl_nav.objectives`) |
| ("obstacle", "done" / "terminated" / "truncated") | [*B, K, 1] | bool: the robot's episode ended |
| ("obstacle", "info", "outcome" / "t") | [*B, K] | float32: the robot's `core.Outcome` (0 while running) and steps |
| "done" / "terminated" / "truncated" | [*B, 1] | bool |

Seeding, resets and the rules are NavEnv's: env i plays the episode chain of its seed, and the
obstacles move under exactly the core's rules; only their choices come from the policy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, OneHot, Unbounded

from marl_nav import core
from marl_nav.objectives import Objective, Transition, objective
from marl_nav.policies import Planner
from marl_nav.policies.driver import RobotDriver
from marl_nav.rl.env import _CPU, OBSTACLE, NavEnv, _action_shape, _done_spec
from marl_nav.scenario import Scenario


class ObstacleEnv(NavEnv):
    """B environments whose obstacles learn against a frozen robot (see the module docstring).

    Args:
        scenario: a shipped scenario name, a TOML path or a `Scenario` (it needs obstacles).
        batch_size, seed, device, categorical_actions: as `NavEnv`.
        robot: the robot under test, a registered planner name (`marl_nav.policies.registry`)
            built with `robot_args`, or a planner.
        objective: the obstacles' rewards, a registered name (`marl_nav.objectives.OBJECTIVES`).
        **overrides: scenario overrides, as `NavEnv`.
    """

    def __init__(
        self,
        scenario: str | Path | Scenario = "B",
        batch_size=(1,),
        seed: int | None = None,
        robot: str | Planner = "dqn",
        objective_: str | Objective = "adversary",
        robot_args: dict | None = None,
        device="cpu",
        categorical_actions: bool = True,
        **overrides,
    ):
        self.objective = objective(objective_)  # read by _make_specs, which NavEnv's __init__ calls
        shape = [batch_size] if isinstance(batch_size, int) else list(batch_size)
        driver = RobotDriver(robot, int(np.prod(shape)) if shape else 1, **(robot_args or {}))
        # the robot's own settings (a learned planner's observation and actions), unless overridden
        overrides = driver.scenario_overrides | overrides
        super().__init__(scenario, batch_size, seed, device, None, categorical_actions, **overrides)
        if self.n_obstacles == 0:
            raise ValueError(f"ObstacleEnv: scenario {self.scenario.name!r} has no dynamic obstacles to learn")
        drawn = self.scenario.speed_range or (self.scenario.generator and self.scenario.generator.n_obstacles_range)
        if drawn:  # a learned obstacle policy is trained for one speed and one walker count
            raise ValueError(
                f"ObstacleEnv: scenario {self.scenario.name!r} draws its speed or walker count per episode"
                f" ({list(drawn)}); obstacles learn at one speed and count: give a number"
            )
        self.driver = driver

    def _make_specs(self) -> None:
        B, K, k, dev = self.batch_size, self.n_obstacles, self.speed, self.device
        dim = core.obstacle_obs_dim(self.params) + self.objective.extra_obs_dim
        info = Composite(
            outcome=Unbounded((*B, K), dtype=torch.float32, device=dev),
            t=Unbounded((*B, K), dtype=torch.float32, device=dev),
            shape=(*B, K),
        )
        obs = Bounded(-1.0, 1.0, (*B, K, dim), dtype=torch.float32, device=dev)
        self.observation_spec = Composite(
            {OBSTACLE: Composite(observation=obs, info=info, shape=(*B, K))}, shape=B, device=dev
        )
        choice = Categorical if self.categorical_actions else OneHot
        action = choice(
            core.N_SUBMOVES, _action_shape((*B, K, k), core.N_SUBMOVES, choice), device=dev, dtype=torch.int64
        )
        self.action_spec = Composite({OBSTACLE: Composite(action=action, shape=(*B, K))}, shape=B, device=dev)
        self.reward_spec = Composite(
            {OBSTACLE: Composite(reward=Unbounded((*B, K, 1), device=dev), shape=(*B, K))}, shape=B, device=dev
        )
        top = _done_spec(B, dev)
        top[OBSTACLE] = _done_spec((*B, K), dev)
        self.done_spec = top
        self.state_spec = Composite(shape=B, device=dev)

    def _reset(self, tensordict: TensorDictBase | None = None, seed: int | None = None, **kwargs) -> TensorDictBase:
        if kwargs:
            raise TypeError(f"ObstacleEnv.reset: unexpected arguments {sorted(kwargs)}; allowed: tensordict, seed")
        idx, seeds = self._reset_envs(tensordict, seed)
        if len(idx):
            self.driver.reset(self.scenario, self._live.state, seeds, idx)
        no = np.zeros(self.n_envs, dtype=bool)
        return self._output(self._live.robot_obs, self._live.obstacle_obs, None, no, no)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        live = self._live
        self._check_running()
        if tensordict.get((OBSTACLE, "action"), None) is None:
            raise KeyError(
                "ObstacleEnv.step: the tensordict has no ('obstacle', 'action'); the obstacles' policy must write it"
            )
        submoves = self._submoves(tensordict)
        action = self.driver.act(live.robot_obs, live.state)
        before = Transition.snapshot(live.state)
        result = core.step(self.params, live.state, action, submoves)
        rewards = self.objective(Transition.of(self.params, before, live.state, result))
        self.outcome[:] = result.outcome
        np.logical_or(result.terminated, result.truncated, out=live.finished)
        live.robot_obs, live.obstacle_obs = core.observe(self.params, live.state)
        return self._output(live.robot_obs, live.obstacle_obs, rewards, result.terminated, result.truncated)

    def _output(self, robot_obs, obstacle_obs, reward, terminated, truncated) -> TensorDict:
        B, K = self.batch_size, self.n_obstacles
        new, cpu = TensorDict._new_unsafe, _CPU
        done = terminated | truncated
        extra = self.objective.extra_observation(self._live.state)
        obs = np.concatenate([obstacle_obs, extra], -1) if extra.shape[-1] else obstacle_obs
        group = {"observation": torch.from_numpy(np.ascontiguousarray(obs)).view(*B, K, -1)}
        for key, value in (("done", done), ("terminated", terminated), ("truncated", truncated)):
            group[key] = torch.from_numpy(np.repeat(value, K)).view(*B, K, 1)
        info = {
            "outcome": torch.from_numpy(np.repeat(self.outcome.astype(np.float32), K)).view(*B, K),
            "t": torch.from_numpy(np.repeat(self._live.state.t.astype(np.float32), K)).view(*B, K),
        }
        group["info"] = new(info, batch_size=self._obstacle_shape, device=cpu)
        if reward is not None:
            group["reward"] = torch.from_numpy(reward).view(*B, K, 1)
        out = {
            key: torch.from_numpy(value.copy()).view(*B, 1)
            for key, value in (("done", done), ("terminated", terminated), ("truncated", truncated))
        }
        out[OBSTACLE] = new(group, batch_size=self._obstacle_shape, device=cpu)
        td = new(out, batch_size=B, device=cpu)
        if self.device != _CPU:
            td = td.to(self.device)
        return td
