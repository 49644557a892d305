"""Sweep files: the grid they describe, and a one-line error naming the file and field for each kind of mistake."""

import json
import subprocess
import sys

import pytest

from marl_nav import cli
from marl_nav.rl.config import PRESETS, preset
from marl_nav.sweep import SweepError, load_sweep, parse_sweep
from tests.sweep.conftest import EXAMPLES

GRID = """
name = "grid"
[axes]
preset = ["paper", "improved"]
seed = "0-2"
speed = [1, 2]
lr = 0.0005

[train]
episodes = 50
lidar_range = 4

[evaluation]
planners = ["trained", "astar", "dwa"]
scenarios = ["A", "B"]
episodes = 30
planner_args = { dwa = { horizon = 3 } }
"""


def test_the_grid_is_the_cross_product_of_the_axes_with_the_fixed_values():
    sweep = parse_sweep(GRID, source="grid.toml")
    assert len(sweep.cells) == 2 * 3 * 2
    assert sweep.varying == ["preset", "seed", "speed"]
    first = sweep.cells[0]
    assert first.name == "preset-paper_seed-0_speed-1"
    assert first.axes == {"preset": "paper", "seed": 0, "speed": 1, "lr": 0.0005}
    # a preset's values, then [train], then the cell's axis values; scenario keys become overrides
    improved = next(c for c in sweep.cells if c.axes == {"preset": "improved", "seed": 2, "speed": 2, "lr": 0.0005})
    assert improved.config == preset(
        "improved", seed=2, lr=0.0005, episodes=50, scenario_overrides={"lidar_range": 4, "speed": 2}
    )
    assert improved.config.n_step == PRESETS["improved"]["n_step"]
    # one reference per planner and distinct scenario overrides: speed 1 and 2, shared by 6 cells each
    names = sorted(r.name for r in sweep.references)
    assert names == ["astar_speed-1", "astar_speed-2", "dwa_speed-1", "dwa_speed-2"]
    dwa = next(r for r in sweep.references if r.name == "dwa_speed-2")
    assert dwa.planner_args == {"horizon": 3} and len(dwa.cells) == 6
    world = {"actions": 4, "collision": "swept", "observation": "paper", "sensing_radius": None}
    world |= {"observe_speed": False, "observe_goal_field": False, "observe_forecast": False}
    world |= {"lidar_noise": 0.0, "map_noise": 0.0}
    assert dwa.overrides == {"max_steps": 200, **world, "lidar_range": 4, "speed": 2}
    assert sweep.evaluation.scenarios == ("A", "B") and sweep.evaluation.episodes == 30


def test_values_that_are_not_plain_get_a_clean_folder_name_and_a_hash():
    sweep = parse_sweep("[axes]\nhidden = [[64], [128, 64]]\nrewards = [{goal = 10.0}, {goal = 20.0}]\n")
    names = [c.name for c in sweep.cells]
    assert len(set(names)) == 4
    assert names[0].startswith("hidden-64-") and "_rewards-goal-10.0-" in names[0]
    assert sweep.cells[1].config.hidden == (64,)
    assert sweep.cells[1].config.scenario_overrides == {"rewards": {"goal": 20.0}}


def test_relative_scenario_paths_are_read_from_the_sweep_files_folder():
    sweep = load_sweep(EXAMPLES / "tiny.toml")
    assert sweep.cells[0].config.scenario == str(EXAMPLES / "strip.toml")
    assert sweep.evaluation.scenarios == (str(EXAMPLES / "strip.toml"),)
    assert [c.name for c in sweep.cells][:2] == ["seed-0_speed-1", "seed-0_speed-2"]


def test_a_sweep_without_axes_is_one_cell_and_without_evaluation_has_no_references():
    sweep = parse_sweep("[train]\nepisodes = 5\n")
    assert [c.name for c in sweep.cells] == ["run"]
    assert sweep.evaluation is None and sweep.references == []


