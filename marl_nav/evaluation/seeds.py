"""The frozen seed ranges: test episodes, validation episodes and the unseen suite's generated layouts.

| range | what plays it |
|---|---|
| [1_000_000, 2_000_000) | test episodes: every evaluation cell (`eval_seeds`) |
| [2_000_000, 3_000_000) | validation episodes: snapshot selection during training (`validation_seeds`) |
| [3_000_000, 3_001_000) | the unseen suite's 1000 generated layouts, one episode each (`unseen_seeds`) |

Training draws its episode seeds elsewhere (docs/evaluation.md; tests/test_evaluate.py checks it).
"""

from __future__ import annotations

import numpy as np

EVAL_SEED_BASE = 1_000_000  # test seeds are EVAL_SEED_BASE + i, i < EVAL_SEED_LIMIT
EVAL_SEED_LIMIT = 1_000_000  # so every test seed lies in [1_000_000, 2_000_000)
VALIDATION_SEED_BASE = 2_000_000  # above every test seed: snapshot selection's held-out episodes
VALIDATION_SEED_LIMIT = 1_000_000  # so every validation seed lies in [2_000_000, 3_000_000)
UNSEEN_SEED_BASE = 3_000_000  # above every validation seed: the unseen suite's generated layouts
UNSEEN_LAYOUTS = 1000  # the frozen generated set: seeds 3_000_000 .. 3_000_999
DEFAULT_EPISODES = 1000
PAPER_EPISODES = 10


def eval_seeds(n: int, base: int = EVAL_SEED_BASE) -> np.ndarray:
    """The frozen test seeds of an n-episode cell: base, base + 1, ..., base + n - 1."""
    if not 0 < n <= EVAL_SEED_LIMIT:
        raise ValueError(f"episodes must be in 1..{EVAL_SEED_LIMIT}, got {n}")
    return base + np.arange(n, dtype=np.int64)


def validation_seeds(n: int) -> np.ndarray:
    """The frozen validation seeds: 2_000_000, 2_000_001, ..., 2_000_000 + n - 1."""
    if not 0 < n <= VALIDATION_SEED_LIMIT:
        raise ValueError(f"validation episodes must be >= 1 and <= {VALIDATION_SEED_LIMIT}, got {n}")
    return VALIDATION_SEED_BASE + np.arange(n, dtype=np.int64)


def unseen_seeds(n: int = UNSEEN_LAYOUTS) -> np.ndarray:
    """The first n seeds of the unseen suite's frozen generated set: 3_000_000, ..., 3_000_000 + n - 1."""
    if not 0 < n <= UNSEEN_LAYOUTS:
        raise ValueError(
            f"the unseen suite's generated set has {UNSEEN_LAYOUTS} layouts; episodes must be in 1..{UNSEEN_LAYOUTS}, got {n}"
        )
    return UNSEEN_SEED_BASE + np.arange(n, dtype=np.int64)
