"""The world's options (docs/env-spec.md) in every view, under the ecosystem's checkers.

Each option is a scenario field, an override of `parallel_env`, `robot_env` and `NavEnv`, and a
flag of the commands that take a scenario; here each runs through PettingZoo's
`parallel_api_test` and `parallel_seed_test`, Gymnasium's `check_env` and TorchRL's
`check_env_specs` (native and through `PettingZooWrapper`), warnings as errors.
"""

import pytest
import torch
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import marl_nav
from marl_nav import cli, core
from marl_nav.core import Outcome
from marl_nav.rl import NavEnv
from marl_nav.scenario import parse_scenario

pytestmark = pytest.mark.filterwarnings("error")

# (scenario, overrides): each option alone, and a few combinations
OPTIONS = [
    ("A", {"actions": 5}),
    ("B", {"actions": 8}),
    ("C", {"actions": 9, "collision": "end"}),
    ("D", {"collision": "enter", "speed": 2}),
    ("train", {"actions": 5, "collision": "enter"}),
    ("A", {"observation": "local"}),
    ("C", {"observation": "local", "sensing_radius": 2, "observe_speed": True, "observe_goal_field": True}),
    ("train", {"observation": "local", "map_noise": 0.1, "actions": 9, "speed": 2}),
    ("B", {"lidar_noise": 0.2, "collision": "end"}),
    ("D", {"observation": "diagonals", "lidar_noise": 0.5, "actions": 8}),
    # randomized tasks: start and goal, walker count and speed drawn per episode
    ("train", {"speed": [1, 6], "n_obstacles": [2, 8], "random_start_goal": True}),
    ("train", {"random_start_goal": True, "min_start_goal_distance": 20, "actions": 9}),
    ("train", {"n_obstacles": [0, 3], "observation": "local", "observe_speed": True, "speed": [1, 3]}),
    ("B", {"speed": [2, 4], "collision": "end"}),
    ("train", {"speed": [1, 6], "speed_weights": [5, 1, 1, 1, 1, 1], "observation": "local", "observe_speed": True}),
    ("train", {"maze_share": 0.5, "random_start_goal": True, "observation": "local", "observe_goal_field": True}),
    ("train", {"maze_share": 0.25, "rows_share": 0.5, "random_start_goal": True, "observation": "local"}),
    ("B", {"observation": "local", "observe_forecast": True, "speed": [1, 6], "actions": 5}),
]
IDS = [f"{s}-" + "-".join(f"{k}={v}" for k, v in o.items()) for s, o in OPTIONS]


def seeded_env(scenario, seed=0, **overrides):
    env = marl_nav.parallel_env(scenario, **overrides)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    return env


@pytest.mark.parametrize(("scenario", "overrides"), OPTIONS, ids=IDS)
def test_pettingzoo_checkers(scenario, overrides):
    parallel_api_test(seeded_env(scenario, **overrides), num_cycles=100)
    parallel_seed_test(lambda: seeded_env(scenario, **overrides), num_cycles=100)


@pytest.mark.parametrize(("scenario", "overrides"), OPTIONS, ids=IDS)
def test_gymnasium_and_torchrl_checkers(scenario, overrides):
    env = marl_nav.robot_env(scenario, **overrides)
    assert env.action_space.n == overrides.get("actions", 4)
    check_env(env, skip_render_check=True)
    native = NavEnv(scenario, batch_size=[2], seed=0, **overrides)
    check_env_specs(native, seed=0)
    wrapper = PettingZooWrapper(marl_nav.parallel_env(scenario, **overrides))
    check_env_specs(wrapper, seed=0)
    n = overrides.get("actions", 4)
    assert (
        native.full_action_spec["robot", "action"].space.n == n == wrapper.full_action_spec["robot", "action"].space.n
    )
    obs = native.full_observation_spec["robot", "observation"]
    wrapped_obs = wrapper.full_observation_spec["robot", "observation"]
    assert obs.shape[-2:] == wrapped_obs.shape == (1, env.observation_space.shape[0])
    if overrides.get("observation") == "local":  # the window and features keys, for a CNN
        params = native.params
        side, c = core.window_side(params), len(core.local_channels(params))
        assert native.full_observation_spec["robot", "window"].shape == (2, 1, c, side, side)
        td = native.reset()
        flat = td["robot", "observation"]
        assert torch.equal(td["robot", "window"].flatten(-3), flat[..., : c * side * side])
        assert torch.equal(td["robot", "features"], flat[..., c * side * side :])


