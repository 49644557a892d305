"""The hindsight-optimal oracle against brute force through `core.step`, and as a bound on planners."""

import numpy as np
import pytest

import marl_nav
from marl_nav import core
from marl_nav.policies import RandomPlanner, Stationary, obstacle_policy
from marl_nav.policies.astar import AStarPlanner
from marl_nav.policies.dwa import DWAPlanner
from marl_nav.policies.oracle import OraclePlanner, solve, solve_all
from marl_nav.scenario import parse_scenario


def tiny(
    picture: str,
    speed: int = 1,
    max_steps: int = 12,
    policy: str = "random_walk",
    actions: int = 4,
    collision: str = "swept",
):
    return parse_scenario(
        f'name = "tiny"\nmax_steps = {max_steps}\nactions = {actions}\ncollision = "{collision}"\n'
        f'map = """\n{picture.strip()}\n"""\n[obstacles]\npolicy = "{policy}"\nspeed = {speed}\n'
    )


def step_copy(scenario, state: core.State, action: int) -> tuple[core.State, core.Outcome]:
    """One core step of a copy of `state`, the obstacles driven by the scenario's policy."""
    params = scenario.params()
    state = state.copy()
    _, obstacle_obs = core.observe(params, state)
    result = core.step(params, state, np.array([action]), obstacle_policy(scenario.obstacle_policy)(obstacle_obs))
    return state, core.Outcome(int(result.outcome[0]))


def brute_force_bfs(scenario, seed: int) -> tuple[int | None, bool]:
    """(fewest steps to success or None, whether some action sequence survives to a timeout).

    A breadth-first search over robot cells and time, every transition made by `core.step` on a
    copy of the state; (cell, t) is the whole search state since the obstacles' future is fixed.
    """
    frontier = {tuple(scenario.start): scenario.initial_state([seed])}
    timeout = False
    for t in range(scenario.max_steps):
        nxt = {}
        for state in frontier.values():
            for action in range(scenario.actions):
                new, outcome = step_copy(scenario, state, action)
                if outcome == core.Outcome.SUCCESS:
                    return t + 1, False
                if outcome == core.Outcome.TIMEOUT:
                    timeout = True
                elif outcome == core.Outcome.RUNNING:
                    nxt.setdefault(tuple(int(v) for v in new.robot[0]), new)
        frontier = nxt
    return None, timeout


def exhaustive(scenario, seed: int) -> int | None:
    """Fewest steps to success over every action sequence of length <= max_steps (no merging)."""
    best = None

    def search(state, depth):
        nonlocal best
        if best is not None and depth + 1 >= best:
            return
        for action in range(scenario.actions):
            new, outcome = step_copy(scenario, state, action)
            if outcome == core.Outcome.SUCCESS:
                best = depth + 1
                return
            if outcome == core.Outcome.RUNNING:
                search(new, depth + 1)

    search(scenario.initial_state([seed]), 0)
    return best


TINY_MAPS = {
    "open_one": "...G\n....\n.o..\nS...",
    "wall_two": "..oG\n.#..\n.#o.\nS...",
    "crowded": ".o.G\n.#..\no...\nS.#.",
}


@pytest.mark.parametrize("speed", [1, 2])
@pytest.mark.parametrize("name", sorted(TINY_MAPS))
def test_oracle_equals_brute_force_on_tiny_maps(name, speed):
    scenario = tiny(TINY_MAPS[name], speed=speed)
    outcomes = set()
    for seed in range(8):
        steps, path = solve(scenario, seed)
        expected, survives = brute_force_bfs(scenario, seed)
        assert steps == expected, (name, speed, seed)
        if steps is None:
            outcomes.add("none")
            solution = solve_all(scenario, [seed])[0]
            assert (solution.outcome == core.Outcome.TIMEOUT) == survives
        else:
            outcomes.add("success")
            assert path[0] == scenario.start and path[-1] == scenario.goal and len(path) == steps + 1
    assert "success" in outcomes


