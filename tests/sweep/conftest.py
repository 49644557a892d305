"""Fixtures of the sweep tests: a tiny sweep on the 6 x 3 strip of docs/examples/sweeps."""

from pathlib import Path

import pytest

from marl_nav.sweep import parse_sweep, summary

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples" / "sweeps"

# 3 seeds of the paper preset (one seed group), 60 short episodes (checkpoints every 10), then 10
# test episodes for the trained network and for A*: a fraction of a second of training, so that
# the tests' time is mostly their processes' start-up (each imports torch and TorchRL).
# 150 episodes: after the first checkpoint (episode 10) a cell trains for long enough that a test's
# watcher, polling beside a loaded machine, kills its worker before it finishes (test_backends.py)
TINY = """
name = "tiny-test"

[axes]
seed = [0, 1, 2]

[train]
scenario = "strip.toml"
max_steps = 12
episodes = 150
eps_decay = 0.9
checkpoint_every = 10
select_every = 0
eval_episodes = 0
compile = false
figures = false

[evaluation]
planners = ["trained", "astar"]
scenarios = ["strip.toml"]
episodes = 10
"""


@pytest.fixture(scope="session")
def tiny_sweep():
    return parse_sweep(TINY, source="tiny-test.toml", base=EXAMPLES)


RESAMPLES = 200  # bootstrap resamples of the tests' aggregates (a sweep's: marl_nav.stats.BOOTSTRAP_RESAMPLES)


@pytest.fixture(scope="session", autouse=True)
def fewer_resamples():
    """rliable's bootstrap costs milliseconds per resample; the tests compare estimates, not their precision."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(summary, "BOOTSTRAP_RESAMPLES", RESAMPLES)
        yield
