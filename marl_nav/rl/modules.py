"""Policy pieces for the group layout of `NavEnv` and `PettingZooWrapper`.

The robot's actor and the obstacles' behaviour are two `TensorDictModule`s in one
`TensorDictSequential`: the actor writes ("robot", "action"), the obstacle module reads
("obstacle", "observation") and writes ("obstacle", "action"). Which obstacle module runs is
configuration, never a code change: a registered name (`marl_nav.policies.OBSTACLE_POLICIES`:
"random_walk", "stationary", "chase"), the path of a learned policy saved as an `ObstacleMLP`
checkpoint (`save_obstacle_policy`; loaded with `torch.load(weights_only=True)`), or an import
reference "package.module:attr" to any other behaviour (an `ObstaclePolicy`, an `nn.Module`
from observations (..., K, 8 + k) to sub-moves (..., K, k), or a `TensorDictModule`; a class is
instantiated without arguments).
"""

from __future__ import annotations

import importlib
import os
import tempfile
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.modules import MLP

from marl_nav.core import N_SUBMOVES
from marl_nav.policies import OBSTACLE_POLICIES, ObstaclePolicy, obstacle_policy

CHECKPOINT_FORMAT = "marl_nav.obstacle_mlp"
CHECKPOINT_VERSION = 1

ObstacleSpec = str | Path | ObstaclePolicy | TensorDictModuleBase | torch.nn.Module


class ObstacleMLP(torch.nn.Module):
    """A learned obstacle behaviour: an MLP from one obstacle's observation (8 + k) to the logits
    of its k sub-moves (k, 5); `forward` acts greedily (argmax), `logits` is what a learner trains.
    """

    def __init__(self, speed: int = 1, hidden: tuple[int, ...] = (64, 64)):
        super().__init__()
        self.speed, self.hidden = int(speed), tuple(int(h) for h in hidden)
        self.obs_dim = 8 + self.speed  # core.obstacle_obs_dim: 8 values, then k noise values
        self.net = MLP(in_features=self.obs_dim, out_features=self.speed * N_SUBMOVES, num_cells=list(self.hidden))

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(
                f"ObstacleMLP for speed {self.speed} reads observations of {self.obs_dim} values, got {obs.shape[-1]}"
            )
        return self.net(obs).unflatten(-1, (self.speed, N_SUBMOVES))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.logits(obs).argmax(-1)


class ObstacleModule(TensorDictModuleBase):
    """Runs an obstacle behaviour on (group, "observation"), writes (group, "action").

    `behaviour` is an `ObstaclePolicy` (its `torch_forward`) or an `nn.Module`, both from
    observations (..., K, 8 + k) to sub-moves (..., K, k). Unlike a plain `TensorDictModule`, it
    writes its output tensor directly: tensordict 0.14's generic write path looks up optional
    packages on every call (about 50 us per output key), a large share of a step at B = 1.
    """

    def __init__(self, behaviour: ObstaclePolicy | torch.nn.Module, group: str = "obstacle"):
        super().__init__()
        if isinstance(behaviour, torch.nn.Module):
            self.net = behaviour  # registered: its parameters follow .to() and state_dict()
            self.policy = None
        else:
            self.net, self.policy = None, behaviour
        self.behaviour_name = getattr(behaviour, "name", type(behaviour).__name__)
        self.in_keys, self.out_keys = [(group, "observation")], [(group, "action")]

    def forward(self, tensordict):
        obs = tensordict.get(self.in_keys[0])
        action = self.net(obs) if self.net is not None else self.policy.torch_forward(obs)
        tensordict.set(self.out_keys[0], action)
        return tensordict

    def extra_repr(self) -> str:
        return f"behaviour={self.behaviour_name}, in_keys={self.in_keys}, out_keys={self.out_keys}"


def direct_writes(module: TensorDictModuleBase) -> TensorDictModuleBase:
    """`module` with every `TensorDictModule` inside it writing its output tensors directly.

    Same results; it skips tensordict 0.14's per-call lookup of optional packages on each output
    key (about 50 us each), a large share of a B = 1 step loop. Returns `module` (changed in
    place). It replaces `TensorDictModule._write_to_tensordict` per instance (the signature of
    tensordict 0.14.3, which we pin); anything but plain tensors goes through the original.
    """
    for sub in module.modules():
        if isinstance(sub, TensorDictModule) and not getattr(sub, "_direct_writes", False):
            sub._write_to_tensordict = _direct_write.__get__(sub)
            sub._direct_writes = True
    return module