def test_the_scenario_file_fields():
    text = 'name = "t"\nactions = 9\ncollision = "end"\nmap = """\nS..\n..G\n"""\n'
    scenario = parse_scenario(text)
    assert (scenario.actions, scenario.collision) == (9, "end")
    assert (scenario.params().actions, scenario.params().collision) == (9, "end")
    assert marl_nav.parallel_env(scenario).action_space("robot").n == 9
    with pytest.raises(marl_nav.ScenarioError, match=r"^<memory>: field 'actions': must be 4 \(paper"):
        parse_scenario(text.replace("actions = 9", "actions = 3"))
    with pytest.raises(marl_nav.ScenarioError, match=r"^<memory>: field 'collision': must be a string, got 1$"):
        parse_scenario(text.replace('collision = "end"', "collision = 1"))
    with pytest.raises(marl_nav.ScenarioError, match="field 'collision': must be one of 'swept', 'end', 'enter'"):
        parse_scenario(text.replace('"end"', '"late"'))


def test_the_observation_fields_and_the_diagonals_alias():
    base = 'name = "t"\nmap = """\nS..\n..G\n"""\n'
    assert parse_scenario("diagonals = true\n" + base).observation == "diagonals"
    assert parse_scenario('observation = "diagonals"\n' + base).diagonals is True
    local = parse_scenario('observation = "local"\nsensing_radius = 2\nobserve_goal_field = true\n' + base)
    assert core.robot_obs_dim(local.params()) == 4 * 25 + 4
    forecast = parse_scenario('observation = "local"\nsensing_radius = 2\nobserve_forecast = true\n' + base)
    assert core.robot_obs_dim(forecast.params()) == 3 * 25 + 4 + 10
    with pytest.raises(marl_nav.ScenarioError, match="'observe_forecast': applies to observation = \"local\" only"):
        parse_scenario("observe_forecast = true\n" + base)
    with pytest.raises(marl_nav.ScenarioError, match="'observe_forecast': must be true/false, got 1"):
        parse_scenario('observation = "local"\nobserve_forecast = 1\n' + base)
    assert marl_nav.load_scenario("A", diagonals=True).with_overrides(observation="local").diagonals is False
    with pytest.raises(marl_nav.ScenarioError, match="'diagonals': true is the older name of observation"):
        parse_scenario('diagonals = true\nobservation = "local"\n' + base)
    with pytest.raises(marl_nav.ScenarioError, match="'map_noise': applies to the window of observation"):
        parse_scenario("map_noise = 0.1\n" + base)
    with pytest.raises(marl_nav.ScenarioError, match=r"'lidar_noise': must be a probability in \[0, 1\], got 1.5"):
        parse_scenario("lidar_noise = 1.5\n" + base)
    with pytest.raises(marl_nav.ScenarioError, match="'sensing_radius': must be an integer in 1..3, got 4"):
        parse_scenario('observation = "local"\nsensing_radius = 4\n' + base)


def test_views_refuse_actions_outside_the_set():
    env = marl_nav.parallel_env("A", actions=5)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="robot action 5 is invalid; allowed: 0 right, 1 left, 2 up, 3 down, 4 wait"):
        env.step({"robot": 5})
    assert env.step({"robot": 4})[0]["robot"].shape == (8,)  # wait is accepted
    gym_env = marl_nav.robot_env("A", actions=8)
    gym_env.reset(seed=0)
    with pytest.raises(ValueError, match="action 8 is invalid; allowed: 0 right, .* 7 down-left"):
        gym_env.step(8)