@pytest.mark.parametrize(
    ("actions", "collision", "speed"),
    [(4, "end", 1), (4, "end", 3), (5, "swept", 2), (5, "end", 3), (8, "swept", 1), (8, "end", 2), (9, "swept", 3)],
)
def test_oracle_equals_brute_force_with_other_actions_and_readings(actions, collision, speed):
    # the crowded map has walls whose corners a diagonal move may not cut
    found = set()
    for name in ("wall_two", "crowded"):
        scenario = tiny(TINY_MAPS[name], speed=speed, actions=actions, collision=collision)
        for seed in range(6):
            solution = solve_all(scenario, [seed])[0]
            expected, survives = brute_force_bfs(scenario, seed)
            assert solution.steps == expected, (name, seed)
            if expected is None:
                assert (solution.outcome == core.Outcome.TIMEOUT) == survives
            found.add(solution.outcome)
            # the plan replays through the env to exactly what the oracle said
            episode = marl_nav.run_episode(marl_nav.parallel_env(scenario), OraclePlanner(), seed)
            assert episode.outcome == solution.outcome.name.lower(), (name, seed)
            assert episode.steps == len(solution.actions)
    assert core.Outcome.SUCCESS in found


def test_the_end_reading_is_never_harder_than_swept():
    # "end" checks a subset of the sub-steps "swept" checks: the optimum can only shrink, and at
    # speed 3 some walkers cross the optimal route mid-step, which only "swept" counts
    better = 0
    for seed in range(6):
        swept = solve(tiny(TINY_MAPS["crowded"], speed=3, collision="swept"), seed)[0]
        end = solve(tiny(TINY_MAPS["crowded"], speed=3, collision="end"), seed)[0]
        assert end is not None or swept is None
        assert swept is None or end <= swept
        better += swept is None and end is not None or (swept is not None and end < swept)
    assert better >= 2


def test_refuses_the_enter_reading():
    scenario = tiny(TINY_MAPS["open_one"], collision="enter")
    with pytest.raises(ValueError, match="oracle: collision reading 'enter' lets the robot block the obstacles"):
        solve(scenario, 0)
    with pytest.raises(ValueError, match="allowed: swept, end"):
        marl_nav.run_episode(marl_nav.parallel_env(scenario), OraclePlanner(), 0)


def test_wait_and_diagonals_never_make_the_oracle_slower():
    # each larger action set contains the smaller ones, so the optimum can only shrink
    for seed in range(6):
        steps = {n: solve(tiny(TINY_MAPS["wall_two"], speed=2, actions=n), seed)[0] for n in (4, 5, 8, 9)}
        big = 10**6
        as_int = {n: big if v is None else v for n, v in steps.items()}
        assert as_int[9] <= min(as_int[5], as_int[8]) and max(as_int[5], as_int[8]) <= as_int[4], steps


def test_oracle_equals_exhaustive_search():
    scenario = tiny("..G\no..\nS..", speed=2, max_steps=6)
    results = [solve(scenario, seed)[0] for seed in range(6)]
    assert results == [exhaustive(scenario, seed) for seed in range(6)]
    assert any(r is not None for r in results)


@pytest.mark.parametrize(
    ("picture", "outcome", "survives", "episode_steps"),
    [
        # a stationary obstacle plugs the only corridor: the robot can survive but never arrive
        ("S.o.G\n##.##", core.Outcome.TIMEOUT, True, 10),
        # both moves from the corner lead onto a stationary obstacle; the other two leave the grid
        ("So.\no.G", core.Outcome.COLLISION_DYNAMIC, False, 1),
    ],
)
def test_no_path_cases(picture, outcome, survives, episode_steps):
    scenario = tiny(picture, max_steps=10, policy="stationary")
    solution = solve_all(scenario, [0])[0]
    assert solution.steps is None and solution.outcome == outcome
    assert brute_force_bfs(scenario, 0) == (None, survives)
    episode = marl_nav.run_episode(marl_nav.parallel_env(scenario), OraclePlanner(), 0)
    assert episode.outcome == outcome.name.lower() and episode.steps == episode_steps


