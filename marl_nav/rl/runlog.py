"""The per-episode log of a training run (log.csv), shared by both training loops."""

from __future__ import annotations

import csv
import io
from pathlib import Path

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
