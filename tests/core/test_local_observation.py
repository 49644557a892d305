"""The local observation and the robot's sensor noise (env-spec section 10) on hand-built states."""

from dataclasses import replace

import numpy as np
import pytest

import marl_nav
from marl_nav import core
from marl_nav.core import Action, SubMove

from .helpers import step1, submoves, world

f32 = np.float32


def local(params, **options):
    return replace(params, observation="local", **options)


def window_of(params, state):
    robot_obs, _ = core.observe(params, state)
    assert robot_obs.shape == (state.batch_size, core.robot_obs_dim(params))
    return core.split_local(params, robot_obs)


def drawn(layer):
    """A (S, S) layer [x, y] as map text, top line the largest y."""
    return "\n".join(
        "".join("#" if v == 1 else "." if v == 0 else "?" for v in layer[:, j]) for j in reversed(range(layer.shape[1]))
    )


def test_the_window_in_a_corner():
    # R = 2: the window reaches 2 cells past the left and bottom borders
    params, state = world(
        """
        .....G
        ......
        .#0...
        R.....
        """
    )
    params = local(params, sensing_radius=2)
    window, features = window_of(params, state)
    assert window.shape == (1, 3, 5, 5) and core.local_channels(params) == ("static", "walkers", "walkers_before")
    assert drawn(window[0, 0]) == "\n".join(["##...", "##.#.", "##...", "#####", "#####"])
    assert drawn(window[0, 1]) == "\n".join([".....", "....#", ".....", ".....", "....."])
    assert np.array_equal(window[0, 2], window[0, 1])  # at reset the earlier layer is the current one
    assert features[0].tolist() == [f32(5 / 6), f32(3 / 4), 0.0, 0.0]


def test_the_window_at_the_border_and_the_earlier_layer_after_a_step():
    params, state = world(
        """
        .....G
        ..0R..
        ......
        ......
        """
    )
    params = local(params, sensing_radius=1, observe_speed=True)
    step1(params, state, Action.UP, submoves(params, SubMove.UP))  # robot (3, 2) -> (3, 3), walker (2, 2) -> (2, 3)
    window, features = window_of(params, state)
    # the robot is on the top row: the window's row above it, y = 4, is off the grid
    assert drawn(window[0, 0]) == "###\n...\n..."
    assert drawn(window[0, 1]) == "...\n#..\n..."  # the walker now, left of the robot
    assert drawn(window[0, 2]) == "...\n...\n#.."  # and where it stood when the step began
    assert features[0].tolist() == [f32(2 / 6), 0.0, f32(3 / 6), f32(3 / 4), f32(1 / 16)]
    assert core.robot_obs_dim(params) == 3 * 9 + 5


def test_the_goal_field():
    # G at (3, 3); the wall hides the cells behind it; R = 1 around the robot at (1, 1)
    params, state = world(
        """
        ...G
        .#..
        .R#.
        ....
        """
    )
    params = local(params, sensing_radius=1, observe_goal_field=True)
    window, _ = window_of(params, state)
    field = window[0, 3]
    dist = state.goal_distance[0]
    assert dist[1, 1] == 6 and dist[1, 2] == -1 and dist[0, 2] == 4  # 4-connected around the walls
    # (d(cell) - d(robot)) / 2R, clipped to [-1, 1]; walls and off-grid cells read 1
    expected = np.full((3, 3), 1.0, dtype=np.float32)
    for i in range(3):
        for j in range(3):
            x, y = i, j  # window cell (i, j) is (1 + i - 1, 1 + j - 1)
            if dist[x, y] >= 0:
                expected[i, j] = np.clip((dist[x, y] - 6) / 2, -1, 1)
    assert np.array_equal(field, expected)
    assert field[1, 1] == 0.0 and field[0, 1] == -0.5 and field[0, 2] == -1.0 and field[1, 2] == 1.0
    # with diagonal moves the distances follow the robot's action set: (2, 2) is one diagonal from
    # the goal, but the robot may not squeeze to it between the walls (corner rule), so (1, 1) stays 6
    diag = core.goal_distances(replace(params, actions=8), state.walls, state.goal)[0]
    assert diag[2, 2] == 1 and diag[1, 1] == 6 and diag[0, 1] == 5
    empty = np.zeros((1, 4, 4), dtype=bool)
    assert core.goal_distances(params, empty, [[3, 3]])[0, 0, 0] == 6  # 4 moves: Manhattan
    assert core.goal_distances(replace(params, actions=9), empty, [[3, 3]])[0, 0, 0] == 3  # diagonals: Chebyshev