def test_no_path_when_max_steps_too_short():
    scenario = tiny(TINY_MAPS["open_one"], max_steps=5)  # the goal is 6 moves away
    assert all(solve(scenario, seed)[0] is None for seed in range(3))
    assert all(brute_force_bfs(scenario, seed)[0] is None for seed in range(3))
    # reaching the goal on the last allowed step is a success, as in the core
    scenario = tiny(TINY_MAPS["open_one"], max_steps=6)
    results = [solve(scenario, seed)[0] for seed in range(6)]
    assert results == [brute_force_bfs(scenario, seed)[0] for seed in range(6)]
    assert 6 in results


@pytest.mark.parametrize("name", ["A", "B", "C", "D"])
def test_replayed_path_succeeds_in_exactly_that_many_steps(name):
    scenario = marl_nav.load_scenario(name, speed=2)
    env = marl_nav.parallel_env(scenario)
    seeds = list(range(100, 104))
    for seed, solution in zip(seeds, solve_all(scenario, seeds), strict=True):
        episode = marl_nav.run_episode(env, OraclePlanner(), seed)
        assert episode.outcome == solution.outcome.name.lower()
        if solution.steps is not None:
            assert episode.outcome == "success" and episode.steps == solution.steps
            assert episode.robot_path == solution.path


@pytest.mark.parametrize(("name", "speed"), [("A", 1), ("B", 1), ("C", 1), ("D", 1), ("D", 3)])
def test_oracle_bounds_every_planner(name, speed):
    scenario = marl_nav.load_scenario(name, speed=speed)
    env = marl_nav.parallel_env(scenario)
    seeds = list(range(200, 205))
    solutions = solve_all(scenario, seeds)
    for planner in (RandomPlanner(), AStarPlanner(), DWAPlanner()):
        for seed, solution in zip(seeds, solutions, strict=True):
            episode = marl_nav.run_episode(env, planner, seed)
            if episode.outcome == "success":
                assert solution.steps is not None and solution.steps <= episode.steps, (planner.name, seed)


def test_batched_solve_equals_one_by_one():
    scenario = marl_nav.load_scenario("C", speed=3)
    seeds = [5, 6, 7, 8]
    batched = solve_all(scenario, seeds)
    for seed, solution in zip(seeds, batched, strict=True):
        assert solve(scenario, seed) == (solution.steps, solution.path)
    chunked = solve_all(scenario, seeds, chunk=3)
    assert [(s.steps, s.path) for s in chunked] == [(s.steps, s.path) for s in batched]


def test_generated_layouts_are_solved_per_seed():
    scenario = marl_nav.load_scenario("train")
    for seed, solution in zip([1, 2], solve_all(scenario, [1, 2]), strict=True):
        walls = scenario.initial_state([seed]).walls[0]
        assert not any(walls[x, y] for x, y in solution.path[:-1])


def test_replay_detects_obstacles_driven_by_another_policy():
    # an instance drives the env's walkers as given (a name would become the scenario's field, which
    # the oracle then solves with); the scenario says random_walk
    env = marl_nav.parallel_env("A", obstacle_policy=Stationary())
    with pytest.raises(RuntimeError, match="obstacles are not where the solved episode has them"):
        marl_nav.run_episode(env, OraclePlanner(), 0)


def test_refuses_robot_dependent_obstacles():
    scenario = marl_nav.load_scenario("A", obstacle_policy="chase")
    with pytest.raises(ValueError, match="'chase' depends on the robot"):
        solve(scenario, 0)
    with pytest.raises(ValueError, match="allowed: random_walk, stationary"):
        marl_nav.run_episode(marl_nav.parallel_env(scenario), OraclePlanner(), 0)


def test_without_obstacles_the_oracle_is_the_shortest_static_path():
    scenario = tiny("...G\n.##.\n.#..\nS...", max_steps=20)  # K = 0; shortest path: 6 moves
    assert exhaustive(scenario, 0) == 6 == solve(scenario, 0)[0]
