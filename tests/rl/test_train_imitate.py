"""DAgger from a planner (`--algorithm dagger`): a tiny run that learns, rounds that do not depend on
the worker count, the `ppo` planner playing its actor, and the refusals."""

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from marl_nav.core import Outcome
from marl_nav.evaluation import eval_seeds, run_episodes
from marl_nav.policies.hindsight import Scores
from marl_nav.policies.planner import RandomPlanner
from marl_nav.policies.registry import make_planner
from marl_nav.rl import factories as F
from marl_nav.rl import train_imitate as T
from marl_nav.rl.config import preset
from marl_nav.rl.train import train


def tiny(room, **changes):
    cfg = preset(
        "imitate", scenario=room, max_steps=12, sensing_radius=3, scenario_overrides={}, expert_args={"samples": 16},
        rounds=3, round_episodes=40, hidden=(32, 32), epochs=30, minibatch_size=64, processes=1, select_episodes=50,
        eval_episodes=200, eval_scenarios=(room,), logger="none",
    )  # fmt: skip
    return replace(cfg, **changes)


@pytest.fixture(scope="module")
def run(room, tmp_path_factory):
    out = tmp_path_factory.mktemp("dagger")
    return out, train(tiny(room), out, progress=False)


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_tiny_dagger_learns_far_above_random(room, run):
    out, summary = run
    scenario = F.make_scenario(tiny(room), room)
    random = np.mean(run_episodes(scenario, RandomPlanner(), eval_seeds(200)).outcome == Outcome.SUCCESS)
    learned = summary["evaluation"][room]["success_rate"]
    assert random < 0.25 and learned > random + 0.5, (random, learned)
    for name in ("config.json", "log.csv", "rounds.csv", "model.pt", "model-r2.pt", "best_model.pt", "selection.csv"):
        assert (out / name).is_file(), name
    log, rounds = rows(out / "log.csv"), rows(out / "rounds.csv")
    assert len(log) == 3 * 40 and [r["driver"] for r in log[::40]] == ["expert", "actor", "actor"]
    assert [int(r["round"]) for r in rounds] == [0, 1, 2]
    # every step played is labelled: the labels of a round are the steps of its episodes
    for r in rounds:
        assert int(r["new_labels"]) == sum(int(e["steps"]) for e in log if e["round"] == r["round"])
    assert summary["labels"] == sum(int(e["steps"]) for e in log)


def test_rounds_do_not_depend_on_the_worker_count(room, run, tmp_path):
    out, _ = run
    cfg = replace(tiny(room), rounds=2, select_every=0, eval_episodes=0, processes=2)
    train(cfg, tmp_path / "two", progress=False)
    assert (tmp_path / "two" / "log.csv").read_text().splitlines() == (out / "log.csv").read_text().splitlines()[:81]
    first, second = (torch.load(p / "model-r1.pt", weights_only=False) for p in (out, tmp_path / "two"))
    for key, value in first["state_dict"].items():
        assert torch.equal(value, second["state_dict"][key]), key


def test_play_labels_every_step_with_the_experts_action(room):
    cfg = tiny(room)
    obs, labels, outcomes, steps = T.play_labelled(cfg, None, T.round_seeds(cfg, 0)[:5])
    assert len(obs) == len(labels) == steps.sum() and obs.dtype == np.float32
    # the expert drove: replaying its episodes gives the same outcomes
    expert = T.make_expert(cfg)
    again = run_episodes(F.make_scenario(cfg), expert, T.round_seeds(cfg, 0)[:5])
    assert again.outcome.tolist() == outcomes.tolist() and again.steps.tolist() == steps.tolist()


def test_round_seeds_avoid_the_frozen_ranges(room):
    cfg = tiny(room, seed=3, rounds=5, round_episodes=1000)
    seeds = np.concatenate([T.round_seeds(cfg, r) for r in range(5)])
    assert len(set(seeds.tolist())) == 5000 and seeds.min() >= T.TRAIN_SEED_BASE > 3_001_000
    assert set(seeds.tolist()).isdisjoint(T.round_seeds(replace(cfg, seed=4), 0).tolist())


def test_the_ppo_planner_plays_the_actor_as_the_run_evaluated_it(room, run):
    out, summary = run
    planner = make_planner("ppo", checkpoint=str(out / "model.pt"), shield_depth=2)
    scenario = F.make_scenario(tiny(room), room)
    success = np.mean(run_episodes(scenario, planner, eval_seeds(200)).outcome == Outcome.SUCCESS)
    assert success == summary["evaluation"][room]["success_rate"]


