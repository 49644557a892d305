"""DQN training: the epsilon schedule, learning on a tiny map, the improved preset, the CLI."""

import csv
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from marl_nav.core import Outcome
from marl_nav.evaluation import run_episodes
from marl_nav.policies import RandomPlanner
from marl_nav.policies.dqn import DQNPlanner
from marl_nav.rl import factories as F
from marl_nav.rl.config import PRESETS, TrainConfig, preset
from marl_nav.rl.runlog import LOG_COLUMNS
from marl_nav.rl.train import train
from marl_nav.scenario import load_scenario

# A 6 x 6 room with one random walker: a policy must learn to go right and up.
TINY = '''
name = "tiny"
description = "6 x 6, one random walker, for fast tests."
max_steps = 15
lidar_range = 3
map = """
.....G
......
......
...o..
......
S.....
"""
[obstacles]
policy = "random_walk"
speed = 1
'''

# A corridor without obstacles: random moves almost never reach G (5 rights in a row, no
# up/down off the grid); a learner finds "right" within a few hundred updates.
CORRIDOR = '''
name = "corridor"
description = "6 x 2, a corridor above a wall, no obstacles, for the learning test."
max_steps = 8
lidar_range = 3
map = """
S....G
######
"""
'''


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("scenario") / "tiny.toml"
    path.write_text(TINY)
    return str(path)


