"""The default robot is the paper's: stored episodes replay bit for bit.

`tests/data/default_episodes.npz` holds episodes recorded before the world gained its options
(wait and diagonal moves, local observations, sensor noise, collision readings): per map (A-D,
train), per seed, and per robot driver (a fixed action sequence, a seeded walk over the legal moves, and the A*
planner), every
step's robot and obstacle observations, reward, outcome, robot cell and obstacle cells. Played
again with the default options, through the PettingZoo env, every array must be equal.

Re-record (only if a change of the default robot is intended, and say so in the commit):
`python tests/test_default_robot.py`.
"""

from pathlib import Path

import numpy as np
import pytest

import marl_nav
from marl_nav import core
from marl_nav.policies.astar import AStarPlanner

FIXTURE = Path(__file__).parent / "data" / "default_episodes.npz"
MAPS = ("A", "B", "C", "D", "train")
SEEDS = (0, 7, 1_000_000)
DRIVERS = ("scripted", "wander", "astar")
SPEEDS = {"B": 3}
LEGAL = (
    core.Outcome.RUNNING,
    core.Outcome.SUCCESS,
)  # moves that stay on the grid and out of walls  # one map also at speed 3, so sub-move trajectories are covered


def record(scenario: str, seed: int, driver: str) -> dict[str, np.ndarray]:
    """One episode of the default robot, every step's observations, rewards, outcome and cells."""
    env = marl_nav.parallel_env(scenario, speed=SPEEDS.get(scenario, 1))
    obs, _ = env.reset(seed=seed)
    planner = AStarPlanner() if driver == "astar" else None
    if planner is not None:
        planner.reset(env.scenario, env.sim.state, seed)
    # mostly right and up, so scripted episodes run long enough to meet the walkers
    script = np.random.default_rng([seed, 99]).choice(4, size=env.scenario.max_steps, p=[0.4, 0.1, 0.4, 0.1])
    wander = np.random.default_rng([seed, 98])
    rows = {"robot_obs": [], "obstacle_obs": [], "robot": [], "obstacles": [], "reward": [], "outcome": []}

    def keep(obs):
        rows["robot_obs"].append(obs["robot"])
        rows["obstacle_obs"].append(np.stack([obs[a] for a in env.obstacle_names]))
        rows["robot"].append(env.sim.state.robot[0].copy())
        rows["obstacles"].append(env.sim.state.obstacles[0].copy())

    keep(obs)
    t = 0
    while env.agents:
        if driver == "astar":
            action = planner.act(obs["robot"], env.sim.state)
        elif driver == "wander":  # uniform over the moves that stay on the grid and out of walls
            state, params = env.sim.state, env.sim.params
            moves = [
                a
                for a in range(4)
                if core.robot_move(params, state.walls[0], state.goal[0], state.robot[0], a)[1] in LEGAL
            ]
            action = moves[int(wander.integers(len(moves)))]
        else:
            action = int(script[t])
        obs, rewards, _, _, infos = env.step({"robot": action})
        keep(obs)
        rows["reward"].append(rewards["robot"])
        rows["outcome"].append(int(infos["robot"]["outcome"]))
        t += 1
    return {k: np.asarray(v) for k, v in rows.items()}


def _name(scenario, seed, driver, field):
    return f"{scenario}/{seed}/{driver}/{field}"


CASES = [(m, s, d) for m in MAPS for s in SEEDS for d in DRIVERS]


@pytest.fixture(scope="module")
def stored():
    with np.load(FIXTURE) as data:
        return dict(data)


@pytest.mark.parametrize(("scenario", "seed", "driver"), CASES)
def test_default_robot_replays_the_stored_episode(stored, scenario, seed, driver):
    episode = record(scenario, seed, driver)
    for field, value in episode.items():
        expected = stored[_name(scenario, seed, driver, field)]
        assert value.dtype == expected.dtype and value.shape == expected.shape, field
        assert np.array_equal(value, expected), (scenario, seed, driver, field)


def test_the_fixture_covers_every_ending():
    with np.load(FIXTURE) as data:
        ends = {int(data[_name(*case, "outcome")][-1]) for case in CASES}
    assert {1, 2, 3, 4} <= ends  # success and each kind of collision


if __name__ == "__main__":
    arrays = {_name(*case, field): value for case in CASES for field, value in record(*case).items()}
    np.savez_compressed(FIXTURE, **arrays)
    print(f"wrote {FIXTURE} ({len(CASES)} episodes)")
