"""The classical planners on hand-built states: A* shortest paths and blocking, DWA's prediction."""

import itertools
from collections import deque

import numpy as np
import pytest

import marl_nav
from marl_nav import core
from marl_nav.policies.astar import AStarPlanner, astar, reach_counts
from marl_nav.policies.dwa import DWAConfig, DWAPlanner
from marl_nav.policies.registry import make_planner, planner_names
from marl_nav.scenario import parse_scenario

OPEN_7 = "\n".join(["......G", *["......."] * 5, "S.o...."])


def scenario_of(picture: str, speed: int = 1, policy: str = "random_walk", **top):
    extra = "".join(f"{k} = {v}\n" for k, v in top.items())
    return parse_scenario(
        f'name = "hand"\n{extra}map = """\n{picture.strip()}\n"""\n[obstacles]\npolicy = "{policy}"\nspeed = {speed}\n'
    )


def placed(scenario, robot, obstacles) -> core.State:
    """The scenario's t = 0 state with the robot and obstacles moved by hand."""
    state = scenario.initial_state([0])
    state.robot[0] = robot
    state.obstacles[0] = np.asarray(obstacles, dtype=np.int64).reshape(-1, 2)
    return state


def bfs_length(walls: np.ndarray, start, goal) -> int | None:
    w, h = walls.shape
    dist = {tuple(start): 0}
    queue = deque([tuple(start)])
    while queue:
        x, y = queue.popleft()
        if (x, y) == tuple(goal):
            return dist[(x, y)]
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < w and 0 <= ny < h and not walls[nx, ny] and (nx, ny) not in dist:
                dist[(nx, ny)] = dist[(x, y)] + 1
                queue.append((nx, ny))
    return None


# ---------------------------------------------------------------------------------------------- A*


def test_astar_is_shortest_on_random_static_maps():
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(60):
        walls = rng.random((9, 7)) < 0.3
        start, goal = (0, 0), (8, 6)
        walls[start] = walls[goal] = False
        path = astar(walls, start, goal)
        expected = bfs_length(walls, start, goal)
        if expected is None:
            assert path is None
            continue
        checked += 1
        assert len(path) == expected
        cell = np.array(start)
        for action in path:  # a valid path: every cell on the grid and free
            cell = cell + core.ROBOT_DELTAS[action]
            assert 0 <= cell[0] < 9 and 0 <= cell[1] < 7 and not walls[tuple(cell)]
        assert tuple(cell) == goal
    assert checked > 20


def test_astar_planner_takes_the_shortest_route_on_a_static_map():
    scenario = scenario_of("....G\n.###.\n.#...\n.#.#.\nS....", max_steps=50)
    episode = marl_nav.run_episode(marl_nav.parallel_env(scenario), AStarPlanner(), 0)
    assert episode.outcome == "success"
    assert episode.steps == bfs_length(scenario.walls, scenario.start, scenario.goal) == 8


@pytest.mark.parametrize("speed", [1, 2, 3])
def test_reach_is_every_cell_the_core_can_move_an_obstacle_through(speed):
    scenario = scenario_of("..#..G\n.#..o.\n....#.\n......\nS.....", speed=speed)  # o next to G and walls
    params, state = scenario.params(), scenario.initial_state([0])
    seen = set()
    for moves in itertools.product(range(core.N_SUBMOVES), repeat=speed):
        trial = state.copy()
        trajectory = core.move_obstacles(params, trial, np.array(moves).reshape(1, 1, speed))
        seen |= {tuple(int(v) for v in cell) for cell in trajectory[0, :, 0]}
    counts = reach_counts(scenario.walls, scenario.goal, state.obstacles[0], speed)
    assert {tuple(c) for c in np.argwhere(counts > 0).tolist()} == seen
    assert counts.max() == 1


def test_astar_blocks_sensed_obstacles_and_their_next_cells():
    scenario = scenario_of(OPEN_7)
    planner = AStarPlanner()
    state = placed(scenario, (2, 3), [(4, 3)])  # the obstacle can reach (3, 3) this step
    planner.reset(scenario, state, 0)
    assert planner.act(None, state) != core.Action.RIGHT and not planner.last_fallback
    # at speed 2 an obstacle at (3, 4) can reach both (3, 3) and (2, 4): the robot detours
    fast = scenario.with_overrides(speed=2)
    state = placed(fast, (2, 3), [(3, 4)])
    planner.reset(fast, state, 0)
    assert planner.act(None, state) not in (core.Action.RIGHT, core.Action.UP) and not planner.last_fallback


def test_astar_senses_only_within_its_radius():
    scenario = scenario_of("#######G\nS....o..")  # one corridor along y = 0
    state = placed(scenario, (0, 0), [(5, 0)])  # 5 cells away, R = 3: not sensed
    near, full = AStarPlanner(), AStarPlanner(full_knowledge=True)
    for planner in (near, full):
        planner.reset(scenario, state, 0)
        assert planner.act(None, state) == core.Action.RIGHT
    assert not near.last_fallback and full.last_fallback  # full knowledge sees the corridor plugged
    state = placed(scenario, (2, 0), [(5, 0)])  # 3 cells away: sensed
    near.act(None, state)
    assert near.last_fallback