def test_wait_through_the_pettingzoo_env():
    env = marl_nav.parallel_env("A", actions=5)
    obs, _ = env.reset(seed=3)
    cell = tuple(env.sim.state.robot[0])
    _, rewards, _, _, infos = env.step({"robot": 4})
    assert tuple(env.sim.state.robot[0]) == cell and infos["robot"]["outcome"] == Outcome.RUNNING
    assert rewards["robot"] == pytest.approx(env.scenario.rewards.unchanged)


def test_the_cli_world_flags(capsys):
    assert cli.main(["simulate", "--scenario", "A", "--policy", "random", "--episodes", "2", "--actions", "9"]) == 0
    out = capsys.readouterr().out
    assert "9 robot actions, collision swept" in out
    assert cli.main(["scenarios", "show", "A", "--actions", "5", "--collision", "end"]) == 0
    assert "5 actions (0 right, 1 left, 2 up, 3 down, 4 wait), collision reading end" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cli.main(["compare", "--actions", "6"])
    assert "invalid choice: 6" in capsys.readouterr().err
    # every command that takes a scenario has the flags
    parser = cli.build_parser()
    from marl_nav.commands.world import world_overrides

    flags = ["--actions", "8", "--collision", "enter", "--observation", "local", "--sensing-radius", "2"]
    flags += ["--observe-speed", "--observe-goal-field", "--observe-forecast", "--map-noise", "0.25"]
    expected = dict(actions=8, collision="enter", observation="local", sensing_radius=2)
    expected |= dict(observe_speed=True, observe_goal_field=True, observe_forecast=True, map_noise=0.25)
    for argv in (["simulate"], ["compare"], ["stress"], ["reproduce"], ["render"], ["scenarios", "show", "A"]):
        assert world_overrides(parser.parse_args([*argv, *flags])) == expected, argv
    assert world_overrides(parser.parse_args(["simulate", "--lidar-noise", "0.5"])) == {"lidar_noise": 0.5}
    args = parser.parse_args(["train", *flags])
    assert {k: getattr(args, k) for k in expected} == expected


def test_the_randomized_task_flags(capsys):
    parser = cli.build_parser()
    from marl_nav.commands.world import world_overrides

    flags = ["--speed-range", "1", "6", "--n-obstacles", "2", "8", "--random-start-goal"]
    flags += ["--min-start-goal-distance", "16", "--maze-share", "0.5", "--maze-openings", "2", "--rows-share", "0.25"]
    expected = dict(speed=[1, 6], n_obstacles=[2, 8], random_start_goal=True, min_start_goal_distance=16)
    expected.update(maze_share=0.5, maze_openings=2, rows_share=0.25)
    for argv in (["simulate"], ["compare"], ["stress"], ["reproduce"], ["render"], ["scenarios", "show", "train"]):
        assert world_overrides(parser.parse_args([*argv, *flags])) == expected, argv
    assert world_overrides(parser.parse_args(["simulate", "--n-obstacles", "3"])) == {"n_obstacles": 3}
    argv = ["simulate", "--scenario", "train", "--policy", "astar", "--episodes", "2", *flags]
    assert cli.main(argv) == 0
    capsys.readouterr()
    assert cli.main(["scenarios", "show", "train", *flags, "--samples", "1"]) == 0
    out = capsys.readouterr().out
    assert "start and goal drawn per episode, at least 16 apart" in out
    assert "dynamic      2-8 obstacles, policy random_walk, speed k = 1-6 (ranges drawn per episode)" in out
    assert "mazes in 50% of episodes (2 openings), wall rows in 25% of episodes" in out
    layout = out.split("moves):\n")[1].split("\n\n")[0]
    assert layout.count("S") == layout.count("G") == 1 and 2 <= layout.count("o") <= 8


def test_compare_passes_the_flags_to_every_map(tmp_path):
    out = tmp_path / "cmp"
    argv = ["compare", "--scenarios", "A", "--planners", "random", "--episodes", "20", "--actions", "5"]
    assert cli.main([*argv, "--collision", "end", "--out", str(out), "--quiet"]) == 0
    import json

    meta = json.loads((out / "table1.json").read_text())["meta"]
    assert meta["actions"] == 5 and meta["collision"] == "end"