def test_refusals_in_one_line(room, tmp_path):
    for changes, words in [
        ({"observation": "paper"}, "'observation' = 'paper' is invalid; allowed: local"),
        ({"shield": True}, "'shield' = True is invalid"),
        ({"drive_shield_depth": 3}, "'drive_shield_depth' = 3 is invalid; allowed: 0, 1, 2"),
        ({"rounds": 0}, "'rounds' = 0 is invalid"),
    ]:
        with pytest.raises(ValueError, match=words) as err:
            tiny(room, **changes)
        assert "\n" not in str(err.value)
    with pytest.raises(
        ValueError, match="'augment' = True is invalid; allowed: false, or true with --algorithm dagger"
    ):
        preset("ppo", augment=True)
    with pytest.raises(ValueError, match="'labels' = 'scores' is invalid; allowed: action, or scores with --algo"):
        preset("ppo", labels="scores")
    with pytest.raises(ValueError, match="'label_temperature' = 0 is invalid; allowed: > 0"):
        tiny(room, labels="scores", label_temperature=0)
    with pytest.raises(ValueError, match="'labels' = 'scores' needs an expert that scores every action") as err:
        train(tiny(room, labels="scores", expert="astar", expert_args={}), tmp_path / "z", progress=False)
    assert "\n" not in str(err.value) and not (tmp_path / "z" / "log.csv").exists()
    with pytest.raises(ValueError, match="config fields 'expert' / 'expert_args' .* unknown planner 'nope'") as err:
        train(tiny(room, expert="nope"), tmp_path / "x", progress=False)
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="enter") as err:  # hindsight refuses the "enter" reading before any play
        train(tiny(room, collision="enter"), tmp_path / "y", progress=False)
    assert "\n" not in str(err.value) and not (tmp_path / "y" / "log.csv").exists()


def test_the_imitate_planner_plays_a_runs_last_rounds_as_one_policy(room, run):
    out, _ = run
    planner = make_planner("imitate", checkpoint=str(out), members=2)
    assert planner.checkpoint == f"{out / 'model-r1.pt'},{out / 'model-r2.pt'}"
    assert (planner.shield, planner.shield_depth, planner.shield_max_speed) == (True, 2, 0)
    alone = make_planner("imitate", checkpoint=str(out), members=1)  # the last round: model.pt's weights
    final = make_planner("ppo", checkpoint=str(out / "model.pt"), shield_depth=2)
    scenario = F.make_scenario(tiny(room), room)
    obs = scenario.initial_state(list(range(64)))
    from marl_nav import core

    window = core.observe(scenario.params(), obs, obstacles=False)[0]
    assert np.array_equal(alone.act_batch(window), final.act_batch(window))
    for bad, words in [({"members": 4}, "3 round snapshots"), ({"members": 0}, "members must be an integer >= 1")]:
        with pytest.raises(ValueError, match=words) as err:
            make_planner("imitate", checkpoint=str(out), **bad)
        assert "\n" not in str(err.value)


def test_the_shipped_imitate_planner_reads_its_layout_and_beats_astar_at_4x():
    from marl_nav.scenario import load_scenario

    planner = make_planner("imitate")
    assert [p.split("/")[-2:] for p in planner.checkpoint.split(",")] == [
        ["imitate", "model-r5.pt"], ["imitate", "model-r6.pt"], ["imitate", "model-r7.pt"]
    ]  # fmt: skip
    assert (planner.shield, planner.shield_depth) == (True, 2)
    assert planner.scenario_overrides == {
        "observation": "local", "actions": 5, "sensing_radius": 5, "observe_speed": True, "observe_goal_field": True,
        "observe_forecast": True,
    }  # fmt: skip
    seeds = eval_seeds(60)  # the harness's first test seeds of B at 4x (1000 seeds: 69.3 % against astar's 43.7)
    players = {"imitate": planner, "astar": make_planner("astar")}
    scenarios = {
        name: load_scenario("B", speed=4, **getattr(p, "scenario_overrides", {})) for name, p in players.items()
    }
    success = {
        name: np.mean(run_episodes(scenarios[name], p, seeds).outcome == Outcome.SUCCESS) for name, p in players.items()
    }
    assert success["imitate"] > success["astar"] + 0.1, success


def test_augmented_dagger_learns_and_maps_its_labels(room, tmp_path):
    cfg = tiny(room, augment=True, rounds=2, select_every=0)
    summary = train(cfg, tmp_path / "aug", progress=False)
    assert summary["evaluation"][room]["success_rate"] > 0.75  # random: below 0.25 (the test above)
    # the fit saw the mapped labels: one pass over a set of right-moves also teaches the other three
    scenario = F.make_scenario(cfg, room)
    net = T.make_actor(cfg, scenario)
    sym = T.symmetries(cfg, scenario)
    obs = torch.zeros((1, net.obs_dim))
    got, labels = sym.apply(obs.repeat(8, 1), torch.zeros(8, dtype=torch.int64), torch.arange(8))
    assert sorted(set(labels.tolist())) == [0, 1, 2, 3]  # right maps to right, left, up, down, never wait
    assert T.symmetries(replace(cfg, augment=False), scenario) is None


