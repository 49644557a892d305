"""The lean paper loop: the same transitions as the Collector loop, lanes that equal single runs,
eq. 6 per lane, per-lane resume after a kill, learning in a lane, and the TorchRL loggers."""

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential

from marl_nav import cli
from marl_nav.core import Outcome
from marl_nav.evaluation import run_episodes
from marl_nav.policies.dqn import DQNPlanner
from marl_nav.rl import checkpoint as ckpt
from marl_nav.rl import factories as F
from marl_nav.rl import paper_loop
from marl_nav.rl.config import TrainConfig, preset
from marl_nav.rl.env import NavEnv
from marl_nav.rl.train import train
from marl_nav.scenario import load_scenario

RUN_FILES = ("log.csv", "model.pt", "best_model.pt", "selection.csv")

# The room of conftest.py with another layout (a wall cell, the walker elsewhere): same Params.
ROOM_WALLED = '''
name = "room-walled"
description = "5 x 5, one wall cell, one random walker."
max_steps = 12
lidar_range = 3
map = """
....G
.#...
.....
...o.
S....
"""
[obstacles]
policy = "random_walk"
speed = 1
'''

CORRIDOR = '''
name = "corridor"
description = "6 x 2, a corridor above a wall, no obstacles."
max_steps = 8
lidar_range = 3
map = """
S....G
######
"""
'''


def room_config(room, **kw):
    # eager: lanes equal single runs in either mode; compiling costs seconds per run at this budget
    base = dict(
        scenario=room,
        episodes=30,
        max_steps=12,
        eps_decay=0.9,
        checkpoint_every=10,
        eval_episodes=0,
        select_every=10,
        select_episodes=30,
        compile=False,
        logger="none",
    )
    return preset("paper", **(base | kw))


