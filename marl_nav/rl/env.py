"""`NavEnv`: a native, batched TorchRL environment over the simulation core.

B environments live in one `marl_nav.core.State`; a step is one call to `core.step` and one to
`core.observe` for the whole batch, so no per-agent Python dicts are built on the hot path. The
tensordict layout is the one `torchrl.envs.PettingZooWrapper(marl_nav.parallel_env(...))` gives
(a "robot" group of one agent and an "obstacle" group of K agents), with the batch dims in front,
so a policy written for one runs on the other:

| key | shape | dtype |
|---|---|---|
| ("robot", "observation") | [*B, 1, D] | float32: D = 8 in [0, 1] ("paper"), 12 ("diagonals"), C (2R+1)^2 + F in [-1, 1] ("local") |
| ("robot", "window") | [*B, 1, C, 2R+1, 2R+1] | float32 in [-1, 1], "local" only: the observation's window, [channel, x + R, y + R] |
| ("robot", "features") | [*B, 1, F] | float32 in [-1, 1], "local" only: the entries after the window |
| ("robot", "action") | [*B, 1] | int64, 0..n-1 (`Categorical(n)`, n = `actions`: 4 default, 5, 8, 9) |
| ("robot", "reward") | [*B, 1, 1] | float32 |
| ("robot", "done" / "terminated" / "truncated") | [*B, 1, 1] | bool |
| ("robot", "info", "outcome") | [*B, 1] | float32, a `core.Outcome` value (0 while running) |
| ("robot", "info", "t") | [*B, 1] | float32, robot steps taken this episode |
| ("obstacle", "observation") | [*B, K, 8 + k] | float32, in [-1, 1] |
| ("obstacle", "action") | [*B, K, k] | int64, 0..4 |
| ("obstacle", "reward") | [*B, K, 1] | float32 (always 0) |
| ("obstacle", "done" / "terminated" / "truncated") | [*B, K, 1] | bool |
| "done" / "terminated" / "truncated" | [*B, 1] | bool |
| "state" | [*B, 4 W H + 2] | float32 in [0, 1], with `return_state=True` only: `core.global_state` (walls, goal, robot, walkers as W x H channels, then t / max_steps and k / 16), as `PettingZooWrapper(..., return_state=True)` gives it |

Seeding follows TorchRL's convention for a batch of environments (`SerialEnv`): env 0 gets the
seed s, env i + 1 gets `torchrl._utils.seed_generator(seed of env i)`. Each env then plays the
episode chain of `marl_nav.parallel_env(...)` seeded with its seed: its first episode has seed s_i,
every later one the seed `int(np_random.integers(2**62))` drawn from `np_random =
gymnasium.utils.seeding.np_random(s_i)`, as `NavParallelEnv.reset()` does. So `NavEnv(B=1,
seed=s)` plays exactly the episodes of `PettingZooWrapper(parallel_env(...))` started with
`reset(seed=s)`, and `NavEnv(B)` those of `SerialEnv(B, ...)` of such wrappers (or of NavEnvs
with B = 1) seeded with s.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from gymnasium.utils import seeding
from tensordict import TensorDict, TensorDictBase
from torchrl._utils import seed_generator
from torchrl.data import Bounded, Categorical, Composite, OneHot, Unbounded
from torchrl.envs import EnvBase

from marl_nav import core
from marl_nav.policies import ObstaclePolicy, obstacle_policy
from marl_nav.scenario import Scenario, load_scenario

ROBOT, OBSTACLE = "robot", "obstacle"  # group names, as PettingZooWrapper derives them
_CPU = torch.device("cpu")
_SEED_BLOCK = 64
_EPISODE_SEEDS = 2**62  # NavParallelEnv.reset() draws episode seeds in [0, 2**62)


class EpisodeSeeds:
    """The episode-seed chains of several envs, one per first seed: what `NavParallelEnv.reset()` draws.

    Env i's first episode has seed `first[i]`; every later one the seed `int(np_random.integers(2**62))`
    from `np_random = gymnasium.utils.seeding.np_random(first[i])`. The numbers are drawn a block at a
    time (the same numbers as one draw per reset). `started[i]` counts the episodes env i began, so
    `EpisodeSeeds(first, started)` continues a chain where a checkpoint left it.
    """

    def __init__(self, first, started=None):
        self.first = np.asarray(first, dtype=np.int64).reshape(-1)
        n = len(self.first)
        self._rngs = [seeding.np_random(int(s))[0] for s in self.first]
        self._block = np.empty((n, _SEED_BLOCK), dtype=np.int64)
        self._block[:, 0] = self.first
        for i, rng in enumerate(self._rngs):
            self._block[i, 1:] = rng.integers(_EPISODE_SEEDS, size=_SEED_BLOCK - 1)
        self._pos = np.zeros(n, dtype=np.int64)  # next unused entry of each row
        self.started = np.zeros(n, dtype=np.int64)
        if started is not None:
            for i, count in enumerate(np.asarray(started, dtype=np.int64).reshape(n)):
                for _ in range(int(count)):
                    self.next(np.array([i]))

    def next(self, idx: np.ndarray) -> np.ndarray:
        """The seeds of the next episode of envs `idx` (distinct indices), each from its own chain."""
        spent = idx[self._pos[idx] == _SEED_BLOCK]
        for i in spent:  # rare: once every _SEED_BLOCK episodes of an env
            self._block[i] = self._rngs[i].integers(_EPISODE_SEEDS, size=_SEED_BLOCK)
            self._pos[i] = 0
        seeds = self._block[idx, self._pos[idx]]
        self._pos[idx] += 1
        self.started[idx] += 1
        return seeds


class NavEnv(EnvBase):
    """B navigation environments stepped together, in the layout of `PettingZooWrapper`.

    Args:
        scenario: a shipped scenario name ("A", "train"), a TOML path, or a `Scenario`.
        batch_size: the batch shape, e.g. `[1024]` (default `[1]`).
        seed: the seed of env 0 (see the module docstring); None draws one at random.
        device: where the tensordicts live (the simulation itself runs on the CPU).
        categorical_actions: actions as indices (default, as PettingZooWrapper's default) or, if
            False, one-hot: ("robot", "action") [*B, 1, n], ("obstacle", "action") [*B, K, k, 5].
        obstacle_policy: drives the obstacles when a step's tensordict has no
            ("obstacle", "action"); default the scenario's policy.
        return_state: also write the global state "state" [*B, 4 W H + 2] (`core.global_state`,
            what a centralized critic reads), as `PettingZooWrapper(..., return_state=True)` does.
        **overrides: scenario overrides (`marl_nav.scenario.OVERRIDES`: speed, max_steps, lidar_range,
            actions, collision, observation, ..., obstacle_policy, rewards, and the randomized
            tasks' speed=[lo, hi], n_obstacles, random_start_goal, min_start_goal_distance). A
            batch may then mix speeds and walker counts: K and k of the specs are the largest,
            absent walkers observe zeros and their actions are ignored (docs/env-spec.md section 2).

    The episode of an env ends (done) on success, collision or timeout; step it again only after
    resetting it (a `Collector` or `rollout` does so through the "_reset" mask).
    """

    batch_locked = True

    def __init__(
        self,
        scenario: str | Path | Scenario = "A",
        batch_size=(1,),
        seed: int | None = None,
        device="cpu",
        obstacle_policy: str | ObstaclePolicy | None = None,
        categorical_actions: bool = True,
        return_state: bool = False,
        **overrides,
    ):
        if isinstance(obstacle_policy, (str, Path)):  # a spec is a scenario field: loaded and checked with it
            overrides["obstacle_policy"], obstacle_policy = str(obstacle_policy), None
        scenario = load_scenario(scenario, **overrides)
        batch_size = torch.Size([batch_size] if isinstance(batch_size, int) else batch_size)
        if len(batch_size) == 0 or any(b < 1 for b in batch_size):
            raise ValueError(f"NavEnv: batch_size must be a non-empty shape of positive sizes, got {list(batch_size)}")
        super().__init__(device=device, batch_size=batch_size, allow_done_after_reset=False)
        self._return_state = bool(return_state)
        self.scenario = scenario
        self.params = scenario.params()
        self.obstacle_policy = _obstacle_policy(obstacle_policy or scenario.obstacle_policy)
        self.n_envs = int(np.prod(batch_size))
        self.categorical_actions = bool(categorical_actions)
        self.n_obstacles, self.speed = self.params.n_obstacles, self.params.speed
        self._robot_shape, self._obstacle_shape = (
            torch.Size((*batch_size, 1)),
            torch.Size((*batch_size, self.n_obstacles)),
        )
        self._local = "window" if self.params.observation == "local" else None
        self._make_specs()
        self._reset_keys = list(self.reset_keys)  # the property sorts the done keys on every call
        # What changes every step lives on a plain namespace: EnvBase (an nn.Module) makes every
        # attribute assignment on the env itself cost microseconds.
        self._live = SimpleNamespace(
            state=None,  # core.State of the n_envs environments (flat batch)
            robot_obs=None,  # (n_envs, D) float32, the observations of the last step or reset
            obstacle_obs=None,  # (n_envs, K, 8 + k) float32, also read by the built-in obstacle policy
            finished=np.ones(self.n_envs, dtype=bool),  # the episode ended: reset before stepping
        )
        self.outcome = np.zeros(self.n_envs, dtype=np.int64)  # core.Outcome of the last step
        self.episode_seed = np.zeros(self.n_envs, dtype=np.int64)  # seed of each env's current episode
        self._set_seed(seed)

    @property
    def state(self) -> core.State | None:
        """The core state of the batch (flat: n_envs environments), None before the first reset."""
        return self._live.state

    # ------------------------------------------------------------------------------------------
    # specs

    def _make_specs(self) -> None:
        B, K, k, dev = self.batch_size, self.n_obstacles, self.speed, self.device
        low = core.robot_obs_low(self.params)
        robot_obs = Bounded(low, 1.0, (*B, 1, core.robot_obs_dim(self.params)), dtype=torch.float32, device=dev)
        local = {}
        if self.params.observation == "local":  # the same numbers, shaped for a CNN
            c, side = len(core.local_channels(self.params)), core.window_side(self.params)
            local["window"] = Bounded(-1.0, 1.0, (*B, 1, c, side, side), dtype=torch.float32, device=dev)
            local["features"] = Bounded(
                -1.0, 1.0, (*B, 1, len(core.local_features(self.params))), dtype=torch.float32, device=dev
            )
        info = Composite(
            # float32, as PettingZooWrapper stores every info value
            outcome=Unbounded((*B, 1), dtype=torch.float32, device=dev),
            t=Unbounded((*B, 1), dtype=torch.float32, device=dev),
            shape=(*B, 1),
        )
        obs = {ROBOT: Composite(observation=robot_obs, info=info, **local, shape=(*B, 1))}
        choice = Categorical if self.categorical_actions else OneHot
        n = self.params.actions
        robot_action = choice(n, _action_shape((*B, 1), n, choice), device=dev, dtype=torch.int64)
        actions = {ROBOT: Composite(action=robot_action, shape=(*B, 1))}
        rewards = {ROBOT: Composite(reward=Unbounded((*B, 1, 1), device=dev), shape=(*B, 1))}
        dones = {ROBOT: _done_spec((*B, 1), dev)}
        if K:
            obstacle_obs = Bounded(
                -1.0, 1.0, (*B, K, core.obstacle_obs_dim(self.params)), dtype=torch.float32, device=dev
            )
            obs[OBSTACLE] = Composite(observation=obstacle_obs, shape=(*B, K))
            obstacle_action = choice(
                core.N_SUBMOVES, _action_shape((*B, K, k), core.N_SUBMOVES, choice), device=dev, dtype=torch.int64
            )
            actions[OBSTACLE] = Composite(action=obstacle_action, shape=(*B, K))
            rewards[OBSTACLE] = Composite(reward=Unbounded((*B, K, 1), device=dev), shape=(*B, K))
            dones[OBSTACLE] = _done_spec((*B, K), dev)
        if self._return_state:
            obs["state"] = Bounded(0.0, 1.0, (*B, core.state_dim(self.params)), dtype=torch.float32, device=dev)
        self.observation_spec = Composite(obs, shape=B, device=dev)
        self.action_spec = Composite(actions, shape=B, device=dev)
        self.reward_spec = Composite(rewards, shape=B, device=dev)
        top = _done_spec(B, dev)
        for group, spec in dones.items():
            top[group] = spec
        self.done_spec = top
        self.state_spec = Composite(shape=B, device=dev)

    # ------------------------------------------------------------------------------------------
    # seeding

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % _EPISODE_SEEDS)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
            raise ValueError(f"NavEnv: seed must be an integer in [0, 2**63) or None, got {seed!r}")
        chain = [int(seed)]
        for _ in range(self.n_envs):
            chain.append(int(seed_generator(chain[-1])))
        self.seed = chain[0]
        self.env_seeds = np.array(chain[: self.n_envs], dtype=np.int64)  # first episode of each env
        self._next_seed = chain[self.n_envs]  # what a further env created alongside would get
        self._chains = EpisodeSeeds(self.env_seeds)

    def set_seed(self, seed: int | None = None, static_seed: bool = False) -> int | None:
        """Seeds env 0 with `seed` and env i + 1 with `seed_generator(seed of env i)`.

        Returns the seed for a further environment created alongside (the next link of the chain),
        so several NavEnvs seeded in sequence, as `SerialEnv` seeds its workers, equal one NavEnv.
        """
        self._set_seed(seed)
        if seed is None or static_seed:
            return seed
        return self._next_seed

    def _episode_seeds(self, idx: np.ndarray) -> np.ndarray:
        """The seeds of the next episode of envs `idx`, each from its own chain."""
        return self._chains.next(idx)

    # ------------------------------------------------------------------------------------------
    # reset and step

    def _reset(self, tensordict: TensorDictBase | None = None, seed: int | None = None, **kwargs) -> TensorDictBase:
        if kwargs:
            raise TypeError(
                f"{type(self).__name__}.reset: unexpected arguments {sorted(kwargs)}; allowed: tensordict, seed"
            )
        self._reset_envs(tensordict, seed)
        no = np.zeros(self.n_envs, dtype=bool)
        return self._output(self._live.robot_obs, self._live.obstacle_obs, None, no, no)

    def _reset_envs(self, tensordict: TensorDictBase | None, seed: int | None) -> tuple[np.ndarray, np.ndarray]:
        """Start new episodes in the envs the "_reset" entries name (all without any); returns
        their indices and episode seeds."""
        if seed is not None:  # reset(seed=s) is set_seed(s) followed by a reset of every env
            self._set_seed(seed)
            tensordict = None
        mask = self._reset_mask(tensordict)
        idx = np.flatnonzero(mask)
        live = self._live
        if live.state is None or len(idx) == self.n_envs:
            seeds = self._episode_seeds(idx)
            live.state = self.scenario.initial_state(seeds)
            live.robot_obs, live.obstacle_obs = core.observe(self.params, live.state)
        elif len(idx):
            seeds = self._episode_seeds(idx)
            fresh = self.scenario.initial_state(seeds)
            core.assign(live.state, mask, fresh)
            # observe only the new episodes; the others' observations are those of the last step
            # (copied: the last step's output tensors share their memory)
            fresh_robot, fresh_obstacles = core.observe(self.params, fresh)
            live.robot_obs, live.obstacle_obs = live.robot_obs.copy(), live.obstacle_obs.copy()
            live.robot_obs[idx], live.obstacle_obs[idx] = fresh_robot, fresh_obstacles
        else:
            seeds = idx
        self.episode_seed[idx] = seeds
        self.outcome[idx] = core.Outcome.RUNNING
        live.finished[idx] = False
        return idx, seeds

    def _reset_mask(self, tensordict: TensorDictBase | None) -> np.ndarray:
        """(n_envs,) bool: the envs to reset, from the "_reset" entries (all when there are none)."""
        if tensordict is None or self._live.state is None:
            return np.ones(self.n_envs, dtype=bool)
        mask = None
        for key in self._reset_keys:
            reset = tensordict.get(key, None)
            if reset is not None:
                # a group's reset is (*B, n_agents, 1): any agent of an env resets the whole env
                reset = reset.reshape(self.n_envs, -1).any(-1)
                mask = reset if mask is None else mask | reset
        if mask is None:
            return np.ones(self.n_envs, dtype=bool)
        return mask.cpu().numpy()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        live = self._live
        self._check_running()
        action = tensordict.get((ROBOT, "action"), None)
        if action is None:
            raise KeyError("NavEnv.step: the tensordict has no ('robot', 'action'); the robot's actor must write it")
        if not self.categorical_actions:
            action = action.argmax(-1)
        action = action.reshape(self.n_envs).cpu().numpy()
        # the compiled kernels index their move tables with the actions unchecked
        n = self.params.actions
        if action.min() < 0 or action.max() >= n:
            raise ValueError(
                f"NavEnv.step: robot actions must be in 0..{n - 1} ({core.describe_actions(n)}), got {action.tolist()[:10]}"
            )
        result = core.step(self.params, live.state, action, self._submoves(tensordict))
        self.outcome[:] = result.outcome
        np.logical_or(result.terminated, result.truncated, out=live.finished)
        live.robot_obs, live.obstacle_obs = core.observe(self.params, live.state)
        return self._output(live.robot_obs, live.obstacle_obs, result.reward, result.terminated, result.truncated)

    def _check_running(self) -> None:
        if self._live.finished.any():
            done = np.flatnonzero(self._live.finished).tolist()
            raise RuntimeError(
                f"{type(self).__name__}.step: envs {done[:10]} have finished their episode; reset them first"
            )

    def _submoves(self, tensordict: TensorDictBase) -> np.ndarray:
        """(n_envs, K, k) sub-moves: the tensordict's ("obstacle", "action"), else the env's obstacle policy."""
        live = self._live
        submoves = tensordict.get((OBSTACLE, "action"), None) if self.n_obstacles else None
        if submoves is None:
            return self.obstacle_policy(live.obstacle_obs, live.state)
        if not self.categorical_actions:
            submoves = submoves.argmax(-1)
        submoves = submoves.reshape(self.n_envs, self.n_obstacles, self.speed).cpu().numpy()
        if submoves.min() < 0 or submoves.max() >= core.N_SUBMOVES:
            raise ValueError(
                f"{type(self).__name__}.step: obstacle sub-moves must be in 0..4 (right, left, up, down, stay),"
                f" got values {np.unique(submoves).tolist()}"
            )
        return submoves

    def _output(self, robot_obs, obstacle_obs, reward, terminated, truncated) -> TensorDict:
        # Built with TensorDict._new_unsafe from fresh tensors of known shapes: the checks of the
        # public constructor cost more than the simulation itself at B = 1.
        B, K = self.batch_size, self.n_obstacles
        new, cpu = TensorDict._new_unsafe, _CPU
        done = terminated | truncated

        def flags(shape, agents):
            return {
                key: torch.from_numpy(np.repeat(value, agents)).view(shape)
                for key, value in (("done", done), ("terminated", terminated), ("truncated", truncated))
            }

        info = {
            "outcome": torch.from_numpy(self.outcome.astype(np.float32)).view(*B, 1),
            "t": torch.from_numpy(self._live.state.t.astype(np.float32)).view(*B, 1),
        }
        robot = {"observation": torch.from_numpy(robot_obs).view(*B, 1, robot_obs.shape[-1])}
        if self._local is not None:  # views of the same memory, shaped for a CNN
            window, features = core.split_local(self.params, robot_obs)
            robot["window"] = torch.from_numpy(window).view(*B, 1, *window.shape[1:])
            robot["features"] = torch.from_numpy(features).view(*B, 1, features.shape[-1])
        robot.update(flags((*B, 1, 1), 1))
        robot["info"] = new(info, batch_size=self._robot_shape, device=cpu)
        if reward is not None:
            robot["reward"] = torch.from_numpy(reward).view(*B, 1, 1)
        out = flags((*B, 1), 1)
        out[ROBOT] = new(robot, batch_size=self._robot_shape, device=cpu)
        if K:
            obstacle = {"observation": torch.from_numpy(obstacle_obs).view(*B, K, -1)}
            obstacle.update(flags((*B, K, 1), K))
            if reward is not None:
                obstacle["reward"] = torch.zeros((*B, K, 1), dtype=torch.float32)
            out[OBSTACLE] = new(obstacle, batch_size=self._obstacle_shape, device=cpu)
        if self._return_state:
            out["state"] = torch.from_numpy(core.global_state(self.params, self._live.state)).view(*B, -1)
        td = new(out, batch_size=B, device=cpu)
        if self.device != _CPU:
            td = td.to(self.device)
        return td

    def _step_proc_data(self, next_tensordict_out):
        # `_output` writes every reward and done key at its spec shape, so EnvBase's completion
        # pass (reshapes, missing done keys) has nothing to do; it only runs for type checks.
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out


def _action_shape(shape, n: int, choice) -> tuple[int, ...]:
    return (*shape, n) if choice is OneHot else tuple(shape)


def _done_spec(shape, device) -> Composite:
    spec = {
        key: Categorical(2, (*shape, 1), dtype=torch.bool, device=device) for key in ("done", "terminated", "truncated")
    }
    return Composite(spec, shape=shape, device=device)


def _obstacle_policy(policy: str | ObstaclePolicy) -> ObstaclePolicy:
    return obstacle_policy(policy)


class LaneEnvs:
    """N environments in one core `State`, stepped directly: the env of the lean paper loop.

    No TensorDict and no spec checks on the hot path: `step` is one `core.step` and one
    `core.observe` for all lanes, with the obstacles driven by a numpy `ObstaclePolicy`. Lane i
    plays the episodes `NavEnv(scenarios[i], batch_size=[1], seed=seeds[i])` plays (the same
    `EpisodeSeeds` chain), so for the same actions it produces the same transitions
    (tests/rl/test_paper_loop.py). The scenarios may differ in layout but must share their
    `Params` (grid size, obstacle count, speed, rewards).

    `robot_obs` (N, 8) is the observation each lane acts on. After `step`, lanes whose episode
    ended keep their terminal observation until `reset(lanes)` starts their next episode.
    """

    def __init__(
        self,
        scenarios: list[Scenario],
        seeds,
        obstacle_policy: str | ObstaclePolicy | None = None,
        started=None,
        state: core.State | None = None,
    ):
        self.scenarios = list(scenarios)
        self.params = self.scenarios[0].params()
        for sc in self.scenarios[1:]:
            if sc.params() != self.params:
                raise ValueError(
                    f"LaneEnvs: scenario {sc.name!r} has other parameters than {self.scenarios[0].name!r};"
                    " lanes must share grid size, obstacle count, speed and rewards"
                )
        self.n = len(self.scenarios)
        self.drive = _obstacle_policy(obstacle_policy or self.scenarios[0].obstacle_policy)
        self.chains = EpisodeSeeds(seeds, started)
        if len(self.chains.first) != self.n:
            raise ValueError(f"LaneEnvs: {len(self.chains.first)} seeds for {self.n} scenarios")
        self.state = self._initial(np.arange(self.n)) if state is None else state
        self.robot_obs, self.obstacle_obs = core.observe(self.params, self.state)

    def _initial(self, lanes: np.ndarray) -> core.State:
        seeds = self.chains.next(lanes)
        if all(self.scenarios[i] is self.scenarios[lanes[0]] for i in lanes):
            return self.scenarios[lanes[0]].initial_state(seeds)
        return core.concat_states(
            [self.scenarios[i].initial_state(s) for i, s in zip(lanes.tolist(), seeds.tolist(), strict=True)]
        )

    def step(self, action: np.ndarray) -> core.StepResult:
        """Every lane moves once (actions (N,) in 0..3); returns the core's StepResult."""
        result = core.step(self.params, self.state, action, self.drive(self.obstacle_obs))
        self.robot_obs, self.obstacle_obs = core.observe(self.params, self.state)
        return result

    def reset(self, lanes: np.ndarray) -> None:
        """Start the next episode of `lanes` (from each lane's seed chain)."""
        if not len(lanes):
            return
        mask = np.zeros(self.n, dtype=bool)
        mask[lanes] = True
        fresh = self._initial(np.flatnonzero(mask))
        core.assign(self.state, mask, fresh)
        robot, obstacles = core.observe(self.params, fresh)
        self.robot_obs, self.obstacle_obs = self.robot_obs.copy(), self.obstacle_obs.copy()
        self.robot_obs[mask], self.obstacle_obs[mask] = robot, obstacles
