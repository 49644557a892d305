"""Randomized tasks (docs/scenarios.md, "Randomized tasks"): start and goal, walker count and
speed drawn per episode from its seed, and a batch whose environments differ in k and walker count.
"""

from dataclasses import replace

import numpy as np
import pytest

import marl_nav
from marl_nav import core
from marl_nav.core.rng import mix
from marl_nav.policies import obstacle_policy
from marl_nav.scenario import (
    COUNT_SALT,
    GOAL_SALT,
    MAZE_SALT,
    SPEED_SALT,
    START_SALT,
    ScenarioError,
    draw_start_goal,
    maze_walls,
    parse_scenario,
    reachable,
    row_walls,
)
from tests.core.helpers import world

RANDOM = {"speed": [1, 6], "n_obstacles": [2, 8], "random_start_goal": True}


def uniform(seed: int, salt: int) -> float:
    """The draw's uniform written out: the top 24 bits of mix(key ^ mix(salt)) / 2^24, key = mix(seed)."""
    key = int(mix(np.uint64(seed)))  # mix returns a Python int: back to uint64 before each call
    return (int(mix(np.uint64(key ^ int(mix(np.uint64(salt)))))) >> 40) * 2.0**-24


def present(state: core.State) -> np.ndarray:
    return (state.obstacles[..., 0] >= 0).sum(-1)


def test_the_draws_are_the_documented_functions_of_the_seed():
    scenario = marl_nav.load_scenario("train", **RANDOM)
    assert (scenario.speed, scenario.speed_range, scenario.n_obstacles) == (6, (1, 6), 8)
    seeds = [0, 1, 2, 3, 41, 2**40]
    state = scenario.initial_state(seeds)
    for b, seed in enumerate(seeds):
        assert state.speed[b] == 1 + int(uniform(seed, SPEED_SALT) * 6)
        assert present(state)[b] == 2 + int(uniform(seed, COUNT_SALT) * 7)
        free = np.argwhere(~scenario.walls)  # the base map is empty: every cell, x-major
        far = np.abs(free[:, None] - free[None]).sum(-1) >= 14
        starts = free[far.any(1)]
        start = starts[int(uniform(seed, START_SALT) * len(starts))]
        goals = free[np.abs(free - start).sum(-1) >= 14]
        goal = goals[int(uniform(seed, GOAL_SALT) * len(goals))]
        assert tuple(state.robot[b]) == tuple(start) and tuple(state.goal[b]) == tuple(goal)