def test_goal_distances_mark_unreachable_cells():
    params, state = world("R.#.\n..#G\n###.")
    dist = state.goal_distance[0]
    assert dist[3, 1] == 0 and dist[3, 2] == 1 and dist[3, 0] == 1
    assert dist[0, 2] == -1 and dist[1, 1] == -1  # the robot's side has no path; walls read -1
    window, _ = window_of(local(params, sensing_radius=1, observe_goal_field=True), state)
    assert (window[0, 3] == 1.0).all()  # nothing reachable in view: every cell reads 1


# --- sensor noise --------------------------------------------------------------------------


def beams(obs):
    return obs[:, 4:8]


def test_lidar_noise_replaces_readings_with_valid_ones_at_the_asked_rate():
    scenario = marl_nav.load_scenario("A")
    seeds = np.arange(4000)
    state = scenario.initial_state(seeds)
    clean, _ = core.observe(scenario.params(), state)
    noisy, _ = core.observe(scenario.with_overrides(lidar_noise=0.3).params(), state)
    changed = beams(noisy) != beams(clean)
    assert np.array_equal(noisy[:, :4], clean[:, :4])
    # a replacement draws uniformly from {1/3, 2/3, 1}, so 1/3 of them equal the clean reading
    assert abs(changed.mean() - 0.3 * 2 / 3) < 0.01
    assert set(np.unique(beams(noisy)).tolist()) <= {f32(1 / 3), f32(2 / 3), 1.0}
    all_noise, _ = core.observe(scenario.with_overrides(lidar_noise=1.0).params(), state)
    counts = np.unique(beams(all_noise), return_counts=True)[1]
    assert len(counts) == 3 and counts.min() > 0.3 * counts.sum() and counts.max() < 0.37 * counts.sum()
    again, _ = core.observe(scenario.with_overrides(lidar_noise=0.3).params(), state)
    assert np.array_equal(again, noisy)  # a function of the episode key, t and the beam
    state.t[:] = 1
    later, _ = core.observe(scenario.with_overrides(lidar_noise=0.3).params(), state)
    assert not np.array_equal(later, noisy)


def test_map_noise_flips_free_cells_of_the_walker_layers():
    params, state = world("....G\n.#...\n..R..\n.0...\n.....")
    clean = window_of(local(params, sensing_radius=2), state)[0][0]
    flipped = window_of(local(params, sensing_radius=2, map_noise=1.0), state)[0][0]
    free = clean[0] == 0
    assert np.array_equal(flipped[0], clean[0])  # the static layer is never noisy
    assert np.array_equal(flipped[1][free], 1 - clean[1][free]) and (flipped[1][~free] == 0).all()
    assert np.array_equal(flipped[1], flipped[2])  # at reset both layers read the same noise


def test_the_earlier_layer_reads_the_last_steps_noise():
    # what the "walkers now" layer showed at t for a cell, the "before" layer shows at t + 1
    scenario = marl_nav.load_scenario("A", observation="local", sensing_radius=3, map_noise=0.3)
    params = scenario.params()
    state = scenario.initial_state([5])
    now_before = core.split_local(params, core.observe(params, state)[0])[0][0, 1].copy()
    robot_before = state.robot[0].copy()
    for action in (Action.UP, Action.RIGHT, Action.UP):
        _, obstacle_obs = core.observe(params, state)
        core.step(params, state, np.array([action]), marl_nav.policies.RandomWalk()(obstacle_obs))
        window = core.split_local(params, core.observe(params, state)[0])[0][0]
        shift = state.robot[0] - robot_before  # the window moved with the robot
        r = params.window_radius
        for i in range(2 * r + 1):
            for j in range(2 * r + 1):
                pi, pj = i + shift[0], j + shift[1]
                if 0 <= pi <= 2 * r and 0 <= pj <= 2 * r and window[0, i, j] == 0:
                    assert window[2, i, j] == now_before[pi, pj]
        now_before, robot_before = window[1].copy(), state.robot[0].copy()


