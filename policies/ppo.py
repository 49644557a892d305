"""The `ppo` robot planner: the greedy (argmax) action of a PPO actor trained by `marl-nav train --preset ppo`.

Senses only the robot's local observation (docs/env-spec.md section 10: the egocentric window of
static cells, walkers now and one step earlier and, with `observe_goal_field`, the static
distance to the goal, then the goal offset, position and speed); `state` is ignored. By default
it loads the shipped run `policies/checkpoints/ppo/` (made by the command in docs/training.md,
"--preset ppo"); given a run directory it loads the selected snapshot `best_model.pt`, else the
final `model.pt`. Several checkpoints separated by commas (`ppo:checkpoint=runs/a,runs/b`) play as
one policy (`ActorEnsemble`): the argmax of the mean of their action probabilities; they must read
the same layout.

The network file records the observation layout it was trained on (observation, window radius,
channel and feature names, action count); the evaluation harness gives the planner's episodes
those settings (`scenario_overrides`), and a scenario that observes otherwise is refused in one
line naming the checkpoint and both layouts (`marl_nav.policies.robust.LearnedLayout`).

```python
from marl_nav.policies.ppo import PPOPlanner

planner = PPOPlanner()                 # the shipped run
planner = PPOPlanner("runs/ppo-s0")    # a run directory: its best_model.pt, else model.pt
planner = PPOPlanner(shield=True)      # vetoed by the one-step shield (marl_nav.policies.shield)
planner = PPOPlanner(shield_depth=2)   # the shield with its two-step look-ahead (implies shield=True)
planner = PPOPlanner("runs/ppo-s0,runs/ppo-s1")  # two runs as one policy: their mean action probabilities
actions = planner.act_batch(observations)  # (B, D) flat local observations -> (B,) int64
```
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import torch
from torch import nn

from marl_nav.core.constants import FORECAST_FEATURES
from marl_nav.policies.planner import Planner
from marl_nav.policies.robust import LearnedLayout
from marl_nav.policies.shield import check_options, features_risk, mask_logits, up_to_speed
from marl_nav.threads import single_threaded_torch

CHECKPOINT_DIR = Path(str(resources.files("marl_nav.policies") / "checkpoints"))  # package data
DEFAULT_CHECKPOINT = CHECKPOINT_DIR / "ppo"
NAVIGATOR_CHECKPOINT = CHECKPOINT_DIR / "ppo-nav"  # the `ppo-nav` planner's run (docs/training.md)
SPEED_CHECKPOINT = CHECKPOINT_DIR / "ppo-speed"  # the `ppo-speed` planner's run (docs/training.md)
IMITATE_CHECKPOINT = CHECKPOINT_DIR / "imitate"  # the `imitate` planner's run: --preset imitate (docs/training.md)
PPO_FORMAT, PPO_VERSION = "marl-nav/ppo-model", 1


def observation_layout(params) -> dict:
    """What a network reads, from a scenario's `Params`: the settings `PPOPlanner` checks a scenario against."""
    from marl_nav import core

    return {
        "observation": params.observation,
        "window_radius": int(params.window_radius),
        "channels": list(core.local_channels(params)),
        "features": list(core.local_features(params)),
        "actions": int(params.actions),
    }