def test_augment_refuses_a_grid_that_is_not_square(room, tmp_path):
    with open(room) as f:
        rows = f.read().split("\n")
    first = rows.index("....G")
    narrow = "\n".join(rows[: first + 1] + rows[first + 2 :])  # one free map row fewer: 5 wide, 4 high
    path = tmp_path / "narrow.toml"
    path.write_text(narrow)
    with pytest.raises(ValueError, match="'augment' = True needs a square grid; scenario .* is 5 x 4") as err:
        train(tiny(str(path), augment=True), tmp_path / "n", progress=False)
    assert "\n" not in str(err.value)


def test_soft_targets_price_each_action_from_the_experts_tallies(room):
    cfg = tiny(room, labels="scores", label_temperature=2.0, label_failure_steps=100)
    # 4 futures; action 0 wins all in 10 steps each, 1 all in 12, 2 three in 10 (one loss), 3 none
    scores = Scores(wins=np.array([4, 4, 3, 0]), steps=np.array([40, 48, 30, 0]), survived=np.zeros(4), horizon=20,
                    futures=4)  # fmt: skip
    cost = np.array([10.0, 12.0, (30 + 100) / 4, 100.0])
    want = np.exp(-(cost - 10) / 2)
    np.testing.assert_allclose(T.soft_targets(scores, cfg), want / want.sum(), rtol=1e-6)


def test_dagger_on_scores_learns_and_labels_with_distributions(room, tmp_path):
    cfg = tiny(room, labels="scores")
    obs, labels, outcomes, steps = T.play_labelled(cfg, None, T.round_seeds(cfg, 0)[:5])
    assert labels.shape == (len(obs), 5) and labels.dtype == np.float32
    np.testing.assert_allclose(labels.sum(-1), 1, rtol=1e-5)
    picks = T.play_labelled(tiny(room), None, T.round_seeds(cfg, 0)[:5])[1]  # the same expert, its picks
    assert np.mean(labels.argmax(-1) == picks) > 0.9  # the two orders mostly agree (soft_targets)
    summary = train(replace(cfg, select_every=0), tmp_path / "soft", progress=False)
    assert summary["evaluation"][room]["success_rate"] > 0.75  # random: below 0.25 (the test above)


def test_mixed_rounds_play_the_drawn_scenario_of_each_seed(room, tmp_path):
    other = tmp_path / "other.toml"
    other.write_text(Path(room).read_text().replace("....G", "...G."))  # the goal one cell left: another map
    cfg = tiny(room, mix_scenarios=(str(other),), mix_share=0.5)
    seeds = T.round_seeds(cfg, 0)[:12]
    which = T.episode_scenarios(cfg, seeds)
    assert 0 < which.sum() < len(seeds) and which.tolist() == T.episode_scenarios(cfg, seeds).tolist()
    assert not T.episode_scenarios(tiny(room), seeds).any()
    _, _, outcomes, steps = T.play_labelled(cfg, None, seeds)
    expert = T.make_expert(cfg)
    for index, name in ((0, room), (1, str(other))):  # the expert's episodes replayed on each map alone
        mine = seeds[which == index]
        again = run_episodes(F.make_scenario(cfg, name), expert, mine)
        assert again.steps.tolist() == steps[which == index].tolist()
        assert again.outcome.tolist() == outcomes[which == index].tolist()
    many = T.episode_scenarios(replace(cfg, mix_share=0.25), T.round_seeds(replace(cfg, round_episodes=4000), 0))
    assert 0.22 < np.mean(many > 0) < 0.28


def test_mix_refusals_in_one_line(room, tmp_path):
    for changes, words in [
        ({"mix_share": 0.5}, "'mix_share' = 0.5 is invalid; allowed: 0..1; above 0 only with --mix-scenarios"),
        ({"mix_scenarios": ("A",)}, r"'mix_scenarios' = \('A',\) is invalid; allowed: \(\), or scenarios with"),
    ]:
        with pytest.raises(ValueError, match=words) as err:
            tiny(room, **changes)
        assert "\n" not in str(err.value)
    with pytest.raises(
        ValueError, match="'mix_scenarios': 'A' is 15 x 15, the training scenario .* 5 x 5; allowed"
    ) as err:
        train(tiny(room, mix_scenarios=("A",), mix_share=0.5), tmp_path / "m", progress=False)
    assert "\n" not in str(err.value)