def _direct_write(self, tensordict, tensors, tensordict_out=None, out_keys=None):
    out_keys = self.out_keys_source if out_keys is None else out_keys
    if len(tensors) != len(out_keys) or not all(isinstance(t, torch.Tensor) for t in tensors):
        return type(self)._write_to_tensordict(self, tensordict, tensors, tensordict_out, out_keys)
    if tensordict_out is None:
        if self.inplace is True:
            tensordict_out = tensordict
        else:
            tensordict_out = tensordict.empty() if self.inplace == "empty" else TensorDict()
    for key, tensor in zip(out_keys, tensors, strict=True):
        if key != "_":
            tensordict_out.set(key, tensor)
    return tensordict_out


def obstacle_module(policy: ObstacleSpec = "random_walk", group: str = "obstacle") -> TensorDictModuleBase:
    """The obstacles' behaviour as a module reading (group, "observation"), writing (group, "action").

    `policy` is one of:
    - a registered name ("random_walk", "stationary", "chase") or an `ObstaclePolicy`: scripted;
    - the path of an `ObstacleMLP` checkpoint written by `save_obstacle_policy` (a learned policy);
    - an import reference "package.module:attr" naming an `ObstaclePolicy`, an `nn.Module` from
      observations (..., K, 8 + k) to sub-moves (..., K, k) or a `TensorDictModule` (a class is
      instantiated without arguments);
    - a `TensorDictModule` (returned as is) or an `nn.Module` from observations to sub-moves.
    """
    if isinstance(policy, TensorDictModuleBase):
        return policy
    if isinstance(policy, (ObstaclePolicy, torch.nn.Module)):
        return ObstacleModule(policy, group)
    if isinstance(policy, str) and policy in OBSTACLE_POLICIES:
        return ObstacleModule(obstacle_policy(policy), group)
    if isinstance(policy, str) and ":" in policy and not Path(policy).exists():
        return obstacle_module(_import(policy), group)
    path = Path(policy)
    if not path.suffix and not path.exists():
        raise ValueError(
            f"unknown obstacle policy {str(policy)!r}; allowed: {', '.join(sorted(OBSTACLE_POLICIES))}"
            ", the path of a saved ObstacleMLP (.pt) or an import reference 'package.module:attr'"
        )
    return ObstacleModule(load_module(path), group)


def save_obstacle_policy(module: ObstacleMLP, path: str | Path) -> None:
    """Write an `ObstacleMLP` checkpoint atomically (a temp file in the same directory, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "speed": module.speed,
        "hidden": list(module.hidden),
        "state_dict": module.state_dict(),
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _import(reference: str):
    module_name, _, attr = reference.partition(":")
    try:
        target = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"obstacle policy {reference!r}: cannot import it: {err}") from None
    if isinstance(target, type):
        target = target()
    if not isinstance(target, (ObstaclePolicy, torch.nn.Module)):
        raise ValueError(
            f"obstacle policy {reference!r} is a {type(target).__name__}; allowed: an ObstaclePolicy, an nn.Module"
            " or a TensorDictModule"
        )
    return target


def load_module(path: str | Path) -> ObstacleMLP:
    """A learned obstacle policy from an `ObstacleMLP` checkpoint (see `save_obstacle_policy`).

    Errors name the file and the problem in one line (missing, truncated, not a policy, mismatch).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: obstacle policy file not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many kinds on a truncated or foreign file
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{path}: cannot load an obstacle policy: {reason}") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(
            f"{path}: not an obstacle policy; expected an ObstacleMLP checkpoint written by save_obstacle_policy"
        )
    if payload.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: obstacle policy version {payload.get('version')!r}; allowed: {CHECKPOINT_VERSION}")
    try:
        module = ObstacleMLP(payload["speed"], tuple(payload["hidden"]))
        module.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, RuntimeError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{path}: obstacle policy checkpoint does not match ObstacleMLP: {reason}") from None
    return module.eval()


def make_policy(
    robot_actor: TensorDictModuleBase,
    obstacle: ObstacleSpec | None = "random_walk",
) -> TensorDictSequential:
    """The joint policy: `robot_actor` (writes ("robot", "action")), then the obstacles' module.

    `obstacle` is anything `obstacle_module` accepts; None leaves the obstacles out (NavEnv then
    moves them with its scenario's obstacle policy; PettingZooWrapper needs their action).
    """
    if obstacle is None:
        return TensorDictSequential(robot_actor)
    return TensorDictSequential(robot_actor, obstacle_module(obstacle))
