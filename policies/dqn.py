"""The `dqn` robot planner: greedy actions of a trained Q-network.

Senses only the robot's 8-entry observation (paper eq. 1); `state` is ignored. By default it
loads the shipped checkpoint of the paper protocol, seed 0 (`policies/checkpoints/paper-s0/`,
made by `marl-nav train --preset paper --seed 0 --out runs/paper-s0`, see docs/training.md).
Given a run directory it loads the selected snapshot `best_model.pt` (the weights that played
best on held-out training episodes, `marl_nav.rl.selection`) when the run has one, else the
final weights `model.pt`; name the file to pick one.

```python
from marl_nav.policies.dqn import DQNPlanner

planner = DQNPlanner()                       # shipped paper checkpoint
planner = DQNPlanner("runs/paper-s0")           # a run directory: its best_model.pt, else model.pt
planner = DQNPlanner("runs/paper-s0/model.pt")  # or any model.pt / best_model.pt / checkpoint.pt
actions = planner.act_batch(observations)   # (B, 8) -> (B,) int64, for batched evaluation
```
"""

from __future__ import annotations

from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np
import torch

from marl_nav.policies.planner import Planner
from marl_nav.threads import single_threaded_torch

CHECKPOINT_DIR = Path(str(resources.files("marl_nav.policies") / "checkpoints"))  # package data
DEFAULT_CHECKPOINT = CHECKPOINT_DIR / "paper-s0"


class DQNPlanner(Planner):
    """Greedy policy argmax_a Q(s, a) of a Q-network loaded from a checkpoint (ties: lowest action)."""

    name = "dqn"

    def __init__(self, checkpoint: str | Path | None = None):
        from marl_nav.models import load_model, model_file

        self.checkpoint = model_file(checkpoint if checkpoint is not None else DEFAULT_CHECKPOINT)
        self.net = load_model(self.checkpoint)

    @classmethod
    def from_network(cls, net: torch.nn.Module) -> DQNPlanner:
        """A planner around an in-memory Q-network (e.g. during training)."""
        planner = cls.__new__(cls)
        planner.checkpoint, planner.net = None, net
        return planner

    @cached_property
    def obs_dim(self) -> int:
        """Observation length the network reads: 8 (paper eq. 1) or 12 (trained with `diagonals`)."""
        return next(m for m in self.net.modules() if isinstance(m, torch.nn.Linear)).in_features

    @cached_property
    def n_actions(self) -> int:
        """Robot actions the network scores: 4 (paper), or 5, 8, 9 (trained with `actions`)."""
        return [m for m in self.net.modules() if isinstance(m, torch.nn.Linear)][-1].out_features

    def reset(self, scenario, state, seed: int) -> None:
        if scenario.actions != self.n_actions:
            raise ValueError(
                f"dqn planner {self.checkpoint or '<in memory>'}: the network scores {self.n_actions} robot actions, "
                f"the scenario has {scenario.actions}; set `actions = {self.n_actions}` in the scenario (or pass --actions)"
            )

    def q_values(self, observations: np.ndarray) -> np.ndarray:
        """(B, obs_dim) observations -> (B, n_actions) Q-values, float32."""
        obs = np.asarray(observations, dtype=np.float32)
        width = obs.shape[-1] if obs.ndim else 0
        if width != self.obs_dim:
            hint = (
                "; set `diagonals = true` in the scenario (or pass --diagonals)"
                if self.obs_dim == 12
                else "; give the scenario the observation it was trained with (see its config.json)"
            )
            raise ValueError(
                f"dqn planner {self.checkpoint or '<in memory>'}: the network reads {self.obs_dim} observation "
                f"values, the scenario gives {width}{hint}"
            )
        # one thread: more only add synchronisation for an MLP this small (see single_threaded_torch)
        with torch.no_grad(), single_threaded_torch():
            return self.net(torch.from_numpy(obs.reshape(-1, width))).numpy()

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """(B, 8) observations -> (B,) greedy actions, int64."""
        return self.q_values(observations).argmax(axis=1).astype(np.int64)

    def act(self, observation: np.ndarray, state=None) -> int:
        return int(self.act_batch(observation)[0])
