"""Learned robot networks on disk: file names, the model file format, building and loading a Q-network.

A run directory holds `model.pt` (the final weights), `best_model.pt` (the snapshot chosen on
held-out training episodes) and `checkpoint.pt` (the full training state, which embeds the model).
Every file holds only tensors, numbers, strings, lists and dicts, so `torch.load(weights_only=True)`
reads it without running pickled code. A missing, truncated or mismatched file raises a one-line
`CheckpointError` naming the file and the problem. The planners, the evaluation and the training
loop all read and write models through this module.
"""

from __future__ import annotations

import io
from pathlib import Path

import torch
from torch import nn
from torchrl.modules import MLP

from marl_nav.files import atomic_write_bytes

MODEL, BEST_MODEL, CHECKPOINT = "model.pt", "best_model.pt", "checkpoint.pt"
CHECKPOINT_FORMAT, MODEL_FORMAT, VERSION = "marl-nav/dqn-checkpoint", "marl-nav/dqn-model", 1


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or does not fit; the message names the file."""


def atomic_torch_save(obj, path: str | Path) -> Path:
    """`torch.save` atomically. Serialized in memory first: saved to a file, torch names the
    archive's records after that (temporary) file, and equal weights would differ in bytes."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    return atomic_write_bytes(path, buf.getvalue())


def torch_load(path: Path, what: str) -> dict:
    """A dict saved with torch.save, loaded with weights_only; one-line errors naming `path`."""
    if not path.is_file():
        raise CheckpointError(f"{path}: {what} not found")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # truncated zip, bad magic, unsafe pickle content...
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        # torch's weights-only refusal goes on to suggest weights_only=False: not advice we give
        reason = reason.split(". In PyTorch")[0]
        raise CheckpointError(f"{path}: unreadable {what} (truncated or corrupted?): {reason}") from None
    if not isinstance(obj, dict):
        raise CheckpointError(f"{path}: not a marl-nav {what} (got {type(obj).__name__})")
    return obj


def check_format(obj: dict, path: Path, fmt: str, keys: tuple[str, ...]) -> None:
    """Refuse a file of another format or version, or one missing `keys`."""
    if obj.get("format") != fmt:
        raise CheckpointError(f"{path}: not a {fmt} file (format {obj.get('format')!r})")
    if obj.get("version") != VERSION:
        raise CheckpointError(f"{path}: version {obj.get('version')!r} is not supported; allowed: {VERSION}")
    missing = [k for k in keys if k not in obj]
    if missing:
        raise CheckpointError(f"{path}: missing entries {', '.join(missing)}")


def q_network(obs_dim: int, n_actions: int, hidden: tuple[int, ...], dueling: bool = False) -> nn.Module:
    """The Q-network: an MLP obs_dim - hidden... - n_actions with ReLU (paper 8-128-64-4), linear
    output; with `dueling`, the same trunk under a value and an advantage head (`DuelingQNet`)."""
    if dueling:
        return DuelingQNet(obs_dim, n_actions, hidden)
    return MLP(in_features=obs_dim, out_features=n_actions, num_cells=list(hidden), activation_class=nn.ReLU)


