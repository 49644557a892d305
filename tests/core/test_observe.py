"""Observation layout (marl_nav.core.observe) and the obstacles' noise entries (marl_nav.core.rng)."""

import numpy as np

from marl_nav import core
from marl_nav.core import Action, SubMove

from .helpers import step1, submoves, world

THIRD, TWO_THIRDS = np.float32(1 / 3), np.float32(2 / 3)
f32 = np.float32


def test_robot_observation_layout_on_a_non_square_grid():
    # W = 6, H = 4, so the x entries divide by W and the y entries by H
    params, state = world(
        """
        ....G.
        ......
        .R#...
        ......
        """
    )
    robot_obs, _ = core.observe(params, state)
    assert robot_obs.shape == (1, core.ROBOT_OBS_DIM) and robot_obs.dtype == np.float32
    assert robot_obs[0].tolist() == [f32(1 / 6), f32(1 / 4), f32(4 / 6), f32(3 / 4), 1.0, TWO_THIRDS, THIRD, TWO_THIRDS]


def test_obstacle_observation_layout():
    params, state = world(
        """
        .....G
        ..0...
        ......
        ....1R
        """,
        speed=2,
        key=1234,
    )
    state.t[0] = 5
    _, obs = core.observe(params, state)
    assert obs.shape == (1, 2, 8 + 2) == (1, params.n_obstacles, core.obstacle_obs_dim(params))
    noise = core.obstacle_noise(state.key, state.t, 2, 2)[0]
    # obstacle 0 at (2,2): the border 2 above, 3 below and 3 to the left; nothing to the right
    assert obs[0, 0].tolist() == [
        f32(2 / 6), f32(2 / 4),
        TWO_THIRDS, 1.0, 1.0, 1.0,
        f32((5 - 2) / 6), f32((0 - 2) / 4),
        *noise[0].tolist(),
    ]  # fmt: skip
    # obstacle 1 at (4,0): the robot right of it is transparent, the border is 2 away
    assert obs[0, 1].tolist() == [
        f32(4 / 6), 0.0,
        1.0, THIRD, TWO_THIRDS, 1.0,
        f32(1 / 6), 0.0,
        *noise[1].tolist(),
    ]  # fmt: skip


def test_observe_without_obstacles():
    params, state = world("R.G\n0..")
    robot_obs, obstacle_obs = core.observe(params, state, obstacles=False)
    assert obstacle_obs is None and robot_obs.shape == (1, 8)


def test_noise_entries_are_those_of_the_coming_step():
    # after a step, t = 1, so the observation carries the noise the next step's sub-moves will use
    params, state = world("R...G\n.0...\n.....", speed=3, key=99)
    _, before = core.observe(params, state)
    step1(params, state, Action.UP, submoves(params, SubMove.STAY))
    _, after = core.observe(params, state)
    assert (before[0, :, 8:] == core.obstacle_noise(state.key, np.array([0]), 1, 3)).all()
    assert (after[0, :, 8:] == core.obstacle_noise(state.key, np.array([1]), 1, 3)).all()
    assert not (before[0, :, 8:] == after[0, :, 8:]).all()


def test_noise_is_uniform_on_a_2_to_the_minus_24_lattice():
    keys = core.seed_to_key(np.arange(64))
    noise = core.obstacle_noise(keys, np.zeros(64, dtype=np.int64), 50, 5)
    assert noise.shape == (64, 50, 5) and noise.dtype == np.float32
    assert ((noise >= 0) & (noise < 1)).all()
    assert (noise * 2**24 == np.floor(noise * 2**24)).all()
    # uniform enough for a random walk: each quarter holds about a quarter of the 16000 draws
    counts = np.histogram(noise, bins=4, range=(0, 1))[0]
    assert (np.abs(counts - noise.size / 4) < 0.05 * noise.size / 4).all()


def test_noise_streams_of_different_seeds_are_unrelated():
    # Regression: the value of seed a at counter b once equalled that of seed b at counter a (the
    # key and the counter were mixed by the same function and xor-ed), and every seed s shared one
    # constant value at counter s. Counter c = t * lanes + lane + 1; here t = 0 and lanes = 40.
    seeds = np.arange(1, 41)
    noise = core.obstacle_noise(core.seed_to_key(seeds), np.zeros(40, dtype=np.int64), 8, 5).reshape(40, 40)
    a, b = np.triu_indices(40, 1)
    assert (noise[a, b] != noise[b, a]).mean() > 0.99
    assert len(np.unique(np.diag(noise))) > 35
    # 1600 draws from 2**24 values: a handful of coincidences at most
    assert len(np.unique(noise)) > 1590


def test_noise_is_a_pure_function():
    keys = core.seed_to_key([3, 4])
    t = np.array([10, 0])
    first = core.obstacle_noise(keys, t, 3, 2)
    assert (first == core.obstacle_noise(keys, t, 3, 2)).all()
    # environment 0 alone gets the same values as inside the batch
    assert (first[:1] == core.obstacle_noise(keys[:1], t[:1], 3, 2)).all()
    assert (core.seed_to_key([3, 4]) == keys).all() and keys[0] != keys[1]


def test_diagonal_sensing_adds_the_four_diagonal_cells():
    # beyond the paper: entries 8..11 are 1.0 where a walker stands up-right, up-left, down-right,
    # down-left of the robot; walls there, the border and walkers elsewhere read 0.0
    from dataclasses import replace

    params, state = world(
        """
        ....G.
        .0.#..
        ..R1..
        .2....
        """
    )
    plain, _ = core.observe(params, state)
    params = replace(params, diagonals=True)
    robot_obs, _ = core.observe(params, state)
    assert core.robot_obs_dim(params) == 12 and robot_obs.shape == (1, 12)
    np.testing.assert_array_equal(robot_obs[0, :8], plain[0])  # eq. 1's entries are unchanged
    assert robot_obs[0, 8:].tolist() == [0.0, 1.0, 0.0, 1.0]  # wall up-right, walker up-left, down-left
    state.obstacles[0, 2] = (3, 0)  # now down-right
    robot_obs, _ = core.observe(params, state)
    assert robot_obs[0, 8:].tolist() == [0.0, 1.0, 1.0, 0.0]
    state.robot[0] = (0, 3)  # top-left corner: three diagonal cells lie off the grid
    robot_obs, _ = core.observe(params, state)
    assert robot_obs[0, 8:].tolist() == [0.0, 0.0, 1.0, 0.0]  # (1, 2) holds walker 0
