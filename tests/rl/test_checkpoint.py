"""Checkpoints: model round trip, exact resume, and one-line errors for bad files."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from marl_nav import cli, models
from marl_nav.policies.dqn import DQNPlanner
from marl_nav.rl import checkpoint as ckpt
from marl_nav.rl.config import preset
from marl_nav.rl.train import train


def room_config(room, **kw):
    base = dict(scenario=room, episodes=40, max_steps=12, eps_decay=0.95, checkpoint_every=20, eval_episodes=0)
    return preset("paper", **(base | kw))


@pytest.fixture(scope="module")
def full_run(room, tmp_path_factory):
    """An uninterrupted 40-episode run (checkpoints at 20 and 40), with the default compiled update."""
    out = tmp_path_factory.mktemp("full")
    train(room_config(room), out, progress=False)
    return out


def test_model_round_trip(full_run):
    net = models.load_model(full_run / models.MODEL)
    state = torch.load(full_run / ckpt.CHECKPOINT, weights_only=True)
    # model.pt holds exactly the online network of the final checkpoint
    for key, value in state["model"]["state_dict"].items():
        assert torch.equal(net.state_dict()[key], value)
    obs = np.random.default_rng(0).random((64, 8), dtype=np.float32)
    planner = DQNPlanner(full_run)
    q = planner.q_values(obs)
    assert q.shape == (64, 4)
    np.testing.assert_array_equal(planner.act_batch(obs), q.argmax(1))
    assert planner.act(obs[3], None) == int(q[3].argmax())
    # the full checkpoint also loads as a model
    reloaded = models.load_model(full_run / ckpt.CHECKPOINT)
    np.testing.assert_array_equal(reloaded(torch.from_numpy(obs)).detach().numpy(), q)


def test_resume_continues_the_episode_count_and_the_curve_exactly(room, full_run, tmp_path):
    cfg = room_config(room)
    train(replace(cfg, episodes=20), tmp_path, progress=False)  # "killed" after its checkpoint at 20
    state = torch.load(tmp_path / ckpt.CHECKPOINT, weights_only=True)
    assert state["counters"]["episode"] == 20 and state["loop"] == "lean" and state["replay"]["len"] > 0
    summary = train(cfg, tmp_path, resume=True, progress=False)
    assert summary["episodes"] == 40
    assert (tmp_path / "log.csv").read_text() == (full_run / "log.csv").read_text()
    a = torch.load(tmp_path / models.MODEL, weights_only=True)["state_dict"]
    b = torch.load(full_run / models.MODEL, weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_truncated_missing_and_foreign_files_give_one_line_errors(full_run, tmp_path):
    data = (full_run / ckpt.CHECKPOINT).read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(
        models.CheckpointError, match=r"truncated\.pt: unreadable checkpoint \(truncated or corrupted\?\)"
    ):
        ckpt.load_checkpoint(truncated, room_config("x"))
    with pytest.raises(models.CheckpointError, match=r"nothing\.pt: model file not found"):
        models.load_model(tmp_path / "nothing.pt")
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(models.CheckpointError, match=r"foreign\.pt: not a marl-nav/dqn-model file"):
        models.load_model(foreign)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint at all")
    with pytest.raises(models.CheckpointError, match="garbage.pt: unreadable") as err:
        DQNPlanner(garbage)
    assert "\n" not in str(err.value)


def test_mismatched_config_is_named(room, full_run):
    with pytest.raises(models.CheckpointError, match=r"different config: hidden=\(128, 64\) \(now \(64,\)\)"):
        ckpt.load_checkpoint(full_run / ckpt.CHECKPOINT, room_config(room, hidden=(64,)))
    # the episode budget may grow on resume
    ckpt.load_checkpoint(full_run / ckpt.CHECKPOINT, room_config(room, episodes=100))


def test_cli_resume_without_checkpoint_is_a_clear_error(tmp_path, capsys):
    assert cli.main(["train", "--resume", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "missing/checkpoint.pt: no checkpoint to resume from" in err


def test_prioritized_batched_run_resumes_with_its_priorities(room, tmp_path):
    cfg = preset(
        "improved",
        scenario=room,
        episodes=60,
        max_steps=12,
        num_envs=2,
        buffer_size=300,
        batch_size=16,
        learning_starts=32,
        target_update=10,
        eval_episodes=0,
        checkpoint_every=30,
        compile=False,
    )
    train(replace(cfg, episodes=30), tmp_path, progress=False)
    state = torch.load(tmp_path / ckpt.CHECKPOINT, weights_only=True)  # no pickled C++ trees inside
    saved = state["replay_buffer"]["_sampler"]["_sum_tree"]
    assert saved.shape == (300,) and saved.sum() > 0
    from marl_nav.rl import factories as F

    buffer = F.make_replay_buffer(cfg)
    ckpt._load_buffer_state(buffer, state["replay_buffer"])
    assert len(buffer) >= 16 and buffer.sample().batch_size == (16,)
    np.testing.assert_array_equal(np.asarray(buffer.sampler._sum_tree[np.arange(300)]), saved.numpy())
    summary = train(cfg, tmp_path, resume=True, progress=False)
    assert summary["episodes"] == 60


def test_a_fresh_run_refuses_a_folder_that_holds_a_run(tmp_path, capsys):
    (tmp_path / ckpt.CHECKPOINT).write_bytes(b"a run's checkpoint")
    assert cli.main(["train", "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{tmp_path}: already holds a run (checkpoint.pt)" in err
    assert f"--resume {tmp_path}" in err
    assert (tmp_path / ckpt.CHECKPOINT).read_bytes() == b"a run's checkpoint"