def test_weighted_speeds_follow_the_documented_draw_and_their_shares():
    # speed_weights [5, 1, 1, 1, 1, 1]: k = the first value whose cumulative share exceeds u
    scenario = marl_nav.load_scenario("train", **RANDOM, speed_weights=[5, 1, 1, 1, 1, 1])
    assert scenario.speed_weights == (5.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    seeds = list(range(40))
    state = scenario.initial_state(seeds)
    bounds = np.cumsum([5, 1, 1, 1, 1, 1]) / 10
    for b, seed in enumerate(seeds):
        assert state.speed[b] == 1 + int(np.searchsorted(bounds, uniform(seed, SPEED_SALT), side="right"))
    speeds = scenario.initial_state(np.arange(20000)).speed
    shares = np.bincount(speeds, minlength=7)[1:] / len(speeds)
    assert abs(shares[0] - 0.5) < 0.02 and np.all(np.abs(shares[1:] - 0.1) < 0.01), shares
    # the other draws do not move: the same starts, goals and walker counts as without weights
    plain = marl_nav.load_scenario("train", **RANDOM).initial_state(seeds)
    assert np.array_equal(plain.robot, state.robot) and np.array_equal(present(plain), present(state))
    # another speed drops the weights; the weights need a range of as many speeds
    assert scenario.with_overrides(speed=2).speed_weights is None
    with pytest.raises(ScenarioError, match=r"'obstacles.speed_weights': needs 6 weights, one per speed 1..6, got 2"):
        scenario.with_overrides(speed_weights=[1, 1])
    with pytest.raises(ScenarioError, match=r"'obstacles.speed_weights': needs a speed range \[lo, hi\], got 2"):
        marl_nav.load_scenario("B", speed_weights=[1, 1])
    with pytest.raises(
        ScenarioError, match=r"'speed_weights': must be a list of numbers >= 0, not all 0, got \[0, 0\]"
    ):
        marl_nav.load_scenario("train", speed=[1, 2], speed_weights=[0, 0])
    toml = parse_scenario(
        'name = "w"\nmap = """\nS..\n...\n..G\n"""\n[obstacles]\nspeed = [1, 3]\nspeed_weights = [2, 1, 1]\n',
        source="w.toml",
    )
    assert toml.speed_weights == (2.0, 1.0, 1.0)
    with pytest.raises(ScenarioError, match=r"w.toml: field 'obstacles.speed_weights': must be a list of numbers"):
        parse_scenario(
            'name = "w"\nmap = """\nS..\n..G\n"""\n[obstacles]\nspeed = [1, 2]\nspeed_weights = [-1, 2]\n',
            source="w.toml",
        )


def test_start_and_goal_on_a_hand_built_corridor():
    # a 5 x 1 corridor: the one pair of cells 4 apart is its two ends
    walls = np.zeros((5, 1), dtype=bool)
    for seed in range(20):
        start, goal = draw_start_goal(walls, 4, core.seed_to_key(seed)[0])
        assert {start, goal} == {(0, 0), (4, 0)}  # the one pair 4 cells apart, either way round
    # as a scenario (the row below all walls): with the corridor's first cell a wall no pair is 4 apart
    text = (
        'name = "c"\nmap = """\n#S..G\n#####\n"""\n[generator]\nrandom_start_goal = true\nmin_start_goal_distance = 4\n'
    )
    with pytest.raises(ScenarioError, match="min_start_goal_distance.*no two free cells"):
        parse_scenario(text, "c.toml")
    ok = parse_scenario(text.replace("#S..G", ".S..G"), "c.toml")
    for seed in range(5):
        state = ok.initial_state([seed])
        assert {tuple(state.robot[0]), tuple(state.goal[0])} == {(0, 1), (4, 1)}


def test_every_episode_is_a_valid_task():
    scenario = marl_nav.load_scenario("train", **RANDOM)
    state = scenario.initial_state(range(100))
    counts = present(state)
    assert set(state.speed.tolist()) == set(range(1, 7)) and set(counts.tolist()) == set(range(2, 9))
    for b in range(100):
        start, goal = tuple(state.robot[b]), tuple(state.goal[b])
        assert abs(start[0] - goal[0]) + abs(start[1] - goal[1]) >= 14
        assert not state.walls[b][start] and not state.walls[b][goal]
        assert reachable(state.walls[b], start, goal)
        walkers = state.obstacles[b, : counts[b]]
        assert (state.obstacles[b, counts[b] :] == core.ABSENT).all()  # the rest parked off the grid
        assert not state.walls[b][tuple(walkers.T)].any()
        cells = {tuple(c) for c in walkers.tolist()}
        assert len(cells) == counts[b] and start not in cells and goal not in cells
        assert state.goal_distance[b][start] >= 14


def test_same_seed_same_episode_and_batch_equals_one_by_one():
    scenario = marl_nav.load_scenario("train", **RANDOM)
    batch = scenario.initial_state([5, 6, 7])
    again = core.concat_states([scenario.initial_state([s]) for s in (5, 6, 7)])
    for name in ("walls", "goal", "robot", "obstacles", "key", "speed", "goal_distance"):
        np.testing.assert_array_equal(getattr(batch, name), getattr(again, name))


def test_the_defaults_draw_nothing():
    # without the new fields an episode is today's: the map's start and goal, 6 walkers, speed 1
    train = marl_nav.load_scenario("train")
    state = train.initial_state(range(10))
    assert (state.robot == train.start).all() and (state.goal == train.goal).all()
    assert (present(state) == 6).all() and (state.speed == 1).all()
    assert train.with_overrides(speed=[3, 3]).speed_range is None  # lo == hi is that one number


def fixed_twin(scenario, state, b):
    """A fixed-layout scenario of env b's draw: its walls, start, goal, present walkers and speed."""
    walkers = state.obstacles[b, : present(state)[b]]
    return replace(
        scenario,
        walls=state.walls[b].copy(),
        start=tuple(int(v) for v in state.robot[b]),
        goal=tuple(int(v) for v in state.goal[b]),
        obstacles=tuple(map(tuple, walkers.tolist())),
        speed=int(state.speed[b]),
        speed_range=None,
        generator=None,
    )


@pytest.mark.parametrize("collision", ["swept", "end", "enter"])
def test_a_mixed_batch_equals_each_env_as_a_fixed_scenario(collision):
    """Envs of different k and walker counts stepped together play exactly what each plays alone
    as a fixed scenario of its draw: the same walker trajectories, rewards and outcomes."""
    scenario = marl_nav.load_scenario("train", collision=collision, actions=5, **RANDOM)
    seeds = [11, 12, 13, 14, 15, 16]
    state = scenario.initial_state(seeds)
    assert len(set(state.speed.tolist())) > 1 and len(set(present(state).tolist())) > 1
    params, walk = scenario.params(), obstacle_policy("random_walk")
    twins = [fixed_twin(scenario, state, b) for b in range(len(seeds))]
    alone = [t.initial_state([s]) for t, s in zip(twins, seeds, strict=True)]
    actions = np.random.default_rng(0).integers(5, size=(40, len(seeds)))
    running = np.ones(len(seeds), dtype=bool)
    for step in range(40):
        _, obstacle_obs = core.observe(params, state)
        result = core.step(params, state, actions[step], walk(obstacle_obs))
        for b in np.flatnonzero(running):
            twin, mine = twins[b], alone[b]
            tp = twin.params()
            _, own_obs = core.observe(tp, mine)
            n, k = tp.n_obstacles, tp.speed
            np.testing.assert_array_equal(obstacle_obs[b, :n, : 8 + k], own_obs[0])
            assert not obstacle_obs[b, n:].any() and not obstacle_obs[b, :, 8 + k :].any()
            own = core.step(tp, mine, actions[step, b : b + 1], walk(own_obs))
            assert (result.reward[b], result.outcome[b]) == (own.reward[0], own.outcome[0])
            np.testing.assert_array_equal(state.obstacles[b, :n], mine.obstacles[0])
            np.testing.assert_array_equal(state.robot[b], mine.robot[0])
            np.testing.assert_array_equal(result.trajectory[b, : k + 1, :n], own.trajectory[0])
            # after its own k sub-moves an env's walkers stay put; absent ones never move
            assert (result.trajectory[b, k:, :n] == own.trajectory[0, k]).all()
            assert (result.trajectory[b, :, n:] == core.ABSENT).all()
        running &= result.outcome == core.Outcome.RUNNING
        if not running.any():
            break
        # finished envs are not stepped again: keep them in the batch with a fresh episode
        done = ~running
        if done.any():
            core.assign(state, done, scenario.initial_state(np.array(seeds)[done] + 1000))


def test_an_absent_walker_is_seen_by_nothing():
    params, state = world(
        """
        .....
        .R.0.
        .....
        ..1.G
        """,
        speed=2,
    )
    params = replace(params, observation="local", observe_speed=True, sensing_radius=2)
    state.obstacles[0, 1] = core.ABSENT  # walker 1 absent
    state.previous = state.obstacles.copy()
    state.speed[:] = 1
    robot_obs, obstacle_obs = core.observe(params, state)
    window, features = core.split_local(params, robot_obs)
    assert window[0, 1].sum() == 1 and window[0, 1, 4, 2] == 1  # only walker 0, two cells right of the robot
    assert features[0, -1] == 1 / 16  # this env's k, not the batch's 2
    assert not obstacle_obs[0, 1].any()  # an absent walker observes zeros
    assert obstacle_obs[0, 0, 9] == 0 and obstacle_obs[0, 0, 8] > 0  # noise only for its own k = 1
    result = core.step(params, state, np.array([3]), np.array([[[2, 2], [0, 0]]]))
    assert (state.obstacles[0, 1] == core.ABSENT).all() and result.outcome[0] == core.Outcome.RUNNING
    assert (result.trajectory[0, 1] == result.trajectory[0, 2]).all()  # k = 1: the second sub-move is not made


def test_the_scenario_file_fields_and_their_errors():
    text = (
        'name = "r"\nmap = """\nS....\n.....\n.....\n.....\n....G\n"""\n[obstacles]\nspeed = [2, 4]\n'
        "[generator]\nn_obstacles = [1, 3]\nrandom_start_goal = true\nmin_start_goal_distance = 6\n"
    )
    s = parse_scenario(text, "r.toml")
    assert (s.speed, s.speed_range) == (4, (2, 4))
    assert (s.generator.n_obstacles, s.generator.n_obstacles_range) == (3, (1, 3))
    state = s.initial_state(range(30))
    assert set(state.speed.tolist()) <= {2, 3, 4} and set(present(state).tolist()) <= {1, 2, 3}
    for bad, field in (
        ("speed = [2, 4]", "speed = [4, 2]"),
        ("speed = [2, 4]", "speed = [0, 4]"),
        ("speed = [2, 4]", "speed = [2, 40]"),
        ("n_obstacles = [1, 3]", "n_obstacles = [1, 2, 3]"),
        ("min_start_goal_distance = 6", "min_start_goal_distance = 9"),
        ("random_start_goal = true", "random_start_goal = 1"),
    ):
        with pytest.raises(ScenarioError, match=r"^r\.toml: field '(obstacles|generator)\."):
            parse_scenario(text.replace(bad, field), "r.toml")


def test_the_overrides_and_their_errors():
    assert marl_nav.load_scenario("B", speed=[1, 6]).speed_range == (1, 6)  # a speed range fits any map
    with pytest.raises(ScenarioError, match="n_obstacles.*fixed layout"):
        marl_nav.load_scenario("B", n_obstacles=[1, 2])
    with pytest.raises(ScenarioError, match="random_start_goal.*fixed layout"):
        marl_nav.load_scenario("A", random_start_goal=True)
    with pytest.raises(ScenarioError, match="field 'speed'"):
        marl_nav.load_scenario("train", speed=[1, "x"])
    s = marl_nav.load_scenario("train", **RANDOM).with_overrides(speed=2, n_obstacles=4, random_start_goal=False)
    assert s.speed_range is None and s.generator.n_obstacles_range is None and not s.generator.random_start_goal


def free_graph(walls: np.ndarray) -> tuple[int, int, int]:
    """(free cells, 4-neighbour edges between them, connected components) of a wall grid."""
    free = {tuple(c) for c in np.argwhere(~walls)}
    edges = sum((x + 1, y) in free for x, y in free) + sum((x, y + 1) in free for x, y in free)
    seen, parts = set(), 0
    for cell in free:
        if cell in seen:
            continue
        parts += 1
        todo = [cell]
        while todo:
            x, y = todo.pop()
            if (x, y) in seen:
                continue
            seen.add((x, y))
            todo += [n for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)) if n in free]
    return len(free), edges, parts