@pytest.fixture(scope="module")
def walled(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("scenario") / "walled.toml"
    path.write_text(ROOM_WALLED)
    return str(path)


@pytest.fixture(scope="module")
def lockstep(room, walled, tmp_path_factory):
    """Seeds 0 and 1 in lockstep on the room; seeds 0 and 1 again with lane 1 on the walled room;
    seed 0 alone."""
    root = tmp_path_factory.mktemp("lockstep")
    cfg = room_config(room)
    same, changed = root / "same", root / "changed"
    paper_loop.run([replace(cfg, seed=s) for s in (0, 1)], [same / "seed-0", same / "seed-1"], progress=False)
    scenarios = [F.make_scenario(cfg), F.make_scenario(cfg, walled)]
    dirs = [changed / "seed-0", changed / "seed-1"]
    paper_loop.run([replace(cfg, seed=s) for s in (0, 1)], dirs, progress=False, scenarios=scenarios)
    train(replace(cfg, seed=0), root / "single-0", progress=False)
    return root


def read_log(path: Path) -> list[dict]:
    return list(csv.DictReader(path.read_text().splitlines()))


def test_lean_and_collector_loops_store_the_same_transitions(room):
    cfg = preset("paper", scenario=room, max_steps=12, buffer_size=200, loop="collector")
    scenario = F.make_scenario(cfg)
    actions = np.random.default_rng(3).integers(0, 4, size=150)
    # TorchRL's path: Collector over NavEnv, a scripted robot playing `actions`, replay buffer writes
    step = iter(actions.tolist())
    robot = TensorDictModule(
        lambda obs: torch.full(obs.shape[:-1], next(step), dtype=torch.int64),
        in_keys=[F.OBS],
        out_keys=[F.ACTION],
    )
    env = NavEnv(scenario, batch_size=[1], seed=11)
    collector = F.make_collector(env, TensorDictSequential(robot, F.make_obstacle_module(scenario)), cfg)
    buffer = F.make_replay_buffer(cfg)
    for t, data in enumerate(collector):
        F.store(buffer, F.robot_transitions(data))
        if t + 1 == len(actions):
            break
    collector.shutdown()
    # the lean path: the core stepped directly, TorchRL's storage written directly
    envs = F.make_lane_envs(cfg, [11], [scenario])
    storage = F.make_lane_storage(cfg)
    for t, a in enumerate(actions):
        obs = envs.robot_obs
        result = envs.step(np.array([a]))
        storage.set(t, F.lane_transitions(obs, np.array([a]), envs.robot_obs, result))
        envs.reset(np.flatnonzero(result.terminated | result.truncated))
    collected, lean = buffer[: len(actions)], storage.get(slice(0, len(actions)))[:, 0]
    ended = int(lean["next", "robot", "done"].sum())
    assert ended >= 10  # the sequence spans many episodes, so resets are compared too
    for key in F.TRANSITION_KEYS:
        assert torch.equal(collected.get(key), lean.get(key)), key


def test_lanes_equal_single_runs_and_do_not_depend_on_each_other(lockstep):
    for name in RUN_FILES:
        single = (lockstep / "single-0" / name).read_bytes()
        assert (lockstep / "same" / "seed-0" / name).read_bytes() == single, name
        # lane 1 played another map: lane 0 is unchanged, byte for byte
        assert (lockstep / "changed" / "seed-0" / name).read_bytes() == single, name
    assert (lockstep / "same" / "seed-1" / "log.csv").read_text() != (
        lockstep / "changed" / "seed-1" / "log.csv"
    ).read_text()


def test_every_lane_decays_epsilon_per_its_own_episodes(lockstep, room):
    cfg = room_config(room)
    logs = [read_log(lockstep / "same" / f"seed-{s}" / "log.csv") for s in (0, 1)]
    for rows in logs:
        assert len(rows) == cfg.episodes
        eps = cfg.eps_start
        for row in rows:  # eq. 6: eps_{e+1} = max(eps_min, eps_e * decay), after each of this lane's episodes
            assert float(row["epsilon"]) == eps
            eps = max(cfg.eps_min, eps * cfg.eps_decay)
    # the lanes finish their episodes at different env steps, so a shared schedule would differ
    assert [r["env_steps"] for r in logs[0]] != [r["env_steps"] for r in logs[1]]


def test_lane_resumes_after_a_kill_between_two_lanes_checkpoints(lockstep, room, tmp_path, monkeypatch):
    cfg = room_config(room)
    dirs = [tmp_path / "seed-0", tmp_path / "seed-1"]
    save, calls = ckpt.save_lane_checkpoint, []

    def killed(*args, **kwargs):
        if len(calls) == 3:  # the second round has written lane 0's checkpoint, not lane 1's
            raise KeyboardInterrupt
        calls.append(1)
        save(*args, **kwargs)

    monkeypatch.setattr(ckpt, "save_lane_checkpoint", killed)
    with pytest.raises(KeyboardInterrupt):
        paper_loop.run([replace(cfg, seed=s) for s in (0, 1)], dirs, progress=False)
    monkeypatch.setattr(ckpt, "save_lane_checkpoint", save)
    steps = [torch.load(d / ckpt.CHECKPOINT, weights_only=True)["counters"]["env_steps"] for d in dirs]
    assert steps[0] > steps[1]  # lanes stopped at different env steps: they resume as two groups
    assert cli.main(["train", "--resume", str(tmp_path), "--no-progress"]) == 0
    for s, d in enumerate(dirs):
        for name in RUN_FILES:
            assert (d / name).read_bytes() == (lockstep / "same" / f"seed-{s}" / name).read_bytes(), (s, name)


def test_lanes_learn_a_tiny_map(tmp_path):
    corridor = tmp_path / "corridor.toml"
    corridor.write_text(CORRIDOR)
    cfg = preset(
        "paper",
        scenario=str(corridor),
        episodes=80,
        max_steps=8,
        eps_decay=0.93,
        eval_episodes=0,
        select_every=0,
        compile=False,
        logger="none",
    )
    dirs = [tmp_path / f"seed-{s}" for s in (0, 1, 2)]
    paper_loop.run([replace(cfg, seed=s) for s in (0, 1, 2)], dirs, progress=False)
    scenario, seeds = load_scenario(corridor), np.arange(1000, 1100)
    for d in dirs:
        rate = np.mean(run_episodes(scenario, DQNPlanner(d), seeds).outcome == Outcome.SUCCESS)
        assert rate >= 0.9, (d.name, rate)  # a random policy succeeds < 5 % here (tests/rl/test_train.py)


def test_compiled_lane_equals_the_compiled_single_run(room, tmp_path):
    cfg = room_config(room, compile=True, episodes=20, select_every=0)
    paper_loop.run([replace(cfg, seed=s) for s in (4, 5)], [tmp_path / "seed-4", tmp_path / "seed-5"], progress=False)
    train(replace(cfg, seed=5), tmp_path / "single-5", progress=False)
    for name in ("log.csv", "model.pt"):
        assert (tmp_path / "seed-5" / name).read_bytes() == (tmp_path / "single-5" / name).read_bytes(), name


def test_cli_seeds_writes_one_run_folder_per_seed(room, tmp_path, capsys):
    out = tmp_path / "runs"
    args = ["train", "--seeds", "2,4", "--scenario", room, "--episodes", "6", "--max-steps", "12"]
    args += ["--eval-episodes", "2", "--eval-scenarios", room, "--no-compile", "--no-progress", "--out", str(out)]
    assert cli.main(args) == 0
    for seed in (2, 4):
        lane = out / f"seed-{seed}"
        for name in ("config.json", "log.csv", "checkpoint.pt", "model.pt", "summary.json", "fig4_success.png"):
            assert (lane / name).is_file(), (lane, name)
        assert len(read_log(lane / "log.csv")) == 6
    assert "seed-2:" in capsys.readouterr().out
    assert cli.main(["train", "--seeds", "3-1", "--out", str(out)]) == 2
    assert "'3-1' must be a seed >= 0 or a range a-b with a <= b" in capsys.readouterr().err
    # a fresh run never writes over another: the folder's runs are refused, left byte for byte
    before = (out / "seed-4" / "log.csv").read_bytes()
    assert cli.main([*args[:2], "4,5", *args[3:]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "seed-4: already holds a run (checkpoint.pt); continue it with --resume" in err
    assert (out / "seed-4" / "log.csv").read_bytes() == before and not (out / "seed-5").exists()


def test_seeds_split_over_worker_processes_equal_the_lockstep_run(lockstep, room, tmp_path, capsys):
    # seeds 0 and 1 trained in two spawned processes, one lane each: the files of the two-lane run
    out = tmp_path / "split"
    args = ["train", "--seeds", "0-1", "--workers", "2", "--scenario", room, "--episodes", "30", "--max-steps", "12"]
    args += ["--eps-decay", "0.9", "--checkpoint-every", "10", "--eval-episodes", "0", "--select-every", "10"]
    args += ["--select-episodes", "30", "--no-compile", "--logger", "none", "--no-progress", "--out", str(out)]
    assert cli.main(args) == 0
    assert f"run directory: {out} (2 seeds, 2 processes)" in capsys.readouterr().out
    for s in (0, 1):
        for name in RUN_FILES:
            assert (out / f"seed-{s}" / name).read_bytes() == (lockstep / "same" / f"seed-{s}" / name).read_bytes()
    # --workers needs seeds to split, and at least one process
    for bad, message in (
        (["--seed", "0", "--workers", "2"], "--workers 2: splits the seeds of --seeds over processes"),
        (["--seeds", "0-1", "--workers", "0"], "--workers 0: must be at least 1"),
    ):
        assert cli.main(["train", *bad, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "bad").exists()


def test_lean_loop_refuses_what_it_does_not_implement():
    with pytest.raises(ValueError, match=r"'loop' = 'lean' runs the paper's algorithm; n_step=3 need --loop collector"):
        preset("paper", n_step=3)
    assert preset("improved").loop == "collector"
    # a config written before the lean loop existed is a Collector run (and resumes as one)
    assert TrainConfig.from_dict({"seed": 3}).loop == "collector" and preset("paper").loop == "lean"


@pytest.mark.parametrize("kind", ["csv", "tensorboard"])
def test_torchrl_logger_writes_the_training_scalars(room, tmp_path, kind):
    if kind == "tensorboard":
        pytest.importorskip("tensorboard")
    cfg = room_config(room, episodes=12, logger=kind, select_every=6)
    train(cfg, tmp_path / "run", progress=False)
    rows = read_log(tmp_path / "run" / "log.csv")
    logs = tmp_path / "run" / F.LOGS / "run"
    if kind == "csv":
        returns = (logs / "scalars" / "train" / "return.csv").read_text().split()
        assert [line.split(",") for line in returns] == [[r["episode"], str(float(r["return"]))] for r in rows]
        validation = (logs / "scalars" / "validation" / "success.csv").read_text().split()
        assert [int(line.split(",")[0]) for line in validation] == [6, 12]
    else:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        events = EventAccumulator(str(logs))
        events.Reload()
        assert {"train/return", "train/success_100", "validation/success"} <= set(events.Tags()["scalars"])
        logged = [(e.step, e.value) for e in events.Scalars("train/return")]
        assert logged == [(int(r["episode"]), pytest.approx(float(r["return"]))) for r in rows]
