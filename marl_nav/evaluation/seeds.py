"""The frozen seed ranges: test episodes and validation episodes."""

from __future__ import annotations

import numpy as np

EVAL_SEED_BASE = 1_000_000  # test seeds are EVAL_SEED_BASE + i, i < EVAL_SEED_LIMIT
EVAL_SEED_LIMIT = 1_000_000  # so every test seed lies in [1_000_000, 2_000_000)
VALIDATION_SEED_BASE = 2_000_000  # above every test seed: snapshot selection's held-out episodes
DEFAULT_EPISODES = 1000
PAPER_EPISODES = 10


def eval_seeds(n: int, base: int = EVAL_SEED_BASE) -> np.ndarray:
    """The frozen test seeds of an n-episode cell: base, base + 1, ..., base + n - 1."""
    if not 0 < n <= EVAL_SEED_LIMIT:
        raise ValueError(f"episodes must be in 1..{EVAL_SEED_LIMIT}, got {n}")
    return base + np.arange(n, dtype=np.int64)


def validation_seeds(n: int) -> np.ndarray:
    """The frozen validation seeds: 2_000_000, 2_000_001, ..., 2_000_000 + n - 1."""
    if n < 1:
        raise ValueError(f"validation episodes must be >= 1, got {n}")
    return VALIDATION_SEED_BASE + np.arange(n, dtype=np.int64)