class DuelingQNet(nn.Module):
    """Dueling Q-network (Wang et al. 2016): Q(s, a) = V(s) + A(s, a) - mean_a A(s, a).

    `trunk` is an MLP obs_dim - hidden... with ReLU after every layer; `value` (hidden[-1] -> 1)
    and `advantage` (hidden[-1] -> n_actions) are linear heads. The advantage head is the last
    `nn.Linear` of `modules()`, so its width is the number of actions, as for a plain MLP.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: tuple[int, ...]):
        super().__init__()
        *inner, last = (int(h) for h in hidden)
        self.trunk = MLP(
            in_features=obs_dim,
            out_features=last,
            num_cells=inner,
            activation_class=nn.ReLU,
            activate_last_layer=True,
        )
        self.value = nn.Linear(last, 1)
        self.advantage = nn.Linear(last, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = self.trunk(obs)
        advantage = self.advantage(h)
        return self.value(h) + advantage - advantage.mean(-1, keepdim=True)


def model_payload(q_net: nn.Module) -> dict:
    """What `model.pt` holds: the layer sizes and a copy of the weights."""
    layers = [m for m in q_net.modules() if isinstance(m, nn.Linear)]
    dueling = isinstance(q_net, DuelingQNet)
    hidden = [m.out_features for m in (q_net.trunk.modules() if dueling else layers[:-1]) if isinstance(m, nn.Linear)]
    return {
        "format": MODEL_FORMAT,
        "version": VERSION,
        "obs_dim": layers[0].in_features,
        "n_actions": layers[-1].out_features,
        "hidden": hidden,
        **({"dueling": True} if dueling else {}),  # absent for a plain MLP: its files stay as they were
        "state_dict": {k: v.detach().clone() for k, v in q_net.state_dict().items()},
    }


def model_file(path: str | Path) -> Path:
    """The weights file a path names: a file as is; a run directory's `best_model.pt`, else its `model.pt`."""
    path = Path(path)
    if path.is_dir():
        return path / BEST_MODEL if (path / BEST_MODEL).is_file() else path / MODEL
    return path


def load_model(path: str | Path) -> nn.Module:
    """The Q-network (an MLP in eval mode) saved in a `model.pt` / `best_model.pt` (or a full `checkpoint.pt`)."""
    path = Path(path)
    obj = torch_load(path, "model file")
    if obj.get("format") == CHECKPOINT_FORMAT:
        obj = obj.get("model", {})
    return model_from_payload(obj, path)


def model_from_payload(obj: dict, path: Path) -> nn.Module:
    """The MLP (eval mode) of a model payload as `model_payload` makes it; errors name `path`."""
    check_format(obj, path, MODEL_FORMAT, ("obs_dim", "n_actions", "hidden", "state_dict"))
    dueling = bool(obj.get("dueling", False))
    net = q_network(obj["obs_dim"], obj["n_actions"], tuple(obj["hidden"]), dueling)
    try:
        net.load_state_dict(obj["state_dict"])
    except RuntimeError as err:
        kind = "a dueling MLP" if dueling else "an MLP"
        raise CheckpointError(
            f"{path}: weights do not fit {kind} {obj['hidden']}: {str(err).splitlines()[0]}"
        ) from None
    return net.eval()


# ---------------------------------------------------------------------------------------------
# Learned obstacle policies (`ObstacleMLP`), saved by `marl-nav train-obstacles`

OBSTACLE_FORMAT, OBSTACLE_VERSION = "marl_nav.obstacle_mlp", 2
NOISE_START = 8  # index of u_1 in an obstacle observation (core.observe): 8 values, then k noise values


