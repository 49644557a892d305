"""The robust preset: its values, a tiny-budget run that learns, the `robust` planner and its layout check."""

from dataclasses import replace

import numpy as np
import pytest

from marl_nav.core import Outcome
from marl_nav.evaluation import cell_specs, evaluate, run_episodes
from marl_nav.models import DuelingQNet, load_model
from marl_nav.policies import RandomPlanner
from marl_nav.policies.registry import make_planner
from marl_nav.policies.robust import RobustPlanner
from marl_nav.rl.config import PRESETS, TrainConfig, preset
from marl_nav.rl.train import train
from marl_nav.scenario import load_scenario

# 6 x 6 with a wall between start and goal and one random walker: the goal field shows the way
# round the wall; random moves (5 actions, 20 steps) almost never get there.
ROOM = '''
name = "robust-room"
description = "6 x 6, a wall across the direct route, one random walker, for the robust preset's tests."
max_steps = 20
lidar_range = 2
map = """
.....G
......
.####.
......
..o...
S.....
"""
[obstacles]
policy = "random_walk"
speed = 1
'''


@pytest.fixture(scope="module")
def room(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("scenario") / "robust-room.toml"
    path.write_text(ROOM)
    return str(path)


def tiny(room: str, **changes) -> TrainConfig:
    """The robust preset at a budget of seconds: the same parts, small sizes."""
    values = dict(
        scenario=room,
        scenario_overrides={},
        hidden=(64, 64),
        num_envs=8,
        buffer_size=4000,
        batch_size=32,
        learning_starts=200,
        updates_per_step=0.5,
        target_update=50,
        eps_frames=1500,
        max_env_steps=2000,
        max_steps=20,
        select_every=0,
        eval_episodes=0,
        compile=False,  # compiling costs more than it saves at this budget
    )
    return preset("robust", **(values | changes))


@pytest.fixture(scope="module")
def run(room, tmp_path_factory):
    out = tmp_path_factory.mktemp("robust-run")
    train(tiny(room), out, progress=False)
    return out


def test_robust_preset_senses_the_local_map_and_waits():
    cfg = preset("robust")
    assert set(PRESETS["robust"]) <= set(TrainConfig.__dataclass_fields__)
    assert cfg.observation == "local" and cfg.observe_goal_field and cfg.observe_speed and cfg.actions == 5
    assert cfg.loop == "collector" and cfg.num_envs > 1 and cfg.max_env_steps > 0
    assert cfg.target != "none" and cfg.double_dqn and cfg.n_step > 1 and cfg.prioritized


def test_robust_preset_trains_on_randomized_tasks_and_evaluates_on_the_test_maps():
    from marl_nav.rl import factories as F

    cfg = preset("robust")
    task = F.make_scenario(cfg)  # train: start and goal, walker count and speed drawn per episode
    assert task.speed_range == (1, 6) and task.n_obstacles == 10
    state = task.initial_state(list(range(20)))
    assert len({tuple(g) for g in state.goal.tolist()}) > 1 and len(set(state.speed.tolist())) > 1
    for name in cfg.eval_scenarios:  # a fixed map keeps its start, goal and walkers, and its layout
        test_map = F.make_scenario(cfg, name)
        assert test_map.observation == "local" and test_map.actions == 5
        assert test_map.n_obstacles == load_scenario(name).n_obstacles


def test_tiny_robust_training_learns(room, run):
    net = load_model(run / "model.pt")
    assert isinstance(net, DuelingQNet) == preset("robust").dueling
    planner = RobustPlanner(run)
    scenario = load_scenario(room, **planner.scenario_overrides)
    seeds = np.arange(1000, 1100)
    learned = np.mean(run_episodes(scenario, planner, seeds).outcome == Outcome.SUCCESS)
    random = np.mean(run_episodes(scenario, RandomPlanner(), seeds).outcome == Outcome.SUCCESS)
    assert random < 0.1
    assert learned >= 0.8, (learned, random)


def test_tiny_robust_training_is_reproducible(room, run, tmp_path):
    train(replace(tiny(room), max_env_steps=600), tmp_path, progress=False)
    longer = (run / "log.csv").read_text().splitlines()
    shorter = (tmp_path / "log.csv").read_text().splitlines()
    assert len(shorter) > 20 and longer[: len(shorter) - 1] == shorter[:-1]


def test_robust_planner_refuses_another_layout_in_one_line(room, run):
    planner = make_planner("robust", checkpoint=str(run))
    assert planner.scenario_overrides == {
        "observation": "local",
        "actions": 5,
        "sensing_radius": preset("robust").sensing_radius or 2,  # the run's R (0: the map's LiDAR range, 2)
        "observe_speed": True,
        "observe_goal_field": True,
        "observe_forecast": False,
    }
    for overrides in ({}, {"observation": "local", "actions": 5}, planner.scenario_overrides | {"actions": 4}):
        scenario = load_scenario(room, **overrides)
        with pytest.raises(ValueError) as err:
            planner.reset(scenario, scenario.initial_state([0]), 0)
        message = str(err.value)
        assert "\n" not in message and "trained on observation local" in message and str(run) in message
    own = load_scenario(room, **planner.scenario_overrides)
    planner.reset(own, own.initial_state([0]), 0)  # its own layout: accepted


def test_the_harness_gives_the_robust_planner_its_layout(room, run):
    specs = cell_specs([room], ["robust", "astar"], planner_kwargs={"robust": {"checkpoint": str(run)}})
    robust, astar = specs
    assert robust.scenario.observation == "local" and robust.scenario.actions == 5
    assert astar.scenario.observation == "paper" and astar.scenario.actions == 4  # the map's own
    cells = evaluate(specs, episodes=10, workers=1, progress=False)
    assert all(len(c.episodes.outcome) == 10 for c in cells)


def test_robust_planner_without_a_run_config_is_one_line(tmp_path, run):
    (tmp_path / "model.pt").write_bytes((run / "model.pt").read_bytes())
    with pytest.raises(FileNotFoundError) as err:
        RobustPlanner(tmp_path)
    assert "config.json" in str(err.value) and "\n" not in str(err.value)
