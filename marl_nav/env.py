"""The PettingZoo view: the robot and every dynamic obstacle are agents."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from marl_nav import core
from marl_nav.policies import ObstaclePolicy
from marl_nav.scenario import Scenario
from marl_nav.sim import RENDER_MODES, Sim


class NavParallelEnv(ParallelEnv):
    """
    ## Description
    A robot crosses a W x H grid (paper: 15 x 15) from its start to its goal among static
    obstacles and dynamic obstacles. Agents: `robot` and `obstacle_0` .. `obstacle_{K-1}`.
    The rules are those of `marl_nav.core` (docs/env-spec.md); this class only adapts them.

    ## Action Space
    | agent | space | meaning |
    |---|---|---|
    | `robot` | `Discrete(4)` (default, `actions = 4`) | 0 right (+1,0), 1 left (-1,0), 2 up (0,+1), 3 down (0,-1) |
    | `robot`, `actions = 5` | `Discrete(5)` | the 4 above, 4 wait (0,0) |
    | `robot`, `actions = 8` | `Discrete(8)` | the 4 above, 4 up-right (+1,+1), 5 up-left (-1,+1), 6 down-right (+1,-1), 7 down-left (-1,-1) |
    | `robot`, `actions = 9` | `Discrete(9)` | the 8 above, 8 wait (0,0) |
    | `obstacle_i` | `MultiDiscrete([5] * k)` | k sub-moves: 0 right, 1 left, 2 up, 3 down, 4 stay |

    A diagonal move past a static obstacle on either side cell is a static collision (no corner
    cutting); wait keeps the robot on its cell while the obstacles move.
    An obstacle agent left out of the actions dict is driven by the scenario's obstacle policy.

    ## Observation Space
    | agent | space | entries |
    |---|---|---|
    | `robot` | `Box(0, 1, (8,), float32)` | xr/W, yr/H, xg/W, yg/H, L_front, L_back, L_right, L_left |
    | `robot`, `observation = "diagonals"` (or `diagonals = true`) | `Box(0, 1, (12,), float32)` | the 8 above, then 1.0 where a walker stands up-right, up-left, down-right, down-left (beyond the paper) |
    | `robot`, `observation = "local"` | `Box(-1, 1, (C (2R+1)^2 + F,), float32)` | an egocentric (2R+1) x (2R+1) window, channel by channel (static-or-off-grid, walkers now, walkers one step earlier, optionally the goal field), then goal offset (xg-xr)/W, (yg-yr)/H, xr/W, yr/H, optionally k/16 (docs/env-spec.md section 10) |
    | `obstacle_i` | `Box(-1, 1, (8 + k,), float32)` | x/W, y/H, 4 LiDAR beams, (xr-x)/W, (yr-y)/H, k noise values u in [0, 1) |

    LiDAR beams point to +y, -y, +x, -x; L = min(d, R) / R with d the cells to the first
    occupied cell (static or dynamic obstacle, or the border); L = 1 when nothing is within R, so an
    adjacent obstacle reads 1/R and one at exactly R reads 1. Obstacles are opaque; the robot and
    the goal are not obstacles for any LiDAR. Everything is built from the cells after the step.

    ## Step order
    1. robot moves (or waits); a move off the grid, into a wall or cutting a wall's corner is a
    collision and the robot stays;
    2. on the goal: success, obstacles do not move; 3. otherwise each obstacle makes k sub-moves
    (sub-move j of every obstacle before sub-move j + 1 of any, obstacles one at a time in index
    order), a sub-move onto a wall, off the grid, onto the goal or onto another obstacle's current
    cell is blocked, obstacles ignore the robot (under `collision = "enter"` the robot's cell blocks
    them too); 4. collision if a dynamic obstacle is on the robot's new cell at a sub-step the
    collision reading checks: "swept" (default) any sub-step 0..k (walking into it, being run over,
    a swap, passing through at k > 1), "end" sub-steps 0 and k, "enter" sub-step 0; truncation when
    `max_steps` steps are reached without termination; 5. observations from the final positions.

    ## Rewards
    Robot (paper eq. 3, values from the scenario's reward table): +10 goal, -5 any collision,
    else +0.2 closer to the goal, -0.2 farther, -0.1 same Euclidean distance (a wait, or a diagonal
    move that keeps it; with the paper's 4 moves it never happens). Obstacles get 0.

    ## Global state
    `state()` (PettingZoo's API; `state_space` is `Box(0, 1, (4 W H + 2,), float32)`) returns
    `core.global_state`: channels static, goal, robot, walkers of the W x H grid, each x-major
    (entry c W H + x H + y), 1.0 where it holds; then t / max_steps and k / 16. What a centralized
    critic needs; `PettingZooWrapper(env, return_state=True)` passes it on as "state".

    ## Termination and truncation
    Every agent ends together: terminated on success or collision, truncated at `max_steps`
    (paper 200). `agents` is empty after the episode ends. `infos["robot"]` holds `outcome`, a
    `marl_nav.core.Outcome` (an `IntEnum`: `.name` says why, the int is what TorchRL stores), and
    `t`, the robot steps taken; reset and step give the same numeric keys, as TorchRL's
    `PettingZooWrapper` requires. The episode seed is `env.sim.seed`.

    ## Seeding
    `reset(seed=s)` starts the episode of seed s: `scenario.initial_state([s])` in the core, with
    the obstacle noise of that seed. With the `random_walk` or `stationary` obstacle policy the
    same seed gives the same obstacle trajectories whatever the robot does, while the episode runs
    (`chase` follows the robot by design). `reset()` without a seed draws the next episode seed
    from the env's RNG.

    ## Registered configurations
    Scenarios `A`, `B`, `C`, `D` (paper Table 1, our layouts) and `train` (randomized layouts);
    `marl_nav.parallel_env("A", speed=3, actions=5, observation="local")` overrides scenario
    fields: `speed`, `max_steps`, `lidar_range`, `actions`, `collision`, `observation`
    (`diagonals`), `sensing_radius`, `observe_speed`, `observe_goal_field`, `lidar_noise`,
    `map_noise`, `obstacle_policy` or `rewards` (`marl_nav.scenario.OVERRIDES`), and the randomized
    tasks (docs/scenarios.md): `speed=[lo, hi]`, `n_obstacles` (a number or [lo, hi]),
    `random_start_goal`, `min_start_goal_distance`. With a walker range the agents are the
    largest count; an episode's absent walkers observe zeros and their actions are ignored.
    """

    metadata = {
        "name": "marl_nav_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 4,
        "is_parallelizable": True,
    }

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
        k = self.sim.params.speed
        self.obstacle_names = [f"obstacle_{i}" for i in range(self.sim.params.n_obstacles)]
        self.possible_agents = ["robot", *self.obstacle_names]
        self.agents: list[str] = []
        params = self.sim.params
        robot_obs = spaces.Box(core.robot_obs_low(params), 1.0, (core.robot_obs_dim(params),), np.float32)
        obstacle_obs = spaces.Box(-1.0, 1.0, (core.obstacle_obs_dim(self.sim.params),), np.float32)
        self._observation_spaces = {"robot": robot_obs} | {a: obstacle_obs for a in self.obstacle_names}
        self._action_spaces = {"robot": spaces.Discrete(self.sim.params.actions)} | {
            a: spaces.MultiDiscrete([core.N_SUBMOVES] * k) for a in self.obstacle_names
        }
        self.state_space = spaces.Box(0.0, 1.0, (core.state_dim(params),), np.float32)
        self.np_random, _ = seeding.np_random(None)

    def state(self) -> np.ndarray:
        """The global state (`core.global_state`): walls, goal, robot and walkers as 4 W x H
        channels, then t / max_steps and k / 16; `state_space` is its Box."""
        if self.sim.state is None:
            raise RuntimeError("state() called before reset()")
        return core.global_state(self.sim.params, self.sim.state)[0]

    def observation_space(self, agent: str) -> spaces.Space:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
            episode_seed = seed
        else:
            episode_seed = int(self.np_random.integers(2**62))
        self.sim.reset(episode_seed)
        self.agents = list(self.possible_agents)
        infos = {a: {} for a in self.agents}
        infos["robot"] = self._robot_info()
        return self._observations(), infos

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        if "robot" not in actions:
            raise ValueError("actions must contain 'robot'")
        robot_action = int(actions["robot"])
        n = self.sim.params.actions
        if not 0 <= robot_action < n:
            raise ValueError(f"robot action {actions['robot']!r} is invalid; allowed: {core.describe_actions(n)}")
        submoves = self._submoves(actions)
        try:
            result = self.sim.step(robot_action, submoves)
        except ValueError:
            for name in self.obstacle_names:  # name the agent whose sub-move core.step refused
                if name in actions:
                    self._obstacle_action(name, actions)
            raise
        terminated, truncated = bool(result.terminated[0]), bool(result.truncated[0])
        observations = self._observations()
        rewards = dict.fromkeys(self.agents, 0.0)
        rewards["robot"] = float(result.reward[0])
        terminations = dict.fromkeys(self.agents, terminated)
        truncations = dict.fromkeys(self.agents, truncated)
        infos = {a: {} for a in self.agents}
        infos["robot"] = self._robot_info()
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _submoves(self, actions: dict) -> np.ndarray:
        """(K, k) sub-moves: the given obstacles' actions, the scenario's policy for the others."""
        given = [i for i, name in enumerate(self.obstacle_names) if name in actions]
        if not given:
            return self.sim.scripted_submoves()
        k = self.sim.params.speed
        try:  # the common case in one conversion; anything irregular is checked agent by agent
            moves = np.array([actions[self.obstacle_names[i]] for i in given], dtype=np.int64).reshape(len(given), k)
        except (TypeError, ValueError):
            moves = None
        # values out of 0..4 are refused by core.step before it changes anything, and step()
        # then names the agent; irregular shapes are checked here, agent by agent
        if moves is None:
            moves = np.stack([self._obstacle_action(self.obstacle_names[i], actions) for i in given])
        if len(given) == len(self.obstacle_names):
            return moves
        submoves = np.array(self.sim.scripted_submoves(), dtype=np.int64)  # a copy we may write to
        submoves[given] = moves
        return submoves

    def _obstacle_action(self, name: str, actions: dict) -> np.ndarray:
        k = self.sim.params.speed
        try:
            move = np.asarray(actions[name], dtype=np.int64).reshape(-1)
        except (TypeError, ValueError):
            move = None
        if move is None or move.shape != (k,) or move.min() < 0 or move.max() >= core.N_SUBMOVES:
            raise ValueError(f"{name} action {actions[name]!r} is invalid; allowed: {k} sub-moves in 0..4")
        return move

    def _robot_info(self) -> dict:
        # numbers only: TorchRL's PettingZooWrapper turns every info value into a tensor
        return {"outcome": self.sim.outcome, "t": int(self.sim.state.t[0])}

    def _observations(self) -> dict:
        # one copy of the obstacle block, handed out row by row: the caller may write to it
        # without touching what the scripted policy reads
        obs = dict(zip(self.obstacle_names, self.sim.obstacle_obs.copy(), strict=True))
        return {"robot": self.sim.robot_obs.copy()} | obs

    def render(self):
        return self.sim.render()

    def close(self):
        pass


def parallel_env(scenario: str | Path | Scenario = "A", render_mode: str | None = None, **overrides) -> NavParallelEnv:
    """The PettingZoo `ParallelEnv` of a scenario: a shipped name ("A"), a TOML path, or a Scenario."""
    return NavParallelEnv(scenario, render_mode=render_mode, **overrides)


@dataclass
class Episode:
    """What `run_episode` saw."""

    seed: int
    outcome: str
    steps: int
    episode_return: float
    robot_path: list[tuple[int, int]] = field(default_factory=list)
    obstacle_paths: list[np.ndarray] = field(default_factory=list)  # per step (K, 2) cells
    frames: list = field(default_factory=list)


def run_episode(env: NavParallelEnv, robot_policy, seed: int, record_frames: bool = False) -> Episode:
    """Play one episode of `env` from `seed`; the scenario's obstacle policy drives the obstacles.

    `robot_policy` is either a planner (an object with `reset(scenario, state, seed)` and
    `act(observation, state) -> action`, see `marl_nav.policies.Planner`) or a plain callable
    `observation -> action`. `state` is the core state of the one environment (`env.sim.state`);
    each planner documents which parts of it it uses.
    """
    obs, _ = env.reset(seed=seed)
    is_planner = hasattr(robot_policy, "act")
    if is_planner:
        robot_policy.reset(env.scenario, env.sim.state, seed)
    episode = Episode(seed=seed, outcome="running", steps=0, episode_return=0.0)

    def record():
        episode.robot_path.append(tuple(int(v) for v in env.sim.state.robot[0]))
        episode.obstacle_paths.append(env.sim.state.obstacles[0].copy())
        if record_frames:
            episode.frames.append(env.render())

    record()
    while env.agents:
        action = robot_policy.act(obs["robot"], env.sim.state) if is_planner else robot_policy(obs["robot"])
        obs, rewards, _, _, infos = env.step({"robot": action})
        episode.steps += 1
        episode.episode_return += rewards["robot"]
        episode.outcome = infos["robot"]["outcome"].name.lower()
        record()
    return episode