@pytest.mark.parametrize(
    "noise",
    [
        {"lidar_noise": 0.5},
        {"observation": "local", "map_noise": 0.5},
        {"observation": "diagonals", "lidar_noise": 1.0},
    ],
)
def test_noise_never_changes_the_obstacles(noise):
    # the same seed and the same robot actions give the same obstacle observations and cells;
    # a planner reading the noisy beams acts otherwise, and the obstacles still move as without noise
    quiet, noisy = marl_nav.parallel_env("C"), marl_nav.parallel_env("C", **noise)
    actions = np.random.default_rng(0).choice(4, size=60, p=[0.4, 0.1, 0.4, 0.1])
    for seed in (0, 1, 2):
        a, _ = quiet.reset(seed=seed)
        b, _ = noisy.reset(seed=seed)
        for action in actions:
            for name in quiet.obstacle_names:
                assert np.array_equal(a[name], b[name])
            assert np.array_equal(quiet.sim.state.obstacles, noisy.sim.state.obstacles)
            if not quiet.agents:
                break
            a, *_ = quiet.step({"robot": int(action)})
            b, *_ = noisy.step({"robot": int(action)})
    quiet_ep = marl_nav.run_episode(marl_nav.parallel_env("C"), marl_nav.policies.RandomPlanner(), 3)
    noisy_ep = marl_nav.run_episode(marl_nav.parallel_env("C", **noise), marl_nav.policies.RandomPlanner(), 3)
    steps = min(len(quiet_ep.obstacle_paths), len(noisy_ep.obstacle_paths))
    assert all(
        np.array_equal(p, q)
        for p, q in zip(quiet_ep.obstacle_paths[:steps], noisy_ep.obstacle_paths[:steps], strict=True)
    )


def test_every_random_stream_has_its_own_salt():
    # two streams with one salt would give equal numbers wherever their counters meet
    from marl_nav.core import rng
    from marl_nav.core.waypoints import WAYPOINT_SALT
    from marl_nav.policies.obstacles import Mixture
    from marl_nav.scenario import COUNT_SALT, GOAL_SALT, SPEED_SALT, START_SALT

    salts = [rng._COUNTER_SALT, rng.LIDAR_SALT, rng.MAP_SALT, WAYPOINT_SALT, Mixture.MEMBER_SALT]
    salts += [START_SALT, GOAL_SALT, COUNT_SALT, SPEED_SALT]  # the randomized tasks' draws
    assert len({int(s) for s in salts}) == len(salts)


def forecast_of(params, state):
    _, features = window_of(params, state)
    names = core.local_features(params)
    assert names[-10:] == core.FORECAST_FEATURES
    return dict(zip(names, features[0].tolist(), strict=True))


def risk(expected_walkers):
    return pytest.approx(1.0 - np.exp(-expected_walkers), rel=1e-6)


def test_the_forecast_in_the_open():
    # the walker two cells right of the robot: one sub-move in four reaches the cell right of it;
    # one pair of sub-moves in sixteen reaches the robot's own cell (via that cell)
    params, state = world(
        """
        ......G
        .......
        .R.0...
        .......
        .......
        """
    )
    params = local(params, sensing_radius=2, observe_forecast=True)
    assert core.local_features(params)[4:] == core.FORECAST_FEATURES  # after the 4 entries, no speed
    assert core.robot_obs_dim(params) == 3 * 25 + 4 + 10
    f = forecast_of(params, state)
    assert f["forecast1_right"] == risk(0.25) and f["forecast2_right"] == risk(0.25)  # no second first visit
    assert f["forecast1_here"] == 0.0 and f["forecast2_here"] == risk(1 / 16)
    for cell in ("left", "up", "down"):  # three or more moves away
        assert f[f"forecast1_{cell}"] == 0.0 and f[f"forecast2_{cell}"] == 0.0
    # at k = 2 the step itself holds two sub-moves
    state.speed[:] = 2
    f = forecast_of(replace(params, speed=2), state)
    assert f["forecast1_here"] == risk(1 / 16) and f["forecast1_up"] == 0.0  # (1, 3) is three moves away
    assert f["forecast2_up"] > 0.0
    # a walker standing on the cell counts at sub-step 0, whatever it does then
    state.speed[:] = 1
    state.obstacles[0, 0] = (2, 2)
    f = forecast_of(params, state)
    assert f["forecast1_right"] == risk(1.0) and f["forecast1_here"] == risk(0.25)


def test_the_forecast_in_a_dead_end():
    # walls left, right and above the walker: three sub-moves in four are blocked and leave it in
    # place, the fourth takes it down onto the cell above the robot
    params, state = world(
        """
        ..#...G
        .#0#...
        .......
        ..R....
        .......
        """
    )
    params = local(params, sensing_radius=3, observe_forecast=True, observe_speed=True)
    f = forecast_of(params, state)
    assert core.local_features(params)[4] == "speed"
    assert f["forecast1_up"] == risk(0.25) and f["forecast2_up"] == risk(0.25 + 0.75 * 0.25)
    state.speed[:] = 2  # the environment's k
    f = forecast_of(params, state)
    assert f["forecast1_up"] == risk(1 - 0.75**2) and f["forecast2_up"] == risk(1 - 0.75**4)
