"""Fixtures of the sweep tests: a tiny sweep on the 6 x 3 strip of docs/examples/sweeps."""

from pathlib import Path

import pytest

from marl_nav.sweep import parse_sweep

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples" / "sweeps"

# 2 seeds of the paper preset, 100 short episodes (checkpoints every 20), then 20 test episodes
# for the trained network and for A*.
TINY = """
name = "tiny-test"

[axes]
seed = [0, 1]

[train]
scenario = "strip.toml"
max_steps = 12
episodes = 100
eps_decay = 0.97
checkpoint_every = 20
select_every = 0
eval_episodes = 0
compile = false

[evaluation]
planners = ["trained", "astar"]
scenarios = ["strip.toml"]
episodes = 20
"""


@pytest.fixture(scope="session")
def tiny_sweep():
    return parse_sweep(TINY, source="tiny-test.toml", base=EXAMPLES)