def test_astar_fallback_picks_a_safe_move_when_walled_off():
    # the only gap (3, 1) holds an obstacle: no path; both moves are safe and equally far, by
    # the static map, so the action order decides
    scenario = scenario_of("...#G\n..o..\nS..#.", policy="stationary")
    state = placed(scenario, (0, 0), [(3, 1)])
    planner = AStarPlanner(full_knowledge=True)
    planner.reset(scenario, state, 0)
    assert planner.act(None, state) == core.Action.RIGHT and planner.last_fallback
    state = placed(scenario, (1, 1), [(3, 1)])  # right (2, 1) is in the obstacle's reach
    assert planner.act(None, state) != core.Action.RIGHT and planner.last_fallback


# --------------------------------------------------------------------------------------------- DWA


def test_dwa_refuses_a_move_into_a_predicted_collision():
    scenario = scenario_of(OPEN_7)
    planner = DWAPlanner()
    first = placed(scenario, (2, 3), [(5, 3)])
    planner.reset(scenario, first, 0)
    planner.act(None, first)  # sees the obstacle at (5, 3)
    second = placed(scenario, (2, 3), [(4, 3)])  # it moved left: predicted at (3, 3) next step
    action = planner.act(None, second)
    by_action = {e.action: e for e in planner.last_evaluations}
    assert by_action[core.Action.RIGHT].collides
    assert action != core.Action.RIGHT
    # seen for the first time at the same cell (velocity 0) the move right is admissible
    fresh = DWAPlanner()
    fresh.reset(scenario, second, 0)
    fresh.act(None, second)
    assert not {e.action: e for e in fresh.last_evaluations}[core.Action.RIGHT].collides


def test_dwa_goes_for_the_goal_when_nothing_is_near():
    scenario = scenario_of(OPEN_7)
    state = placed(scenario, (2, 3), [(6, 0)])  # goal at (6, 6), obstacle out of range
    planner = DWAPlanner()
    planner.reset(scenario, state, 0)
    action = planner.act(None, state)
    assert action in (core.Action.RIGHT, core.Action.UP)
    scores = {e.action: e.score for e in planner.last_evaluations}
    assert scores[core.Action.LEFT] < scores[action] and scores[core.Action.DOWN] < scores[action]


def test_dwa_velocity_term_penalizes_stalling_at_a_wall():
    scenario = scenario_of("......G\n.......\n.#....o\nS......", policy="stationary")
    state = placed(scenario, (1, 0), [(6, 1)])
    planner = DWAPlanner()
    planner.reset(scenario, state, 0)
    planner.act(None, state)
    by_action = {e.action: e for e in planner.last_evaluations}
    assert set(by_action) == {core.Action.RIGHT, core.Action.LEFT}  # up: wall, down: off the grid
    assert by_action[core.Action.RIGHT].velocity == 1.0
    assert by_action[core.Action.LEFT].velocity == pytest.approx(1 / 3)  # one cell, then the border


def test_dwa_fallback_keeps_away_when_every_move_collides():
    scenario = scenario_of(".....G\n......\n......\n......\n.....o\nS...o.")
    planner = DWAPlanner()
    first = placed(scenario, (0, 0), [(1, 0), (0, 3)])
    planner.reset(scenario, first, 0)
    planner.act(None, first)
    second = placed(scenario, (0, 0), [(1, 0), (0, 2)])  # obstacle 1 comes down at (0, 1) next
    action = planner.act(None, second)
    assert all(e.collides for e in planner.last_evaluations)
    # right lands on obstacle 0's cell (distance 0); up is 1 from obstacle 1 and 2 from obstacle 0
    assert action == core.Action.UP


def test_dwa_config_is_validated():
    with pytest.raises(ValueError, match="heading must be one of euclidean, geodesic"):
        DWAConfig(heading="angle")
    with pytest.raises(ValueError, match="horizon must be an integer >= 1"):
        DWAConfig(horizon=0)
    with pytest.raises(ValueError, match="unknown setting"):
        make_planner("dwa", weight=1.0)


# ------------------------------------------------------------------------------------ all planners


@pytest.mark.parametrize("name", ["random", "astar", "dwa", "oracle"])
def test_planners_are_registered_and_deterministic(name):
    assert name in planner_names()
    env = marl_nav.parallel_env("C", speed=2)
    planner = make_planner(name)  # one instance: reset must clear what it remembers
    runs = [marl_nav.run_episode(env, planner, seed) for seed in (3, 4, 3)]
    runs.append(marl_nav.run_episode(env, make_planner(name), 3))
    assert runs[0].robot_path == runs[2].robot_path == runs[3].robot_path
    assert runs[0].outcome == runs[2].outcome == runs[3].outcome


