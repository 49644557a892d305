"""`runlog.RunningEpisodes`: the per-env episode bookkeeping every trainer shares, on a hand-built batch."""

import numpy as np

from marl_nav import core
from marl_nav.rl.runlog import RunningEpisodes, outcome_columns

RUN, WIN, HIT, LATE = core.Outcome.RUNNING, core.Outcome.SUCCESS, core.Outcome.COLLISION_DYNAMIC, core.Outcome.TIMEOUT


def test_finished_episodes_in_time_then_env_order_with_counters_restarted():
    episodes = RunningEpisodes(2)
    rewards = np.array([[1.0, 2.0, 4.0], [0.5, 0.25, 8.0]], dtype=np.float32)
    dones = np.array([[False, True, True], [True, False, True]])
    outcomes = np.array([[RUN, WIN, HIT], [LATE, RUN, WIN]])
    got = list(episodes.finished(rewards, dones, outcomes))
    assert got == [
        (0, 1, 0.5, 1, int(LATE)),
        (1, 0, 3.0, 2, int(WIN)),
        (2, 0, 4.0, 1, int(HIT)),
        (2, 1, 8.25, 2, int(WIN)),
    ]
    # a running episode carries over to the next batch; one step of every env is a [n_envs] batch
    assert list(episodes.finished(np.array([1.0, 1.0]), np.array([False, True]), np.array([RUN, WIN]))) == [
        (0, 1, 1.0, 1, int(WIN))
    ]
    assert episodes.returns.tolist() == [1.0, 0.0] and episodes.steps.tolist() == [1, 0]


def test_outcome_columns():
    assert outcome_columns(WIN) == {"success": 1, "collision": 0, "timeout": 0}
    assert outcome_columns(LATE) == {"success": 0, "collision": 0, "timeout": 1}
    for outcome in core.COLLISIONS:
        assert outcome_columns(int(outcome)) == {"success": 0, "collision": 1, "timeout": 0}
