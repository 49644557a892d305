"""The two reference planners on hand-built states: `astar-beams` (eq. 1's information) and `hindsight`."""

import dataclasses

import numpy as np
import pytest

import marl_nav
from marl_nav import core
from marl_nav.evaluation import eval_seeds, run_episodes
from marl_nav.policies.astar import AStarPlanner
from marl_nav.policies.astar_beams import AStarBeamsPlanner, beam_walkers
from marl_nav.policies.hindsight import HindsightPlanner
from marl_nav.policies.oracle import solve_all
from marl_nav.policies.reach import RobotMoves
from marl_nav.policies.registry import make_planner, planner_names
from marl_nav.scenario import load_scenario, parse_scenario

OPEN_7 = "\n".join(["......G", *["......."] * 5, "S......"])


def scenario_of(picture: str, speed: int = 1, policy: str = "random_walk", **top):
    extra = "".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}\n" for k, v in top.items())
    return parse_scenario(
        f'name = "hand"\n{extra}map = """\n{picture.strip()}\n"""\n[obstacles]\npolicy = "{policy}"\nspeed = {speed}\n'
    )


def placed(scenario, robot, obstacles) -> tuple[core.Params, core.State]:
    """The params and a t = 0 state of `scenario` with the robot and the walkers placed by hand."""
    obstacles = np.asarray(obstacles, dtype=np.int64).reshape(-1, 2)
    params = dataclasses.replace(scenario.params(), n_obstacles=len(obstacles))
    return params, core.make_state(params, scenario.walls[None], [scenario.goal], [robot], obstacles[None], [0])


def sensed(scenario, robot, obstacles) -> set[tuple[int, int]]:
    """The walkers `astar-beams` senses in that state, through the observation the core builds."""
    params, state = placed(scenario, robot, obstacles)
    observation, _ = core.observe(params, state, obstacles=False)
    cells = beam_walkers(observation[0], scenario.walls, robot, scenario.lidar_range, scenario.diagonals)
    return {tuple(c) for c in cells.tolist()}


def without_walkers(name: str, **overrides):
    """Map `name` with its dynamic obstacles removed (their cells become free), with `overrides`."""
    s = load_scenario(name)
    text = s.ascii().replace("o", ".")
    return parse_scenario(f'name = "{name}-empty"\nmax_steps = {s.max_steps}\nmap = """\n{text}\n"""\n').with_overrides(
        **overrides
    )


# ------------------------------------------------------------------------------------- astar-beams


def test_beams_sense_the_first_walker_within_r_minus_one():
    scenario = scenario_of(OPEN_7)  # R = 3
    assert sensed(scenario, (2, 3), [(4, 3)]) == {(4, 3)}  # right beam, 2 cells: reads 2/3
    assert sensed(scenario, (2, 3), [(3, 3)]) == {(3, 3)}  # adjacent: reads 1/3
    assert sensed(scenario, (2, 3), [(5, 3)]) == set()  # exactly R away reads 1, the same as nothing
    assert sensed(scenario, (2, 3), [(3, 3), (4, 3)]) == {(3, 3)}  # the second is behind the first
    assert sensed(scenario, (2, 3), [(2, 5), (2, 1), (0, 3)]) == {(2, 5), (2, 1), (0, 3)}  # up, down, left
    assert sensed(scenario, (2, 3), [(3, 4), (1, 2), (4, 5)]) == set()  # off the beams


def test_beams_do_not_see_through_walls_or_past_the_border():
    scenario = scenario_of("......G\n.......\n.......\n...#...\n.......\n.......\nS......")
    assert sensed(scenario, (2, 3), [(4, 3)]) == set()  # the wall at (3, 3) is the right beam's first hit
    assert sensed(scenario, (2, 3), [(2, 5)]) == {(2, 5)}
    assert sensed(scenario, (0, 0), [(2, 2)]) == set()  # the left and back beams read the border


def test_diagonal_sensing_adds_the_four_diagonal_cells():
    plain, diagonal = scenario_of(OPEN_7), scenario_of(OPEN_7, diagonals=True)
    walkers = [(3, 4), (1, 2), (1, 4), (3, 2), (4, 5)]
    assert sensed(plain, (2, 3), walkers) == set()
    assert sensed(diagonal, (2, 3), walkers) == {(3, 4), (1, 2), (1, 4), (3, 2)}  # (4, 5) is 2 cells off