def test_full_knowledge_and_radius_options():
    scenario = marl_nav.load_scenario("D")
    state = scenario.initial_state([0])
    for cls in (AStarPlanner, DWAPlanner):
        far = cls(sensing_radius=100.0)
        full = cls(full_knowledge=True)
        far.reset(scenario, state, 0)
        full.reset(scenario, state, 0)
        assert far.radius == 100.0 and full.radius == float("inf")
        with pytest.raises(ValueError, match="sensing_radius must be >= 0"):
            cls(sensing_radius=-1.0).reset(scenario, state, 0)


# ------------------------------------------------------------------------ wait and diagonal moves


def test_astar_waits_when_every_move_is_exposed():
    # walkers at (2, 0) and (0, 2) can step onto (1, 0) and (0, 1): both moves out of the corner
    # are exposed, the corner itself is not. With 4 actions the fallback must move; with wait it stays
    scenario = scenario_of("......G\n.......\n.......\n.......\no......\n.......\nS.o....")
    state = placed(scenario, (0, 0), [(2, 0), (0, 2)])
    planner = AStarPlanner()
    planner.reset(scenario, state, 0)
    assert planner.act(None, state) == core.Action.RIGHT and planner.last_fallback
    five = scenario.with_overrides(actions=5)
    planner.reset(five, state, 0)
    assert planner.act(None, state) == 4 and planner.last_fallback  # 4: wait


def test_astar_takes_the_diagonal_shortcut_in_the_open():
    scenario = scenario_of(OPEN_7.replace("S.o", "S.."), max_steps=50)  # no walker: (0, 0) to (6, 6)
    for actions, steps in ((4, 12), (5, 12), (8, 6), (9, 6)):
        episode = marl_nav.run_episode(marl_nav.parallel_env(scenario, actions=actions), AStarPlanner(), 0)
        assert (episode.outcome, episode.steps) == ("success", steps), actions
    planner = AStarPlanner()
    eight = scenario.with_overrides(actions=8)
    state = eight.initial_state([0])
    planner.reset(eight, state, 0)
    assert planner.act(None, state) == 4  # 4: up-right


def test_astar_does_not_cut_corners():
    # a wall at (1, 0) beside the start: up-right from (0, 0) passes it, which the core forbids
    scenario = scenario_of("....G\n.....\n.....\n.....\nS#...", max_steps=30).with_overrides(actions=8)
    state = scenario.initial_state([0])
    path = astar(state.walls[0], (0, 0), scenario.goal, *_moves(scenario))
    cell, params = (0, 0), scenario.params()
    for action in path:  # every move legal by the core's rule, ending on the goal
        cell, outcome = core.robot_move(params, scenario.walls, scenario.goal, cell, action)
        assert outcome in (core.Outcome.RUNNING, core.Outcome.SUCCESS)
    assert cell == scenario.goal and path[0] != 4
    assert len(path) == 5  # up to (0, 1), then 4 moves to (4, 4): one more than the open grid's 4
    episode = marl_nav.run_episode(marl_nav.parallel_env(scenario), AStarPlanner(), 0)
    assert (episode.outcome, episode.steps) == ("success", 5)


def _moves(scenario):
    from marl_nav.policies.reach import RobotMoves

    moves = RobotMoves.on(scenario.walls, scenario.actions)
    return moves.table, moves.diagonal


def test_dwa_waits_when_every_move_is_predicted_to_collide():
    scenario = scenario_of(".....G\n......\n......\n......\n.....o\nS...o.")
    for actions, expected in ((4, None), (5, 4)):
        sc = scenario.with_overrides(actions=actions)
        planner = DWAPlanner()
        first = placed(sc, (0, 0), [(3, 0), (0, 3)])
        planner.reset(sc, first, 0)
        planner.act(None, first)
        second = placed(sc, (0, 0), [(2, 0), (0, 2)])  # both come closer: predicted on (1, 0) and (0, 1)
        action = planner.act(None, second)
        by_action = {e.action: e for e in planner.last_evaluations}
        assert by_action[core.Action.RIGHT].collides and by_action[core.Action.UP].collides
        if expected is None:
            assert action in (core.Action.RIGHT, core.Action.UP)  # the fallback: every move collides
        else:
            assert not by_action[4].collides and by_action[4].velocity == 0.0 and action == expected


def test_dwa_moves_diagonally_in_the_open_and_never_past_a_corner():
    scenario = scenario_of(OPEN_7.replace("S.o", "S.."), max_steps=50, actions=8)
    state = scenario.initial_state([0])
    planner = DWAPlanner()
    planner.reset(scenario, state, 0)
    assert planner.act(None, state) == 4  # up-right: the most progress and speed
    assert {e.action for e in planner.last_evaluations} == {0, 2, 4}  # the rest leave the grid
    assert {e.action: e for e in planner.last_evaluations}[4].velocity == pytest.approx(1.0)
    walled = scenario_of("......G\n.......\n.......\n.......\n.......\n.......\nS#.....", max_steps=50, actions=8)
    state = walled.initial_state([0])
    planner.reset(walled, state, 0)
    planner.act(None, state)
    assert {e.action for e in planner.last_evaluations} == {2}  # right: the wall; up-right: past its corner
