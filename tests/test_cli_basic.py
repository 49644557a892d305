"""Smoke runs of `marl-nav scenarios` and `marl-nav simulate` as a user runs them (subprocesses),
plus a few in-process checks of what they print."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from marl_nav import cli, list_scenarios, load_scenario, parallel_env, run_episode
from marl_nav.policies import RandomPlanner
from marl_nav.policies.registry import PLANNERS, make_planner
from marl_nav.scenario import shortest_path_length

EPISODE_LINE = re.compile(r"^episode +(\d+) +seed +(\d+) +(\w+) +steps +(\d+) +return +([-+][\d.]+)$", re.M)
SUMMARY = re.compile(
    r"^summary: (\d+) episodes, success (\d+), collision (\d+), timeout (\d+), "
    r"success rate ([\d.]+), mean steps ([\d.]+), mean return ([-+][\d.]+)$",
    re.M,
)


def marl_nav(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "marl_nav.cli", *args], capture_output=True, text=True, timeout=120)


def test_scenarios_list():
    run = marl_nav("scenarios", "list")
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].split()[:4] == ["name", "size", "static", "cells"]
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    assert list(rows)[:5] == ["A", "B", "C", "D", "train"]
    assert "unseen/pocket" in rows and "unseen/generated" in rows  # listed by the name to load them by
    for name in "ABCD":
        s = load_scenario(name)
        path = shortest_path_length(s.walls, s.start, s.goal)
        assert rows[name][1:5] == ["15x15", str(int(s.walls.sum())), str(s.n_obstacles), str(path)]
    assert "0%-20%" in " ".join(rows["train"])


def test_scenarios_show_prints_map_and_writes_png(tmp_path, monkeypatch):
    out = tmp_path / "img" / "a.png"
    run = marl_nav("scenarios", "show", "A", "--png", str(out))
    assert run.returncode == 0, run.stderr
    assert load_scenario("A").ascii() in run.stdout
    assert "speed k = 1" in run.stdout and "max_steps    200" in run.stdout and "lidar_range  3" in run.stdout
    with Image.open(out) as img:
        assert img.format == "PNG" and img.width > 200 and img.height > 200
    # without a path: scenario_<name>.png in the current directory
    monkeypatch.chdir(tmp_path)
    assert cli.main(["scenarios", "show", "B", "--png"]) == 0
    with Image.open(tmp_path / "scenario_B.png") as img:
        assert img.format == "PNG"


def test_scenarios_show_generated_layouts(capsys):
    assert cli.main(["scenarios", "show", "train", "--samples", "2", "--seed", "5"]) == 0
    out = capsys.readouterr().out
    assert "layout for seed 6 (" in out and "layout for seed 7 (" not in out
    train = load_scenario("train")
    state = train.initial_state([5])
    n_static = int(state.walls[0].sum())
    moves = shortest_path_length(state.walls[0], train.start, train.goal)
    header = f"layout for seed 5 ({n_static} static cells, path {moves} moves):\n"
    block = out.split(header)[1].split("\n\n")[0].splitlines()
    assert len(block) == 15 and all(len(line) == 15 for line in block)
    # the printed layout is the one episode seed 5 starts from (top line is y = 14)
    walls = {(x, 14 - row) for row, line in enumerate(block) for x, ch in enumerate(line) if ch == "#"}
    assert walls == {tuple(c) for c in zip(*state.walls[0].nonzero(), strict=True)}
    assert sum(line.count("o") for line in block) == train.n_obstacles


def test_scenarios_validate(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text((Path(load_scenario("A").source)).read_text().replace('name = "A"', 'name = "mine"'))
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("speed = 1", "speed = 0"))

    run = marl_nav("scenarios", "validate", str(good), "B")
    assert run.returncode == 0, run.stderr
    assert f"{good}: OK (mine: 15x15, 8 static, 3 dynamic)" in run.stdout

    run = marl_nav("scenarios", "validate", str(good), str(bad))
    assert run.returncode == 1
    assert f"{good}: OK" in run.stdout
    assert "Traceback" not in run.stderr
    assert run.stderr.splitlines() == [f"{bad}: field 'obstacles.speed': must be an integer in 1..16, got 0"]


def test_user_errors_are_one_line(tmp_path):
    run = marl_nav("scenarios", "show", "Z")
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.splitlines() == [
        f"marl-nav scenarios: error: Z: no such scenario; shipped: {', '.join(list_scenarios())} (or give a path to a .toml file)"
    ]
    run = marl_nav("simulate", "--policy", "nope", "--episodes", "1")
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.splitlines() == [
        f"marl-nav simulate: error: unknown planner 'nope'; allowed: {', '.join(sorted(PLANNERS))}"
    ]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--speed", "0"], "with override speed=0: field 'obstacles.speed': must be an integer in 1..16, got 0"),
        (["--episodes", "0"], "--episodes: must be >= 1, got 0"),
        (["--policy-arg", "nokey"], "--policy-arg 'nokey': must be KEY=VALUE"),
        (["--policy-arg", "foo=1"], "planner 'random': bad arguments {'foo': 1}"),
        (["--render", "x.gif", "--episodes", "2", "--render-episodes", "3"], "--render-episodes: must be in 1..2"),
        (["--render", "x.gif", "--fps", "0"], "--fps: must be > 0, got 0.0"),
    ],
)
def test_simulate_bad_arguments(capsys, argv, message):
    assert cli.main(["simulate", *argv]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and message in err, err


def test_simulate_prints_episodes_and_summary():
    run = marl_nav("simulate", "--scenario", "A", "--policy", "random", "--episodes", "10", "--seed", "0")
    assert run.returncode == 0, run.stderr
    episodes = EPISODE_LINE.findall(run.stdout)
    assert [(int(i), int(seed)) for i, seed, *_ in episodes] == [(i, i) for i in range(10)]
    (summary,) = SUMMARY.findall(run.stdout)
    n, success, collision, timeout = map(int, summary[:4])
    outcomes = [outcome for _, _, outcome, _, _ in episodes]
    assert n == 10 and success + collision + timeout == 10
    assert success == outcomes.count("success") and timeout == outcomes.count("timeout")
    assert float(summary[5]) == pytest.approx(sum(int(e[3]) for e in episodes) / 10, abs=0.05)

    # the same seeds played in this process give the same episodes (a run is reproducible)
    env = parallel_env("A")
    planner = RandomPlanner()
    for _, seed, outcome, steps, ret in episodes:
        ep = run_episode(env, planner, seed=int(seed))
        assert (ep.outcome, ep.steps) == (outcome, int(steps))
        assert ep.episode_return == pytest.approx(float(ret), abs=0.05)


def test_simulate_renders_gif_with_speed_override(tmp_path):
    gif = tmp_path / "out.gif"
    run = marl_nav(
        "simulate", "--scenario", "B", "--episodes", "3", "--seed", "4", "--speed", "3", "--render", str(gif)
    )
    assert run.returncode == 0, run.stderr
    assert "speed 3" in run.stdout.splitlines()[0]
    steps = [int(m[3]) for m in EPISODE_LINE.findall(run.stdout)]
    frames = sum(s + 1 for s in steps)  # every episode: its start and one frame per step
    assert f"wrote {gif} ({frames} frames, episodes 0..2 of 3)" in run.stdout
    with Image.open(gif) as img:
        assert img.format == "GIF" and img.is_animated == (frames > 1)
        assert img.n_frames == frames
        assert img.size == (15 * 24, 15 * 24 + 18)  # the env's rgb_array frame plus the caption strip
    # episodes at speed 3 are those of the override, not of the file's speed 1
    env = parallel_env("B", speed=3)
    assert [run_episode(env, RandomPlanner(), seed=4 + i).steps for i in range(3)] == steps


def test_planner_registry():
    assert isinstance(make_planner("random"), RandomPlanner)
    with pytest.raises(ValueError, match=r"^unknown planner 'astar2'; allowed: .*random"):
        make_planner("astar2")
