"""The walkers' waypoints (marl_nav/core/waypoints.py): each numbered rule on hand-built states."""

import numpy as np

from marl_nav import core
from marl_nav.core.rng import mix
from marl_nav.core.waypoints import WAYPOINT_SALT
from tests.core.helpers import world

ROOM = """
..#G
.#..
R.01
"""


def candidates(walls, goal):
    """Rule 2 written out: free cells other than the goal, x-major."""
    w, h = walls.shape
    return [(x, y) for x in range(w) for y in range(h) if not walls[x, y] and (x, y) != tuple(goal)]


def expected(state, b, i, t, period=core.WAYPOINT_PERIOD):
    """Rule 3 written out in Python integers."""
    n, k = t // period, state.obstacles.shape[1]
    counter = np.uint64(n * k + i + 1)
    u = int(mix(np.uint64(state.key[b]) ^ mix(counter ^ WAYPOINT_SALT)) >> np.uint64(40)) / 2**24
    cells = candidates(state.walls[b], state.goal[b])
    return cells[min(int(u * len(cells)), len(cells) - 1)]


def test_waypoints_follow_the_rules_exactly():
    _, state = world(ROOM, key=12345)
    for t in (0, 19, 20, 57, 199):
        state.t[:] = t
        got = core.waypoints(state)
        for i in range(2):
            assert tuple(got[0, i]) == expected(state, 0, i, t)


def test_a_waypoint_is_held_for_a_period_then_changes():
    _, state = world(ROOM, key=7)
    seq = []
    for t in range(0, 200):
        state.t[:] = t
        seq.append(core.waypoints(state)[0].copy())
    seq = np.array(seq)  # (200, K, 2)
    blocks = seq.reshape(200 // core.WAYPOINT_PERIOD, core.WAYPOINT_PERIOD, 2, 2)
    assert (blocks == blocks[:, :1]).all()  # constant within each period
    assert len({tuple(map(tuple, b[0])) for b in blocks}) > 1  # and not the same forever


def test_waypoints_are_never_a_wall_or_the_goal():
    _, state = world(ROOM, key=0)
    seen = set()
    for key in range(300):
        state.key[:] = core.seed_to_key(key)
        for cell in core.waypoints(state)[0]:
            seen.add(tuple(cell))
    assert seen == set(candidates(state.walls[0], state.goal[0]))  # every candidate, nothing else


def test_waypoints_ignore_robot_obstacles_and_the_rest_of_the_batch():
    _, a = world(ROOM, key=99)
    _, b = world(
        """
..#G
.#1.
.R0.
""",
        key=99,
    )
    a.t[:] = b.t[:] = 33
    np.testing.assert_array_equal(core.waypoints(a), core.waypoints(b))
    batch = core.concat_states([a, world(ROOM, key=5)[1], a])
    batch.t[:] = 33
    got = core.waypoints(batch)
    np.testing.assert_array_equal(got[0], got[2])
    np.testing.assert_array_equal(got[:1], core.waypoints(a))


def test_waypoint_offsets_are_relative_and_normalized():
    _, state = world(ROOM, key=3)
    wp = core.waypoints(state)
    off = core.waypoint_offsets(state)
    assert off.dtype == np.float32 and off.shape == (1, 2, 2)
    np.testing.assert_allclose(off[0, :, 0], (wp[0, :, 0] - state.obstacles[0, :, 0]) / 4)
    np.testing.assert_allclose(off[0, :, 1], (wp[0, :, 1] - state.obstacles[0, :, 1]) / 3)
