"""Obstacle behaviours: functions from obstacle observations to sub-moves.

One interface for scripted and learned behaviours. A policy maps the obstacles' observations
(B, K, 8 + k), as built by `marl_nav.core.observe`, to sub-moves (B, K, k) with values in
0..4 (right, left, up, down, stay). The last k entries of an observation are the episode's
uniform noise for this step, so a stochastic behaviour stays reproducible from the episode seed
and independent of the robot. `torch_forward` is the same function on tensors, which TorchRL
wraps in a `TensorDictModule` to act inside a policy sequence.

`obstacle_policy(spec)` builds one from a spec string:

| spec | behaviour |
|---|---|
| `random_walk`, `stationary`, `chase` | scripted (`OBSTACLE_POLICIES`) |
| a path to a `.pt` file | a learned policy saved by `marl-nav train-obstacles` (`LearnedObstacles`) |
| `mix:A,B,...` | per episode, one of the members A, B, ... (specs of the two kinds above), drawn from the episode key (`Mixture`) |

The callers that run a behaviour (the PettingZoo env, `NavEnv`, the evaluation) pass the core
state too, `policy(obs, state)`: a learned policy reads its objective's extra observation from it
(e.g. its waypoint), a mixture the episode key. The scripted ones ignore it. A behaviour that
reacts to the robot has `robot_dependent = True` (`chase`, learned policies, a mixture holding
one): the seed then fixes no obstacle trajectory, and the oracle refuses it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit

NOISE_START = 8  # index of u_1 in an obstacle observation
REL_X, REL_Y = 6, 7  # robot position relative to the obstacle, normalized
MIX_PREFIX = "mix:"


class ObstaclePolicy:
    """Base class: override `__call__` (numpy) and `torch_forward` (torch)."""

    name = "base"
    robot_dependent = False  # the sub-moves depend on where the robot is
    needs_state = False  # `__call__` needs the core state beside the observations

    def __call__(self, obs: np.ndarray, state=None) -> np.ndarray:
        raise NotImplementedError

    def torch_forward(self, obs):
        raise NotImplementedError

    def as_module(self, group: str = "obstacle", one_hot: bool = False):
        """A `TensorDictModule` reading (group, "observation") and writing (group, "action").

        The action is the sub-moves (..., K, k) as int64, the layout of TorchRL's
        `PettingZooWrapper` (default `categorical_actions=True`); with `one_hot=True` it is
        (..., K, k, 5), for a wrapper built with `categorical_actions=False`.
        """
        from tensordict.nn import TensorDictModule

        forward = self.torch_forward
        if one_hot:
            import torch

            from marl_nav.core import N_SUBMOVES  # imported late: marl_nav imports policies

            def forward(obs):
                return torch.nn.functional.one_hot(self.torch_forward(obs), N_SUBMOVES)

        return TensorDictModule(forward, in_keys=[(group, "observation")], out_keys=[(group, "action")])


class RandomWalk(ObstaclePolicy):
    """Each sub-move uniform over right, left, up, down (the paper's random walk).

    At speed k the obstacle makes k such independent moves per robot step (the speed-scaled
    walk of the stress test); it never chooses to stay, but a blocked move leaves it in place.
    """

    name = "random_walk"

    def __call__(self, obs, state=None):
        # min(floor(4 u), 3), compiled: numpy's three passes cost 3x more on one environment
        return _walk_kernel(np.ascontiguousarray(obs), NOISE_START)

    def torch_forward(self, obs):
        return (obs[..., NOISE_START:] * 4).long().clamp(max=3)


@njit(cache=True, inline="always")
def walk_move(u):
    """RandomWalk's sub-move of one noise value u in [0, 1): min(floor(4 u), 3) (the hindsight
    planner's compiled sweep draws its walkers' moves with it too)."""
    return np.int64(min(u * 4.0, 3.0))


@njit(cache=True)
def _walk_kernel(obs, start):
    """RandomWalk's sub-moves of the noise entries obs[..., start:]."""
    d = obs.shape[-1]
    k = d - start
    rows = obs.size // d
    flat = obs.reshape(-1)
    out = np.empty(rows * k, np.int64)
    for r in range(rows):
        for m in range(k):
            out[r * k + m] = walk_move(flat[r * d + start + m])
    return out.reshape(obs.shape[:-1] + (k,))


