"""Snapshot selection: held-out validation seeds, training unchanged, best_model.pt, resume."""

import csv
from dataclasses import replace

import numpy as np
import pytest
import torch

from marl_nav import models
from marl_nav.evaluation import EVAL_SEED_BASE, EVAL_SEED_LIMIT, eval_seeds, validation_seeds
from marl_nav.models import BEST_MODEL
from marl_nav.policies.dqn import DQNPlanner
from marl_nav.rl.config import preset
from marl_nav.rl.selection import SELECTION_LOG, greedy_summary
from marl_nav.rl.train import train
from marl_nav.scenario import load_scenario


def room_config(room, **kw):
    # compile=False: compiling the update costs seconds, more than it saves at this budget
    base = dict(
        scenario=room, episodes=40, max_steps=12, eps_decay=0.9, checkpoint_every=20, eval_episodes=0, compile=False
    )
    return preset("paper", **(base | dict(select_every=10, select_episodes=50) | kw))


@pytest.fixture(scope="module")
def selected_run(room, tmp_path_factory):
    out = tmp_path_factory.mktemp("selected")
    summary = train(room_config(room), out, progress=False)
    return out, summary


def read_rows(path):
    return list(csv.DictReader(path.read_text().splitlines()))


def test_validation_seeds_are_disjoint_from_the_test_seeds():
    assert validation_seeds(3).tolist() == [2_000_000, 2_000_001, 2_000_002]
    assert validation_seeds(1).min() >= EVAL_SEED_BASE + EVAL_SEED_LIMIT > eval_seeds(EVAL_SEED_LIMIT).max()
    with pytest.raises(ValueError, match="validation episodes must be >= 1"):
        validation_seeds(0)


def test_selection_does_not_change_training(room, selected_run, tmp_path):
    out, _ = selected_run
    train(room_config(room, select_every=0), tmp_path, progress=False)
    assert (tmp_path / "log.csv").read_text() == (out / "log.csv").read_text()
    assert (tmp_path / models.MODEL).read_bytes() == (out / models.MODEL).read_bytes()  # equal weights, equal files
    assert not (tmp_path / BEST_MODEL).exists() and not (tmp_path / SELECTION_LOG).exists()


def test_best_model_is_the_best_validated_snapshot(room, selected_run):
    out, summary = selected_run
    rows = read_rows(out / SELECTION_LOG)
    assert [int(r["episode"]) for r in rows] == [10, 20, 30, 40]
    scores = [float(r["val_success"]) for r in rows]
    first_best = int(np.argmax(scores))  # ties: the earlier snapshot
    assert [int(r["best"]) for r in rows][first_best] == 1
    assert summary["selection"]["best_episode"] == int(rows[first_best]["episode"])
    assert summary["selection"]["best_val_success"] == pytest.approx(max(scores))
    # best_model.pt replays to its recorded validation score, and the planner prefers it in a run dir
    best = models.load_model(out / BEST_MODEL)
    score = greedy_summary(best, load_scenario(room), validation_seeds(50))["success_rate"]
    assert score == pytest.approx(max(scores))
    obs = np.random.default_rng(0).random((32, 8), dtype=np.float32)
    np.testing.assert_array_equal(DQNPlanner(out).q_values(obs), best(torch.from_numpy(obs)).detach().numpy())
    # the learner beats the first snapshot's greedy play at some point of this run, else the check is empty
    assert max(scores) > min(scores)


def test_resumed_run_selects_like_an_uninterrupted_one(room, selected_run, tmp_path):
    out, _ = selected_run
    cfg = room_config(room)
    train(replace(cfg, episodes=20), tmp_path, progress=False)
    (tmp_path / BEST_MODEL).unlink()  # lost with the crash: the checkpoint restores it
    train(cfg, tmp_path, resume=True, progress=False)
    assert (tmp_path / SELECTION_LOG).read_text() == (out / SELECTION_LOG).read_text()
    a = torch.load(tmp_path / BEST_MODEL, weights_only=True)["state_dict"]
    b = torch.load(out / BEST_MODEL, weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
