"""The hindsight planner's compiled sweep equals its batched one (the core's calls, the policy's `__call__`)."""

import numpy as np
import pytest

import marl_nav
from marl_nav.env import run_episode
from marl_nav.policies.hindsight import HindsightPlanner

CASES = [
    ("D", {}),
    ("B", {"speed": 3}),
    ("C", {"actions": 5}),
    ("A", {"actions": 9, "collision": "end"}),
    ("A", {"obstacle_policy": "stationary", "actions": 8}),
    ("train", {"speed": [1, 4], "n_obstacles": [2, 8], "random_start_goal": True}),
]


class Both(HindsightPlanner):
    """Plays the compiled sweep and checks every step's tallies against the batched one."""

    def _sweep_compiled(self, state, keys, horizon, starts):
        compiled = super()._sweep_compiled(state, keys, horizon, starts)
        batched = self._sweep(state, keys.copy(), horizon, starts)
        for got, want in zip(compiled, batched, strict=True):
            np.testing.assert_array_equal(got, want)
        self.checked += 1
        return compiled


@pytest.mark.parametrize(("name", "overrides"), CASES)
def test_compiled_sweep_equals_the_batched_one(name, overrides):
    env = marl_nav.parallel_env(name, **overrides)
    planner = Both(samples=8, slack=None if name == "C" else 24)
    planner.checked = 0
    for seed in (0, 1):
        run_episode(env, planner, seed)
    assert planner.checked > 0


@pytest.mark.parametrize("unseen", ["absent", "uniform"])
@pytest.mark.parametrize(("name", "overrides"), [("B", {"speed": 3, "actions": 5}), ("train", {"n_obstacles": [2, 8]})])
def test_compiled_sweep_equals_the_batched_one_with_a_sensing_radius(name, overrides, unseen):
    env = marl_nav.parallel_env(name, **overrides)
    planner = Both(samples=8, radius=2, unseen=unseen)
    planner.checked = 0
    for seed in (0, 1):
        run_episode(env, planner, seed)
    assert planner.checked > 0


def test_a_sensing_radius_leaves_the_far_walkers_out():
    from marl_nav.core import ABSENT

    scenario = marl_nav.load_scenario("B")
    state = scenario.initial_state(np.array([5]))
    state.robot[0] = (7, 7)
    state.obstacles[0, :3] = [(7, 9), (10, 7), (4, 5)]  # Chebyshev 2, 3, 3 from the robot
    planner = HindsightPlanner(radius=2)
    starts = planner.future_walkers(state, 3)  # every sampled future starts from what it senses
    assert starts.shape == (3, *state.obstacles.shape[1:])
    for seen in starts:
        assert seen[0].tolist() == [7, 9]
        assert all(tuple(w) == ABSENT for w in seen[1:3].tolist())
        far = [tuple(w) for w in state.obstacles[0, 3:].tolist()]
        kept = [tuple(w) for w in seen[3:].tolist()]
        assert all(
            k == w if max(abs(w[0] - 7), abs(w[1] - 7)) <= 2 else k == ABSENT for w, k in zip(far, kept, strict=True)
        )
    assert state.obstacles[0, 1].tolist() == [10, 7]  # the real state is untouched
    assert HindsightPlanner(radius=3).future_walkers(state, 1)[0, 1].tolist() == [10, 7]
    assert np.array_equal(HindsightPlanner().future_walkers(state, 2), np.repeat(state.obstacles, 2, axis=0))
    with pytest.raises(ValueError, match="hindsight: radius must be an integer >= 1 or None, got 0"):
        HindsightPlanner(radius=0)


def test_unseen_walkers_start_each_future_on_a_free_cell_outside_the_window():
    scenario = marl_nav.load_scenario("B")
    state = scenario.initial_state(np.array([5]))
    state.robot[0] = (7, 7)
    state.obstacles[0, :3] = [(7, 9), (10, 7), (4, 5)]  # Chebyshev 2, 3, 3 from the robot
    planner = HindsightPlanner(radius=2, unseen="uniform")
    planner.rng = np.random.default_rng(0)
    far = planner.far(state)
    assert far[1] and far[2] and not far[0]
    starts = planner.future_walkers(state, 500)
    assert starts.shape == (500, *state.obstacles.shape[1:])
    assert (starts[:, ~far] == state.obstacles[0, ~far]).all()  # the sensed ones where they are
    moved = starts[:, far].reshape(-1, 2)
    assert (np.abs(moved - (7, 7)).max(axis=1) > 2).all()  # outside the window
    assert not state.walls[0][moved[:, 0], moved[:, 1]].any()  # on free cells
    assert not ((moved == state.goal[0]).all(axis=1)).any()  # never the goal
    assert len({tuple(c) for c in moved.tolist()}) > 50  # spread over the cells, future by future
    absent = HindsightPlanner(radius=2).future_walkers(state, 3)
    assert (absent[:, far] == -1).all() and (absent[:, ~far] == state.obstacles[0, ~far]).all()
    with pytest.raises(ValueError, match="hindsight: unseen must be one of absent, uniform, got 'everywhere'"):
        HindsightPlanner(radius=2, unseen="everywhere")
