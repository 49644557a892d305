"""Which weights a run ships: the snapshot that plays best on held-out training episodes.

A DQN's greedy policy swings from one snapshot to the next (the paper protocol has no target
network), so the final weights are a lottery. Every `select_every` episodes, and at the last one,
the training loop hands the Q-network to `Selection.evaluate`, which plays it greedily (no
exploration) on `select_episodes` episodes of the *training* scenario with the validation seeds
2_000_000 + i. Those are disjoint from the test seeds 1_000_000 + i of `marl-nav compare` and
`reproduce` (and, with probability 1 - 1e-14, from the training episodes, which NavEnv draws in
[0, 2**62)), so the choice never sees a test episode.

The snapshot with the highest validation success (ties: the earlier one) is written to
`best_model.pt`, and each evaluation is a row of `selection.csv` (episode, env_steps,
val_success, val_mean_steps, best). The evaluation draws no random numbers of the training run:
with or without selection a run has the same log, curve and final weights (tested).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import torch

from marl_nav import core
from marl_nav.evaluation import eval_seeds, run_batched_episodes, validation_seeds
from marl_nav.files import atomic_write_bytes
from marl_nav.models import BEST_MODEL, atomic_torch_save, model_payload
from marl_nav.policies.dqn import DQNPlanner
from marl_nav.rl.config import TrainConfig
from marl_nav.scenario import Scenario

SELECTION_LOG = "selection.csv"
COLUMNS = ["episode", "env_steps", "val_success", "val_mean_steps", "best"]


def greedy_summary(q_net: torch.nn.Module, scenario: Scenario, seeds: np.ndarray, planner=None) -> dict:
    """The greedy network on `seeds` of `scenario` (batched): episodes, successes, success_rate and
    mean_steps, the mean length of the successful episodes (None without one: strict JSON).
    `planner` makes the planner of a network (default `DQNPlanner.from_network`)."""
    episodes = run_batched_episodes(scenario, (planner or DQNPlanner.from_network)(q_net), seeds, clearance=False)
    success = episodes.outcome == core.Outcome.SUCCESS
    return {
        "episodes": int(len(success)),
        "successes": int(success.sum()),
        "success_rate": float(success.mean()),
        "mean_steps": float(episodes.steps[success].mean()) if success.any() else None,
    }


class Selection:
    """Periodic validation of the greedy Q-network; keeps the best snapshot in `best_model.pt`.

    `planner` and `payload` (a network -> its planner, its model file's dict) default to the DQN's;
    the PPO loop passes the actor's."""

    def __init__(
        self,
        out: Path,
        scenario: Scenario,
        every: int,
        episodes: int,
        state: dict | None = None,
        planner=None,
        payload=model_payload,
    ):
        self.out, self.scenario, self.every = Path(out), scenario, every
        self.planner, self.payload = planner, payload
        self.seeds = validation_seeds(episodes) if every else None
        self.rows: list[dict] = []
        self.best_success, self.best_episode, self.best_payload = -1.0, -1, None
        if state:
            self.rows = list(state["rows"])
            self.best_success, self.best_episode = float(state["best_success"]), int(state["best_episode"])
            self.best_payload = state["best_model"]
            if self.best_payload is not None:  # the file may hold a snapshot from after the checkpoint
                self._write_best()

    def due(self, episode: int, last: bool) -> bool:
        """Whether to validate after `episode` (every `every` episodes and at the `last`), once per episode."""
        if not self.every or (self.rows and self.rows[-1]["episode"] == episode):
            return False
        return episode % self.every == 0 or last

    def evaluate(self, q_net: torch.nn.Module, cfg, episode: int, env_steps: int) -> dict:
        """Validate the current weights; write best_model.pt if they beat every earlier snapshot."""
        was_training = q_net.training
        q_net.eval()
        result = greedy_summary(q_net, self.scenario, self.seeds, self.planner)
        success, mean_steps = result["success_rate"], result["mean_steps"]
        q_net.train(was_training)
        best = success > self.best_success
        if best:
            self.best_success, self.best_episode = success, episode
            self.best_payload = dict(self.payload(q_net), episode=episode, val_success=success)
            self._write_best()
        row = {
            "episode": episode,
            "env_steps": env_steps,
            "val_success": round(success, 6),
            "val_mean_steps": round(mean_steps, 3) if mean_steps is not None else "",
            "best": int(best),
        }
        self.rows.append(row)
        self._write_log()
        return row

    def _write_best(self) -> None:
        atomic_torch_save(self.best_payload, self.out / BEST_MODEL)

    def _write_log(self) -> None:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_bytes(self.out / SELECTION_LOG, buf.getvalue().encode())

    def state_dict(self) -> dict:
        """What a checkpoint keeps, so that a resumed run selects as an uninterrupted one."""
        return {
            "rows": list(self.rows),
            "best_success": self.best_success,
            "best_episode": self.best_episode,
            "best_model": self.best_payload,
        }

    def summary(self) -> dict:
        if not self.rows:
            return {}
        return {
            "best_episode": self.best_episode,
            "best_val_success": self.best_success,
            "validation_episodes": int(len(self.seeds)),
            "evaluations": len(self.rows),
        }


def evaluate_greedy(q_net: torch.nn.Module, cfg: TrainConfig, planner=None) -> dict:
    """Greedy success rate and mean steps of successful episodes on each test map (batched)."""
    from marl_nav.rl.factories import make_scenario

    seeds = eval_seeds(cfg.eval_episodes)
    return {name: greedy_summary(q_net, make_scenario(cfg, name), seeds, planner) for name in cfg.eval_scenarios}


def end_evaluations(net: torch.nn.Module, cfg: TrainConfig, out: Path, selection: Selection, planner, load):
    """The end-of-run greedy evaluations on the test maps (`evaluate_greedy`): of the final network,
    and of the selected snapshot (`best_model.pt`, read with `load`); each {} when skipped."""
    if not cfg.eval_episodes:
        return {}, {}
    final = evaluate_greedy(net, cfg, planner)
    best = evaluate_greedy(load(Path(out) / BEST_MODEL), cfg, planner) if selection.best_payload is not None else {}
    return final, best