def sample_submoves(logits: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
    """Sub-moves drawn from softmax(logits) (..., k, 5) by inverse CDF with uniforms `noise` (..., k).

    With the observation's noise values u as the uniforms, a learned obstacle's sub-move j is the
    first move whose cumulative probability exceeds u_j: a draw from the policy that the episode
    seed fixes, like the scripted random walk's (env-spec section 11).
    """
    cdf = logits.softmax(-1).cumsum(-1)
    return (noise.unsqueeze(-1) >= cdf).sum(-1).clamp(max=logits.shape[-1] - 1)


class ObstacleMLP(nn.Module):
    """A learned obstacle behaviour: the logits of each obstacle's k sub-moves from its features.

    An obstacle's observation is the core's 8 + k values (position, LiDAR, robot offset, then its
    k noise values u) and, for an objective that observes more (`marl_nav.objectives`, e.g. the
    waypoint offset of `yield`), `extra_obs` values after them. The features are the observation
    without the noise, 8 + extra_obs values; `logits(obs)` maps them to (..., K, k, 5); calling
    the module acts: sub-move j is drawn from its softmax by inverse CDF with u_j
    (`sample_submoves`), so the noise is the policy's only randomness and a seed fixes it.

    `n_agents=None`: one MLP for every obstacle (shared parameters, any K); `n_agents=K`: one MLP
    per obstacle index (independent parameters, a `MultiAgentMLP` with `share_params=False`).
    """

    def __init__(
        self,
        speed: int = 1,
        hidden: tuple[int, ...] = (64, 64),
        n_agents: int | None = None,
        extra_obs: int = 0,
        objective: str = "",
    ):
        super().__init__()
        from torchrl.modules import MultiAgentMLP

        self.speed, self.hidden = int(speed), tuple(int(h) for h in hidden)
        self.n_agents, self.extra_obs, self.objective = n_agents, int(extra_obs), objective
        self.obs_dim = NOISE_START + self.speed + self.extra_obs
        n_in, n_out = NOISE_START + self.extra_obs, self.speed * 5
        if n_agents is None:
            self.net = MLP(in_features=n_in, out_features=n_out, num_cells=list(self.hidden), activation_class=nn.Tanh)
        else:
            self.net = MultiAgentMLP(
                n_in, n_out, int(n_agents), centralized=False, share_params=False, num_cells=list(self.hidden),
                activation_class=nn.Tanh,
            )  # fmt: skip

    def _check(self, obs: torch.Tensor) -> None:
        if obs.shape[-1] != self.obs_dim:
            extra = f" + {self.extra_obs} of objective {self.objective!r}" if self.extra_obs else ""
            raise ValueError(
                f"ObstacleMLP for speed {self.speed} reads observations of {self.obs_dim} values"
                f" (8 + k{extra}), got {obs.shape[-1]}"
            )
        if self.n_agents is not None and (obs.ndim < 2 or obs.shape[-2] != self.n_agents):
            got = obs.shape[-2] if obs.ndim >= 2 else 1
            raise ValueError(f"ObstacleMLP with independent parameters drives {self.n_agents} obstacles, got {got}")

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        """The network's input: the observation without its k noise values."""
        return torch.cat([obs[..., :NOISE_START], obs[..., NOISE_START + self.speed :]], -1)

    def noise(self, obs: torch.Tensor) -> torch.Tensor:
        """The observation's k noise values (..., k), the uniforms of the sub-move draws."""
        return obs[..., NOISE_START : NOISE_START + self.speed]

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        """(..., K, 8 + k + extra_obs) observations -> (..., K, k, 5) sub-move logits."""
        self._check(obs)
        return self.net(self.features(obs)).unflatten(-1, (self.speed, 5))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return sample_submoves(self.logits(obs), self.noise(obs))


def save_obstacle_policy(module: ObstacleMLP, path: str | Path) -> Path:
    """Write an `ObstacleMLP` checkpoint atomically: format, version, speed, hidden sizes,
    n_agents, extra_obs, objective and the weights."""
    payload = {
        "format": OBSTACLE_FORMAT,
        "version": OBSTACLE_VERSION,
        "speed": module.speed,
        "hidden": list(module.hidden),
        "n_agents": module.n_agents,
        "extra_obs": module.extra_obs,
        "objective": module.objective,
        "state_dict": {k: v.detach().clone() for k, v in module.state_dict().items()},
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_torch_save(payload, path)


def load_obstacle_policy(path: str | Path) -> ObstacleMLP:
    """An `ObstacleMLP` (in eval mode) from a file written by `save_obstacle_policy`.

    Errors name the file and the problem in one line (missing, truncated, not a policy, mismatch).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: obstacle policy file not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many kinds on a truncated or foreign file
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(f"{path}: cannot load an obstacle policy: {reason.split('. In PyTorch')[0]}") from None
    if not isinstance(payload, dict) or payload.get("format") != OBSTACLE_FORMAT:
        raise ValueError(
            f"{path}: not an obstacle policy; expected an ObstacleMLP checkpoint written by save_obstacle_policy"
        )
    if payload.get("version") != OBSTACLE_VERSION:
        raise ValueError(f"{path}: obstacle policy version {payload.get('version')!r}; allowed: {OBSTACLE_VERSION}")
    try:
        module = ObstacleMLP(
            payload["speed"], tuple(payload["hidden"]), payload["n_agents"], payload["extra_obs"], payload["objective"]
        )
        module.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, RuntimeError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{path}: obstacle policy checkpoint does not match ObstacleMLP: {reason}") from None
    return module.eval()