@pytest.fixture(scope="module")
def corridor(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("scenario") / "corridor.toml"
    path.write_text(CORRIDOR)
    return str(path)


def test_epsilon_schedule_is_eq6_exactly():
    # eq. 6: eps_0 = 0.99, eps_{e+1} = max(0.01, 0.995 * eps_e), applied after each episode
    cfg = preset("paper")
    schedule = F.EpsilonSchedule(cfg.eps_start, cfg.eps_decay, cfg.eps_min)
    values = [schedule.value] + [schedule.step() for _ in range(2999)]
    expected, eps = [], 0.99
    for _ in range(3000):
        expected.append(eps)
        eps = max(0.01, eps * 0.995)
    assert values == expected
    assert values[0] == 0.99 and values[1] == 0.99 * 0.995 and values[-1] == 0.01
    first_floor = next(i for i, v in enumerate(values) if v == 0.01)
    assert values[first_floor - 1] > 0.01 and first_floor == 917  # 0.99 * 0.995^917 < 0.01 < 0.99 * 0.995^916


def test_paper_preset_is_the_paper():
    cfg = preset("paper")
    assert cfg.hidden == (128, 64) and cfg.lr == 1e-3 and cfg.loss == "l2" and cfg.gamma == 0.95
    assert cfg.buffer_size == 2000 and cfg.batch_size == 32 and cfg.updates_per_step == 1.0
    assert cfg.target == "none" and not cfg.double_dqn and cfg.n_step == 1 and not cfg.prioritized
    assert (cfg.eps_start, cfg.eps_decay, cfg.eps_min) == (0.99, 0.995, 0.01)
    assert cfg.episodes == 3000 and cfg.max_steps == 200 and cfg.num_envs == 1 and cfg.scenario == "train"
    loss = F.make_loss(cfg, F.make_model(cfg, F.make_env(cfg, seed=0)))
    assert not loss.delay_value  # eq. 8: the target comes from the same network
    improved = preset("improved")
    assert improved.target != "none" and improved.double_dqn and improved.n_step > 1 and improved.prioritized
    assert set(PRESETS["improved"]) <= set(TrainConfig.__dataclass_fields__)


def test_bad_config_value_is_one_clear_line():
    with pytest.raises(ValueError, match=r"config field 'loss' = 'huber' is invalid; allowed: l2, smooth_l1"):
        preset("paper", loss="huber")
    with pytest.raises(ValueError, match="double_dqn.*needs --target"):
        preset("paper", double_dqn=True)


def test_tiny_training_learns_and_is_reproducible(corridor, tmp_path):
    cfg = preset(
        "paper",
        scenario=corridor,
        episodes=80,
        max_steps=8,
        eps_decay=0.93,
        checkpoint_every=40,
        eval_episodes=20,
        eval_scenarios=(corridor,),
        compile=False,  # compiling costs more than it saves at this budget (tests/rl/test_checkpoint.py compiles)
    )
    summary = train(cfg, tmp_path / "a", progress=False)
    scenario = load_scenario(corridor)
    seeds = np.arange(1000, 1100)
    learned = run_episodes(scenario, DQNPlanner(tmp_path / "a"), seeds)
    random = run_episodes(scenario, RandomPlanner(), seeds)
    learned_rate = np.mean(learned.outcome == Outcome.SUCCESS)
    random_rate = np.mean(random.outcome == Outcome.SUCCESS)
    assert random_rate < 0.05
    assert learned_rate >= 0.9, (learned_rate, random_rate)
    # the end-of-training evaluation reports the same planner on the test map
    assert summary["evaluation"][corridor]["success_rate"] >= 0.9
    # same seed, same curve (a shorter run is a prefix of the longer one)
    train(replace(cfg, episodes=30, eval_episodes=0), tmp_path / "b", progress=False)
    rows_a = (tmp_path / "a" / "log.csv").read_text().splitlines()
    rows_b = (tmp_path / "b" / "log.csv").read_text().splitlines()
    assert len(rows_b) == 31 and rows_a[:31] == rows_b


def test_improved_preset_parts_run_together(tiny, tmp_path):
    cfg = preset(
        "improved",
        scenario=tiny,
        episodes=40,
        max_steps=15,
        num_envs=4,
        buffer_size=500,
        batch_size=16,
        learning_starts=32,
        updates_per_step=0.5,
        target_update=10,
        eval_episodes=0,
    )
    assert cfg.compile  # the compiled update with a target network, Double DQN, n-step and priorities
    assert cfg.double_dqn and cfg.prioritized and cfg.n_step == 3 and cfg.loss == "smooth_l1"
    summary = train(cfg, tmp_path, progress=False)
    rows = list(csv.DictReader((tmp_path / "log.csv").read_text().splitlines()))
    assert summary["episodes"] == 40 == len(rows) and summary["updates"] > 0
    assert [int(r["episode"]) for r in rows] == list(range(40))
    assert all(np.isfinite(float(r["mean_loss"])) for r in rows[-5:])


def test_cli_smoke_writes_log_checkpoint_plots(tiny, tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "marl_nav.cli", "train", "--preset", "paper", "--scenario", tiny]
    cmd += ["--episodes", "12", "--max-steps", "10", "--checkpoint-every", "5", "--eval-episodes", "4"]
    cmd += ["--eval-scenarios", tiny, "--seed", "3", "--out", str(out), "--no-progress", "--no-compile"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("config.json", "log.csv", "checkpoint.pt", "model.pt", "fig3_rewards.png", "fig4_success.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "fig4_success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader((out / "log.csv").read_text().splitlines()))
    assert list(rows[0]) == LOG_COLUMNS and len(rows) == 12
    assert TrainConfig.load(out / "config.json").seed == 3
    # epsilon column: the schedule of eq. 6 with this run's values
    eps = [float(r["epsilon"]) for r in rows]
    assert eps[0] == 0.99 and all(b == max(0.01, a * 0.995) for a, b in zip(eps, eps[1:], strict=False))
    for r in rows:
        assert int(r["success"]) + int(r["collision"]) + int(r["timeout"]) == 1
    assert "greedy on" in proc.stdout and Path(tiny).name in proc.stdout


def test_diagonal_sensing_trains_a_12_input_network(corridor, tmp_path):
    # beyond the paper: --diagonals gives the network 12 inputs; the planner refuses 8-value observations
    cfg = preset("paper", scenario=corridor, episodes=5, max_steps=8, diagonals=True, eval_episodes=0)
    train(replace(cfg, compile=False, select_every=0), tmp_path, progress=False)
    planner = DQNPlanner(tmp_path)
    assert planner.obs_dim == 12
    obs12 = load_scenario(corridor, diagonals=True).initial_state([0])
    from marl_nav.core import observe

    robot_obs, _ = observe(load_scenario(corridor, diagonals=True).params(), obs12)
    assert planner.act_batch(robot_obs).shape == (1,)
    with pytest.raises(ValueError, match=r"reads 12 observation values, the scenario gives 8; set `diagonals = true`"):
        planner.act_batch(robot_obs[:, :8])


def test_training_follows_the_action_set(corridor, tmp_path):
    # the Q-network scores the config's action set; the planner refuses a scenario with another
    cfg = preset("paper", scenario=corridor, episodes=3, max_steps=8, actions=9, collision="end", eval_episodes=0)
    train(replace(cfg, compile=False, select_every=0), tmp_path, progress=False)
    planner = DQNPlanner(tmp_path)
    assert planner.n_actions == 9
    scenario = load_scenario(corridor, actions=9)
    planner.reset(scenario, scenario.initial_state([0]), 0)
    assert run_episodes(scenario, planner, [0, 1]).outcome.shape == (2,)
    with pytest.raises(ValueError, match="scores 9 robot actions, the scenario has 4; set `actions = 9`"):
        run_episodes(load_scenario(corridor), planner, [0])
    assert TrainConfig.load(tmp_path / "config.json").actions == 9
    with pytest.raises(ValueError, match="config field 'actions' = 6 is invalid; allowed: 4, 5, 8, 9"):
        preset("paper", actions=6)


def _update_pair(lanes: int):
    """Two identical lane Q-networks, losses and optimizers, and a batch maker for them."""
    import torch
    from tensordict import TensorDict

    cfg, scenario = preset("paper"), load_scenario("train")
    parts = []
    for _ in range(2):
        q = F.make_stacked_q_network(cfg, list(range(lanes)), scenario)
        loss = F.make_loss(cfg, F.make_lane_actor(q), reduction="none")
        parts.append((q, loss, F.make_optimizer(cfg, loss)))
    generator = torch.Generator().manual_seed(0)

    def batch(size: int = 32) -> TensorDict:
        obs = torch.rand(size, lanes, 8, generator=generator)
        later = {"observation": torch.rand(size, lanes, 8, generator=generator)}
        later["reward"] = torch.rand(size, lanes, 1, generator=generator)
        later |= {k: torch.rand(size, lanes, 1, generator=generator) < 0.2 for k in ("done", "terminated")}
        now = {"observation": obs, "action": torch.randint(4, (size, lanes), generator=generator)}
        return TensorDict({"robot": now, "next": {"robot": later}}, [size, lanes])

    return cfg, parts, batch


def test_compiled_update_without_guard_checks_computes_what_the_guarded_one_does():
    """After its warm-up calls the compiled loss runs without dynamo's guard evaluation: the same
    losses and the same weights, bit for bit, as the same compiled graph with its guards checked."""
    import torch

    cfg, [(q_fast, loss_fast, opt_fast), (q_slow, loss_slow, opt_slow)], batch = _update_pair(lanes=2)
    fast = F.make_update(cfg, loss_fast, opt_fast, per_lane=True)  # skips the guards from its third call
    torch._dynamo.reset()
    guarded = torch.compile(loss_slow)
    step = torch.compile(opt_slow.step)
    for _ in range(6):
        sample = batch()
        got = fast(sample.clone())
        opt_slow.zero_grad(set_to_none=True)
        lanes = guarded(sample)["loss"].transpose(0, 1).contiguous().mean(-1)
        lanes.sum().backward()
        step()
        assert torch.equal(got, lanes.detach())
    for a, b in zip(q_fast.parameters(), q_slow.parameters(), strict=True):
        assert torch.equal(a, b)


def test_compiled_update_refuses_a_sample_of_another_layout_after_warm_up():
    cfg, [(_, loss, optimizer), _], batch = _update_pair(lanes=1)
    update = F.make_update(cfg, loss, optimizer, per_lane=True)
    update(batch())
    update(batch())
    update(batch())  # without guard checks from here on
    with pytest.raises(ValueError, match=r"^update: a sample of shape \(16, 1\) .* takes one layout$"):
        update(batch(16))