class PolicyNet(nn.Module):
    """Logits (or a value) from the local window and features.

    `network="mlp"`: an MLP over the flat observation (the window flattened channel-major, then the
    features: the order of the env's flat observation). `network="cnn"`: 3x3 convolutions (padding
    1, ReLU) over the window, flattened and joined with the features, then the MLP. Leading dims
    are free: window (..., C, S, S), features (..., F) -> (..., out). `shield=True` (an actor only)
    sets the logits of the actions the one-step shield vetoes to -1e9 (`marl_nav.policies.shield`);
    with `shield_max_speed=K` (K >= 1, needs the speed feature) only where the walkers' k <= K.
    `blind` names window channels the network never reads (they enter as zeros; the shield still
    sees them): an ablation of what the robot senses.
    """

    def __init__(
        self,
        layout: dict,
        out: int,
        hidden=(256, 256),
        network: str = "mlp",
        cnn_channels=(16, 32),
        shield=False,
        blind=(),
        shield_max_speed: int = 0,
    ):
        super().__init__()
        self.layout, self.network, self.shield = dict(layout), network, bool(shield)
        if shield_max_speed and not (self.shield and "speed" in layout["features"]):
            raise ValueError("PolicyNet: shield_max_speed needs shield=True and the speed feature (observe_speed)")
        self.shield_max_speed = int(shield_max_speed)
        unknown = sorted(set(blind) - set(layout["channels"]))
        if unknown:
            raise ValueError(f"blind channels {unknown}: not in the window; allowed: {', '.join(layout['channels'])}")
        self.blind = tuple(name for name in layout["channels"] if name in set(blind))
        keep = torch.tensor([0.0 if name in self.blind else 1.0 for name in layout["channels"]])
        self.register_buffer("keep", keep[:, None, None], persistent=False)
        self.hidden, self.cnn_channels, self.out = tuple(hidden), tuple(cnn_channels), out
        c, side, f = len(layout["channels"]), 2 * layout["window_radius"] + 1, len(layout["features"])
        self.side = side
        if network == "cnn":
            layers, width = [], c
            for ch in cnn_channels:
                layers += [nn.Conv2d(width, ch, 3, padding=1), nn.ReLU()]
                width = ch
            self.conv = nn.Sequential(*layers, nn.Flatten())
            torso = width * side * side + f
        else:
            self.conv = None
            torso = c * side * side + f
        sizes, mlp = [torso, *hidden], []
        for a, b in zip(sizes[:-1], sizes[1:], strict=True):
            mlp += [nn.Linear(a, b), nn.Tanh()]
        self.mlp = nn.Sequential(*mlp, nn.Linear(sizes[-1], out))

    @property
    def obs_dim(self) -> int:
        """Length of the flat observation the network reads."""
        return len(self.layout["channels"]) * self.side**2 + len(self.layout["features"])

    def forward(self, window: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        lead = features.shape[:-1]
        seen = window * self.keep if self.blind else window
        if self.conv is None:
            x = torch.cat([seen.reshape(*lead, -1), features], -1)
        else:
            x = self.conv(seen.reshape(-1, *seen.shape[-3:])).reshape(*lead, -1)
            x = torch.cat([x, features], -1)
        logits = self.mlp(x)
        if self.shield:
            masked = mask_logits(logits, self.risk(window, features))
            if self.shield_max_speed:  # unshielded where the walkers are faster than shield_max_speed
                masked = up_to_speed(masked, logits, features, self.layout["features"], self.shield_max_speed)
            logits = masked
        return logits

    def risk(self, window: torch.Tensor, features: torch.Tensor, depth: int = 1) -> torch.Tensor:
        """The shield's risk of each action (..., n) (`marl_nav.policies.shield.features_risk`)."""
        return features_risk(window, features, self.layout["features"], self.layout["actions"], depth)

    def split(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Flat observations (..., D) -> window (..., C, S, S), features (..., F), as `marl_nav.core.split_local`."""
        cells = len(self.layout["channels"]) * self.side**2
        window = obs[..., :cells].reshape(*obs.shape[:-1], len(self.layout["channels"]), self.side, self.side)
        return window, obs[..., cells:]

    def forward_flat(self, obs: torch.Tensor) -> torch.Tensor:
        """The same from flat observations (..., D)."""
        return self(*self.split(obs))


def round_snapshots(run: str | Path, members: int) -> str:
    """The last `members` round snapshots `model-rR.pt` of a DAgger run directory (`--preset imitate`),
    joined by commas as an ensemble checkpoint; a one-line error if the folder has fewer."""
    import re

    run = Path(run)
    rounds = sorted(
        (int(m.group(1)), path)
        for path in run.glob("model-r*.pt")
        if (m := re.fullmatch(r"model-r(\d+)\.pt", path.name))
    )
    if not isinstance(members, int) or isinstance(members, bool) or members < 1:
        raise ValueError(f"imitate planner: members must be an integer >= 1, got {members!r}")
    if len(rounds) < members:
        raise ValueError(
            f"{run}: {len(rounds)} round snapshots (model-rR.pt), the ensemble needs {members};"
            " give a DAgger run directory or fewer members"
        )
    return ",".join(str(path) for _, path in rounds[-members:])


def ppo_payload(actor: PolicyNet, **extra) -> dict:
    """What `model.pt` / `best_model.pt` of a PPO run hold: the actor's architecture, layout and weights."""
    return {
        "format": PPO_FORMAT,
        "version": PPO_VERSION,
        "layout": dict(actor.layout),
        "network": actor.network,
        "hidden": list(actor.hidden),
        "cnn_channels": list(actor.cnn_channels),
        "shield": actor.shield,
        "shield_max_speed": actor.shield_max_speed,
        "blind": list(actor.blind),
        "n_actions": actor.out,
        "state_dict": {k: v.detach().clone() for k, v in actor.state_dict().items()},
        **extra,
    }


def load_actor(path: str | Path) -> PolicyNet:
    """The actor (eval mode) saved in a PPO run's model file; one-line `CheckpointError`s naming `path`."""
    from marl_nav.models import CheckpointError, torch_load

    path = Path(path)
    obj = torch_load(path, "PPO model file")
    if obj.get("format") != PPO_FORMAT:
        raise CheckpointError(f"{path}: not a {PPO_FORMAT} file (format {obj.get('format')!r})")
    if obj.get("version") != PPO_VERSION:
        raise CheckpointError(f"{path}: version {obj.get('version')!r} is not supported; allowed: {PPO_VERSION}")
    net = PolicyNet(
        obj["layout"], obj["n_actions"], obj["hidden"], obj["network"], obj["cnn_channels"], obj.get("shield", False),
        obj.get("blind", ()), obj.get("shield_max_speed", 0),
    )  # fmt: skip
    try:
        net.load_state_dict(obj["state_dict"])
    except RuntimeError as err:
        raise CheckpointError(f"{path}: weights do not fit the recorded network: {str(err).splitlines()[0]}") from None
    return net.eval()


class ActorEnsemble(nn.Module):
    """Several PPO actors of one observation layout played as one policy: the log of the mean of
    their action probabilities (an action every member masks keeps probability 0). It reads, splits
    and shields as its first member; `members` is the list of `(path, actor)` (paths name the files in errors). Members trained
    under the shield and without it may mix: the ensemble counts as shielded at every speed only
    if every member is (`shield`, and `shield_max_speed` the largest of theirs), so that a planner's
    play-time shield masks wherever some member was not masked in training."""

    def __init__(self, members: list[tuple[Path, PolicyNet]]):
        super().__init__()
        (first_path, first), *others = members
        for path, actor in others:
            for what in ("layout", "out"):
                if getattr(actor, what) != getattr(first, what):
                    raise ValueError(
                        f"ppo planner ensemble: {path} has {what} {getattr(actor, what)!r}, {first_path} has"
                        f" {getattr(first, what)!r}; the members of an ensemble must agree"
                    )
        self.actors = nn.ModuleList(actor for _, actor in members)
        self.layout, self.out = first.layout, first.out
        self.shield = all(actor.shield for actor in self.actors)
        self.shield_max_speed = max(actor.shield_max_speed for actor in self.actors) if self.shield else 0
        self.obs_dim, self.split, self.risk = first.obs_dim, first.split, first.risk

    def forward(self, window: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        return torch.stack([actor(window, features).softmax(-1) for actor in self.actors]).mean(0).log()


class PPOPlanner(LearnedLayout, Planner):
    """Greedy policy argmax_a pi(a | s) of a PPO actor (ties: lowest action).

    `shield=True` plays among the actions the one-step shield allows, `shield_depth=2` with its
    two-step look-ahead (`marl_nav.policies.shield`); `shield_max_speed=K` (K >= 1) applies that
    shield only where the speed feature says the walkers' k <= K, the actor as trained above it.
    """

    name = "ppo"

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        shield: bool = False,
        shield_depth: int = 1,
        shield_max_speed: int = 0,
    ):
        from marl_nav.models import model_file

        check_options("ppo planner", shield, shield_depth)
        paths = [model_file(p) for p in str(checkpoint if checkpoint is not None else DEFAULT_CHECKPOINT).split(",")]
        if len(paths) == 1:
            self.checkpoint, self.net = paths[0], load_actor(paths[0])
        else:  # "a,b,...": one policy from several runs (ActorEnsemble)
            self.checkpoint = ",".join(map(str, paths))
            self.net = ActorEnsemble([(path, load_actor(path)) for path in paths])
        if shield_depth == 2 and self.net.layout["window_radius"] < 2:
            raise ValueError(
                f"ppo planner {self.checkpoint}: shield_depth=2 needs a window radius >= 2, the actor reads"
                f" {self.net.layout['window_radius']}"
            )
        if not (isinstance(shield_max_speed, int) and not isinstance(shield_max_speed, bool) and shield_max_speed >= 0):
            raise ValueError(
                f"ppo planner: shield_max_speed must be an integer >= 0 (0: every speed), got {shield_max_speed!r}"
            )
        if shield_max_speed and not (shield and "speed" in self.net.layout["features"]):
            raise ValueError(
                "ppo planner: shield_max_speed needs shield=True and an actor that reads the speed (observe_speed)"
            )
        self.shield, self.shield_depth, self.shield_max_speed = shield, shield_depth, shield_max_speed

    @classmethod
    def from_network(cls, net: PolicyNet, shield: bool = False, shield_depth: int = 1) -> PPOPlanner:
        """A planner around an in-memory actor (e.g. during training)."""
        check_options("ppo planner", shield, shield_depth)
        planner = cls.__new__(cls)
        planner.checkpoint, planner.net, planner.shield, planner.shield_depth = None, net, shield, shield_depth
        planner.shield_max_speed = 0
        return planner

    @property
    def layout(self) -> dict:
        """The scenario fields the actor was trained with (observation layout and action set), as
        `marl_nav.policies.robust.trained_layout` gives them: the harness applies them to this
        planner's episodes (`scenario_overrides`), `reset` refuses a scenario with others."""
        layout = self.net.layout
        return {
            "observation": layout["observation"],
            "actions": layout["actions"],
            "sensing_radius": layout["window_radius"],
            "observe_speed": "speed" in layout["features"],
            "observe_goal_field": "goal_field" in layout["channels"],
            "observe_forecast": FORECAST_FEATURES[0] in layout["features"],
        }

    def reset(self, scenario, state, seed: int) -> None:
        self.check_layout(scenario)

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """(B, D) flat local observations -> (B,) greedy actions, int64."""
        obs = np.asarray(observations, dtype=np.float32)
        width = obs.shape[-1] if obs.ndim else 0
        if width != self.net.obs_dim:
            raise ValueError(
                f"ppo planner {self.checkpoint or '<in memory>'}: the network reads {self.net.obs_dim} observation"
                f" values, the scenario gives {width}; load the scenario with the planner's scenario_overrides"
                f" ({self.scenario_overrides})"
            )
        with torch.no_grad(), single_threaded_torch():
            window, features = self.net.split(torch.from_numpy(obs.reshape(-1, width)))
            logits = played = self.net(window, features)
            if self.shield_depth == 2:  # its allowed actions are among the one-step shield's: masks compose
                played = mask_logits(logits, self.net.risk(window, features, depth=2))
            elif self.shield and (not self.net.shield or self.net.shield_max_speed):
                # an actor shielded at every speed has masked its logits already; one shielded up to its own
                # shield_max_speed is masked here at every speed
                played = mask_logits(logits, self.net.risk(window, features))
            if self.shield_max_speed:  # the play-time shield only where the walkers' k is at most this
                played = up_to_speed(played, logits, features, self.net.layout["features"], self.shield_max_speed)
        return played.argmax(-1).numpy().astype(np.int64)

    def act(self, observation: np.ndarray, state=None) -> int:
        return int(self.act_batch(observation)[0])