MALFORMED = [
    ("name = 'a'\n[axes\n", "not valid TOML"),
    ("nme = 'x'\n", "unknown field 'nme'; allowed: axes, description, evaluation, name, train"),
    ("axes = 3\n", "field 'axes': must be a table [axes]"),
    ("name = 'a b'\n", "field 'name': 'a b' must be letters"),
    ("[axes]\nlearning_rate = [0.1]\n", "unknown field 'axes.learning_rate'; allowed: a TrainConfig field (preset,"),
    ("[axes]\nlr = ['fast']\n", "field 'axes.lr[0]': must be a number, got 'fast'"),
    ("[axes]\nseed = []\n", "field 'axes.seed': an axis needs at least one value"),
    ("[axes]\nseed = '3-1'\n", "field 'axes.seed': '3-1': a range is low-high"),
    ("[axes]\nseed = 'a-b'\n", "field 'axes.seed': 'a-b' is not a list of integers"),
    ("[axes]\nseed = [1, 1]\n", "field 'axes.seed': a value appears twice"),
    ("[axes]\npreset = ['paper', 'best']\n", "field 'axes.preset[1]': unknown preset 'best'; allowed: paper"),
    ("[axes]\nseed = [0, 1]\n[train]\nseed = 3\n", "field 'train.seed': is also an axis"),
    ("[axes]\nhidden = [[64], []]\n", "field 'axes.hidden[1]': must be a non-empty list of integers"),
    ("[train]\ncompile = 'no'\n", "field 'train.compile': must be true/false, got 'no'"),
    (
        "[axes]\nlr = [0.001, -1.0]\n",
        "field 'axes.lr' (cell lr=-1.0): config field 'lr' = -1.0 is invalid; allowed: > 0",
    ),
    (
        "[train]\nbatch_size = 5000\n",
        "fields train.batch_size: config field 'buffer_size' = 2000 is invalid; allowed: >= batch_size (5000); buffer_size is the preset's value",
    ),
    ("[axes]\nspeed = [1, 99]\n", "field 'axes.speed' (cell speed=99): "),
    ("[train]\nlidar_range = 0\n", "field 'train.lidar_range': "),
    ("[train]\nscenario = 'nowhere'\n", "field 'train.scenario': nowhere: no such scenario"),
    ("[axes]\nscenario = ['A', 'missing.toml']\n", "field 'axes.scenario' (cell scenario='missing.toml'): "),
    ("[evaluation]\nplanner = ['astar']\n", "unknown field 'evaluation.planner'; allowed: episodes, planner_args"),
    ("[evaluation]\nplanners = ['astar', 'teleport']\n", "field 'evaluation.planners': unknown planner 'teleport'"),
    ("[evaluation]\nplanners = []\n", "field 'evaluation.planners': must be a non-empty list of names"),
    ("[evaluation]\nepisodes = 0\n", "field 'evaluation.episodes': must be an integer in 1..1000000, got 0"),
    ("[evaluation]\nspeeds = [0, 2]\n", "field 'evaluation.speeds': must be integers in 1..16"),
    ("[evaluation]\nscenarios = ['Q']\n", "field 'evaluation.scenarios': Q: no such scenario"),
    ("[evaluation]\nweights = 'last'\n", "field 'evaluation.weights': 'last'; allowed: best, final"),
    (
        "[evaluation]\nplanners = ['dwa']\nplanner_args = { astar = {} }\n",
        "field 'evaluation.planner_args.astar': not a listed",
    ),
    (
        "[evaluation]\nplanners = ['dwa']\nplanner_args = { dwa = { depth = 3 } }\n",
        "field 'evaluation.planner_args.dwa': dwa: unknown setting(s) depth",
    ),
]


@pytest.mark.parametrize(("text", "message"), MALFORMED)
def test_a_malformed_sweep_file_gets_a_one_line_error_naming_the_file_and_field(text, message):
    with pytest.raises(SweepError) as err:
        parse_sweep(text, source="bad.toml")
    text = str(err.value)
    assert text.startswith("bad.toml: ") and "\n" not in text.strip(), text
    assert message in text, text


def test_the_command_prints_one_line_and_exits_2_on_a_malformed_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes]\nseed = 'x'\n")
    run = subprocess.run([sys.executable, "-m", "marl_nav.cli", "sweep", str(bad)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stdout == ""
    (line,) = run.stderr.strip().splitlines()
    assert line.startswith(f"marl-nav sweep: error: {bad}: field 'axes.seed': "), line
    missing = tmp_path / "missing.toml"
    assert cli.main(["sweep", str(missing)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"marl-nav sweep: error: {missing}: file not found"), line


def test_dry_run_lists_the_cells(capsys):
    assert cli.main(["sweep", str(EXAMPLES / "tiny.toml"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "cell seed-2_speed-2: seed=2, speed=2" in out
    assert out.strip().endswith("6 trainings, 2 references -> runs/tiny")


def test_the_shipped_example_sweeps_parse():
    ps = load_sweep(EXAMPLES / "presets-speeds.toml")
    assert len(ps.cells) == len(ps.axes["preset"]) * 5 * 2
    assert {r.planner for r in ps.references} == {"astar", "dwa"}


def test_scenario_overrides_reach_the_training_scenario_and_the_train_flags():
    import argparse

    from marl_nav.rl import factories as F
    from marl_nav.rl.config import TrainConfig, add_config_arguments, config_from_args

    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    args = parser.parse_args(["--scenario-overrides", "speed=3", "rewards={goal = 20}", "--max-steps", "50"])
    cfg = config_from_args(args)
    assert cfg.scenario_overrides == {"speed": 3, "rewards": {"goal": 20}}
    assert TrainConfig.from_dict(json.loads(cfg.to_json())) == cfg
    trained, tested = F.make_scenario(cfg), F.make_scenario(cfg, "A")
    assert (trained.speed, trained.max_steps, trained.rewards.goal) == (3, 50, 20.0)
    assert (tested.speed, tested.rewards.goal, tested.rewards.collision) == (3, 20.0, -5.0)
    with pytest.raises(ValueError, match="'max_steps' is a config field of its own"):
        TrainConfig(scenario_overrides={"max_steps": 5})
    with pytest.raises(ValueError, match="--scenario-overrides 'speed': must be KEY=VALUE"):
        config_from_args(parser.parse_args(["--scenario-overrides", "speed"]))
