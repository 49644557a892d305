"""Obstacle training (MAPPO): parameter layouts, a tiny-budget adversary that learns, resume, rounds, the CLI."""

import csv
import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch

from marl_nav.models import load_obstacle_policy
from marl_nav.rl import factories as F
from marl_nav.rl.config import PRESETS
from marl_nav.rl.modules import CentralCritic, ObstacleActorNet
from marl_nav.rl.obstacle_config import ObstacleConfig
from marl_nav.rl.train_obstacles import alternate, train_obstacles

# 5 x 5, two walkers between start and goal: A* gets through random walkers almost always, and
# walkers that learn to stand in its way or step into it cut that within a few thousand steps.
ROOM = '''
name = "walkers"
description = "5 x 5, two walkers between start and goal, for the obstacle-training tests."
max_steps = 20
lidar_range = 3
map = """
....G
.....
.o.o.
.....
S....
"""
[obstacles]
policy = "random_walk"
speed = 1
'''


@pytest.fixture(scope="module")
def walkers(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("scenario") / "walkers.toml"
    path.write_text(ROOM)
    return str(path)


def tiny(walkers, **changes) -> ObstacleConfig:
    cfg = ObstacleConfig(
        scenario=walkers, robot="astar", max_steps=20, num_envs=16, rollout_steps=32, minibatch_size=256,
        frames=16 * 32 * 12, lr=1e-3, hidden=(32, 32), eval_episodes=200, checkpoint_every=4,
    )  # fmt: skip
    return replace(cfg, **changes)


@pytest.mark.parametrize("share", [True, False])
def test_shared_and_independent_parameter_shapes(share):
    k, n = 2, 3
    net = ObstacleActorNet(speed=k, n_agents=n, hidden=(16, 8), share_params=share, extra_obs=2, objective="yield")
    shapes = {name: tuple(p.shape) for name, p in net.mlp.named_parameters()}
    lead = () if share else (n,)  # independent: one set per obstacle, stacked on a leading agent dim
    assert shapes == {
        "params.0.weight": (*lead, 16, 10), "params.0.bias": (*lead, 16),
        "params.2.weight": (*lead, 8, 16), "params.2.bias": (*lead, 8),
        "params.4.weight": (*lead, 10, 8), "params.4.bias": (*lead, 10),
    }  # fmt: skip
    obs = torch.rand(5, n, 8 + k + 2)
    logits, noise = net(obs)
    assert logits.shape == (5, n, k, 5) and torch.equal(noise, obs[..., 8 : 8 + k])
    saved = net.to_obstacle_mlp()
    assert torch.allclose(saved.logits(obs), logits)
    if not share:  # independent agents really differ
        same = obs[:, :1].expand(5, n, -1)
        out = net(same)[0]
        assert not torch.allclose(out[:, 0], out[:, 1])
    critic = CentralCritic(12, n, (16,), share_params=share)
    assert critic(obs).shape == (5, n, 1)
    lone = CentralCritic(12, n, (16,), share_params=share, central="none")
    assert lone.mlp.n_agent_inputs == 12 and critic.mlp.n_agent_inputs == 12 * (n + 1)


def test_tiny_adversary_training_lowers_a_scripted_robots_success(walkers, tmp_path):
    cfg = tiny(walkers)
    summary = train_obstacles(cfg, tmp_path / "a", progress=False)
    learned, random = summary["evaluation"]["learned"], summary["evaluation"]["random_walk"]
    assert random["success"] >= 0.85, random  # A* gets through random walkers
    assert learned["success"] <= random["success"] - 0.25, (learned, random)
    for name in ("config.json", "log.csv", "batches.csv", "checkpoint.pt", "obstacles.pt", "training.png"):
        assert (tmp_path / "a" / name).is_file(), name
    policy = load_obstacle_policy(tmp_path / "a" / "obstacles.pt")
    assert policy.speed == 1 and policy.n_agents is None and policy.objective == "adversary"
    # the same seed gives the same run
    again = train_obstacles(replace(cfg, eval_episodes=0), tmp_path / "b", progress=False)
    assert again["env_steps"] == summary["env_steps"]
    assert (tmp_path / "a" / "log.csv").read_bytes() == (tmp_path / "b" / "log.csv").read_bytes()
    assert (tmp_path / "a" / "batches.csv").read_bytes() == (tmp_path / "b" / "batches.csv").read_bytes()


def test_resume_continues_and_a_changed_config_is_refused(walkers, tmp_path):
    cfg = tiny(walkers, robot="random", frames=16 * 32 * 4, eval_episodes=0, checkpoint_every=2)
    first = train_obstacles(cfg, tmp_path, progress=False)
    assert first["batches"] == 4
    longer = replace(cfg, frames=16 * 32 * 6)
    second = train_obstacles(longer, tmp_path, resume=True, progress=False)
    assert second["batches"] == 6 and second["env_steps"] == 16 * 32 * 6
    rows = (tmp_path / "batches.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == [str(b) for b in range(1, 7)]
    with pytest.raises(ValueError, match=r"checkpoint.pt: written with a different config: lr=0.001 \(now 0.01\)"):
        train_obstacles(replace(longer, lr=0.01), tmp_path, resume=True, progress=False)


def test_independent_parameters_and_a_local_critic_train(walkers, tmp_path):
    cfg = tiny(walkers, robot="random", share_params=False, critic="local", frames=16 * 32 * 2, eval_episodes=0)
    train_obstacles(cfg, tmp_path, progress=False)
    policy = load_obstacle_policy(tmp_path / "obstacles.pt")
    assert policy.n_agents == 2


def test_rounds_keep_every_rounds_checkpoints(walkers, tmp_path, monkeypatch):
    monkeypatch.setitem(PRESETS, "improved", dict(PRESETS["improved"], compile=False, learning_starts=64))
    cfg = tiny(walkers, robot="random", frames=16 * 32 * 2, eval_episodes=20, rounds=2, robot_episodes=40)
    cfg = replace(cfg, robot_max_env_steps=5000)
    rounds = alternate(cfg, tmp_path, progress=False)
    for r in (1, 2):
        assert (tmp_path / f"round-{r}" / "obstacles" / "obstacles.pt").is_file()
        assert (tmp_path / f"round-{r}" / "robot" / "model.pt").is_file()
    # round 2's obstacles trained against round 1's robot; its robot met both learned policies
    assert json.loads((tmp_path / "round-2" / "obstacles" / "config.json").read_text())["robot"] == "dqn"
    robot_cfg = json.loads((tmp_path / "round-2" / "robot" / "config.json").read_text())
    assert robot_cfg["max_env_steps"] == 5000 and robot_cfg["episodes"] == 40  # the round's robot budget
    assert robot_cfg["obstacle_policy"] == (
        f"mix:random_walk,{tmp_path}/round-1/obstacles/obstacles.pt,{tmp_path}/round-2/obstacles/obstacles.pt"
    )
    assert set(rounds[-1]["robot_against"]) == {"random_walk", "round-1", "round-2"}
    assert json.loads((tmp_path / "rounds.json").read_text()) == rounds


def test_cli_smoke(walkers, tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "marl_nav.cli", "train-obstacles", "--scenario", walkers, "--robot", "random",
           "--objective", "yield", "--frames", "512", "--num-envs", "8", "--rollout-steps", "16",
           "--minibatch-size", "64", "--eval-episodes", "10", "--no-progress", "--out", str(out)]  # fmt: skip
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "success against learned walkers" in result.stdout
    assert load_obstacle_policy(out / "obstacles.pt").extra_obs == 2  # yield observes its waypoint


def test_cli_errors_are_one_line(capsys, tmp_path):
    from marl_nav.cli import main

    with pytest.raises(SystemExit):
        main(["train-obstacles", "--critic", "global"])
    assert "invalid choice: 'global'" in capsys.readouterr().err
    assert main(["train-obstacles", "--num-envs", "0", "--out", str(tmp_path)]) == 2
    assert "config field 'num_envs' = 0 is invalid; allowed: >= 1" in capsys.readouterr().err
    assert main(["train-obstacles", "--robot", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown planner 'nope'" in capsys.readouterr().err
    assert main(["train-obstacles", "--resume", str(tmp_path / "none")]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err


def test_env_factory_uses_the_config(walkers):
    env = F.make_obstacle_env(tiny(walkers, objective="yield", speed=2), seed=0)
    assert env.speed == 2 and env.objective.name == "yield" and env.params.max_steps == 20
    assert np.all(env.full_observation_spec["obstacle", "observation"].shape[-1:] == (12,))


@pytest.mark.parametrize("kind", ["csv", "tensorboard"])
def test_torchrl_logger_writes_every_batchs_scalars(walkers, tmp_path, kind):
    if kind == "tensorboard":
        pytest.importorskip("tensorboard")
    cfg = tiny(walkers, robot="random", frames=16 * 32 * 3, eval_episodes=0, logger=kind)
    train_obstacles(cfg, tmp_path / "run", progress=False)
    batches = list(csv.DictReader((tmp_path / "run" / "batches.csv").read_text().splitlines()))
    logs = tmp_path / "run" / F.LOGS / "run"
    expected = [(int(b["env_steps"]), float(b["loss_objective"])) for b in batches]
    if kind == "csv":
        lines = (logs / "scalars" / "ppo" / "loss_objective.csv").read_text().split()
        assert [(int(s), float(v)) for s, v in (line.split(",") for line in lines)] == expected
        assert (logs / "scalars" / "train" / "robot_success.csv").is_file()
    else:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        events = EventAccumulator(str(logs))
        events.Reload()
        assert {"train/robot_success", "train/reward", "ppo/entropy"} <= set(events.Tags()["scalars"])
        logged = [(e.step, e.value) for e in events.Scalars("ppo/loss_objective")]
        assert logged == [(s, pytest.approx(v)) for s, v in expected]
    assert json.loads((tmp_path / "run" / "config.json").read_text())["logger"] == kind
