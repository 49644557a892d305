"""The per-episode log of a training run (log.csv) and the running episodes of a batch of envs,
shared by every training loop."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from marl_nav import core
from marl_nav.files import atomic_write_bytes

LOG_COLUMNS = ["episode", "return", "steps", "success", "collision", "timeout", "epsilon", "mean_loss", "env_steps"]


class EpisodeLog:
    """A CSV of one row per episode (or per batch); rows are buffered and flushed with each
    checkpoint (atomic rewrite). `columns` default to the robot's `LOG_COLUMNS`."""

    def __init__(self, path: Path, rows: list[dict] | None = None, columns: list[str] | None = None):
        self.path, self.rows, self.columns = path, rows or [], columns or LOG_COLUMNS

    def add(self, **row) -> None:
        self.rows.append(row)

    def flush(self) -> None:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self.columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_bytes(self.path, buf.getvalue().encode())

    @staticmethod
    def read(path: Path) -> list[dict]:
        """The rows, each value an int where it is written as one, else a float."""
        with open(path, newline="") as f:
            return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _number(text: str) -> int | float:
    try:
        return int(text)
    except ValueError:
        return float(text)


def outcome_columns(outcome: int) -> dict[str, int]:
    """The success / collision / timeout columns of a finished episode's `core.Outcome`."""
    return {
        "success": int(outcome == core.Outcome.SUCCESS),
        "collision": int(outcome in core.COLLISIONS),
        "timeout": int(outcome == core.Outcome.TIMEOUT),
    }


class RunningEpisodes:
    """The return and length of every env's running episode over collected batches.

    `finished(rewards, dones, outcomes)` takes one batch as [n_envs, T] arrays (T = 1: one step
    of every env), adds step t's rewards for every env, and yields each episode that ends at t
    as `(t, env, return, steps, outcome)`, in time order, then env order; that env's counters
    restart before it is yielded. Returns accumulate in float64, step by step.
    """

    def __init__(self, n_envs: int):
        self.returns = np.zeros(n_envs)
        self.steps = np.zeros(n_envs, dtype=np.int64)

    def finished(self, rewards, dones, outcomes) -> Iterator[tuple[int, int, float, int, int]]:
        rewards, dones, outcomes = (np.asarray(x).reshape(len(self.steps), -1) for x in (rewards, dones, outcomes))
        for t in range(dones.shape[1]):
            self.returns += rewards[:, t]
            self.steps += 1
            for i in np.flatnonzero(dones[:, t]):
                episode_return, steps = float(self.returns[i]), int(self.steps[i])
                self.returns[i], self.steps[i] = 0.0, 0
                yield t, int(i), episode_return, steps, int(outcomes[i, t])


def write_summary(out: Path, counts: dict, wall: float, cpu: float, rows: list[dict], **results) -> dict:
    """A finished run's summary.json (written atomically), returned: `counts` (episodes, env steps,
    updates, ...), the loop's wall-clock and CPU seconds, the last-100 training success of the
    log `rows`, then `results` in the order given (evaluations, selection, timeline, ...)."""
    summary = {
        **counts,
        "wall_seconds": round(wall, 2),
        "cpu_seconds": round(cpu, 2),
        "success_last_100": float(np.mean([r["success"] for r in rows[-100:]])) if rows else None,
        **results,
    }
    atomic_write_bytes(Path(out) / "summary.json", json.dumps(summary, indent=2).encode())
    return summary
