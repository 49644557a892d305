"""Thread settings shared by the planners, the evaluation and training (no torch import of its own)."""

from __future__ import annotations

import sys
from contextlib import contextmanager


@contextmanager
def single_threaded_torch():
    """Run torch ops on one thread inside the block (restored after), if torch is in use at all.

    A forward pass of the small Q-network on a few hundred rows is far too short to split across
    threads: on this 2-core machine shared with other jobs, torch's default 2 threads made the
    batched DQN evaluation 10-20x slower (benchmarks/eval_throughput.py).
    """
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)