class Stationary(ObstaclePolicy):
    """Never moves: turns dynamic obstacles into static ones that the LiDAR still sees."""

    name = "stationary"

    def __call__(self, obs, state=None):
        return np.full(obs[..., NOISE_START:].shape, 4, dtype=np.int64)

    def torch_forward(self, obs):
        import torch

        return torch.full_like(obs[..., NOISE_START:], 4, dtype=torch.long)


class Chase(ObstaclePolicy):
    """Every sub-move steps toward the robot's position at the start of the step (an adversary).

    Moves along the axis with the larger gap; an exact tie picks the axis by the noise.
    """

    name = "chase"
    robot_dependent = True

    def __call__(self, obs, state=None):
        dx, dy, u = obs[..., REL_X : REL_X + 1], obs[..., REL_Y : REL_Y + 1], obs[..., NOISE_START:]
        along_x = (np.abs(dx) > np.abs(dy)) | ((np.abs(dx) == np.abs(dy)) & (u < 0.5))
        move_x = np.where(dx > 0, 0, 1)
        move_y = np.where(dy > 0, 2, 3)
        moves = np.where(along_x, move_x, move_y)
        return np.where((dx == 0) & (dy == 0), 4, moves).astype(np.int64)

    def torch_forward(self, obs):
        import torch

        dx, dy, u = obs[..., REL_X : REL_X + 1], obs[..., REL_Y : REL_Y + 1], obs[..., NOISE_START:]
        along_x = (dx.abs() > dy.abs()) | ((dx.abs() == dy.abs()) & (u < 0.5))
        move_x = torch.where(dx > 0, 0, 1)
        move_y = torch.where(dy > 0, 2, 3)
        moves = torch.where(along_x, move_x, move_y)
        return torch.where((dx == 0) & (dy == 0), 4, moves).long()


OBSTACLE_POLICIES: dict[str, type[ObstaclePolicy]] = {cls.name: cls for cls in (RandomWalk, Stationary, Chase)}