def test_astar_beams_walks_where_a_hidden_walker_can_step_in():
    # the walker at (3, 4) is diagonal to the robot: astar (radius 3) blocks its reach (3, 3), so it
    # does not move right; astar-beams does not see it and takes the first move of its shortest path
    scenario = scenario_of(OPEN_7)
    params, state = placed(scenario, (2, 3), [(3, 4)])
    observation, _ = core.observe(params, state, obstacles=False)
    beams, radius = AStarBeamsPlanner(), AStarPlanner()
    for planner in (beams, radius):
        planner.reset(scenario, state, 0)
    assert beams.act(observation[0], state) == core.Action.RIGHT
    assert radius.act(observation[0], state) != core.Action.RIGHT
    seen = scenario_of(OPEN_7, diagonals=True)  # with the diagonal cells it sees the walker
    params, state = placed(seen, (2, 3), [(3, 4)])
    observation, _ = core.observe(params, state, obstacles=False)
    beams.reset(seen, state, 0)
    assert beams.act(observation[0], state) != core.Action.RIGHT


# ---------------------------------------------------------------------------------------- hindsight


@pytest.mark.parametrize("actions", [4, 5, 8, 9])
@pytest.mark.parametrize("name", ["A", "B", "C", "D"])
def test_hindsight_equals_the_oracle_without_walkers(name, actions):
    shortest = int(RobotMoves.on(load_scenario(name).walls, actions).distances(load_scenario(name).goal)[0, 0])
    for max_steps in (200, shortest - 1):  # one step short of the static path: both time out
        scenario = without_walkers(name, max_steps=max_steps, actions=actions)
        seeds = [0, 1]
        oracle = solve_all(scenario, seeds)
        episodes = run_episodes(scenario, HindsightPlanner(samples=4), seeds)
        assert [s.outcome for s in oracle] == [core.Outcome(o) for o in episodes.outcome]
        assert [s.steps or max_steps for s in oracle] == episodes.steps.tolist()
    assert oracle[0].steps is None and solve_all(without_walkers(name, actions=actions), [0])[0].steps == shortest


@pytest.mark.parametrize("actions", [4, 9])
@pytest.mark.parametrize("name", ["C", "D"])
def test_hindsight_equals_the_oracle_with_walkers_standing_still(name, actions):
    # stationary walkers: every sampled future is the true one, so each step's choice is optimal
    scenario = load_scenario(name, obstacle_policy="stationary", actions=actions)
    seeds = [0]
    episodes = run_episodes(scenario, HindsightPlanner(samples=2), seeds)
    assert episodes.steps.tolist() == [s.steps for s in solve_all(scenario, seeds)]
    assert (episodes.outcome == core.Outcome.SUCCESS).all()


def test_hindsight_on_randomized_tasks():
    # random start and goal without walkers: the oracle's shortest path, as on a fixed map
    scenario = load_scenario("train", random_start_goal=True, n_obstacles=0)
    seeds = [0, 1, 2]
    episodes = run_episodes(scenario, HindsightPlanner(samples=2), seeds)
    assert episodes.steps.tolist() == [s.steps for s in solve_all(scenario, seeds)]
    # walker counts and speeds drawn per episode (absent walkers, mixed k in its sampled futures)
    scenario = load_scenario("train", random_start_goal=True, n_obstacles=[0, 4], speed=[1, 3])
    hindsight = run_episodes(scenario, HindsightPlanner(samples=8), seeds)
    random = run_episodes(scenario, make_planner("random"), seeds)
    assert (hindsight.outcome == core.Outcome.SUCCESS).sum() >= (random.outcome == core.Outcome.SUCCESS).sum()