@pytest.mark.parametrize("shape", [(15, 15), (5, 5), (6, 4), (1, 7)])
def test_a_maze_is_a_spanning_tree_of_its_rooms_plus_its_openings(shape):
    width, height = shape
    rooms = ((width + 1) // 2) * ((height + 1) // 2)
    for seed in range(20):
        walls = maze_walls(shape, np.random.default_rng(seed), 0)
        x, y = np.indices(shape)
        assert not walls[(x % 2 == 0) & (y % 2 == 0)].any()  # every room is open
        assert walls[(x % 2 == 1) & (y % 2 == 1)].all()  # every pillar stands
        # a tree: rooms and the rooms - 1 walls knocked down, one component, no loop
        assert free_graph(walls) == (2 * rooms - 1, 2 * rooms - 2, 1)
        opened = maze_walls(shape, np.random.default_rng(seed), 3)
        # the walls with a room on either side: odd x, even y (left and right) or even x, odd y
        between = ((x % 2 == 1) & (y % 2 == 0) & (x + 1 < width)) | ((x % 2 == 0) & (y % 2 == 1) & (y + 1 < height))
        extra = min(3, int((walls & between).sum()))
        assert (opened <= walls).all() and (walls & ~opened).sum() == extra and not (walls & ~opened & ~between).any()
        cells, edges, parts = free_graph(opened)
        assert (cells, parts) == (2 * rooms - 1 + extra, 1) and edges - cells + 1 == extra  # one loop each
        assert (maze_walls(shape, np.random.default_rng(seed), 3) == opened).all()  # a function of the rng


def test_maze_episodes_are_the_salted_share_and_the_others_keep_their_layouts():
    seeds = list(range(400))
    plain = marl_nav.load_scenario("train", **RANDOM)
    mazes = plain.with_overrides(maze_share=0.25, maze_openings=2)
    assert (mazes.generator.maze_share, mazes.generator.maze_openings) == (0.25, 2)
    a, b = plain.initial_state(seeds), mazes.initial_state(seeds)
    drawn = np.array([uniform(seed, MAZE_SALT) < 0.25 for seed in seeds])
    assert 0.2 < drawn.mean() < 0.3
    for i, maze in enumerate(drawn):
        if maze:  # a maze away from start and goal (their clearance is kept free), reachable
            assert is_maze(b, i) and reachable(b.walls[i], tuple(b.robot[i]), tuple(b.goal[i]))
            assert not b.walls[i][tuple(b.obstacles[i][b.obstacles[i, :, 0] >= 0].T)].any()
        else:  # every other number of the episode is the plain generator's
            assert (a.walls[i] == b.walls[i]).all() and (a.obstacles[i] == b.obstacles[i]).all()
        assert (a.robot[i] == b.robot[i]).all() and (a.goal[i] == b.goal[i]).all() and a.speed[i] == b.speed[i]
    assert (mazes.with_overrides(maze_share=0).initial_state(seeds).walls == a.walls).all()
    every = mazes.with_overrides(maze_share=1).initial_state(seeds[:50])
    assert all(is_maze(every, i) for i in range(50))
    assert not any(is_maze(a, i) for i in np.flatnonzero(~drawn))  # random walls are no maze


def is_maze(state: core.State, i: int) -> bool:
    """Every pillar (odd x and y) stands outside the start's and goal's clearance, which is free."""
    x, y = np.indices(state.walls.shape[1:])
    keep = np.zeros(state.walls.shape[1:], dtype=bool)
    for cx, cy in (state.robot[i], state.goal[i]):
        keep[max(0, cx - 1) : cx + 2, max(0, cy - 1) : cy + 2] = True
    return bool(state.walls[i][(x % 2 == 1) & (y % 2 == 1) & ~keep].all() and not state.walls[i][keep].any())


def test_the_maze_fields_and_their_errors():
    text = 'name = "m"\nmap = """\nS....\n.....\n.....\n.....\n....G\n"""\n[generator]\nmaze_share = 1\nmaze_openings = 0\n'
    s = parse_scenario(text, "m.toml")
    assert (s.generator.maze_share, s.generator.maze_openings) == (1, 0)
    walls = s.initial_state([7]).walls[0]
    assert walls[1, 1] and walls[3, 3] and not walls[0, 0] and not walls[4, 4]
    for bad, message in (
        ("maze_share = 1.5", r"'generator.maze_share': must be a share in \[0, 1\], got 1.5"),
        ('maze_share = "x"', r"'generator.maze_share': must be a number or an integer, got 'x'"),
        ("maze_openings = -1", r"'generator.maze_openings': must be an integer >= 0, got -1"),
    ):
        field = bad.split(" =")[0]
        replaced = text.replace(next(line for line in text.splitlines() if line.startswith(field)), bad)
        with pytest.raises(ScenarioError, match=r"^m\.toml: field " + message):
            parse_scenario(replaced, "m.toml")
    with pytest.raises(ScenarioError, match="maze_share.*fixed layout"):
        marl_nav.load_scenario("B", maze_share=0.5)
    with pytest.raises(ScenarioError, match="maze_openings': must be an integer >= 0, got 1.5"):
        marl_nav.load_scenario("train", maze_openings=1.5)


def test_the_oracle_and_a_planner_on_randomized_tasks():
    from marl_nav.evaluation import run_episodes
    from marl_nav.policies.oracle import solve_all
    from marl_nav.policies.registry import make_planner

    scenario = marl_nav.load_scenario("train", **RANDOM)
    seeds = [1, 2, 3, 4]
    state = scenario.initial_state(seeds)
    batched = solve_all(scenario, seeds)
    for b, seed in enumerate(seeds):  # the batched sweep equals the fixed twin's
        (alone,) = solve_all(fixed_twin(scenario, state, b), [seed])
        assert (batched[b].steps, batched[b].actions) == (alone.steps, alone.actions)
    episodes = run_episodes(scenario, make_planner("astar"), seeds)
    assert len(episodes.outcome) == 4


def test_train_takes_them_as_scenario_overrides():
    from marl_nav import cli
    from marl_nav.rl.config import config_from_args
    from marl_nav.rl.factories import make_scenario

    overrides = ["speed=[1, 6]", "n_obstacles=[2, 8]", "random_start_goal=true", "maze_share=0.25"]
    overrides.append("rewards={farther=-0.3}")
    cfg = config_from_args(cli.build_parser().parse_args(["train", "--scenario-overrides", *overrides]))
    scenario = make_scenario(cfg)
    assert scenario.speed_range == (1, 6) and scenario.generator.n_obstacles_range == (2, 8)
    assert scenario.generator.random_start_goal and scenario.generator.maze_share == 0.25
    assert (scenario.rewards.farther, scenario.rewards.closer) == (-0.3, 0.2)  # the others keep the rules'


def test_the_worked_example_of_the_docs():
    """docs/scenarios.md, "Randomized tasks": the numbers and the picture printed there."""
    from pathlib import Path

    s = marl_nav.load_scenario("train", speed=[1, 6], n_obstacles=[2, 8], random_start_goal=True)
    st = s.initial_state([0, 1, 2])
    assert st.robot.tolist() == [[4, 5], [9, 14], [10, 10]] and st.goal.tolist() == [[10, 14], [0, 8], [1, 4]]
    assert st.speed.tolist() == [5, 4, 6] and present(st).tolist() == [5, 2, 3]
    doc = (Path(__file__).resolve().parents[2] / "docs" / "scenarios.md").read_text()
    assert marl_nav.render.ansi(st, 0) in doc


def test_learned_obstacles_refuse_a_drawn_speed_or_count():
    from marl_nav.rl.obstacle_env import ObstacleEnv

    for overrides in ({"speed": [1, 3]}, {"n_obstacles": [2, 4]}):
        with pytest.raises(ValueError, match="draws its speed or walker count per episode"):
            ObstacleEnv("train", robot="astar", **overrides)


def test_the_mixed_speed_example_of_the_env_spec():
    params = core.Params(width=6, height=1, n_obstacles=1, speed=3, actions=5)
    walls = np.zeros((2, 6, 1), dtype=bool)
    goal = [[5, 0], [5, 0]]
    state = core.make_state(params, walls, goal, [[4, 0], [4, 0]], [[[0, 0]], [[0, 0]]], [0, 0], speed=[3, 1])
    result = core.step(params, state, np.array([4, 4]), np.zeros((2, 1, 3), dtype=np.int64))  # wait; right x 3
    assert result.trajectory[:, :, 0, 0].tolist() == [[0, 1, 2, 3], [0, 1, 1, 1]]


def test_absent_walkers_in_the_evaluation_and_the_pictures():
    from marl_nav.evaluation.episodes import _clearance
    from marl_nav.render import COLORS

    # the robot at (0, 0) is 2 cells from (-1, -1): an absent walker must not count as near
    assert _clearance(np.array([[0, 0]]), np.array([[[-1, -1], [3, 4]]])).tolist() == [7.0]
    assert _clearance(np.array([[0, 0]]), np.array([[[-1, -1]]])).tolist() == [np.inf]
    env = marl_nav.parallel_env("train", render_mode="rgb_array", n_obstacles=[0, 2], random_start_goal=True)
    env.reset(seed=4)
    state = env.sim.state
    image = env.render()  # y up: the cell (x, y) is the block at row H - 1 - y, column x
    x, y = state.robot[0]
    assert tuple(image[(14 - y) * 24 + 12, x * 24 + 12]) == COLORS["robot"]
    red = np.all(image == np.array(COLORS["obstacle"], dtype=np.uint8), -1)
    assert red.sum() // (23 * 23) == present(state)[0]  # absent walkers are not drawn


def lines_of(walls: np.ndarray, share: float) -> tuple[bool, np.ndarray]:
    """(columns?, the indices of the lines across which the walls lie) of a wall-rows layout: the
    axis whose lines hold the walls in fewer lines, and those of its lines at least `share` walled."""
    by_column, by_row = walls.sum(1), walls.sum(0)  # walls per x (a column), per y (a row)
    columns = (by_column > 0).sum() < (by_row > 0).sum()
    counts = by_column if columns else by_row
    return bool(columns), np.flatnonzero(
        counts > 0 if share == 0 else counts >= share * walls.shape[1 if columns else 0]
    )


@pytest.mark.parametrize("shape", [(15, 15), (12, 10)])
def test_wall_rows_are_2_or_3_lines_with_1_to_3_short_gaps(shape):
    orientations = set()
    for seed in range(200):
        walls = row_walls(shape, np.random.default_rng(seed))
        columns, lines = lines_of(walls, 0)
        orientations.add(columns)
        across, along = shape if columns else shape[::-1]
        cells = walls if columns else walls.T  # [line, position along it]
        assert 2 <= len(lines) <= 3 and not cells[np.setdiff1d(np.arange(across), lines)].any()  # walls only on lines
        assert lines.min() >= 2 and lines.max() <= across - 3 and (np.diff(lines) >= 3).all()
        for line in lines:
            free = np.flatnonzero(~cells[line])
            runs = 1 + int((np.diff(free) > 1).sum())
            assert 1 <= len(free) <= 6 and runs <= 3  # 1-3 gaps of 1-2 cells, overlapping or not
        assert (row_walls(shape, np.random.default_rng(seed)) == walls).all()  # a function of the rng
    assert orientations == {True, False}


def test_row_episodes_are_the_share_after_the_mazes_and_the_others_keep_their_layouts():
    seeds = list(range(400))
    mazes = marl_nav.load_scenario("train", **RANDOM, maze_share=0.25)
    rows = mazes.with_overrides(rows_share=0.25)
    assert rows.generator.rows_share == 0.25
    a, b = mazes.initial_state(seeds), rows.initial_state(seeds)
    u = np.array([uniform(seed, MAZE_SALT) for seed in seeds])
    drawn = (u >= 0.25) & (u < 0.5)
    assert 0.2 < drawn.mean() < 0.3
    for i in range(len(seeds)):
        if drawn[i]:  # wall lines away from start and goal, reachable
            _, lines = lines_of(b.walls[i], 1 / 3)  # a line keeps >= 5 of its 15 cells past its gaps and the clearance
            assert len(lines) >= 2 and reachable(b.walls[i], tuple(b.robot[i]), tuple(b.goal[i]))
            assert not is_maze(b, i)
        else:  # the mazes and the random walls of the other episodes are the same, number for number
            assert (a.walls[i] == b.walls[i]).all() and (a.obstacles[i] == b.obstacles[i]).all()
        assert (a.robot[i] == b.robot[i]).all() and (a.goal[i] == b.goal[i]).all() and a.speed[i] == b.speed[i]
    every = marl_nav.load_scenario("train", rows_share=1.0).initial_state(seeds[:50])
    assert all(len(lines_of(w, 1 / 3)[1]) >= 2 for w in every.walls)


@pytest.mark.parametrize(
    "overrides",
    [{"rows_share": 1.5}, {"rows_share": -0.1}, {"rows_share": True}, {"maze_share": 0.5, "rows_share": 0.6}],
)
def test_a_rows_share_out_of_range_is_refused_in_one_line(overrides):
    with pytest.raises(
        ScenarioError,
        match=r"field 'generator.rows_share': must be a share in \[0, 1\] with maze_share \+ rows_share <= 1",
    ) as err:
        marl_nav.load_scenario("train", **overrides)
    assert "\n" not in str(err.value)