class LearnedObstacles(ObstaclePolicy):
    """A learned policy from a file written by `marl-nav train-obstacles` (an `ObstacleMLP`).

    Each sub-move is drawn from the network's distribution with the observation's noise value as
    the uniform (inverse CDF), so a seed fixes the obstacles' choices as it fixes the random
    walk's. A policy trained on an objective that observes more than the core's 8 + k values
    (`yield`: the waypoint offset) computes those from the state, so `__call__` needs it then.
    Torch runs on one thread; the file is read once per process (cached by path and mtime).
    """

    robot_dependent = True

    def __init__(self, path: str | Path):
        from marl_nav.models import load_obstacle_policy

        self.path = Path(path)
        self.name = str(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: obstacle policy file not found")
        stat = self.path.stat()
        key = (str(self.path.resolve()), stat.st_mtime_ns, stat.st_size)
        if key not in _LOADED:  # one-line errors: truncated, foreign, mismatched
            _LOADED[key] = load_obstacle_policy(self.path)
        self.net = _LOADED[key]
        self.speed, self.n_agents, self.extra_obs = self.net.speed, self.net.n_agents, self.net.extra_obs
        self.needs_state = self.extra_obs > 0

    def check(self, speed: int, n_obstacles: int) -> None:
        """One-line error unless the policy fits a world of `speed` sub-moves and `n_obstacles` walkers."""
        if speed != self.speed:
            raise ValueError(
                f"{self.path}: the obstacle policy was trained for speed {self.speed}; the scenario runs speed {speed}"
            )
        if self.n_agents is not None and n_obstacles != self.n_agents:
            raise ValueError(
                f"{self.path}: the obstacle policy has independent parameters for {self.n_agents} obstacles;"
                f" the scenario has {n_obstacles}"
            )

    def observation(self, obs: np.ndarray, state) -> np.ndarray:
        """The network's observation: the core's, then its objective's extra values (from `state`)."""
        if not self.extra_obs:
            return obs
        if state is None:
            raise ValueError(
                f"{self.path}: this obstacle policy also reads its objective's observation"
                f" ({self.net.objective!r}), which is computed from the state: call it as policy(obs, state)"
            )
        from marl_nav.objectives import objective

        return np.concatenate([obs, objective(self.net.objective).extra_observation(state)], -1)

    def __call__(self, obs, state=None):
        import torch

        from marl_nav.threads import single_threaded_torch

        with torch.no_grad(), single_threaded_torch():
            return self.net(torch.from_numpy(np.ascontiguousarray(self.observation(obs, state)))).numpy()

    def torch_forward(self, obs):
        import torch

        with torch.no_grad():
            return self.net(obs)


_LOADED: dict = {}  # LearnedObstacles' networks, by (path, mtime, size)


class Mixture(ObstaclePolicy):
    """Per episode, one member behaviour drives all obstacles: member floor(u * n) of n, with u a
    uniform drawn from the episode key (`core.rng.key_uniform`), so a seed fixes the choice. List
    a member twice to weight it double: `mix:random_walk,random_walk,runs/adv/obstacles.pt`."""

    needs_state = True
    MEMBER_SALT = 0x6A09E667F3BCC909  # the key stream of the member draw

    def __init__(self, members: list[ObstaclePolicy]):
        if not members or any(isinstance(m, Mixture) for m in members):
            raise ValueError("mix: give one or more member policies (names or .pt paths), none of them a mix")
        self.members = members
        self.name = MIX_PREFIX + ",".join(m.name for m in members)
        self.robot_dependent = any(m.robot_dependent for m in members)

    def choice(self, state) -> np.ndarray:
        """(B,) the member index of each environment's episode."""
        from marl_nav.core.rng import key_uniform

        if state is None:
            raise ValueError(
                f"{self.name}: a mixture draws its member from the episode key: call it as policy(obs, state)"
            )
        u = key_uniform(state.key, self.MEMBER_SALT)
        return np.minimum((u * len(self.members)).astype(np.int64), len(self.members) - 1)

    def __call__(self, obs, state=None):
        choice = self.choice(state)
        out = np.empty(obs.shape[:-1] + (obs.shape[-1] - NOISE_START,), dtype=np.int64)
        for m, member in enumerate(self.members):
            rows = np.flatnonzero(choice == m)
            if len(rows):
                out[rows] = member(obs[rows], state.index(rows))
        return out

    def check(self, speed: int, n_obstacles: int) -> None:
        for member in self.members:
            if hasattr(member, "check"):
                member.check(speed, n_obstacles)


def resolve_policy_spec(spec: str, folder: str | Path | None) -> str:
    """`spec` with every relative path in it (a .pt file, or a mix member) taken relative to `folder`
    (a scenario file's folder), when the file is there; names are left as they are."""
    if folder is None or spec in OBSTACLE_POLICIES:
        return spec
    if spec.startswith(MIX_PREFIX):
        return MIX_PREFIX + ",".join(resolve_policy_spec(m.strip(), folder) for m in spec[len(MIX_PREFIX) :].split(","))
    path = Path(spec)
    if not path.is_absolute() and (Path(folder) / path).is_file():
        return str(Path(folder) / path)
    return spec


def obstacle_policy(spec: str | Path | ObstaclePolicy) -> ObstaclePolicy:
    """An obstacle policy from a spec (see the module docstring) or the given instance; an unknown
    name, a bad file or a malformed mix is a one-line error."""
    if isinstance(spec, ObstaclePolicy):
        return spec
    spec = str(spec)
    if spec in OBSTACLE_POLICIES:
        return OBSTACLE_POLICIES[spec]()
    if spec.startswith(MIX_PREFIX):
        return Mixture([obstacle_policy(m.strip()) for m in spec[len(MIX_PREFIX) :].split(",") if m.strip()])
    if Path(spec).suffix == ".pt" or Path(spec).is_file():
        return LearnedObstacles(spec)
    raise ValueError(
        f"unknown obstacle policy {spec!r}; allowed: {', '.join(sorted(OBSTACLE_POLICIES))}, the path of a"
        f" saved obstacle policy (.pt) or {MIX_PREFIX}A,B,..."
    )