def test_hindsight_is_never_below_random_and_is_reproducible():
    scenario = load_scenario("C", speed=2)
    seeds = eval_seeds(12)
    hindsight = run_episodes(scenario, HindsightPlanner(samples=16), seeds)
    random = run_episodes(scenario, make_planner("random"), seeds)
    assert (hindsight.outcome == core.Outcome.SUCCESS).sum() >= (random.outcome == core.Outcome.SUCCESS).sum()
    assert (hindsight.outcome == core.Outcome.SUCCESS).mean() >= 0.5
    again = run_episodes(scenario, HindsightPlanner(samples=16), seeds[::-1])  # a fresh planner, other order
    assert again.steps[::-1].tolist() == hindsight.steps.tolist()
    assert again.outcome[::-1].tolist() == hindsight.outcome.tolist()


def test_hindsight_keeps_out_of_a_walkers_reach_by_its_model():
    # the random walker at (2, 0) steps left onto (1, 0) with probability 1/4; up (0, 1) is out of
    # its reach, and both moves start a shortest path (8 moves) to the goal
    scenario = scenario_of("......G\n.......\nS.o....")
    state = scenario.initial_state([5])
    planner = HindsightPlanner(samples=64)
    planner.reset(scenario, state, 5)
    action = planner.act(None, state)
    wins, survived = planner.last_scores.wins, planner.last_scores.survived
    assert action == core.Action.UP
    assert wins[core.Action.LEFT] == wins[core.Action.DOWN] == 0  # off the grid: dead in every future
    assert survived[core.Action.LEFT] == survived[core.Action.DOWN] == 0
    assert 32 < wins[core.Action.RIGHT] < wins[core.Action.UP] == 64  # about 3/4 of the futures: 48
    # the same walker standing still: moving right (onto the corridor under it) is safe too
    still = scenario.with_overrides(obstacle_policy="stationary")
    planner.reset(still, state, 5)
    assert planner.act(None, state) == core.Action.RIGHT  # a tie broken by the action order
    assert planner.last_scores.wins.tolist() == [64, 0, 64, 0]


def test_hindsight_waits_when_every_move_is_exposed():
    # random walkers at (0, 2) and (2, 0) can each step onto two of the robot's four neighbours;
    # its own cell (1, 1) is two sub-moves from both
    scenario = scenario_of("......G\n.......\n.......\n.......\no......\n.......\nS.o....", actions=5)
    _, state = placed(scenario, (1, 1), [(0, 2), (2, 0)])
    planner = HindsightPlanner(samples=64)
    planner.reset(scenario, state, 3)
    assert planner.act(None, state) == 4  # 4: wait
    wins = planner.last_scores.wins
    assert wins[4] == 64 and wins[:4].max() < 64


def test_the_end_reading_credits_every_future_the_swept_one_does():
    # at speed 2 the walker at (2, 0) may pass (1, 0) in mid-step: a collision when swept, not at the end
    swept = scenario_of("......G\n.......\n.......\n.......\n.......\n.......\nS.o....", speed=2)
    end = swept.with_overrides(collision="end")
    scores = {}
    for scenario in (swept, end):
        planner = HindsightPlanner(samples=64)
        state = scenario.initial_state([11])
        planner.reset(scenario, state, 11)  # the same seed: the same sampled futures
        planner.act(None, state)
        scores[scenario.collision] = planner.last_scores.wins
    assert (scores["end"] >= scores["swept"]).all()  # the end reading checks a subset of the instants
    assert scores["end"][core.Action.RIGHT] > scores["swept"][core.Action.RIGHT]


def test_hindsight_refuses_robot_dependent_walkers_and_bad_settings():
    scenario = load_scenario("A", obstacle_policy="chase")
    with pytest.raises(ValueError, match="hindsight: obstacle policy 'chase' depends on the robot"):
        marl_nav.run_episode(marl_nav.parallel_env(scenario), HindsightPlanner(), 0)
    blocking = load_scenario("A", collision="enter")
    with pytest.raises(ValueError, match="hindsight: collision reading 'enter' lets the robot block"):
        marl_nav.run_episode(marl_nav.parallel_env(blocking), HindsightPlanner(), 0)
    with pytest.raises(ValueError, match="samples must be an integer >= 1"):
        HindsightPlanner(samples=0)
    with pytest.raises(ValueError, match="slack must be an integer >= 0 or None"):
        make_planner("hindsight", slack=-1)
    assert {"astar-beams", "hindsight"} <= set(planner_names())
