"""The robot's PPO: a tiny-budget run that learns, the `ppo` planner's loading and refusals, the CNN's specs."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs.utils import check_env_specs

from marl_nav import core
from marl_nav.core import FORECAST_FEATURES, Outcome
from marl_nav.evaluation import eval_seeds, run_episodes
from marl_nav.models import CheckpointError
from marl_nav.policies.planner import RandomPlanner
from marl_nav.policies.ppo import PPOPlanner
from marl_nav.policies.registry import make_planner
from marl_nav.rl import factories as F
from marl_nav.rl.config import preset
from marl_nav.rl.modules import obstacle_module
from marl_nav.rl.train import train


def tiny(room, **changes):
    cfg = preset(
        "ppo", scenario=room, max_steps=12, num_envs=16, rollout_steps=32, minibatch_size=256,
        max_env_steps=16 * 32 * 12, hidden=(32, 32), lr=1e-3, eval_episodes=200, eval_scenarios=(room,),
        select_every=4, select_episodes=50, logger="none", scenario_overrides={},
    )  # fmt: skip
    return replace(cfg, **changes)


@pytest.fixture(scope="module")
def run(room, tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    return out, train(tiny(room), out, progress=False)


def test_tiny_ppo_learns_far_above_random(room, run):
    out, summary = run
    scenario = F.make_scenario(tiny(room), room)
    seeds = eval_seeds(200)
    random = np.mean(run_episodes(scenario, RandomPlanner(), seeds).outcome == Outcome.SUCCESS)
    learned = summary["evaluation"][room]["success_rate"]
    assert random < 0.25 and learned > random + 0.5, (random, learned)
    for name in ("config.json", "log.csv", "batches.csv", "model.pt", "best_model.pt", "selection.csv"):
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text())["env_steps"] == 16 * 32 * 12


def test_same_seed_same_log(room, run, tmp_path):
    out, _ = run
    train(replace(tiny(room), max_env_steps=16 * 32 * 2, select_every=0, eval_episodes=0), tmp_path / "a", False)
    first = (tmp_path / "a" / "log.csv").read_text()
    assert first and first.splitlines()[1:] == (out / "log.csv").read_text().splitlines()[1 : len(first.splitlines())]


def test_planner_loads_the_run_and_plays_as_in_training(room, run):
    out, summary = run
    planner = make_planner("ppo", checkpoint=str(out / "model.pt"))
    scenario = F.make_scenario(tiny(room), room)
    success = np.mean(run_episodes(scenario, planner, eval_seeds(200)).outcome == Outcome.SUCCESS)
    assert success == summary["evaluation"][room]["success_rate"]
    assert planner.scenario_overrides == {
        "observation": "local", "actions": 5, "sensing_radius": 3, "observe_speed": True, "observe_goal_field": True,
        "observe_forecast": False,
    }  # fmt: skip


def test_planner_refuses_another_observation_layout_in_one_line(room, run):
    out, _ = run
    planner = PPOPlanner(out)
    base = F.make_scenario(tiny(room), room)
    state = base.initial_state([0])
    for change, given in [
        ({"observe_goal_field": False}, "local (R 3, speed), 5 actions"),
        ({"observe_speed": False}, "local (R 3, goal field), 5 actions"),
        ({"sensing_radius": 2}, "local (R 2, goal field, speed), 5 actions"),
        ({"actions": 4}, "local (R 3, goal field, speed), 4 actions"),
        ({"observe_forecast": True}, "local (R 3, goal field, speed, forecast), 5 actions"),
        ({"observation": "paper", "observe_speed": False, "observe_goal_field": False}, "paper, 5 actions"),
    ]:
        with pytest.raises(ValueError, match="ppo planner") as err:
            planner.reset(base.with_overrides(**change), state, 0)
        message = str(err.value)
        assert "\n" not in message and message.endswith(
            f"the scenario gives observation {given}; load the scenario with the planner's scenario_overrides"
        ), message
        assert "trained on observation local (R 3, goal field, speed), 5 actions" in message
    with pytest.raises(ValueError, match="reads 201 observation values, the scenario gives 8"):
        planner.act_batch(np.zeros((2, 8), np.float32))


def test_a_run_with_the_forecast_plays_with_it(room, tmp_path):
    cfg = tiny(room, observe_forecast=True, max_env_steps=16 * 32 * 2, select_every=0, eval_episodes=0)
    train(cfg, tmp_path, progress=False)
    planner = PPOPlanner(tmp_path)
    assert planner.scenario_overrides["observe_forecast"] is True
    assert planner.net.layout["features"][-10:] == list(FORECAST_FEATURES)
    scenario = F.make_scenario(cfg, room).with_overrides(**planner.scenario_overrides)
    assert len(run_episodes(scenario, planner, eval_seeds(5)).outcome) == 5  # plays its own layout
    with pytest.raises(ValueError, match="the scenario gives observation local \\(R 3, goal field, speed\\), 5"):
        planner.reset(scenario.with_overrides(observe_forecast=False), scenario.initial_state([0]), 0)
    with pytest.raises(ValueError, match="reads 211 observation values, the scenario gives 201"):
        planner.act_batch(np.zeros((2, 201), np.float32))


def test_an_ensemble_plays_the_argmax_of_its_members_mean_probabilities(room, run, tmp_path):
    from marl_nav.models import atomic_torch_save
    from marl_nav.policies.ppo import load_actor, ppo_payload

    out, _ = run
    last, first = out / "model.pt", tmp_path / "other.pt"
    other = load_actor(last)
    with torch.no_grad():  # a second actor: the run's with its output layer moved
        other.mlp[-1].weight.add_(torch.randn(other.mlp[-1].weight.shape, generator=torch.Generator().manual_seed(0)))
    atomic_torch_save(ppo_payload(other), first)
    scenario = F.make_scenario(tiny(room), room)
    obs = core.observe(scenario.params(), scenario.initial_state(list(range(64))), obstacles=False)[0]
    ensemble = PPOPlanner(f"{first},{last}")
    with torch.no_grad():
        p_first, p_last = (load_actor(p).forward_flat(torch.from_numpy(obs)).softmax(-1) for p in (first, last))
    assert (p_first - p_last).abs().max() > 0.01  # two different snapshots
    assert np.array_equal(ensemble.act_batch(obs), ((p_first + p_last) / 2).argmax(-1).numpy())
    assert np.array_equal(PPOPlanner(f"{last},{last}").act_batch(obs), PPOPlanner(last).act_batch(obs))
    renamed = [name if name != "speed" else "k" for name in other.layout["features"]]  # another layout, same sizes
    atomic_torch_save(dict(ppo_payload(other), layout=dict(other.layout, features=renamed)), tmp_path / "m.pt")
    with pytest.raises(ValueError, match=f"ensemble: {tmp_path / 'm.pt'} has layout .*, {last} has .*; the members"):
        PPOPlanner(f"{last},{tmp_path / 'm.pt'}")

    # a member trained under the shield beside one trained without: the play-time shield masks for both
    from marl_nav.policies.shield import allowed

    atomic_torch_save(dict(ppo_payload(other), shield=True), tmp_path / "s.pt")
    mixed = PPOPlanner(f"{last},{tmp_path / 's.pt'}", shield=True)
    assert not mixed.net.shield and PPOPlanner(f"{tmp_path / 's.pt'},{tmp_path / 's.pt'}").net.shield
    ok = allowed(mixed.net.risk(*mixed.net.split(torch.from_numpy(obs))))
    taken = torch.from_numpy(mixed.act_batch(obs))[:, None]
    assert torch.gather(ok, -1, taken).all() and (~ok).any()


def test_planner_refuses_a_dqn_file(tmp_path):
    from marl_nav.models import atomic_torch_save, model_payload, q_network

    atomic_torch_save(model_payload(q_network(8, 4, (8,))), tmp_path / "model.pt")
    with pytest.raises(CheckpointError, match="not a marl-nav/ppo-model file"):
        PPOPlanner(tmp_path)


def test_cnn_specs_and_rollout(room):
    cfg = tiny(room, network="cnn", cnn_channels=(4, 8))
    env = F.make_env(cfg, seed=0)
    check_env_specs(env)
    actor, critic = F.make_robot_actor_critic(cfg, env)
    policy = TensorDictSequential(actor, critic, obstacle_module("random_walk", "obstacle"))
    data = env.rollout(20, policy, break_when_any_done=False)
    assert all(env.full_action_spec[F.ACTION].is_in(data[F.ACTION][:, t]) for t in range(20))
    assert data[F.STATE_VALUE].shape == (16, 20, 1, 1) and data[F.LOG_PROB].shape == (16, 20, 1)
    net = actor.module[0].module
    flat = data["robot", "observation"][:, 0]
    assert torch.equal(net.forward_flat(flat), net(data[F.WINDOW][:, 0], data[F.FEATURES][:, 0]))


def test_shielded_actor_samples_only_allowed_actions(room):
    from marl_nav.policies.shield import allowed

    cfg = tiny(room, shield=True)
    env = F.make_env(cfg, seed=0)
    actor, critic = F.make_robot_actor_critic(cfg, env)
    policy = TensorDictSequential(actor, critic, obstacle_module("random_walk", "obstacle"))
    data = env.rollout(20, policy, break_when_any_done=False)
    net = actor.module[0].module
    ok = allowed(net.risk(data[F.WINDOW], data[F.FEATURES]))  # [16, 20, 1, 5]
    taken = data[F.ACTION].unsqueeze(-1)
    assert net.shield and torch.gather(ok, -1, taken).all()
    assert (~ok).any(), "no action was ever vetoed: the rollout does not test the mask"


def test_config_refusals(room):
    with pytest.raises(ValueError, match="'loop' = 'lean' is invalid"):
        tiny(room, loop="lean")
    with pytest.raises(ValueError, match="'network' = 'cnn' is invalid; allowed: cnn needs --observation local"):
        tiny(room, network="cnn", observation="paper")
    with pytest.raises(ValueError, match="'minibatch_size' = 1000 is invalid"):
        tiny(room, minibatch_size=1000)
    with pytest.raises(ValueError, match="'shield' = True is invalid; allowed: false, or true with --algorithm ppo"):
        tiny(room, shield=True, observation="paper", network="mlp")
    with pytest.raises(ValueError, match="'blind_channels' = .'motion',. is invalid; allowed: none, or with"):
        tiny(room, blind_channels=("motion",))
    for bad in ({"shield": False}, {"observe_speed": False}):
        with pytest.raises(ValueError, match="'shield_max_speed' = 2 is invalid; allowed: 0, or an integer >= 1 with"):
            tiny(room, **({"shield": True, "observe_speed": True, "shield_max_speed": 2} | bad))
    cfg = tiny(room, shield=True, shield_max_speed=2)
    actor, _ = F.make_robot_actor_critic(cfg, F.make_env(cfg, seed=0))
    assert actor.module[0].module.shield_max_speed == 2


def test_linear_lr_schedule_falls_per_batch_to_lr_over_n(room, tmp_path):
    from marl_nav.rl.config import preset as dqn_preset

    with pytest.raises(ValueError, match="'lr_schedule' = 'linear' is invalid; allowed: constant, or linear with"):
        dqn_preset("robust", lr_schedule="linear")
    with pytest.raises(ValueError, match="'lr_schedule' = 'cosine' is invalid"):
        tiny(room, lr_schedule="cosine")
    cfg = tiny(room, lr_schedule="linear", logger="csv", max_env_steps=16 * 32 * 3, select_every=0, eval_episodes=0)
    train(cfg, tmp_path / "lin", progress=False)
    (rates,) = (tmp_path / "lin" / "logs").rglob("train/lr.csv")
    steps, lrs = np.loadtxt(rates, delimiter=",", ndmin=2).T
    assert steps.tolist() == [512, 1024, 1536] and np.allclose(lrs, [1e-3, 1e-3 * 2 / 3, 1e-3 / 3])
    train(replace(cfg, lr_schedule="constant"), tmp_path / "const", progress=False)
    lin, const = ((tmp_path / run / "log.csv").read_text().splitlines() for run in ("lin", "const"))
    first = sum(int(row.split(",")[-1]) <= 1024 for row in const[1:])  # episodes of the first two batches
    assert lin[: first + 1] == const[: first + 1] and lin != const  # the same first update, then slower ones


def test_blind_channels_are_not_read(room, tmp_path):
    from marl_nav.core import LOCAL_CHANNELS
    from marl_nav.policies.ppo import load_actor, ppo_payload
    from marl_nav.rl.config import CHANNELS

    assert CHANNELS == LOCAL_CHANNELS
    cfg = tiny(room, blind_channels=("walkers_before",))
    actor, critic = F.make_robot_actor_critic(cfg, F.make_env(cfg, seed=0))
    net, value = actor.module[0].module, critic.module
    channels, side = net.layout["channels"], net.side
    window, features = torch.rand(8, len(channels), side, side), torch.rand(8, len(net.layout["features"]))
    other = window.clone()
    other[:, channels.index("walkers_before")] = torch.rand(8, side, side)  # another motion layer
    assert torch.equal(net(window, features), net(other, features))
    assert torch.equal(value(window, features), value(other, features))
    other[:, channels.index("walkers")] = torch.rand(8, side, side)  # the walkers now are read
    assert not torch.equal(net(window, features), net(other, features))
    torch.save(ppo_payload(net), tmp_path / "model.pt")
    assert load_actor(tmp_path / "model.pt").blind == ("walkers_before",)


def test_shipped_checkpoint_loads_with_its_layout():
    planner = make_planner("ppo")
    assert planner.checkpoint.name == "best_model.pt" and planner.checkpoint.parent.name == "ppo"
    assert planner.net.obs_dim == 201 and planner.scenario_overrides == {
        "observation": "local", "actions": 5, "sensing_radius": 3, "observe_speed": True, "observe_goal_field": True,
        "observe_forecast": False,
    }  # fmt: skip


def test_shipped_navigator_loads_with_its_window_and_the_look_ahead():
    planner = make_planner("ppo-nav")
    assert planner.checkpoint.name == "best_model.pt" and planner.checkpoint.parent.name == "ppo-nav"
    assert (planner.shield, planner.shield_depth) == (True, 2)  # its defaults: played with the look-ahead
    assert planner.net.obs_dim == 4 * 11 * 11 + 5 and planner.scenario_overrides == {
        "observation": "local", "actions": 5, "sensing_radius": 5, "observe_speed": True, "observe_goal_field": True,
        "observe_forecast": False,
    }  # fmt: skip
    assert make_planner("ppo-nav", shield_depth=1).shield_depth == 1
    with pytest.raises(ValueError, match=r"ppo planner: shield_depth must be one of \(1, 2\), got 3"):
        make_planner("ppo-nav", shield_depth=3)


def test_shipped_navigator_solves_the_unseen_maze_where_ppo_does_not():
    from marl_nav.scenario import load_scenario

    seeds = eval_seeds(5)  # the harness's first test seeds (docs/results.md: 1000 of them per cell)
    outcomes = {}
    for name in ("ppo-nav", "ppo"):
        planner = make_planner(name)  # each loads its checkpoint once and plays with its own layout
        scenario = load_scenario("unseen/maze", **planner.scenario_overrides)
        outcomes[name] = run_episodes(scenario, planner, seeds).outcome
    assert (outcomes["ppo-nav"] == Outcome.SUCCESS).all(), outcomes
    assert (outcomes["ppo"] != Outcome.SUCCESS).all(), outcomes  # 0.0 % of 1000 seeds: no detour this long


def test_shipped_speed_policy_reads_the_forecast_and_beats_astar_at_4x():
    from marl_nav.scenario import load_scenario

    planner = make_planner("ppo-speed")
    assert planner.checkpoint.name == "best_model.pt" and planner.checkpoint.parent.name == "ppo-speed"
    # the look-ahead up to 3x (where it paid on held-out episodes), as trained above
    assert (planner.shield, planner.shield_depth, planner.shield_max_speed) == (True, 2, 3)
    assert planner.net.obs_dim == 4 * 11 * 11 + 5 + 10 and planner.scenario_overrides == {
        "observation": "local", "actions": 5, "sensing_radius": 5, "observe_speed": True, "observe_goal_field": True,
        "observe_forecast": True,
    }  # fmt: skip
    seeds = eval_seeds(60)  # the harness's first test seeds of B at 4x (1000 seeds: 67.0 % against astar's 43.7)
    success = {}
    for name in ("ppo-speed", "astar"):
        player = planner if name == "ppo-speed" else make_planner(name)
        scenario = load_scenario("B", speed=4, **getattr(player, "scenario_overrides", {}))
        success[name] = np.mean(run_episodes(scenario, player, seeds).outcome == Outcome.SUCCESS)
    assert success["ppo-speed"] > success["astar"] + 0.1, success


def test_shield_max_speed_shields_the_slow_walkers_only():
    from marl_nav.scenario import load_scenario

    plain = make_planner("ppo-speed", shield=False, shield_depth=1, shield_max_speed=0)
    shielded = make_planner("ppo-speed", shield_max_speed=0)
    split = make_planner("ppo-speed")  # its defaults: shield=True, shield_depth=2, shield_max_speed=3
    obs = {}
    for k in (2, 5):  # the first observations of 200 training layouts at each speed
        scenario = load_scenario("train", speed=k, **plain.scenario_overrides)
        obs[k] = core.observe(scenario.params(), scenario.initial_state(list(range(200))), obstacles=False)[0]
    both = np.concatenate([obs[2], obs[5]])
    acts = split.act_batch(both)
    assert np.array_equal(acts[:200], shielded.act_batch(obs[2])) and np.array_equal(
        acts[200:], plain.act_batch(obs[5])
    )
    for k in (2, 5):  # the shield changes some of these actions at both speeds: the split is seen
        assert not np.array_equal(shielded.act_batch(obs[k]), plain.act_batch(obs[k])), k
    for bad, message in [
        ({"shield_max_speed": -1}, "shield_max_speed must be an integer >= 0"),
        ({"shield": False, "shield_depth": 1}, "shield_max_speed needs shield=True"),
    ]:
        with pytest.raises(ValueError, match=message):
            make_planner("ppo-speed", **bad)


def test_init_actor_starts_from_a_saved_actor_and_the_warmup_trains_the_critic_only(room, run, tmp_path):
    out, _ = run
    saved = torch.load(out / "model.pt", weights_only=False)["state_dict"]
    cfg = replace(
        tiny(room), init_actor=str(out / "model.pt"), max_env_steps=16 * 32 * 2, select_every=0, eval_episodes=0
    )
    train(replace(cfg, critic_warmup=2), tmp_path / "warm", progress=False)  # both batches: the critic only
    kept = torch.load(tmp_path / "warm" / "model.pt", weights_only=False)["state_dict"]
    assert all(torch.equal(saved[key], kept[key]) for key in saved)
    train(replace(cfg, critic_warmup=1), tmp_path / "one", progress=False)  # the second batch moves the actor
    moved = torch.load(tmp_path / "one" / "model.pt", weights_only=False)["state_dict"]
    assert not all(torch.equal(saved[key], moved[key]) for key in saved)
    # the first batch was played by the saved actor: the same episodes as a warm run's
    first = (tmp_path / "warm" / "log.csv").read_text().splitlines()
    assert first[1:4] == (tmp_path / "one" / "log.csv").read_text().splitlines()[1:4]


def test_init_actor_refuses_another_network_and_other_algorithms(room, run, tmp_path):
    out, _ = run
    with pytest.raises(
        ValueError, match=r"'init_actor' = .*model.pt': its hidden is \(32, 32\), the run's \(16,\)"
    ) as err:
        train(replace(tiny(room), init_actor=str(out / "model.pt"), hidden=(16,)), tmp_path / "x", progress=False)
    assert "\n" not in str(err.value)
    with pytest.raises(
        ValueError, match="'init_actor' = 'a.pt' is invalid; allowed: '', or a file with --algorithm ppo"
    ):
        preset("robust", init_actor="a.pt")
    with pytest.raises(ValueError, match="'critic_warmup' = 3 is invalid; allowed: 0, or an integer >= 1 with --alg"):
        preset("imitate", critic_warmup=3)
